"""Private helpers for the optional extras: plots (matplotlib), progress bars (tqdm)."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

from .exceptions import OptionalDependencyError


def require(package: str, extra: str, feature: str) -> None:
    """Check that ``package`` is installed, without importing it (for checks made before
    any work starts).

    Raises:
        OptionalDependencyError: It is not; the message names ``feature`` and the pip
            command installing ``handmodel[extra]``.
    """
    try:
        found = importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise OptionalDependencyError(package, extra, feature)


def pyplot(feature: str):
    """``matplotlib.pyplot`` on the non-interactive Agg backend.

    Args:
        feature: What needs it, for the error message.

    Raises:
        OptionalDependencyError: matplotlib is not installed (extra ``plot``).
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise OptionalDependencyError("matplotlib", "plot", feature) from e
    return plt


def progress(
    iterable: Iterable,
    enabled: bool | None,
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
) -> Iterable:
    """Wrap ``iterable`` in a tqdm bar.

    Args:
        iterable: What to iterate over.
        enabled: ``None``: a bar if tqdm is installed; ``True``: always (raising if it is
            not); ``False``: never.
        total: Number of items, if ``iterable`` has no length.
        desc: The bar's label.
        unit: The bar's unit.

    Raises:
        OptionalDependencyError: ``enabled`` is True and tqdm is not installed.
    """
    if enabled is False:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError as e:
        if enabled:
            raise OptionalDependencyError("tqdm", "progress", "a progress bar") from e
        return iterable
    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False)


def figure_format(path, what: str = "figure") -> str:
    """The image format of a figure file, from its suffix (``.png``, ``.pdf``, ``.svg``).

    Raises:
        OptionalDependencyError: matplotlib is not installed (extra ``plot``).
        OutputError: The suffix is not a format matplotlib writes (naming those it does).
    """
    from pathlib import Path

    from .exceptions import OutputError

    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError as e:
        raise OptionalDependencyError("matplotlib", "plot", what) from e
    fmt = Path(path).suffix.lower().lstrip(".")
    formats = FigureCanvasBase.get_supported_filetypes()
    if fmt not in formats:
        raise OutputError(
            f"{what}: cannot write {path}: {('.' + fmt) if fmt else 'no suffix'} is not an "
            f"image format; end the name with one of {', '.join('.' + f for f in formats)}",
            str(path),
        )
    return fmt


def save_figure(fig, path, dpi: int = 110, rect=None, what: str = "figure"):
    """Lay out, write atomically (:func:`handmodel._io.atomic_write`) and close a figure
    (pyplot's or a bare ``matplotlib.figure.Figure``); returns the path as a ``Path``.

    ``rect``: the ``(left, bottom, right, top)`` part of the figure, in figure
    coordinates, the axes are laid out in (room for a figure legend); default all of it.
    The format follows the suffix (:func:`figure_format`).

    Raises:
        OutputError: The suffix is no image format, or the file cannot be written; an
            existing file is then left as it was.
    """
    from ._io import atomic_write

    fmt = figure_format(path, what)
    fig.tight_layout(rect=rect)
    try:
        return atomic_write(path, lambda fh: fig.savefig(fh, dpi=dpi, format=fmt), what=what)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
