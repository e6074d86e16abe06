"""The truth cases of the estimator comparison (:mod:`handmodel.paper.compare`).

A :class:`Cases` holds postures, tendon forces and the true contact forces of one
finger: drawn at random and settled by the quasi-static solver
(:func:`quasistatic_cases`, three families of :data:`FAMILIES`), or sampled from the
MuJoCo cylinder grasps (:func:`grasp_cases`). Forces are those the phalanges exert on
the object [N], vectors in the finger's base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..designs import softhand
from ..estimation.relaxed import phalanx_surfaces
from ..exceptions import ParameterError
from ..model.finger import Finger
from ..sim.mujoco.objects import CONTACT_THRESHOLD, SIDES

__all__ = ["FAMILIES", "MU", "Cases", "grasp_cases", "quasistatic_cases"]

#: Friction coefficient of the quasi-static cases.
MU = 0.5
FAMILIES = ("paper_hypotheses", "single_relaxed", "multi_relaxed")


@dataclass(frozen=True)
class Cases:
    """Truth cases for one finger.

    Attributes:
        name: Family name.
        finger: The finger.
        params: The model the estimators use.
        mu: Friction coefficient the forces respect.
        q: (N, n) postures [rad]; f: (N,) tendon forces [N]; g: (3,) gravity [m/s^2].
        vectors: (N, m, 3) true in-plane force of each phalanx on the object, base frame.
        normal: (N, m) its component along the palmar normal [N].
        location: (N, m) position on the palmar face, NaN without contact.
        tolerance: ``fit_tolerance`` for ``located`` (relative torque residual a
            contact model may leave: the torques of simulated grasps are consistent to
            about 1e-3 only).
        source: Where the cases come from (the MuJoCo grasps: the object's name).
        points: (N, m, 3) true points of application in the base frame [m] (NaN
            without contact), when known.
    """

    name: str
    finger: Finger
    params: softhand.SoftHandParameters
    mu: float
    q: np.ndarray
    f: np.ndarray
    g: np.ndarray
    vectors: np.ndarray
    normal: np.ndarray
    location: np.ndarray
    tolerance: float = 1e-6
    source: str = ""
    points: np.ndarray | None = None

    @property
    def size(self) -> int:
        return len(self.q)


def quasistatic_cases(
    kind: str, N: int, rng: np.random.Generator, mu: float = MU, finger: Finger | None = None
) -> Cases:
    """Random loads, equilibrium postures by the quasi-static solver.

    Args:
        kind: One of :data:`FAMILIES`.
        N: Cases to draw (fewer are returned: those on a joint stop are dropped). For
            ``single_relaxed``, ``2 N`` are drawn and an equal number of kept cases per
            touched phalanx returned (at most ``N / m`` each): a distal load often
            pushes the proximal joint onto its stop, and dropping those would otherwise
            leave mostly proximal contacts.
        rng: Random generator.
        mu: Friction coefficient bounding the inclination.
        finger: Default: the bundled SoftHand finger.
    """
    from ..sim.loads import Loads
    from ..sim.quasistatic import QuasiStaticSolver

    finger = finger or softhand.finger()
    params = softhand.DEFAULTS
    m = finger.m
    surfaces = phalanx_surfaces(finger)
    target = N
    if kind == "single_relaxed":
        N = 2 * N
    touching = _touching(kind, N, m, rng)
    F = rng.uniform(0.25, 0.75, (N, m)) * touching
    if kind == "paper_hypotheses":
        u = np.tile([s.anchor for s in surfaces], (N, 1))
        gamma = np.zeros((N, m))
    else:
        u = rng.uniform(0.0, 1.0, (N, m))
        gamma = rng.uniform(-math.atan(mu), math.atan(mu), (N, m))
    normal, tangential = F * np.cos(gamma), F * np.sin(gamma)
    points = np.stack([s.point(u[:, k]) for k, s in enumerate(surfaces)], axis=1)
    f = rng.uniform(4.0, 10.0, N)
    g = np.array([0.0, 0.0, -9.81])
    loads = Loads.from_contact_forces(finger, normal, tangential, point=points)
    solver = QuasiStaticSolver(finger, params.ligament(), params.r)
    eq = solver.equilibrium(f, loads, g)
    keep = np.asarray(eq.converged) & np.asarray(eq.interior)
    if kind == "single_relaxed":
        keep = _balanced_per_phalanx(keep, np.argmax(touching, axis=1), m, target // m)
    q = np.asarray(eq.q)[keep]
    _, rotations, _ = finger.kinematics(q)
    n_loc, t_loc = finger.contact_directions_local, finger.phalanx_directions
    vec = normal[keep, :, None] * np.einsum("nkij,kj->nki", rotations, n_loc)
    vec = vec + tangential[keep, :, None] * np.einsum("nkij,kj->nki", rotations, t_loc)
    return Cases(
        kind,
        finger,
        params,
        mu,
        q,
        f[keep],
        g,
        vec,
        normal[keep],
        np.where(touching[keep], u[keep], np.nan),
    )


def _touching(kind: str, N: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """(N, m) which phalanges carry a force: one per case for ``single_relaxed``, else
    each with probability 0.6 and at least one."""
    if kind == "single_relaxed":
        touching = np.zeros((N, m), bool)
        touching[np.arange(N), rng.integers(m, size=N)] = True
        return touching
    touching = rng.random((N, m)) < 0.6
    empty = ~touching.any(axis=1)
    touching[empty, rng.integers(m, size=int(empty.sum()))] = True
    return touching


def _balanced_per_phalanx(keep: np.ndarray, which: np.ndarray, m: int, most: int) -> np.ndarray:
    """The first kept cases of each touched phalanx, as many for each (at most ``most``)."""
    per = [np.flatnonzero(keep & (which == k)) for k in range(m)]
    count = min(min(len(i) for i in per), most)
    out = np.zeros(len(keep), bool)
    out[np.concatenate([i[:count] for i in per])] = True
    return out


def grasp_cases(
    objects=("rigid30", "rigid60", "soft60"),
    every: int = 10,
    tolerance: float = 1e-2,
    settings=None,
    rig: str = "placed",
) -> list[Cases]:
    """Samples of the MuJoCo cylinder grasps, one :class:`Cases` per object and finger.

    Every ``every``-th recorded sample with tendon force above 1 N whose recorded
    balance closes (``|r f - E - G - sum J^T F_true| <= tolerance |r f|``: the motion
    is slow enough to be quasi-static), for each object. Each object's cases carry the
    fingers of its own simulation (:meth:`GraspRecord.fingers`) and its name in
    ``source``.

    Args:
        objects: Names of :data:`~handmodel.sim.mujoco.objects.OBJECTS` or
            :class:`~handmodel.sim.mujoco.objects.GraspObject` instances.
        every: Keep one recorded sample in ``every``.
        tolerance: Relative balance a sample must close to; also ``located``'s
            ``fit_tolerance``.
        settings: The simulation settings (default: the rig's, palm down for the placed
            one).
        rig: ``"placed"``: each object a free body placed by the closing fingers
            (:func:`~handmodel.sim.mujoco.deformable.placed_rig`: the soft one a
            ring of sprung pads); ``"fixed"``: held
            in a fixed place (:func:`~handmodel.sim.mujoco.rig.run_grasp`).

    Raises:
        OptionalDependencyError: MuJoCo is not installed.
        ParameterError: ``rig`` is neither ``"placed"`` nor ``"fixed"``.
    """
    from ..sim.mujoco.deformable import placed_rig
    from ..sim.mujoco.rig import run_grasp

    if rig not in ("placed", "fixed"):
        raise ParameterError(f"rig must be 'placed' or 'fixed', got {rig!r}")
    out = []
    for obj in objects:
        rec = (
            placed_rig(obj, settings).run().record if rig == "placed" else run_grasp(obj, settings)
        )
        fingers = rec.fingers()
        g = np.asarray(rec.settings.gravity, float)
        for side in SIDES:
            rows: dict[str, list] = {}
            surfaces = phalanx_surfaces(fingers[side])
            for t in range(0, len(rec), every):
                sample = _grasp_sample(rec, side, fingers[side], surfaces, t, tolerance)
                for key, v in (sample or {}).items():
                    rows.setdefault(key, []).append(v)
            if rows:
                out.append(_grasp_family(rec.name, fingers[side], g, rows, tolerance))
    return out


def _grasp_family(name: str, finger: Finger, g, rows: dict[str, list], tolerance: float):
    """One object's and finger's samples as a :class:`Cases` of ``mujoco_grasps``."""
    return Cases(
        "mujoco_grasps",
        finger,
        softhand.DEFAULTS,
        1.0,
        q=np.array(rows["q"]),
        f=np.array(rows["f"]),
        g=g,
        vectors=np.array(rows["vec"]),
        normal=np.array(rows["n"]),
        location=np.array(rows["u"]),
        tolerance=tolerance,
        source=name,
        points=np.array(rows["p"]),
    )


def _grasp_sample(rec, side: str, fg: Finger, surfaces, t: int, tolerance: float) -> dict | None:
    """One recorded sample of one finger as a truth case (the model: the bundled
    parameters): posture, tendon force, the in-plane true force per phalanx, its
    normal part and its position on the palmar face (``surfaces``); ``None`` below 1 N
    of tendon force or where the balance does not close to ``tolerance |r f|``."""
    from ..sim.mujoco.record import generalized_balance

    params = softhand.DEFAULTS
    if rec.f[t] < 1.0:
        return None
    bal = generalized_balance(rec, side, params, fg, sample=t)
    if np.linalg.norm(bal) > tolerance * np.linalg.norm(params.r) * rec.f[t]:
        return None
    s_i = SIDES.index(side)
    axis = fg.flexion_axis
    q = rec.q[t, s_i]
    origins, rotations, _ = fg.kinematics(q)
    F = rec.force[t, s_i]
    F = F - np.outer(F @ axis, axis)  # in-plane part
    nrm = np.einsum("kij,kj->ki", rotations[0], np.array([s.normal for s in surfaces]))
    u = np.full(fg.m, np.nan)
    for k, srf in enumerate(surfaces):
        p = rec.point[t, s_i, k]
        if np.all(np.isfinite(p)) and F[k] @ nrm[k] > CONTACT_THRESHOLD:
            local = rotations[0, k].T @ (p - origins[0, k])
            u[k] = float(np.clip((local - srf.start) @ srf.tangent / srf.length, 0, 1))
    n = np.einsum("kc,kc->k", F, nrm)
    return {"q": q, "f": rec.f[t], "vec": F, "n": n, "u": u, "p": rec.point[t, s_i]}
