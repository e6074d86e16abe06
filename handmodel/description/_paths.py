"""Where a URDF's mesh ``filename`` points, kept inside the folders the user gave.

A URDF names files; read blindly, ``package://pkg/../../..``, an absolute path or a
``file://`` URL could make the viewer embed any readable file of the machine in a page.
:func:`resolve` maps a filename to a path and refuses it unless the path, symbolic links
followed, lies inside one of the *trusted folders*: the URDF's own folder, the
``package_dirs`` and the ``allow_paths`` given when loading.

Rules: ``package://NAME/rest`` is ``D/NAME/rest`` for the first package dir ``D`` where
that file exists, else ``NAME/rest`` in the URDF's folder (never the current directory);
``file://PATH`` and plain paths are taken as written, relative ones against the URDF's
folder.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import MeshPathError, URDFError


def _real(path: str | os.PathLike) -> str:
    return os.path.realpath(os.path.abspath(os.fspath(path)))


def _inside(path: str, root: str) -> bool:
    try:
        return os.path.commonpath([path, root]) == root
    except ValueError:  # different drives
        return False


def resolve(
    uri: str,
    base: Path | None,
    package_dirs: Sequence[str],
    allow_paths: Sequence[str] = (),
    link: str | None = None,
) -> Path:
    """The file a mesh ``filename`` names, inside a trusted folder.

    Args:
        uri: The filename as written in the URDF.
        base: The URDF's folder (``None`` for a URDF given as a string).
        package_dirs: Folders holding the ``package://`` packages.
        allow_paths: Further folders the user trusts.
        link: The link whose geometry names it, for messages.

    Raises:
        MeshPathError: The path leaves the trusted folders (naming the link, the path and
            the fix).
        URDFError: It is relative, or a package path with no package dirs, and the URDF
            has no folder to resolve it against.
    """
    who = f"link {link!r}: " if link else ""
    trusted = [base] if base is not None else []
    trusted += [Path(d) for d in package_dirs] + [Path(d) for d in allow_paths]
    roots = [_real(d) for d in trusted]
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        candidates = [Path(d) / rest for d in package_dirs]
        candidates += [base / rest] if base is not None else []
        existing = [c for c in candidates if os.path.isfile(c)]
        chosen = existing[0] if existing else (candidates[0] if candidates else None)
        if chosen is None:
            raise URDFError(
                f"{who}mesh {uri!r}: the URDF was given as a string and no package_dirs "
                "were given; pass package_dirs=[folder containing the package]"
            )
    else:
        written = uri[len("file://") :] if uri.startswith("file://") else uri
        if os.path.isabs(written):
            chosen = Path(written)
        elif base is not None:
            chosen = base / written
        else:
            raise URDFError(
                f"{who}mesh {uri!r} is a relative path and the URDF was given as a string "
                "(no folder to resolve it against); load the URDF from its file"
            )
    real = _real(chosen)
    if not any(_inside(real, root) for root in roots):
        folders = ", ".join(str(d) for d in trusted) or "(none)"
        raise MeshPathError(
            f"{who}mesh {uri!r} resolves to {real}, outside the folders the model may read "
            f"(the URDF's folder and package_dirs: {folders}); keep meshes inside them, or "
            "pass allow_paths=[folder] when loading to trust that folder",
            uri,
            link,
        )
    return Path(chosen)
