"""``handmodel estimate --temporal``: the whole log as one chain, its interval from the
log's time column, and the errors that name the fix."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_chunks import MODEL, _encoder_log

from handmodel import cli
from handmodel.cli import estimate as estimate_cli
from handmodel.sensing import logs


def _run(tmp_path: Path, name: str, extra: list[str], src: Path) -> tuple[int, Path]:
    dst = tmp_path / f"{name}.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)]
    return cli.main(argv + extra), dst


def test_the_whole_log_is_one_chain(tmp_path: Path, capsys, monkeypatch):
    """The per-sample estimate goes in blocks of samples; a temporal one weighs the whole
    log at once, so blocks smaller than the log change nothing."""
    src = logs.write_log(tmp_path / "log.npz", _encoder_log(30))
    lam = [f"lambda{j}" for j in (1, 2, 3)]
    code, whole = _run(tmp_path, "whole", ["--temporal", "smooth", "--hazard", "2"], src)
    assert code == 0, capsys.readouterr().err
    monkeypatch.setattr(estimate_cli, "BLOCK", 7)
    code, small = _run(tmp_path, "small", ["--temporal", "smooth", "--hazard", "2"], src)
    assert code == 0, capsys.readouterr().err
    a, b = logs.read_table(whole, finite=False), logs.read_table(small, finite=False)
    np.testing.assert_array_equal(a.data, b.data)
    assert a.meta["temporal"] == "smooth, hazard 2 1/s, dt 0.001 s"  # the log's 1 kHz
    code, per = _run(tmp_path, "per", [], src)
    assert code == 0
    c = logs.read_table(per, finite=False)
    assert "temporal" not in c.meta
    assert not np.array_equal(
        np.column_stack([a.column(x) for x in lam]), np.column_stack([c.column(x) for x in lam])
    )


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--temporal", "smooth", "--method", "paper"], "--method auto"),
        (["--hazard", "2"], "--temporal"),
        (["--temporal", "filter", "--chunk-size", "10"], "--chunk-size"),
        (["--temporal", "smooth", "--hazard", "-1"], "hazard"),
    ],
)
def test_bad_temporal_options_name_the_fix(tmp_path: Path, capsys, extra, match):
    src = logs.write_log(tmp_path / "log.npz", _encoder_log(10))
    code, dst = _run(tmp_path, "out", extra, src)
    assert code != 0 and not dst.exists()
    assert match in capsys.readouterr().err


def test_a_one_sample_log_is_refused(tmp_path: Path, capsys):
    src = logs.write_log(tmp_path / "log.npz", _encoder_log(1))
    code, dst = _run(tmp_path, "out", ["--temporal", "smooth"], src)
    assert code != 0 and not dst.exists()
    assert "one sample" in capsys.readouterr().err
