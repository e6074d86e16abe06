"""Settled MuJoCo grasps as a data set: what the ``"auto"`` estimator's prior is fitted on.

:func:`generate` runs the gripper rig (:mod:`handmodel.sim.mujoco.rig`) on many random
objects and keeps, from every run, the recorded samples that are quasi-static: tendon
force above 1 N and the library's balance closing with the true contact forces to
``tolerance |r f|`` (so samples on a joint stop, whose reaction the balance omits, and
samples still moving are left out). Each kept sample of each finger is one row:
posture, tendon force, and per phalanx the true normal and tangential force on the
object [N] and the contact's position ``u`` on the palmar face (NaN without contact).

Objects (drawn per run, :func:`draw_objects`): cylinders with their axis normal to the
flexion plane, radius, centre and friction coefficient drawn from ranges, rigid
(stiff contact) or compliant (MuJoCo soft contact); the fingers are spaced to clear
each object by 0.5 mm. Two designs: the bundled SoftHand gripper (``"softhand"``,
9 mm phalanges) and the same gripper with 20 mm phalanges (``"softhand_long"``). The
rig models rolling joints only, so both are SoftHand-style fingers; boxes and spheres
are not in the rig.

**Splits.** The ``"train"`` split draws radii outside ``HELD_OUT_RADII`` and the stiff
or the soft contact; the ``"held_out"`` split draws radii inside that band, a contact
stiffness between the two and other seeds: objects the prior never saw.

Regenerate the shipped prior (about 4 minutes of CPU on one core)::

    python -m handmodel.sim.dataset --out out/dataset

which writes the samples (``<design>_<split>.npz``) and the fitted priors
(:func:`handmodel.sim.fit_prior.fit_prior`, on the training split only: its settings
chosen on a validation split of the training runs, never on the held-out one) as
``auto_prior_<design>.json``; copy those into ``urdf/`` to ship them (``--reuse``
refits on samples already written).
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..designs import softhand
from ..exceptions import ParameterError
from ..model.finger import Finger

__all__ = [
    "DESIGNS",
    "HELD_OUT_RADII",
    "GraspSamples",
    "draw_objects",
    "generate",
    "load_samples",
    "main",
]

#: The designs: ``{name: gripper_urdf keyword arguments}``.
DESIGNS: dict[str, dict] = {"softhand": {}, "softhand_long": {"L": 0.02}}
#: Radii [m] the training split never draws (the held-out objects).
HELD_OUT_RADII = (0.018, 0.024)
_RADII = (0.010, 0.034)
_FRICTION = (0.3, 1.2)
_THICKNESS = 0.014  # the SoftHand boxes' size along the palmar normal [m]
_CLEARANCE = 0.0005


@dataclass(frozen=True)
class GraspSamples:
    """Quasi-static samples of simulated grasps, one finger per row.

    Attributes:
        design: The design's name (a key of :data:`DESIGNS`).
        split: ``"train"`` or ``"held_out"``.
        q: (N, n) half angles [rad]. f: (N,) tendon force [N].
        g: (N, 3) gravity in the finger's base frame [m/s^2] (the two fingers of the
            gripper are mounted differently).
        normal: (N, m) true normal force of each phalanx on the object [N].
        tangential: (N, m) true tangential force along the palmar segment, toward the
            tip [N].
        location: (N, m) contact position ``u`` in [0, 1] on the palmar segment (NaN
            without contact above 0.05 N).
        vectors: (N, m, 3) the true in-plane force [N], in the base frame of the design's
            finger (:meth:`finger`).
        friction: (N,) the object's friction coefficient. soft: (N,) compliant object.
        run: (N,) index of the simulated run the sample comes from.
    """

    design: str
    split: str
    q: np.ndarray
    f: np.ndarray
    g: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    location: np.ndarray
    vectors: np.ndarray
    friction: np.ndarray
    soft: np.ndarray
    run: np.ndarray

    @property
    def size(self) -> int:
        return len(self.q)

    def finger(self) -> Finger:
        """The design's finger (one side of its gripper, base frame at its base)."""
        return design_finger(self.design)

    def save(self, path: str | Path) -> Path:
        """Write as ``.npz`` (atomically)."""
        import io

        from .._io import atomic_write_bytes

        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            design=self.design,
            split=self.split,
            **{k: getattr(self, k) for k in _ARRAYS},
        )
        path = Path(path)
        atomic_write_bytes(path, buf.getvalue())
        return path


