"""Tendon transmission and motor model.

The tendon force ``f`` [N] enters the balance through the moment arms ``r`` [m]: the
generalised force on each independent coordinate per newton of tendon tension (the
column ``R^T`` of the paper for one actuator). For a rolling joint whose two halves each
see the tendon at radius ``rho``, the moment arm on the half-angle coordinate is
``2 rho``. The motor relation is the paper's static ``f = alpha_M i``.

A whole hand has one tendon for every finger (:class:`HandTransmission`); its moment
arms come from one pulley radius (:func:`tendon_transmission`) or from the synergy
ratios of a spring-closed hand (:func:`synergy_transmission`), and the plugin's joint
springs give coordinate stiffnesses (:func:`plugin_stiffness`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_samples
from ..exceptions import ParameterError, UnknownNameError


@dataclass(frozen=True)
class Transmission:
    """Moment arms of one tendon on the independent coordinates.

    Attributes:
        r: (n,) generalised force per newton of tendon force [m] (N m/N).
    """

    r: np.ndarray

    if TYPE_CHECKING:  # the constructor takes an array-like; __post_init__ stores an array

        def __init__(self, r: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        r = np.array(self.r, dtype=float).reshape(-1)
        if r.size == 0 or not np.all(np.isfinite(r)):
            raise ParameterError(f"moment arms r must be finite numbers [m], got {self.r!r}")
        r.setflags(write=False)
        object.__setattr__(self, "r", r)

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return len(self.r)

    def torque(self, f) -> np.ndarray:
        """``r f`` [N m]: (n,) for scalar f, (N, n) for (N,) f [N]."""
        f_arr = np.asarray(f, dtype=float)
        if f_arr.ndim == 0:
            return self.r * float(f_arr)
        f_arr = as_samples(f_arr, len(f_arr), "f")
        return f_arr[:, None] * self.r


def checked_transmission(value, n: int, owner: str, names) -> Transmission:
    """``value`` (a :class:`Transmission` or its moment arms [m]) as a transmission with
    one arm per coordinate of ``owner`` ("finger", "hand"), whose coordinates are ``names``.

    Raises:
        ParameterError: The number of moment arms is not ``n``.
    """
    tr = value if isinstance(value, Transmission) else Transmission(value)
    if tr.n != n:
        raise ParameterError(
            f"transmission has {tr.n} moment arms but the {owner} has {n} "
            f"coordinates {list(names)}"
        )
    return tr


@dataclass(frozen=True)
class Motor:
    """Static motor model ``f = alpha_M i``.

    Attributes:
        alpha: Tendon force per ampere [N/A]: the motor's torque constant times its
            gear ratio, divided by the pulley radius.
        offset: Current at zero force (friction, bias) [A].
    """

    alpha: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.alpha) or self.alpha <= 0:
            raise ParameterError(f"alpha must be a positive number [N/A], got {self.alpha}")
        if not np.isfinite(self.offset):
            raise ParameterError(f"offset must be finite [A], got {self.offset}")

    def force(self, current) -> np.ndarray:
        """Tendon force [N] from motor current [A]."""
        return self.alpha * (np.asarray(current, dtype=float) - self.offset)

    def current(self, force) -> np.ndarray:
        """Motor current [A] that produces a tendon force [N]."""
        return np.asarray(force, dtype=float) / self.alpha + self.offset


# ---------------------------------------------------------------------- transmission
@dataclass(frozen=True)
class HandTransmission:
    """One tendon, one motor, every finger: moment arms per finger [m].

    Attributes:
        arms: ``{finger: Transmission}``, each (n_finger,) generalised force per newton of
            tendon force on that finger's independent coordinates [m].
    """

    arms: Mapping[str, Transmission]

    def __post_init__(self) -> None:
        arms = {}
        for name, t in dict(self.arms).items():
            arms[name] = t if isinstance(t, Transmission) else Transmission(t)
        object.__setattr__(self, "arms", arms)

    def __getitem__(self, finger: str) -> Transmission:
        try:
            return self.arms[finger]
        except KeyError:
            raise UnknownNameError("finger", finger, self.arms) from None

    @property
    def r(self) -> np.ndarray:
        """All moment arms, fingers in order, concatenated [m]."""
        return np.concatenate([t.r for t in self.arms.values()])

    def torque(self, f) -> dict[str, np.ndarray]:
        """``{finger: r f}`` [N m] for tendon force ``f`` [N] (scalar or (N,))."""
        return {name: t.torque(f) for name, t in self.arms.items()}


# ---------------------------------------------------------------------- moment arms
def tendon_transmission(fingers: Mapping[str, Any], moment_arm: float) -> HandTransmission:
    """Moment arms from one tendon radius on every revolute joint.

    A tendon that passes each revolute joint at radius ``rho`` changes length by
    ``rho * sum(dq_joint)``; by virtual work the generalised force on coordinate
    ``k`` per newton is ``rho * sum_j S[j, k]`` (``2 rho`` for a rolling joint's half
    angle). Out-of-plane (held) joints take no tendon force here.

    Args:
        fingers: ``{name: Finger}``.
        moment_arm: ``rho`` [m], e.g. a plugin's ``r_finger``.

    Raises:
        ParameterError: ``moment_arm`` is not a positive number.
    """
    rho = float(moment_arm)
    if not (np.isfinite(rho) and rho > 0):
        raise ParameterError(f"moment_arm must be > 0 [m], got {moment_arm}")
    arms = {}
    for k, f in fingers.items():
        rows = [f.robot.movable_joints.index(j) for j in f.joints]
        arms[k] = Transmission(rho * f.S[rows].sum(axis=0))
    return HandTransmission(arms)


def synergy_transmission(
    fingers: Mapping[str, Any],
    ratios: Mapping[str, np.ndarray],
    stiffness,
    closing_force: float,
) -> HandTransmission:
    """Moment arms derived from the synergy ratios, where the synergy is the free
    closure of a hand with linear springs.

    With springs ``E = K q`` the unloaded hand closes where ``r f = K q``; if it
    closes along the synergy, ``q = s sigma``, reaching ``sigma = 1`` at the tendon
    force ``closing_force`` ``F``, then ``r = K s / F`` [m].

    Args:
        fingers: ``{name: Finger}``.
        ratios: ``{name: (n_f,)}`` synergy ratio ``s`` of each coordinate [rad per unit
            of synergy].
        stiffness: ``{name: (n_f,)}`` [N m/rad] (or one number for every coordinate),
            the diagonal of ``K`` per finger.
        closing_force: ``F`` [N], > 0.

    Raises:
        ParameterError: Sizes do not match, values are not finite or ``F <= 0``, or
            a finger has no synergy ratio at all.
        UnknownNameError: ``stiffness`` is a mapping that misses a finger.
    """
    F = float(closing_force)
    if not (np.isfinite(F) and F > 0):
        raise ParameterError(f"closing_force must be > 0 [N], got {closing_force}")
    arms = {}
    for k, f in fingers.items():
        kk = _finger_stiffness(k, f, stiffness)
        if not np.any(ratios[k]):
            raise ParameterError(
                f"finger {k!r} has no synergy ratio: its joints follow no synergy joint "
                "and the roles give none (CouplingRoles(synergy={...}))"
            )
        arms[k] = Transmission(kk * ratios[k] / F)
    return HandTransmission(arms)


def _finger_stiffness(name: str, finger, stiffness) -> np.ndarray:
    """``(n_f,)`` stiffness [N m/rad] of one finger from a mapping or one value."""
    if isinstance(stiffness, Mapping):
        if name not in stiffness:
            raise UnknownNameError("finger", name, stiffness, "stiffness needs every finger")
        kk = np.asarray(stiffness[name], float)
    else:
        kk = np.asarray(stiffness, float)
    kk = np.broadcast_to(kk, (finger.n,)) if kk.ndim == 0 or kk.shape == (1,) else kk
    if kk.shape != (finger.n,) or not np.all(np.isfinite(kk)):
        raise ParameterError(
            f"finger {name!r}: stiffness must be {finger.n} finite numbers [N m/rad] for "
            f"{list(finger.coordinate_names)}, got shape {kk.shape}"
        )
    return kk


def plugin_stiffness(
    fingers: Mapping[str, Any],
    joint_stiffness: Mapping[str, float],
    rigid: Mapping[str, Any],
) -> dict[str, np.ndarray]:
    """``{finger: (n_f,)}`` coordinate stiffness [N m/rad] from per-joint stiffnesses.

    ``sum_j k_j S[j, k]^2`` over the joints of each coordinate; a joint with no
    stiffness of its own takes its rigid master's (the ``*_virtual_joint`` halves a
    plugin springs like their twin).

    Args:
        fingers: ``{name: Finger}``.
        joint_stiffness: ``{joint: k}`` [N m/rad], e.g. a plugin's ``k_*`` tags.
        rigid: ``{joint: Mimic}`` rigid couplings (their ``master``).

    Raises:
        ParameterError: No stiffness at all, or none for a joint of a finger.
    """
    if not joint_stiffness:
        raise ParameterError("the file carries no plugin block with k_* stiffnesses")
    out = {}
    for name, f in fingers.items():
        names = f.robot.movable_joints
        K = np.zeros(f.n)
        for j in f.joints:
            row = f.S[names.index(j)]
            kj = joint_stiffness.get(j)
            if kj is None:
                m = rigid.get(j)
                kj = joint_stiffness.get(m.master) if m is not None else None
            if kj is None:
                raise ParameterError(f"finger {name!r}: the plugin gives no k for {j!r}")
            K += kj * row**2
        out[name] = K
    return out
