"""Every file the library writes goes through one atomic writer: old file kept on
failure, mode from the umask (or the replaced file), stale temporaries removed."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

import handmodel as hm
from handmodel import _io
from handmodel._optional import figure_format, save_figure


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


@pytest.fixture
def umask022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def _boom(fh):
    fh.write(b"partial")
    raise RuntimeError("writer failed half way")


def test_failing_writer_keeps_old_file_and_leaves_no_temporary(tmp_path):
    dst = tmp_path / "out.html"
    dst.write_text("old page")
    with pytest.raises(RuntimeError, match="half way"):
        _io.atomic_write(dst, _boom)
    assert dst.read_text() == "old page"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.html"]
    assert not _io._PENDING


def test_failing_figure_keeps_old_png(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    dst = tmp_path / "plot.png"
    dst.write_bytes(b"old png")
    fig = plt.figure()
    fig.savefig = lambda fh, **kw: _boom(fh)
    with pytest.raises(RuntimeError):
        save_figure(fig, dst)
    assert dst.read_bytes() == b"old png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plot.png"]


def test_figure_written_atomically_in_the_suffix_format(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    fig = plt.figure()
    fig.add_subplot().plot([0, 1], [0, 1])
    png = save_figure(fig, tmp_path / "a.png")
    assert png.read_bytes().startswith(b"\x89PNG")
    fig = plt.figure()
    svg = save_figure(fig, tmp_path / "a.svg")
    assert b"<svg" in svg.read_bytes()[:500]
    with pytest.raises(hm.OutputError, match=r"\.xyz is not an image format.*\.png"):
        figure_format(tmp_path / "a.xyz", "--plot")


def test_new_file_mode_follows_umask(tmp_path, umask022):
    p = _io.atomic_write_text(tmp_path / "new.txt", "x")
    assert _mode(p) == 0o644
    os.umask(0o077)
    q = _io.atomic_write_text(tmp_path / "private.txt", "x")
    assert _mode(q) == 0o600


def test_replacing_keeps_the_replaced_files_mode(tmp_path, umask022):
    p = tmp_path / "kept.txt"
    p.write_text("old")
    os.chmod(p, 0o644)
    _io.atomic_write_text(p, "new")
    assert (p.read_text(), _mode(p)) == ("new", 0o644)
    os.chmod(p, 0o640)
    _io.atomic_write_text(p, "newer")
    assert _mode(p) == 0o640


def test_stale_temporary_of_a_killed_write_is_removed(tmp_path):
    stale = tmp_path / ".forces.csv.abc123.tmp"
    stale.write_text("left by a killed write")
    other = tmp_path / ".other.csv.abc123.tmp"  # another file's: left alone
    other.write_text("x")
    hm.sensing.write_table(tmp_path / "forces.csv", ["time [s]"], [[0.0]])
    assert not stale.exists() and other.exists()


def test_pending_temporaries_are_removed_at_exit(tmp_path):
    """What a write still holds when the interpreter exits is removed by the exit hook."""
    tmp = tmp_path / ".x.1.tmp"
    tmp.write_text("in progress")
    _io._track(str(tmp))
    assert _io._HOOKED  # the hook is registered on the first write, not on import
    _io._remove_pending()
    assert not tmp.exists() and not _io._PENDING


def _under_a_file(d):
    (d / "file").write_text("x")
    return d / "file" / "out.csv"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: d, "is a directory"),
        (lambda d: _under_a_file(d), "is a file"),
        (lambda d: "/proc/out.csv", "cannot write"),
        (lambda d: "/dev/null", "not a regular file"),
    ],
)
def test_unwritable_destinations_are_named(tmp_path, make, message):
    target = make(tmp_path)
    with pytest.raises(hm.OutputError, match=message):
        _io.check_writable(target, what="--out")
    with pytest.raises(hm.OutputError, match=message):
        _io.atomic_write_text(target, "x", what="--out")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_named(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    try:
        with pytest.raises(hm.OutputError, match="ro"):
            _io.check_writable(ro / "out.csv")
    finally:
        os.chmod(ro, 0o755)


def test_design_urdfs_written_atomically(tmp_path, umask022):
    from handmodel.designs.planar import write_urdfs

    paths = write_urdfs(tmp_path)
    assert paths and all(_mode(p) == 0o644 for p in paths)
    assert all(p.read_text().startswith("<?xml") or "<robot" in p.read_text() for p in paths)
    assert not list(tmp_path.glob(".*.tmp"))
    assert np.all([p.stat().st_size > 0 for p in paths])