_ARRAYS = (
    "q",
    "f",
    "g",
    "normal",
    "tangential",
    "location",
    "vectors",
    "friction",
    "soft",
    "run",
)


def load_samples(path: str | Path) -> GraspSamples:
    """Read samples written by :meth:`GraspSamples.save`."""
    with np.load(path, allow_pickle=False) as z:
        return GraspSamples(str(z["design"]), str(z["split"]), *(z[k] for k in _ARRAYS))


def design_finger(design: str) -> Finger:
    """The finger of a design, as the estimator loads it (its own base frame)."""
    if design not in DESIGNS:
        raise ParameterError(f"unknown design {design!r}; choose one of {', '.join(DESIGNS)}")
    return softhand.finger(**DESIGNS[design])


def draw_objects(split: str, count: int, seed: int):
    """``count`` random grasp objects of a split (see the module docstring).

    Returns:
        A list of ``(GraspObject, f_final [N])``.
    """
    from .mujoco.objects import GraspObject

    if split not in ("train", "held_out"):
        raise ParameterError(f"split must be 'train' or 'held_out', got {split!r}")
    rng = np.random.default_rng(seed)
    out: list[tuple[GraspObject, float]] = []
    while len(out) < count:
        if split == "train":
            r = rng.uniform(*_RADII)
            if HELD_OUT_RADII[0] <= r <= HELD_OUT_RADII[1]:
                continue
            soft = bool(rng.random() < 0.35)
            solref = (0.02, 1.0) if soft else (0.002, 1.0)
            solimp = (0.9, 0.95, 0.01) if soft else (0.99, 0.999, 0.001)
        else:
            r = rng.uniform(*HELD_OUT_RADII)
            soft = bool(rng.random() < 0.5)
            solref = (0.008, 1.0)
            solimp = (0.95, 0.98, 0.005)
        dx = rng.uniform(-0.004, 0.004)
        z = rng.uniform(0.6 * r, r + 0.012)
        spacing = 2 * (r + abs(dx) + _CLEARANCE) + _THICKNESS
        obj = GraspObject(
            f"{split}{len(out)}",
            float(r),
            (float(dx), float(z)),
            soft=soft,
            friction=float(rng.uniform(*_FRICTION)),
            solref=solref,
            solimp=solimp,
            spacing=float(spacing),
        )
        out.append((obj, float(rng.uniform(3.0, 10.0))))
    return out


def generate(
    design: str,
    split: str,
    runs: int,
    seed: int,
    *,
    every: float = 0.1,
    tolerance: float = 1e-2,
    progress=None,
) -> GraspSamples:
    """Simulate ``runs`` grasps of a design and keep their quasi-static samples.

    Args:
        design: A key of :data:`DESIGNS`.
        split: ``"train"`` or ``"held_out"``.
        runs: Number of simulated grasps (each gives samples of both fingers).
        seed: Seed of the object draw.
        every: Interval between kept samples [s].
        tolerance: Balance closure required, relative to ``|r f|``.
        progress: Optional ``progress(done, total)`` callback.

    Raises:
        OptionalDependencyError: MuJoCo is not installed.
    """
    from .mujoco.objects import SIDES, SimSettings
    from .mujoco.rig import GripperRig

    design_finger(design)  # validates the name
    params = softhand.DEFAULTS
    rows: dict[str, list] = {k: [] for k in _ARRAYS}
    own = design_finger(design)
    with tempfile.TemporaryDirectory() as tmp:
        for i, (obj, f_final) in enumerate(draw_objects(split, runs, seed)):
            settings = SimSettings(
                f_final=f_final, ramp_time=1.5, settle_time=0.5, record_every=every
            )
            path = Path(tmp) / "gripper.urdf"
            path.write_text(softhand.gripper_urdf(spacing=obj.spacing, **DESIGNS[design]))
            rig = GripperRig(obj, settings, params, urdf_path=path)
            rec = rig.run()
            for side in SIDES:
                turn = _base_rotation(rig.fingers[side], own)
                for t in range(len(rec)):
                    row = _sample(rec, side, rig.fingers[side], t, tolerance, turn)
                    if row is None:
                        continue
                    for k, v in row.items():
                        rows[k].append(v)
                    rows["g"].append(turn.T @ np.asarray(settings.gravity, float))
                    rows["friction"].append(obj.friction)
                    rows["soft"].append(obj.soft)
                    rows["run"].append(i)
            if progress is not None:
                progress(i + 1, runs)
    m = design_finger(design).m
    n = m
    empty = {
        "q": (0, n),
        "g": (0, 3),
        "f": (0,),
        "normal": (0, m),
        "tangential": (0, m),
        "location": (0, m),
        "vectors": (0, m, 3),
    }
    arrays = {
        k: (np.array(v, float) if v else np.zeros(empty.get(k, (0,)))) for k, v in rows.items()
    }
    arrays["soft"] = arrays["soft"].astype(bool)
    arrays["run"] = arrays["run"].astype(int)
    return GraspSamples(design, split, **arrays)


