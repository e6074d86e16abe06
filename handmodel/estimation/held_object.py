"""The free object several fingers hold, and its balance as rows over contact forces.

Frames and signs as :mod:`handmodel.estimation.object_balance`: the hand's base frame
(the palm), forces the phalanges exert on the object [N], the object's centre of mass
[m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._validation import as_real
from ..exceptions import InputError, ParameterError

__all__ = ["HeldObject", "center_from_contacts", "object_rows"]


# ---------------------------------------------------------------------- the object
@dataclass(frozen=True)
class HeldObject:
    """The free object the fingers hold.

    Attributes:
        mass: Its mass [kg], >= 0.
        center: Its centre of mass in the hand's base frame [m], (3,) or (N, 3) (one per
            sample: a known or estimated pose); stored as a read-only array.
        mass_sigma: Standard deviation of ``mass`` [kg]; 0: known exactly (equality).
        center_sigma: Standard deviation of each coordinate of ``center`` [m]; 0: known
            exactly (equality).

    Raises:
        ParameterError: ``mass`` or a sigma is not a finite number >= 0.
        InputError: ``center`` is not real finite numbers of shape (3,) or (N, 3).
    """

    mass: float
    center: npt.ArrayLike
    mass_sigma: float = 0.0
    center_sigma: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "mass_sigma", "center_sigma"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
                raise ParameterError(f"HeldObject.{name} must be a number, got {v!r}")
            if not (np.isfinite(v) and v >= 0):
                unit = "[kg]" if "mass" in name else "[m]"
                raise ParameterError(
                    f"HeldObject.{name} must be a finite number >= 0 {unit}, got {v!r}"
                )
            object.__setattr__(self, name, float(v))
        c = as_real(self.center, "center")
        if c.shape != (3,) and not (c.ndim == 2 and c.shape[1] == 3):
            raise InputError(
                f"center must be the object's centre of mass, shape (3,) or (N, 3) [m] in "
                f"the hand's base frame, got shape {c.shape}",
                "center",
            )
        if not np.all(np.isfinite(c)):
            raise InputError("center holds NaN or inf; give finite coordinates [m]", "center")
        c = c.copy()
        c.flags.writeable = False
        object.__setattr__(self, "center", c)

    def centers(self, N: int) -> np.ndarray:
        """(N, 3) centre of mass per sample [m].

        Raises:
            InputError: A per-sample centre whose count is not N.
        """
        c = np.asarray(self.center)
        if c.ndim == 1:
            return np.broadcast_to(c, (N, 3))
        if len(c) != N:
            raise InputError(
                f"center has {len(c)} rows but there are {N} samples; give one "
                "centre (3,) or one per sample (N, 3)",
                "center",
            )
        return c


def object_rows(
    points: np.ndarray,
    directions: np.ndarray,
    center: np.ndarray,
    weight: np.ndarray,
    plane_normal: np.ndarray | None,
    moments: bool = True,
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """The object's balance as rows over the contact forces: ``B lambda = b``.

    Args:
        points: (N, m, 3) contact points, base frame [m].
        directions: (N, m, 3) unit directions of the forces on the object.
        center: (N, 3) the object's centre of mass [m].
        weight: (N, 3) the object's weight ``m g`` [N].
        plane_normal: (3,) unit normal of the grasp plane, or ``None`` (3D).
        moments: Include the moment rows.

    Returns:
        ``B`` (N, r, m) [-] and [m], ``b`` (N, r) [N] and [N m], row labels: the force
        components (along the plane's axes ``e1 = normalize(n x z_or_x)``, ``e2 = n x
        e1``, or x, y, z) then the moments (about ``n``, or x, y, z). ``B lambda - b`` is
        ``sum_k lambda_k d_k + m g`` and ``sum_k (p_k - c) x lambda_k d_k`` on those axes.
    """
    f_names: tuple[str, ...]
    m_names: tuple[str, ...]
    if plane_normal is None:
        f_axes = m_axes = np.eye(3)
        f_names, m_names = ("force x", "force y", "force z"), ("moment x", "moment y", "moment z")
    else:
        n = plane_normal
        ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.cross(n, ref)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        f_axes, m_axes = np.stack([e1, e2]), n[None, :]
        f_names, m_names = ("force e1", "force e2"), ("moment n",)
    B = [np.einsum("ac,nkc->nak", f_axes, directions)]
    b = [-np.einsum("ac,nc->na", f_axes, weight)]
    names: tuple[str, ...] = f_names
    if moments:
        arm = np.cross(points - center[:, None, :], directions)  # (N, m, 3) [m]
        B.append(np.einsum("ac,nkc->nak", m_axes, arm))
        b.append(np.zeros((len(points), len(m_axes))))
        names = names + m_names
    return np.concatenate(B, axis=1), np.concatenate(b, axis=1), names


def center_from_contacts(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    plane_normal: npt.ArrayLike | None = None,
    *,
    max_condition: float = 1e6,
) -> np.ndarray:
    """A round object's centre from its contacts: the point nearest every normal's line.

    On a sphere or a cylinder (its axis along ``plane_normal``) every contact normal
    passes through the centre (the axis); the least-squares point
    ``c = argmin sum_k |(I - n_k n_k^T)(c - p_k)|^2`` is it, exactly when the contacts are
    on the surface. Any other shape: an estimate (its deviation a pose uncertainty,
    ``HeldObject.center_sigma``).

    Args:
        points: (k, 3) contact points, base frame [m].
        normals: (k, 3) contact normals (any sign, nonzero).
        plane_normal: The grasp plane's normal: the centre is sought in the contacts'
            plane (mean of the points along it), the normals' components along it
            dropped; ``None``: in 3D.
        max_condition: Normals closer to parallel than this condition number of the
            normal equations are an error.

    Returns:
        (3,) the centre [m].

    Raises:
        InputError: Bad shapes, non-finite values, or zero normals.
        ParameterError: The normals are (nearly) parallel: they do not locate a centre.
    """
    p = as_real(points, "points")
    n = as_real(normals, "normals")
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape or len(p) == 0:
        raise InputError(
            f"points and normals must both be (k, 3), k >= 1; got {p.shape} and {n.shape}",
            "points",
        )
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise InputError("points or normals hold NaN or inf", "points")
    axis = None
    if plane_normal is not None:
        axis = as_real(plane_normal, "plane_normal")
        axis = axis / np.linalg.norm(axis)
        n = n - np.outer(n @ axis, axis)
    length = np.linalg.norm(n, axis=1)
    if np.any(length == 0):
        raise InputError("a contact normal is zero (or along the plane's normal)", "normals")
    n = n / length[:, None]
    proj = np.eye(3)[None] - n[:, :, None] * n[:, None, :]  # (k, 3, 3)
    A, rhs = proj.sum(axis=0), np.einsum("kij,kj->i", proj, p)
    if axis is not None:  # the plane's direction: the points' mean along it
        A = A + np.outer(axis, axis)
        rhs = rhs + axis * (p @ axis).mean()
    cond = np.linalg.cond(A)
    if not np.isfinite(cond) or cond > max_condition:
        raise ParameterError(
            f"the contact normals are (nearly) parallel (condition {cond:.1e}): they do "
            "not locate the object's centre; give it (HeldObject.center)"
        )
    return np.linalg.solve(A, rhs)
