"""The forces the viewer draws, normalised once: :class:`ForceFrame`.

The viewer accepts forces as an :class:`~handmodel.Estimate` (one finger), a
:class:`~handmodel.HandEstimate` (every finger of a hand), an array of force values [N],
or a mapping ``{finger: Estimate or array}``; :func:`finger_inputs` checks them with the
coordinates once: :func:`per_finger` splits each value into one part per finger and
:func:`force_frames` turns one finger's part into a :class:`ForceFrame` per instant.
An Estimate is drawn where it says: its ``points`` (which may be located on the phalanx
surface) and its ``vectors`` (which include any tangential part); the finger's contact
model is evaluated only for plain arrays.

Frames: the finger's base frame; points in [m], forces in [N].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..estimation.hand import HandEstimate
from ..estimation.problem import Estimate
from ..exceptions import InputError, UnknownNameError


def _numbers(value, what: str) -> np.ndarray:
    """``value`` as a float array; text, complex or object values are an InputError."""
    try:
        arr = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (ValueError, TypeError) as e:  # a ragged list, say
        raise InputError(f"{what} must be an array of real numbers ({e})", what) from e
    if arr.dtype.kind not in "biuf":
        raise InputError(
            f"{what} must be real numbers, got {type(value).__name__} of dtype {arr.dtype} "
            f"({value!r:.60})",
            what,
        )
    return arr.astype(float, copy=False)


@dataclass(frozen=True)
class ForceFrame:
    """One finger's forces at one instant, in its base frame, ready to draw.

    Attributes:
        points: (m, 3) tail of each phalanx's arrow, its contact point [m].
        normals: (m, 3) unit contact direction of each phalanx (true forces are drawn
            along it).
        forces: (m,) estimated force of each phalanx on the object along
            ``directions`` [N]; a negative one points the other way.
        directions: (m, 3) unit direction of each estimated force.
        std: (m,) standard deviation of ``forces`` [N] (>= 0), or ``None``.
        true: (m,) true or measured force of each phalanx along ``normals`` [N], or
            ``None``.
        span: (m, 2) least and greatest force of each phalanx [N] where the torques do
            not determine it (drawn as a range bar along ``directions``), rows of
            ``nan`` where they do; or ``None``. ``hi`` may be ``inf`` (unbounded).

    Raises:
        InputError: Shapes disagree, a value is not finite, ``std`` < 0, or a range
            with ``lo > hi`` or a non-finite ``lo``.
    """

    points: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    directions: np.ndarray
    std: np.ndarray | None = None
    true: np.ndarray | None = None
    span: np.ndarray | None = None

    def __post_init__(self) -> None:
        forces = _numbers(self.forces, "forces").reshape(-1)
        m = len(forces)
        fields = {"forces": forces}
        for name in ("points", "normals", "directions"):
            fields[name] = _checked(getattr(self, name), name, (m, 3))
        for name in ("std", "true"):
            if getattr(self, name) is not None:
                fields[name] = _checked(getattr(self, name), name, (m,))
        if not np.all(np.isfinite(forces)):
            raise InputError(f"forces must be finite [N], got {forces}", "forces")
        if "std" in fields and np.any(fields["std"] < 0):
            raise InputError(f"std must be standard deviations >= 0 [N], got {self.std}", "std")
        if self.span is not None:
            fields["span"] = checked_span(self.span, m)
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    @property
    def m(self) -> int:
        """Number of phalanges."""
        return len(self.forces)

    @property
    def vectors(self) -> np.ndarray:
        """(m, 3) estimated force of each phalanx on the object [N]."""
        return self.forces[:, None] * self.directions

    @classmethod
    def from_vectors(cls, points, normals, vectors, std=None, true=None, span=None) -> ForceFrame:
        """The frame of force vectors [N]: each drawn along itself with its magnitude;
        a zero vector along its normal.

        Args:
            points: (m, 3) contact points [m].
            normals: (m, 3) unit contact directions.
            vectors: (m, 3) force of each phalanx on the object [N].
            std: (m,) standard deviations of the forces [N], or ``None``.
            true: (m,) true or measured forces along ``normals`` [N], or ``None``.
        """
        v = _numbers(vectors, "vectors")
        n = _numbers(normals, "normals")
        size = np.linalg.norm(v, axis=-1)
        safe = np.where(size > 0, size, 1.0)[..., None]
        directions = np.where(size[..., None] > 0, v / safe, n)
        return cls(points, n, size, directions, std, true, span)


def checked_span(value, m: int) -> np.ndarray:
    """(m, 2) force ranges [N]: each row ``lo <= hi`` (``hi`` may be ``inf``), or both
    ``nan`` (no range).

    Raises:
        InputError: Another shape, a half-given row, ``lo`` not finite, or ``lo > hi``.
    """
    arr = _numbers(value, "force_range")
    if arr.shape != (m, 2):
        raise InputError(f"force_range must have shape ({m}, 2), got {arr.shape}", "force_range")
    none = np.isnan(arr).all(axis=1)
    given = arr[~none]
    if np.isnan(given).any() or not np.all(np.isfinite(given[:, 0])):
        raise InputError(
            f"force_range rows must be [lo, hi] with lo finite (hi may be inf), or both nan "
            f"(no range), got {arr.tolist()}",
            "force_range",
        )
    if np.any(given[:, 0] > given[:, 1]):
        raise InputError(
            f"force_range rows must have lo <= hi [N], got {arr.tolist()}", "force_range"
        )
    return arr


def _checked(value, name: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = _numbers(value, name)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite with shape {shape}, got {arr.shape}", name)
    return arr


# ---------------------------------------------------------------------- splitting
def per_finger(value, what: str, names: Sequence[str], sizes: Sequence[int]) -> list:
    """One part of ``value`` per finger, in ``names`` order.

    Args:
        value: ``{finger: part}``, a :class:`~handmodel.HandEstimate`, one finger's part
            (with one finger), or every finger's values concatenated along the last axis.
        what: The argument's name, for error messages.
        names: The fingers.
        sizes: Each finger's number of values along the last axis.

    Raises:
        UnknownNameError: A mapping names a finger the viewer does not draw.
        InputError: A mapping misses a finger; a concatenation has the wrong length.
    """
    if isinstance(value, HandEstimate):
        value = value.fingers
    if isinstance(value, Mapping):
        return _from_mapping(value, what, names)
    if len(names) == 1:
        return [value]
    if isinstance(value, Estimate):
        raise InputError(
            f"{what}: an Estimate holds one finger's forces; for a hand give a HandEstimate "
            "or {finger: Estimate}",
            what,
        )
    return _from_concatenation(value, what, names, sizes)


def _from_mapping(value: Mapping, what: str, names: Sequence[str]) -> list:
    for key in value:
        if key not in names:
            raise UnknownNameError("finger", str(key), names, f"in {what}")
    missing = [n for n in names if n not in value]
    if missing:
        raise InputError(f"{what} has no entry for finger(s) {', '.join(missing)}", what)
    return [value[n] for n in names]


def _from_concatenation(value, what: str, names: Sequence[str], sizes: Sequence[int]) -> list:
    arr = _numbers(value, what)
    total = int(sum(sizes))
    if arr.ndim == 0 or arr.shape[-1] != total:
        raise InputError(
            f"{what} for a hand must be {{finger: values}} or {total} numbers per frame "
            f"(fingers {', '.join(names)} in order), got shape {arr.shape}",
            what,
        )
    return np.split(arr, np.cumsum(sizes)[:-1], axis=-1)


def rows(value, what: str, name: str, size: int, count: int | None) -> np.ndarray:
    """A finger's values as a (frames, size) array.

    Args:
        value: (size,) or (1, size) for one instant (``count=None``); (count, size)
            for ``count`` frames.
        what: The argument's name, for error messages.
        name: The finger's name, for error messages.
        size: Values per frame.
        count: Number of frames (0: any), or ``None`` for one instant.

    Raises:
        InputError: Not real numbers, wrong shape, not finite, no frames, or another
            number of frames.
    """
    arr = _numbers(value, what)
    if count is None:
        if arr.shape not in ((size,), (1, size)) or not np.all(np.isfinite(arr)):
            raise InputError(
                f"{what} of finger {name!r} must be {size} finite numbers, got shape {arr.shape}",
                what,
            )
        return arr.reshape(1, size)
    if arr.ndim != 2 or arr.shape[1] != size or not np.all(np.isfinite(arr)):
        raise InputError(
            f"{what} of finger {name!r} must be finite with shape (T, {size}), got {arr.shape}",
            what,
        )
    if len(arr) == 0:
        raise InputError(f"{what} of finger {name!r} has no frames; give at least one", what)
    if count and len(arr) != count:
        raise InputError(f"{what} has {len(arr)} frames, q has {count}", what)
    return arr


def _samples(value, name: str, frames: int, m: int) -> np.ndarray:
    """An Estimate's (m, 3) or (N, m, 3) field as (frames, m, 3)."""
    arr = _numbers(value, name)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.shape[1:] != (m, 3) or len(arr) not in (1, frames):
        raise InputError(
            f"the Estimate's {name} have shape {arr.shape}; expected ({frames}, {m}, 3)",
            "forces",
        )
    return np.broadcast_to(arr, (frames, m, 3))


