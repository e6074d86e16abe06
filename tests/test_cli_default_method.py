"""``handmodel estimate`` runs ``auto`` on logs by default, ``paper`` one flag away;
the library's ``ContactEstimator`` keeps ``paper``; long logs show a progress bar."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from test_chunks import MODEL, _encoder_log

import handmodel as hm
from handmodel import cli
from handmodel.designs import softhand
from handmodel.sensing import logs


def _parser():
    import argparse

    from handmodel.cli import estimate

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    estimate.register(sub)
    return parser, sub.choices["estimate"]


def test_estimate_defaults_to_auto_and_says_so():
    parser, sub = _parser()
    base = ["estimate", "--model", "m.toml", "--log", "l.csv", "--out", "o.csv"]
    assert parser.parse_args(base).method == "auto"
    assert parser.parse_args([*base, "--method", "paper"]).method == "paper"
    text = " ".join(sub.format_help().split())
    assert "default auto" in text and "--method paper" in text
    assert "ContactEstimator" in text  # whose default stays paper


def test_the_library_default_stays_paper():
    P = softhand.DEFAULTS
    assert hm.ContactEstimator(softhand.finger(), P.ligament(), P.r).method == "paper"


def test_estimate_on_a_log_runs_auto_unless_told(tmp_path: Path, capsys):
    src = logs.write_log(tmp_path / "log.npz", _encoder_log(40))
    out = {}
    for method in (None, "auto", "paper"):
        dst = tmp_path / f"forces_{method}.csv"
        argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)]
        argv += [] if method is None else ["--method", method]
        assert cli.main(argv) == 0, capsys.readouterr().err
        out[method] = logs.read_table(dst, finite=False)
    assert out[None].meta["method"] == "auto" and out["paper"].meta["method"] == "paper"
    np.testing.assert_array_equal(out[None].data, out["auto"].data)
    lam = [f"lambda{j}" for j in (1, 2, 3)]
    assert not np.array_equal(
        np.column_stack([out[None].column(c) for c in lam]),
        np.column_stack([out["paper"].column(c) for c in lam]),
    )


def test_chunked_estimate_advances_a_progress_bar(tmp_path: Path, capsys, monkeypatch):
    """On a terminal, ``--chunk-size`` shows a bar over the log's samples."""
    import sys

    from handmodel.cli import _chunked

    seen = []

    class Bar:
        n = 0

        def update(self, k):
            seen.append(k)

    import contextlib

    @contextlib.contextmanager
    def bar(total, desc):
        seen.append(("total", total))
        yield Bar()

    monkeypatch.setattr(_chunked, "bar", bar)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    src = logs.write_log(tmp_path / "log.csv", _encoder_log(50))
    dst = tmp_path / "f.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)]
    assert cli.main([*argv, "--chunk-size", "20", "--method", "paper"]) == 0
    assert seen == [("total", 50), 20, 20, 10]