def _base_rotation(in_palm: Finger, own: Finger) -> np.ndarray:
    """(3, 3) rotation from the design finger's base frame to the palm frame."""
    q = np.zeros(own.n)
    _, Rp, _ = in_palm.kinematics(q)
    _, Ro, _ = own.kinematics(q)
    return Rp[0, 0] @ Ro[0, 0].T


def _sample(rec, side: str, fg: Finger, t: int, tolerance: float, turn: np.ndarray) -> dict | None:
    """One recorded sample of one finger (``None`` if not quasi-static): the true
    in-plane force of each phalanx split along its palmar normal and segment tangent
    (:func:`handmodel.estimation.relaxed.phalanx_surfaces`), and its position ``u``;
    vectors turned from the palm frame to the finger's own (``turn``: own to palm)."""
    from ..estimation.relaxed import phalanx_surfaces
    from .mujoco.objects import CONTACT_THRESHOLD, SIDES
    from .mujoco.record import generalized_balance

    if rec.f[t] < 1.0:
        return None
    bal = generalized_balance(rec, side, sample=t, finger=fg)
    if np.linalg.norm(bal) > tolerance * np.linalg.norm(rec.params.r) * rec.f[t]:
        return None
    s_i = SIDES.index(side)
    surfaces = phalanx_surfaces(fg)
    q = rec.q[t, s_i]
    origins, rotations, _ = fg.kinematics(q)
    axis = fg.flexion_axis
    F = rec.force[t, s_i]
    F = F - np.outer(F @ axis, axis)
    nrm = np.einsum("kij,kj->ki", rotations[0], np.array([s.normal for s in surfaces]))
    tng = np.einsum("kij,kj->ki", rotations[0], np.array([s.tangent for s in surfaces]))
    normal = np.einsum("kc,kc->k", F, nrm)
    u = np.full(fg.m, np.nan)
    for k, srf in enumerate(surfaces):
        p = rec.point[t, s_i, k]
        if np.all(np.isfinite(p)) and normal[k] > CONTACT_THRESHOLD:
            local = rotations[0, k].T @ (p - origins[0, k])
            u[k] = float(np.clip((local - srf.start) @ srf.tangent / srf.length, 0, 1))
    return {
        "q": q,
        "f": rec.f[t],
        "normal": normal,
        "tangential": np.einsum("kc,kc->k", F, tng),
        "location": u,
        "vectors": F @ turn,
    }


#: Runs per design and split of the shipped prior, and their seeds.
RUNS = {"train": 150, "held_out": 50}
SEEDS = {"train": 1, "held_out": 1001}


def main(argv=None) -> int:
    """``python -m handmodel.sim.dataset --out DIR``: samples and fitted priors."""
    from .fit_prior import fit_prior

    ap = argparse.ArgumentParser(prog="python -m handmodel.sim.dataset", description=__doc__)
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    ap.add_argument("--designs", nargs="*", default=list(DESIGNS), choices=list(DESIGNS))
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the runs (quick)")
    ap.add_argument(
        "--reuse", action="store_true", help="read the samples already in --out, fit only"
    )
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for design in args.designs:
        for split in ("train", "held_out"):
            runs = max(1, round(RUNS[split] * args.scale))

            def tick(done, total, d=design, s=split):
                print(f"\r{d} {s}: {done}/{total} grasps", end="", flush=True)

            path = args.out / f"{design}_{split}.npz"
            if args.reuse and path.is_file():
                samples = load_samples(path)
            else:
                samples = generate(design, split, runs, SEEDS[split], progress=tick)
                print(f" -> {samples.size} samples")
                samples.save(path)
            if split == "train":
                prior = fit_prior(samples)
                written = prior.save(args.out / f"auto_prior_{design}.json")
                print(f"prior written to {written}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
