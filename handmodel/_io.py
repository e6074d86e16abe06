"""Output files: every file the library writes goes through :func:`atomic_write`.

A write goes to a hidden temporary file in the destination's folder, is flushed to disk,
then renamed over the destination: a failure or a kill leaves either the old file or
none, never a partial one. The new file gets the mode any other tool would give it
(``0666`` less the umask, or the mode of the file it replaces). Temporary files left by
a killed write (``.<name>.*.tmp``) are removed on the next write to the same name, and
any this process still holds (a write interrupted in another thread) on normal exit.
:func:`check_writable` tells, before any work is done, whether a destination can be
written.
"""

from __future__ import annotations

import atexit
import os
import stat
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import IO

from .exceptions import OutputError

_TMP_SUFFIX = ".tmp"
#: Temporaries of writes in progress, removed on normal exit if any remain.
_PENDING: set[str] = set()
_LOCK = threading.Lock()
_HOOKED: list[bool] = []


def _track(tmp: str) -> None:
    with _LOCK:
        if not _HOOKED:  # registered on the first write, not on import
            atexit.register(_remove_pending)
            _HOOKED.append(True)
        _PENDING.add(tmp)


def _untrack(tmp: str) -> None:
    with _LOCK:
        _PENDING.discard(tmp)


def _remove_pending() -> None:
    """Remove the temporaries of writes that never finished (run at exit)."""
    with _LOCK:
        for tmp in list(_PENDING):
            Path(tmp).unlink(missing_ok=True)
        _PENDING.clear()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _target_mode(path: Path) -> int:
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _remove_stale(path: Path) -> None:
    """Remove temporaries of earlier, killed writes to ``path``."""
    for tmp in path.parent.glob(f".{path.name}.*{_TMP_SUFFIX}"):
        try:
            tmp.unlink()
        except OSError:
            pass


def _check_target(path: Path, what: str) -> None:
    """Refuse a directory or a special file (a device, a pipe) as the destination."""
    if path.is_dir():
        raise OutputError(f"{what}: {path} is a directory; give a file name", str(path))
    if path.exists() and not path.is_file():
        raise OutputError(
            f"{what}: {path} is not a regular file (a device or a pipe?); give a file name",
            str(path),
        )


def _existing_folder(path: Path, what: str) -> Path:
    """The nearest existing folder above ``path``; refuse a regular file on the way."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(
            f"{what}: cannot write {path}: {folder} is a file, not a folder", str(path)
        )
    return folder


def atomic_write(
    path: str | os.PathLike, write: Callable[[IO[bytes]], object], *, what: str = "output"
) -> Path:
    """Write a file atomically through ``write(binary_file_object)``.

    Args:
        path: The destination; its folder is created if missing.
        write: Writes the content to the binary file object it is given.
        what: What the file is, for error messages (e.g. ``"--out"``).

    Returns:
        The destination path.

    Raises:
        OutputError: The destination cannot be written (a directory, a read-only or
            missing folder, a path under a regular file); nothing is left behind.
    """
    path = Path(path)
    _check_target(path, what)
    _existing_folder(path, what)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=_TMP_SUFFIX, dir=path.parent)
    except OSError as e:
        raise OutputError(f"{what}: cannot write {path}: {e.strerror or e}", str(path)) from e
    _track(tmp)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _target_mode(path))
        os.replace(tmp, path)
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(f"{what}: cannot write {path}: {e.strerror or e}", str(path)) from e
        raise
    finally:
        _untrack(tmp)
    return path


def check_writable(path: str | os.PathLike, *, what: str = "output") -> Path:
    """Check, without writing it, that :func:`atomic_write` can write ``path``.

    A temporary file is created and removed in the destination's folder (or the
    nearest existing folder above it, which the write would create folders in).

    Returns:
        The destination path.

    Raises:
        OutputError: ``path`` is a directory, lies under a regular file, or its folder
            cannot be written (read-only, no permission, a virtual file system).
    """
    path = Path(path)
    _check_target(path, what)
    folder = _existing_folder(path, what)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=_TMP_SUFFIX, dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise OutputError(
            f"{what}: cannot write {path}: {folder}: {e.strerror or e}; choose another folder",
            str(path),
        ) from e
    return path


def atomic_write_text(path: str | os.PathLike, text: str, *, what: str = "output") -> Path:
    """Write UTF-8 text atomically (see :func:`atomic_write`)."""
    data = text.encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data), what=what)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, what: str = "output") -> Path:
    """Write bytes atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda fh: fh.write(data), what=what)
