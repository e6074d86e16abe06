"""xacro descriptions: expand a ``.xacro`` file (macros, arguments, includes) to URDF text.

Most published robot descriptions are xacro. The expansion is done by ``xacrodoc`` (the
optional extra ``xacro``: ``pip install 'handmodel[xacro]'``), which needs no ROS
installation. ``$(find pkg)`` is resolved through the same ``package_dirs`` as
``package://`` mesh paths: each folder of a ``package_dirs`` entry is a package of that
name. xacrodoc's package finder is reset around each expansion. ``package://`` paths are left
as written, for :func:`handmodel.description.urdf.load`
to resolve.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..exceptions import OptionalDependencyError, URDFError

#: File names taken as xacro (case-insensitive suffixes).
XACRO_SUFFIXES = (".xacro",)

_MISSING = re.compile(r"Package not found: (\S+)")
_ARG = re.compile(r"<\s*xacro:arg\b[^>]*\bname\s*=\s*[\"']([^\"']+)[\"']")


def is_xacro(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a xacro file (it ends with ``.xacro``)."""
    return str(path).lower().endswith(XACRO_SUFFIXES)


def declared_args(text: str) -> tuple[str, ...]:
    """The ``<xacro:arg name=...>`` names a xacro text declares, in order."""
    return tuple(dict.fromkeys(_ARG.findall(text)))


def expand(
    path: str | os.PathLike,
    args: Mapping[str, object] | None = None,
    package_dirs: Sequence[str | os.PathLike] = (),
) -> str:
    """The URDF text of a xacro file.

    Args:
        path: The ``.xacro`` file.
        args: ``{name: value}`` for the file's ``<xacro:arg>`` (as ``name:=value`` on
            the xacro command line); values are turned into strings.
        package_dirs: Folders whose sub-folders are the packages ``$(find pkg)`` names.

    Raises:
        OptionalDependencyError: ``xacrodoc`` is not installed (extra ``xacro``).
        URDFError: The file is missing, an argument is not declared by the file, a
            package is not found in ``package_dirs``, or xacro fails on the file.
    """
    try:
        from xacrodoc import XacroDoc, packages
    except ImportError as e:
        raise OptionalDependencyError("xacrodoc", "xacro", "reading .xacro files") from e

    path = Path(path)
    label = str(path)
    if not path.is_file():
        raise URDFError("no such file; give the path to a .xacro file", label)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise URDFError(f"cannot read the file ({e})", label) from e
    subargs = {str(k): _arg_text(v) for k, v in (args or {}).items()}
    _check_args(subargs, text, label)
    packages.reset()  # only these package_dirs: nothing left from an earlier call
    packages.update_package_cache(_packages(package_dirs))
    captured = io.StringIO()
    try:
        with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
            doc = XacroDoc.from_file(path, walk_up=False, subargs=subargs, resolve_packages=False)
            return doc.to_urdf_string()
    except Exception as e:  # xacro raises assorted types (XacroException, NameError, ...)
        missing = _MISSING.search(str(e))
        if missing:
            dirs = ", ".join(map(str, package_dirs)) or "none given"
            raise URDFError(
                f"xacro cannot find package {missing.group(1)} named by $(find ...) "
                f"(package_dirs: {dirs}); add the folder that contains it to "
                "package_dirs=[...]",
                label,
            ) from e
        detail = captured.getvalue().strip().splitlines()
        where = f" ({detail[-1]})" if detail else ""
        raise URDFError(f"xacro cannot expand it: {e}{where}", label) from e
    finally:
        packages.reset()


def _arg_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _check_args(subargs: Mapping[str, str], text: str, label: str) -> None:
    """Every given argument is one the file declares."""
    declared = declared_args(text)
    unknown = [k for k in subargs if k not in declared]
    if unknown:
        names = ", ".join(repr(a) for a in declared) or "(none)"
        raise URDFError(
            f"xacro argument {unknown[0]!r} is not declared by the file (its <xacro:arg>s: "
            f"{names}); fix the name in xacro_args",
            label,
        )


def _packages(package_dirs: Sequence[str | os.PathLike]) -> dict[str, str]:
    """``{package: folder}`` for every sub-folder of the ``package_dirs`` and for each
    folder itself (first wins)."""
    found: dict[str, str] = {}
    for d in package_dirs:
        root = Path(d).resolve()
        if not root.is_dir():
            continue
        for sub in sorted(root.iterdir()):
            if sub.is_dir():
                found.setdefault(sub.name, str(sub))
        found.setdefault(root.name, str(root))  # a package given itself
    return found