def _span_rows(value, name: str, m: int, count: int | None) -> np.ndarray:
    """A finger's force ranges as (frames, m, 2) [N] (checked per frame)."""
    arr = _numbers(value, "force_range")
    if count is None and arr.shape == (m, 2):
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (m, 2) or (count and len(arr) != count):
        want = f"({m}, 2)" if count is None else f"({count}, {m}, 2)"
        raise InputError(
            f"force_range of finger {name!r} must have shape {want}, got {arr.shape}",
            "force_range",
        )
    for a in arr:
        checked_span(a, m)
    return arr


def force_frames(finger, name: str, q, forces, *, std=None, true=None, span=None, single: bool):
    """One finger's :class:`ForceFrame` per frame.

    Args:
        finger: The :class:`~handmodel.Finger`.
        name: Its name in the viewer, for error messages.
        q: (frames, n) coordinates [rad], already checked.
        forces: An :class:`~handmodel.Estimate`, force values [N], or ``None`` (no
            estimated forces).
        std: Standard deviations [N] overriding the Estimate's, or ``None``.
        true: True or measured forces [N], or ``None``.
        span: Force ranges [N] (m, 2) or (frames, m, 2) (see :class:`ForceFrame`), or
            ``None``.
        single: One instant (values (m,) or (1, m)), else one row per frame of ``q``.

    Returns:
        One :class:`ForceFrame` per row of ``q``.

    Raises:
        InputError: A value has the wrong shape or number of frames, or is not finite.
    """
    frames, m = len(q), finger.m
    count = None if single else frames

    def checked(value, what: str) -> np.ndarray | None:
        return None if value is None else rows(value, what, name, m, count)

    tr = checked(true, "true_forces")
    sp = None if span is None else _span_rows(span, name, m, count)
    if isinstance(forces, Estimate):
        checked(forces.forces, "forces")
        sd = checked(forces.std if std is None else std, "std")
        pts, normals, vectors = (
            _samples(value, what, frames, m)
            for value, what in (
                (forces.points, "points"),
                (forces.directions, "directions"),
                (forces.vectors, "vectors"),
            )
        )
        return [
            ForceFrame.from_vectors(
                pts[t], normals[t], vectors[t], _row(sd, t), _row(tr, t), _row(sp, t)
            )
            for t in range(frames)
        ]
    values = np.zeros((frames, m)) if forces is None else rows(forces, "forces", name, m, count)
    sd = checked(std, "std")
    pts, normals, _ = finger.contact_frames(q)
    return [
        ForceFrame(
            pts[t], normals[t], values[t], normals[t], _row(sd, t), _row(tr, t), _row(sp, t)
        )
        for t in range(frames)
    ]


