"""The closing side of a finger: which way its coordinates move when it grasps.

The default contact normal of each phalanx (hypothesis H2*) must point to the side the
phalanx moves toward as the finger closes; a normal on the wrong side turns a real
squeeze into a pull, which the paper's estimator clips to 0 N. A finger's *closing sign*
``s`` is +1 when its coordinates grow as it closes and -1 when they shrink. It is decided
once, when the finger is built, by the first of these rules that decides:

1. ``given``: the caller's ``closing=+1|-1`` (``Finger.from_urdf(..., closing=-1)``,
   ``Hand.from_urdf(..., closing={finger: -1})``, ``closing`` in a model file);
2. ``synergy``: the sign of the finger's synergy ratios ``d q / d sigma`` (the motor's
   closing direction; hands with a synergy only);
3. ``limits``: the joint-limit asymmetry, the sign of the sum over the coordinates of
   the middle of their range, counting only coordinates whose middle is off zero by
   more than 10 % of the range (``[0, 2.4]`` closes positive, ``[-1.5, 0]`` negative);
4. ``facing``: in a hand, the side facing the other fingers: the sign of the mean over
   the phalanges of ``n . (c - p) / |c - p|`` at the reference posture, ``p`` a
   phalanx's contact point, ``n`` its normal for ``s = +1`` and ``c`` the centroid of
   the other fingers' contact points, when that mean exceeds 0.25 in magnitude;
5. ``default``: +1.

Each phalanx's normal is then ``+-(axis x u)``, the sign chosen so that its contact
point moves along the normal when the finger's coordinates move by ``s`` from the
reference posture (all coordinates at 0, held joints at their values): for a phalanx
whose own joint turns the same way as the coordinate this is ``s (axis x u)``; for the
pad of a parallel linkage (which translates) it is the side the pad travels toward.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError

#: The rules, in the order they are tried (see the module docstring).
SOURCES = ("given", "synergy", "limits", "facing", "default")

_OFF_CENTRE = 0.1  # middle of a range off zero by this fraction of its width
_FACING = 0.25  # |mean cosine| above which the other fingers decide


@dataclass(frozen=True)
class Closing:
    """A finger's closing sign and the rule that decided it.

    Attributes:
        sign: +1 (coordinates grow as the finger closes) or -1.
        source: One of :data:`SOURCES`.
    """

    sign: int = 1
    source: str = "default"

    def __post_init__(self) -> None:
        if self.sign not in (1, -1) or isinstance(self.sign, bool):
            raise ParameterError(
                f"closing must be +1 (positive angles close the finger) or -1, got {self.sign!r}"
            )
        if self.source not in SOURCES:
            raise ParameterError(f"closing source {self.source!r} is not one of {SOURCES}")
        object.__setattr__(self, "sign", int(self.sign))

    @classmethod
    def coerce(cls, value, where: str = "closing") -> Closing | None:
        """``None``, a :class:`Closing`, or +1/-1 given by the caller (``source="given"``).

        Raises:
            ParameterError: Anything else; the message names ``where``.
        """
        if value is None or isinstance(value, Closing):
            return value
        try:
            sign = float(value)
        except (TypeError, ValueError):
            sign = np.nan
        if sign not in (1.0, -1.0) or isinstance(value, bool):
            raise ParameterError(
                f"{where} must be +1 (positive joint angles close the finger) or -1 "
                f"(negative ones do), got {value!r}"
            )
        return cls(int(sign), "given")

    def __str__(self) -> str:
        return f"{'+' if self.sign > 0 else '-'}1 ({self.source})"


def vote(values) -> int:
    """The sign of a sum, 0 when it is zero or not finite."""
    total = float(np.sum(values))
    return int(np.sign(total)) if np.isfinite(total) else 0


def limit_vote(lower: Iterable[float], upper: Iterable[float]) -> int:
    """+1, -1 or 0 (undecided) from the coordinates' limit ranges [rad] (rule 3)."""
    mids = []
    for lo, hi in zip(lower, upper):
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
            continue
        mid = 0.5 * (lo + hi)
        if abs(mid) > _OFF_CENTRE * (hi - lo):
            mids.append(np.sign(mid))
    return vote(mids)


def facing_vote(points: np.ndarray, normals: np.ndarray, others: np.ndarray) -> int:
    """+1, -1 or 0 from a finger's contact points and ``s = +1`` normals (m, 3) and the
    other fingers' contact points (k, 3), all in the base frame [m] (rule 4)."""
    if len(others) == 0 or len(points) == 0:
        return 0
    to = others.mean(axis=0) - points
    dist = np.linalg.norm(to, axis=1)
    ok = dist > 1e-9
    if not np.any(ok):
        return 0
    score = float(np.mean(np.einsum("ij,ij->i", normals[ok], to[ok]) / dist[ok]))
    return int(np.sign(score)) if abs(score) > _FACING else 0


def decide(
    given: Closing | None,
    lower: Iterable[float],
    upper: Iterable[float],
    synergy: int = 0,
    facing: int = 0,
) -> Closing:
    """The closing sign by the rules of this module, in order."""
    if given is not None:
        return given
    for sign, source in ((synergy, "synergy"), (limit_vote(lower, upper), "limits")):
        if sign:
            return Closing(sign, source)
    if facing:
        return Closing(facing, "facing")
    return Closing(1, "default")


def orient(robot, coupling, phalanges: Sequence, sign: int) -> list:
    """The phalanges with each normal on the side it moves toward as the finger closes.

    Args:
        robot: The loaded description.
        coupling: The finger's coupling ``q_full = S q + c``.
        phalanges: The measured :class:`~handmodel.description.tree.Phalanx` es, their
            normals ``axis x u``.
        sign: The closing sign, +1 or -1.

    Returns:
        The phalanges, each normal ``+-(axis x u)`` as the module docstring says.
    """
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    names = list(coupling.joint_names)
    S, c = np.asarray(coupling.S), np.asarray(coupling.c)
    out = []
    for p in phalanges:
        row = S[names.index(p.joint)]
        own = sign * float(np.sign(row[np.argmax(np.abs(row))]))
        step = S @ (sign * (np.abs(row) > 1e-12))
        fid = model.getFrameId(p.link, pin.BODY)
        ends = []
        for h in (1e-6, -1e-6):
            pin.framesForwardKinematics(model, data, c + h * step)
            M = data.oMf[fid]
            ends.append((M.translation + M.rotation @ p.midpoint, M.rotation @ p.normal))
        v = (ends[0][0] - ends[1][0]) / 2e-6
        n = ends[0][1] + ends[1][1]
        along = float(n @ v) / max(float(np.linalg.norm(n)), 1e-300)
        flip = along < 0 if abs(along) > 1e-6 * max(float(np.linalg.norm(v)), 1e-12) else own < 0
        out.append(dataclasses.replace(p, normal=-p.normal) if flip else p)
    return out
