"""Long logs in chunks: the chunked reader, the incremental writer and
``handmodel estimate --chunk-size`` give exactly what the whole-log path gives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handmodel import cli
from handmodel.exceptions import LogFormatError, OutputError, ParameterError
from handmodel.sensing import logs
from handmodel.sensing.chunks import LogChunks, write_table_chunks

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "urdf" / "softhand_finger.toml"
HAND_MODEL = ROOT / "urdf" / "softhand_hand.toml"


def _encoder_log(n: int, m: int = 3, seed: int = 0) -> logs.Log:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    theta = 0.2 + 0.8 * rng.random((n, m))
    theta[n // 3, 0] = 2.5  # out of limits: flagged, still written
    current = 0.3 + 0.5 * rng.random(n)
    return logs.Log(time=t, current=current, theta=theta, meta={"ros_topic": "/x"})


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_chunks_concatenate_to_the_whole_log(tmp_path, suffix):
    log = _encoder_log(103)
    path = logs.write_log(tmp_path / f"log{suffix}", log)
    whole = logs.read_log(path)
    for size in (1, 10, 103, 1000):
        chunks = LogChunks(path, size)
        parts = list(chunks)
        assert [len(p.time) for p in parts[:-1]] == [size] * (len(parts) - 1)
        assert chunks.n_samples == 103
        for name in ("time", "current", "theta"):
            got = np.concatenate([getattr(p, name) for p in parts])
            np.testing.assert_array_equal(got, getattr(whole, name))
        assert chunks.meta == dict(whole.meta)


def test_errors_name_the_row_in_the_file(tmp_path):
    log = _encoder_log(50)
    path = logs.write_log(tmp_path / "log.csv", log)
    lines = path.read_text().splitlines(keepends=True)
    header = next(i for i, line in enumerate(lines) if line.startswith("time"))
    bad = lines.copy()
    bad[header + 37] = bad[header + 37].replace(",", ",abc,", 1).replace(",abc,", ",abc", 1)
    p = tmp_path / "bad.csv"
    p.write_text("".join(bad))
    with pytest.raises(LogFormatError, match="row 37") as e:
        list(LogChunks(p, 10))
    assert e.value.row == 37
    # time going back across a chunk boundary
    back = lines.copy()
    back[header + 21] = "0.0" + back[header + 21][back[header + 21].index(",") :]
    p.write_text("".join(back))
    with pytest.raises(LogFormatError, match="time does not increase") as e:
        list(LogChunks(p, 20))
    assert e.value.row == 21
    with pytest.raises(ParameterError, match="chunk_size"):
        LogChunks(path, 0)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_incremental_writer_equals_write_table(tmp_path, suffix):
    rng = np.random.default_rng(1)
    data = rng.normal(size=(57, 4))
    data[3, 1] = np.nan
    header = ["time [s]", "a [N]", "b [m]", "c [-]"]
    meta = {"k": "v"}
    one = logs.write_table(tmp_path / f"one{suffix}", header, data, meta)
    blocks = (data[s : s + 10] for s in range(0, 57, 10))
    two = write_table_chunks(tmp_path / f"two{suffix}", header, blocks, meta, rows=57)
    a, b = (logs.read_table(p, finite=False) for p in (one, two))
    np.testing.assert_array_equal(a.data, b.data)
    assert a.names == b.names and a.meta == b.meta
    if suffix == ".csv":
        assert one.read_bytes() == two.read_bytes()


def test_a_failing_block_leaves_no_file(tmp_path):
    header = ["time [s]", "a [N]"]

    def blocks():
        yield np.zeros((5, 2))
        raise RuntimeError("the estimate failed midway")

    dst = tmp_path / "out.csv"
    with pytest.raises(RuntimeError, match="midway"):
        write_table_chunks(dst, header, blocks())
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(LogFormatError, match="3 rows were written, 4 announced"):
        write_table_chunks(tmp_path / "out.npz", header, [np.zeros((3, 2))], rows=4)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(OutputError):
        write_table_chunks(tmp_path, header, [np.zeros((3, 2))])


@pytest.mark.parametrize(
    "model, m, suffix, method",
    [
        (MODEL, 3, ".csv", "paper"),
        (MODEL, 3, ".npz", "located"),
        (MODEL, 3, ".csv", "auto"),
        (HAND_MODEL, 14, ".csv", "paper"),
    ],
)
def test_chunked_estimate_equals_the_whole_log(tmp_path, capsys, model, m, suffix, method):
    src = logs.write_log(tmp_path / f"log{suffix}", _encoder_log(97, m))
    outs = []
    # the NumPy chain evaluates blocks of up to 16 samples with one cosine per angle and
    # larger ones by a recurrence (equal to round-off); the fused "paper" kernel is per
    # sample: any chunk size gives the same bits, other methods with chunks of > 16
    sizes = (None, 8, 40, 97, 500) if method == "paper" else (None, 40, 97, 500)
    for chunk in sizes:
        dst = tmp_path / f"forces_{chunk}{suffix}"
        argv = ["estimate", "--model", str(model), "--log", str(src), "--out", str(dst)]
        argv += ["--method", method]
        if chunk is not None:
            argv += ["--chunk-size", str(chunk)]
        assert cli.main(argv) == 0, capsys.readouterr().err
        outs.append(dst)
    ref = logs.read_table(outs[0], finite=False)
    assert len(ref.data) == 97 and ref.column("valid")[97 // 3] == 0
    for dst in outs[1:]:
        got = logs.read_table(dst, finite=False)
        np.testing.assert_array_equal(got.data, ref.data)
        assert got.names == ref.names and got.meta == ref.meta
        if suffix == ".csv":
            assert dst.read_bytes() == outs[0].read_bytes()


def test_chunked_estimate_refuses_imu_logs(tmp_path, capsys):
    from handmodel.designs import softhand
    from handmodel.sensing import synthetic

    finger = softhand.finger()
    t = np.arange(20) * 0.01
    q = np.full((20, 3), 0.3)
    log = synthetic.synthetic_log(finger, t, q, np.full(20, 5.0), (0, 0, -9.81))
    src = logs.write_log(tmp_path / "imu.csv", log)
    dst = tmp_path / "f.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)]
    assert cli.main([*argv, "--chunk-size", "5"]) == 2
    assert "drop --chunk-size" in capsys.readouterr().err
    assert not dst.exists()