def _row(arr: np.ndarray | None, t: int) -> np.ndarray | None:
    return None if arr is None else arr[t]


def hand_estimate_arrays(forces, span, sizes: Sequence[int]):
    """A hand-level :class:`~handmodel.Estimate` (every phalanx of several fingers, as
    :class:`~handmodel.estimation.shared.SharedHandEstimator` returns) as drawable force
    values: the forces it determines (0 elsewhere, never one solution picked) and, unless
    ``span`` is given, the ranges of those it does not. Anything else is returned as is.
    """
    if (
        len(sizes) < 2
        or not isinstance(forces, Estimate)
        or forces.force_range is None
        or np.shape(forces.forces)[-1] != sum(sizes)
    ):
        return forces, span
    det = np.asarray(forces.determined, bool) if forces.determined is not None else None
    if det is None:
        det = np.isfinite(forces.forces)
    values = np.where(det, np.nan_to_num(np.asarray(forces.forces, float)), 0.0)
    if span is None:
        span = np.where(det[..., None], np.nan, np.asarray(forces.force_range, float))
    return values, span


def _split_span(span, names: Sequence[str], sizes: Sequence[int]) -> list:
    """One part of the force ranges per finger: from ``{finger: ranges}`` or every
    finger's concatenated along the phalanx axis (..., m, 2)."""
    if isinstance(span, Mapping):
        return _from_mapping(span, "force_range", names)
    arr = _numbers(span, "force_range")
    total = int(sum(sizes))
    if arr.ndim < 2 or arr.shape[-2:] != (total, 2):
        raise InputError(
            f"force_range must be {{finger: ranges}} or ({total}, 2) per frame (fingers "
            f"{', '.join(names)} in order), got shape {arr.shape}",
            "force_range",
        )
    return np.split(arr, np.cumsum(sizes)[:-1], axis=-2)


