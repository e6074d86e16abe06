"""External loads on the phalanges of a finger, for many cases at once.

A :class:`Loads` holds, per case and phalanx, one force at one point plus one pure
moment: the part of the force fixed in the phalanx frame (a follower load, as a contact
force) and the part fixed in the base frame (a dead load, as a weight). It is the input
of :class:`handmodel.sim.QuasiStaticSolver`; :meth:`Loads.from_contact_forces` converts
the estimators' convention (forces the phalanges exert on the object) into it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import check_finite
from ..exceptions import InputError
from ..model.finger import Finger

__all__ = ["Loads"]


def _per_phalanx(x, N: int, m: int, width: int | None, name: str) -> np.ndarray:
    """Broadcast a load array to (N, m, width) or (N, m), naming the argument on error."""
    shape = (N, m) if width is None else (N, m, width)
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be numeric", name) from e
    try:
        out = np.array(np.broadcast_to(arr, shape))
    except ValueError:
        single = "(m,)" if width is None else f"(m, {width})"
        raise InputError(
            f"{name} has shape {arr.shape}; give {single} for all cases or "
            f"{shape[:1] + shape[1:]} per case (m = {m} phalanges)",
            name,
        ) from None
    check_finite(out, name)
    out.setflags(write=False)
    return out


def _local_axes(finger: Finger) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) contact normals and (m, 3) phalanx directions, each in its link frame."""
    normals = finger.contact_directions_local
    along = finger.phalanx_directions
    return normals, along


@dataclass(frozen=True)
class Loads:
    """External loads **on** the phalanges of a finger, for N cases.

    Every phalanx ``k`` carries one force at one point plus one pure moment (zero by
    default). The force is split into a part fixed in the phalanx frame (a follower
    load, as a contact force normal or tangential to the phalanx) and a part fixed in
    the base frame (a dead load, as a weight).

    Attributes:
        force: (N, m, 3) force on each phalanx in its link frame [N] (follower).
        point: (N, m, 3) point of application in the link frame [m].
        moment: (N, m) pure moment on each phalanx about the finger's flexion axis
            ``finger.flexion_axis`` [N m]; positive in the sense that flexes the finger.
        base_force: (N, m, 3) force on each phalanx in the base frame [N] (dead load),
            applied at the same point.
    """

    force: np.ndarray
    point: np.ndarray
    moment: np.ndarray
    base_force: np.ndarray

    if TYPE_CHECKING:  # the constructor takes array-likes; __post_init__ stores arrays

        def __init__(
            self, force: ArrayLike, point: ArrayLike, moment: ArrayLike, base_force: ArrayLike
        ) -> None: ...

    def __post_init__(self) -> None:
        f = np.asarray(self.force, dtype=float)
        if f.ndim != 3 or f.shape[2] != 3:
            raise InputError(f"force must have shape (N, m, 3), got {f.shape}", "force")
        N, m = f.shape[:2]
        for name, width in (("force", 3), ("point", 3), ("moment", None), ("base_force", 3)):
            object.__setattr__(self, name, _per_phalanx(getattr(self, name), N, m, width, name))

    @property
    def size(self) -> int:
        """Number of cases N."""
        return self.force.shape[0]

    @property
    def m(self) -> int:
        """Number of phalanges."""
        return self.force.shape[1]

    @classmethod
    def zeros(cls, finger: Finger, N: int = 1) -> Loads:
        """No load on any phalanx (points at the default contact points)."""
        pts = finger.contact_points_local
        return cls(np.zeros((N, finger.m, 3)), pts, np.zeros((N, finger.m)), 0.0)

    @classmethod
    def create(
        cls,
        finger: Finger,
        force=0.0,
        point=None,
        moment=0.0,
        base_force=0.0,
        N: int | None = None,
    ) -> Loads:
        """Loads from arrays that broadcast to one row per phalanx (see the attributes).

        Args:
            finger: The finger (for its phalanges and default contact points).
            force: (m, 3) or (N, m, 3) follower force on each phalanx, link frame [N].
            point: (m, 3) or (N, m, 3) points, link frame [m]; default: the finger's
                contact points (the phalanx midpoints unless configured otherwise).
            moment: (m,) or (N, m) moments about the flexion axis [N m].
            base_force: (m, 3) or (N, m, 3) dead forces, base frame [N].
            N: Number of cases; default: inferred from the arrays.
        """
        m = finger.m
        if point is None:
            point = finger.contact_points_local
        arrays = [np.asarray(a, dtype=float) for a in (force, point, moment, base_force)]
        if N is None:
            cand = [a.shape[0] for a in arrays[:2] + arrays[3:] if a.ndim == 3]
            cand += [arrays[2].shape[0]] if arrays[2].ndim == 2 else []
            N = max(cand) if cand else 1
        return cls(
            _per_phalanx(arrays[0], N, m, 3, "force"),
            _per_phalanx(arrays[1], N, m, 3, "point"),
            _per_phalanx(arrays[2], N, m, None, "moment"),
            _per_phalanx(arrays[3], N, m, 3, "base_force"),
        )

    @classmethod
    def from_contact_forces(
        cls, finger: Finger, normal, tangential=0.0, moment=0.0, point=None
    ) -> Loads:
        """Loads from the forces the phalanges exert **on the object** (the estimators'
        and the paper's ``f_ext`` convention), converted to the reactions on the finger.

        Phalanx ``k`` pushes on the object with ``normal_k n_k + tangential_k u_k`` (``n_k``
        its contact direction, ``u_k`` the unit vector along it toward the tip), and with
        a moment ``moment_k`` about the flexion axis; the finger feels the opposite.

        Args:
            finger: The finger.
            normal: (m,) or (N, m) normal force on the object [N] (``lambda``).
            tangential: (m,) or (N, m) tangential force on the object, toward the tip [N].
            moment: (m,) or (N, m) moment on the object about the flexion axis [N m].
            point: (m, 3) or (N, m, 3) contact points, link frame [m]; default: the
                finger's contact points.
        """
        lam = np.asarray(normal, dtype=float)
        t = np.asarray(tangential, dtype=float)
        M = np.asarray(moment, dtype=float)
        N = max([a.shape[0] for a in (lam, t, M) if a.ndim == 2] or [1])
        m = finger.m
        lam = _per_phalanx(lam, N, m, None, "normal")
        t = _per_phalanx(t, N, m, None, "tangential")
        M = _per_phalanx(M, N, m, None, "moment")
        n_loc, u_loc = _local_axes(finger)
        on_object = lam[..., None] * n_loc + t[..., None] * u_loc
        return cls.create(finger, -on_object, point, -M, 0.0, N=N)

    def take(self, index) -> Loads:
        """The loads of a subset of cases (already validated: no checks repeated)."""
        out = object.__new__(Loads)
        for name in ("force", "point", "moment", "base_force"):
            object.__setattr__(out, name, getattr(self, name)[index])
        return out

    def on_object(self, finger: Finger) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The follower loads as forces the phalanges exert on the object, split along
        each contact normal and the phalanx direction: ``(normal, tangential, moment)``,
        each (N, m) [N, N, N m] (the inverse of :meth:`from_contact_forces`; dead loads
        are not included)."""
        n_loc, u_loc = _local_axes(finger)
        F = -self.force
        return (
            np.einsum("nkc,kc->nk", F, n_loc),
            np.einsum("nkc,kc->nk", F, u_loc),
            -self.moment,
        )
