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


def save_figure(fig, path, dpi: int = 110, rect=None):
    """Lay out, write and close a pyplot figure; returns the path as a ``Path``.

    ``rect``: the ``(left, bottom, right, top)`` part of the figure, in figure
    coordinates, the axes are laid out in (room for a figure legend); default all of it.
    """
    from pathlib import Path

    import matplotlib.pyplot as plt

    fig.tight_layout(rect=rect)
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