def finger_inputs(fingers, q, forces, true_forces=None, std=None, *, single: bool, span=None):
    """Every finger's coordinates and forces, checked and normalised once.

    Args:
        fingers: ``[(name, Finger)]`` in drawing order.
        q: Coordinates [rad]: one finger's, ``{finger: q}``, or every finger's
            concatenated; (n,) for one instant, (T, n) for ``T`` frames.
        forces: Estimated forces (see :func:`force_frames`), per finger as
            :func:`per_finger` splits them, or ``None``.
        true_forces: True or measured forces [N], or ``None``.
        std: Standard deviations of ``forces`` [N], or ``None``.
        single: One instant, else frames (their number set by ``q``).
        span: Force ranges [N] (m, 2) per frame, concatenated or ``{finger: ranges}``
            (see :class:`ForceFrame`), or ``None``; a hand-level Estimate brings its own
            (:func:`hand_estimate_arrays`).

    Returns:
        ``(qs, frames)``: per finger, (T, n) coordinates and ``T`` :class:`ForceFrame`
        values (``T = 1`` for one instant).

    Raises:
        InputError, UnknownNameError: A value does not fit the fingers.
    """
    names = [n for n, _ in fingers]
    sizes_m = [f.m for _, f in fingers]
    qs: list[np.ndarray] = []
    for part, (name, f) in zip(per_finger(q, "q", names, [f.n for _, f in fingers]), fingers):
        count = None if single else (len(qs[0]) if qs else 0)
        qs.append(rows(part, "q", name, f.n, count))

    def split(value, what: str) -> list:
        return [None] * len(names) if value is None else per_finger(value, what, names, sizes_m)

    forces, span = hand_estimate_arrays(forces, span, sizes_m)
    spans = [None] * len(names) if span is None else _split_span(span, names, sizes_m)
    parts = zip(
        fingers,
        qs,
        split(forces, "forces"),
        split(true_forces, "true_forces"),
        split(std, "std"),
        spans,
    )
    frames = [
        force_frames(f, name, qf, fp, std=sp, true=tp, span=rg, single=single)
        for (name, f), qf, fp, tp, sp, rg in parts
    ]
    return qs, frames
