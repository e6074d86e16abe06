"""Coordinates several fingers share: one motor across fingers.

A rigid coupling (``<mimic>``) may tie the joints of several fingers to one master joint:
on a Robotiq 2F-85/2F-140 the motor joint ``finger_joint`` moves every joint of both
fingers. Each such finger keeps that master as one of its coordinates; the hand's
coordinates are every finger's coordinates, each once, in the order the fingers first
name them (:func:`hand_coordinates`), and :func:`shared_coordinates` says which
coordinates several fingers share.

Frames and signs are the fingers' (:mod:`handmodel.model.finger`): the base frame is the
URDF's root link, coordinates are master joint angles [rad], contact forces are the normal
forces the phalanges exert on the object [N]. The hand's contact map stacks the fingers'
maps (:func:`stack`): the generalised force on hand coordinate ``i`` per newton on phalanx
``k`` of finger ``f`` is ``J_r,f^T[i_f, k]`` where ``i_f`` is coordinate ``i``'s position
among ``f``'s coordinates, and 0 if ``f`` does not have coordinate ``i``. Because every
finger's coupling is a column selection of the hand coupling ``S`` (one column per
coordinate over every model joint), this equals ``n^T J_full(q_full) S`` over all contacts:
a shared coordinate's balance involves the contacts of every finger it moves.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..exceptions import InputError

__all__ = [
    "finger_indices",
    "hand_coordinates",
    "hand_limits",
    "join",
    "shared_coordinates",
    "stack",
]


def hand_coordinates(fingers: Mapping[str, Any]) -> tuple[str, ...]:
    """Every finger's coordinates, each once, in the order the fingers first name them."""
    out: list[str] = []
    for f in fingers.values():
        out += [c for c in f.coordinate_names if c not in out]
    return tuple(out)


def shared_coordinates(fingers: Mapping[str, Any]) -> dict[str, tuple[str, ...]]:
    """``{coordinate: (finger, ...)}`` for every coordinate two or more fingers have."""
    owners: dict[str, list[str]] = {}
    for name, f in fingers.items():
        for c in f.coordinate_names:
            owners.setdefault(c, []).append(name)
    return {c: tuple(v) for c, v in owners.items() if len(v) > 1}


def finger_indices(fingers: Mapping[str, Any], coordinates) -> dict[str, np.ndarray]:
    """``{finger: (n_f,) int}``: where each finger's coordinates sit in ``coordinates``."""
    pos = {c: i for i, c in enumerate(coordinates)}
    out = {}
    for name, f in fingers.items():
        idx = np.array([pos[c] for c in f.coordinate_names], dtype=np.intp)
        idx.setflags(write=False)
        out[name] = idx
    return out


def hand_limits(
    fingers: Mapping[str, Any], indices: Mapping[str, np.ndarray], n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(n,) lower and upper limits [rad] of each hand coordinate: the tightest over the
    fingers that have it (``-inf``/``inf`` where none limits it)."""
    lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    for k, f in fingers.items():
        idx = indices[k]
        lower[idx] = np.maximum(lower[idx], f.lower)
        upper[idx] = np.minimum(upper[idx], f.upper)
    return lower, upper


def as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice when it is a run of consecutive indices, else itself."""
    if len(idx) and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    if not len(idx):
        return slice(0, 0)
    return idx


def join(
    parts: Mapping[str, np.ndarray],
    indices: Mapping[str, np.ndarray],
    n: int,
    shared: Mapping[str, tuple[str, ...]],
    names,
    tol: float = 1e-12,
) -> np.ndarray:
    """The hand vector(s) (N, n) from ``{finger: (N, n_f)}``.

    A shared coordinate is given once per finger that has it: the values must agree.

    Raises:
        InputError: Two fingers give a shared coordinate different values (the message
            names the coordinate, both fingers and the values).
    """
    count = len(next(iter(parts.values())))
    out = np.full((count, n), np.nan)
    given_by: dict[int, str] = {}
    for k, arr in parts.items():
        idx = indices[k]
        for col, i in enumerate(idx):
            if int(i) in given_by:
                diff = np.abs(out[:, i] - arr[:, col])
                bad = np.flatnonzero(diff > tol * np.maximum(1.0, np.abs(arr[:, col])))
                if len(bad):
                    s = int(bad[0])
                    raise InputError(
                        f"coordinate {names[i]!r} is shared by fingers "
                        f"{', '.join(shared[names[i]])}; q[{given_by[int(i)]!r}] gives it "
                        f"{out[s, i]:.9g} but q[{k!r}] gives {arr[s, col]:.9g} [rad] at "
                        "sample "
                        f"{s}: give every finger the same value, or the hand vector",
                        "q",
                    )
            else:
                out[:, i] = arr[:, col]
                given_by[int(i)] = k
    return out


def stack(maps: Mapping[str, np.ndarray], indices: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """The hand's contact map (N, n, m_total) [m] from ``{finger: (N, n_f, m_f)}``.

    Column blocks follow the fingers' order; each finger's rows go to its coordinates'
    rows of the hand (see the module docstring); a finger contributes nothing to the
    rows of the coordinates it does not have.
    """
    blocks = list(maps.values())
    N = blocks[0].shape[0] if blocks else 0
    m = sum(b.shape[2] for b in blocks)
    out = np.zeros((N, n, m))
    col = 0
    for k, A in maps.items():
        mk = A.shape[2]
        out[:, indices[k], col : col + mk] = A
        col += mk
    return out
