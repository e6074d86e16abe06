"""Private helpers to validate and batch array arguments."""

from __future__ import annotations

import numpy as np

from .exceptions import InputError


def as_real(x, name: str) -> np.ndarray:
    """Return ``x`` as a float array, refusing what a cast would silently change.

    Raises:
        InputError: ``x`` is not numeric (a string, a ragged list), complex (the imaginary
            part would be dropped) or a date/time (it would become day counts).
    """
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as e:  # ragged nested lists
        raise InputError(
            f"{name} must be a numeric array of regular shape, got {type(x).__name__}: {e}",
            name,
        ) from e
    if raw.dtype.kind == "c":
        raise InputError(
            f"{name} holds complex values; give real numbers (np.real(...) if the imaginary "
            "part is known to be zero)",
            name,
        )
    if raw.dtype.kind in "mM":
        raise InputError(
            f"{name} holds dates or durations ({raw.dtype}); give SI numbers [s, rad, N, ...]",
            name,
        )
    if raw.dtype.kind not in "biuf":
        try:
            raw = np.asarray(raw, dtype=float)
        except (TypeError, ValueError) as e:
            raise InputError(
                f"{name} must be numeric, got {type(x).__name__} {x!r:.60}", name
            ) from e
    return np.asarray(raw, dtype=float)


def as_batch(x, width: int, name: str) -> tuple[np.ndarray, bool]:
    """Return ``x`` as a float array of shape (N, width) and whether it was a single row.

    Raises:
        InputError: Not a real numeric array (:func:`as_real`), wrong shape, or NaN or
            inf anywhere (the first bad sample is named).
    """
    arr = as_real(x, name)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise InputError(
            f"{name} must have shape ({width},) or (N, {width}), got {np.shape(x)}", name
        )
    check_finite(arr, name)
    return arr, single


def as_samples(x, count: int, name: str) -> np.ndarray:
    """Return a scalar or (N,) argument as a float array of shape (count,)."""
    arr = as_real(x, name)
    if arr.ndim == 0:
        arr = np.full(count, float(arr))
    elif arr.shape != (count,):
        raise InputError(
            f"{name} must be a scalar or have shape ({count},), got {arr.shape}", name
        )
    check_finite(arr, name)
    return arr


def as_tendon_force(f, count: int, name: str = "f") -> np.ndarray:
    """Return a tendon force [N], scalar or (N,), as a float array of shape (count,).

    A tendon pulls: ``f >= 0``; ``f = 0`` (a slack tendon) is allowed.

    Raises:
        InputError: Not real numbers of that shape, NaN or inf (:func:`as_samples`), or
            a negative force (the first such sample is named).
    """
    arr = as_samples(f, count, name)
    negative = arr < 0
    if np.any(negative):
        s = int(np.argmax(negative))
        where = f"sample {s}" if arr.ndim and count > 1 else "the sample"
        raise InputError(
            f"{name} is negative ({arr[s]:.6g} N) at {where}: a tendon pulls and cannot "
            f"push; give tendon forces >= 0 [N] (0: a slack tendon), e.g. clip the "
            "measured force at zero or drop that sample",
            name,
        )
    return arr


def as_vectors(x, count: int, name: str, width: int = 3) -> np.ndarray:
    """Return a (width,) or (count, width) argument as a float array of shape (count, width)."""
    arr, single = as_batch(x, width, name)
    if single:
        return np.repeat(arr, count, axis=0)
    if arr.shape[0] != count:
        raise InputError(
            f"{name} has {arr.shape[0]} rows but there are {count} samples; give one row "
            f"per sample or a single ({width},) vector",
            name,
        )
    return arr


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise :class:`InputError` naming the first non-finite entry of ``arr``."""
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        if arr.ndim == 2:  # (samples, columns)
            where = f"sample {int(bad[0])}, column {int(bad[1])}"
        elif arr.ndim == 1:
            where = f"entry {int(bad[0])}"
        else:
            where = "index [" + ", ".join(str(int(i)) for i in bad) + "]"
        raise InputError(
            f"{name} holds a non-finite value ({arr[tuple(bad)]}) at {where}; "
            "remove or repair that sample",
            name,
        )


def unbatch(result, keep: tuple[str, ...] = ()):
    """A frozen dataclass of batched results with its leading sample axis dropped.

    Every array field becomes its first row, except the fields named in ``keep`` (arrays
    that are not per sample, e.g. limits); other values are copied as they are.
    """
    import dataclasses

    values = {}
    for f in dataclasses.fields(result):
        v = getattr(result, f.name)
        values[f.name] = v[0] if isinstance(v, np.ndarray) and f.name not in keep else v
    return dataclasses.replace(result, **values)
