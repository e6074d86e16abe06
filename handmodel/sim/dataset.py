"""Settled MuJoCo grasps as a data set: what the ``"auto"`` estimator's prior is fitted on.

:func:`generate` runs the gripper rig (:mod:`handmodel.sim.mujoco.rig`) on many random
objects and keeps, from every run, the recorded samples that are quasi-static: tendon
force above 1 N and the library's balance closing with the true contact forces to
``tolerance |r f|`` (so samples on a joint stop, whose reaction the balance omits, and
samples still moving are left out). Each kept sample of each finger is one row:
posture, tendon force, and per phalanx the true normal and tangential force on the
object [N] and the contact's position ``u`` on the palmar face (NaN without contact).

Objects (drawn per run, :func:`draw_objects`): cylinders (their axis normal to the
flexion plane), boxes (edges' aspect 0.5-1.6, turned about y by up to 0.5 rad) and
spheres (centred in the flexion plane), in shares :data:`SHAPE_SHARES`; their size
(half width 10-34 mm), centre, friction coefficient (0.3-1.2) and tendon force drawn from
ranges, rigid (stiff contact) or compliant (MuJoCo soft contact); the fingers are spaced
to clear each object by 0.5 mm. Sizes and positions are the SoftHand's ranges times the
design's ``scale`` (:class:`~handmodel.sim.grippers.GripperDesign`). Three designs
(:data:`DESIGNS`, :mod:`handmodel.sim.grippers`): the bundled SoftHand gripper
(``"softhand"``, rolling joints, 9 mm phalanges), the same with 20 mm phalanges
(``"softhand_long"``) and a gripper of two OpenHand-style pin-joint fingers
(``"openhand"``: 50 and 40 mm phalanges, the linear springs and moment arms of
``urdf/openhand_finger.toml``; objects scaled by 1.35, tendon forces 4-12 N).

**Splits.** An object's size is its half width along x (a cylinder's or sphere's
radius, a box's in-plane half extent across the gripper). The ``"train"`` split draws
sizes outside ``HELD_OUT_SIZES`` (times the design's scale) and the stiff or the soft
contact; the ``"held_out"`` split draws sizes inside that band, a contact stiffness
between the two and other seeds: objects the prior never saw, of every shape.

Regenerate the priors (52 minutes for the three designs on a machine at load 5-8)::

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

from ..exceptions import ParameterError
from ..model.finger import Finger
from .grippers import GRIPPERS, gripper_design

__all__ = [
    "DESIGNS",
    "HELD_OUT_SIZES",
    "SHAPE_SHARES",
    "GraspSamples",
    "draw_objects",
    "generate",
    "load_samples",
    "main",
]

#: The designs: ``{name: GripperDesign}`` (:data:`handmodel.sim.grippers.GRIPPERS`).
DESIGNS = GRIPPERS
#: Object sizes [m] (half widths along x, SoftHand scale) the training split never draws.
HELD_OUT_SIZES = (0.018, 0.024)
#: Share of each shape in the draws.
SHAPE_SHARES = {"cylinder": 0.4, "box": 0.3, "sphere": 0.3}
_SIZES = (0.010, 0.034)
_BOX_ASPECT = (0.5, 1.6)  # a box's z edge over its x edge before it turns
_BOX_ANGLE = 0.5  # [rad] largest turn of a box about y
_FRICTION = (0.3, 1.2)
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
        shape: (N,) the object's shape (:data:`SHAPE_SHARES`; ``"cylinder"`` in files
            written before boxes and spheres).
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
    shape: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.shape is None:  # samples of cylinders only, as before boxes and spheres
            object.__setattr__(self, "shape", np.full(len(self.q), "cylinder"))

    @property
    def size(self) -> int:
        return len(self.q)

    def finger(self) -> Finger:
        """The design's finger (one side of its gripper, base frame at its base)."""
        return design_finger(self.design)

    def parameters(self):
        """The design's elastic field and tendon moment arms (``r``, ``ligament()``): what
        the simulation applied, for the estimator."""
        return gripper_design(self.design).actuation()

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
    "shape",
)


def load_samples(path: str | Path) -> GraspSamples:
    """Read samples written by :meth:`GraspSamples.save`."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in _ARRAYS if k in z.files}
        arrays.setdefault("shape", np.full(len(arrays["q"]), "cylinder"))
        return GraspSamples(str(z["design"]), str(z["split"]), **arrays)


def design_finger(design: str) -> Finger:
    """The finger of a design, as the estimator loads it (its own base frame)."""
    return gripper_design(design).finger()


def draw_objects(split: str, count: int, seed: int, design: str = "softhand"):
    """``count`` random grasp objects of a split for a design (see the module docstring).

    Returns:
        A list of ``(GraspObject, f_final [N])``.

    Raises:
        ParameterError: An unknown split or design.
    """
    from .mujoco.objects import GraspObject

    if split not in ("train", "held_out"):
        raise ParameterError(f"split must be 'train' or 'held_out', got {split!r}")
    spec = gripper_design(design)
    k = spec.scale
    rng = np.random.default_rng(seed)
    shapes, shares = list(SHAPE_SHARES), np.array(list(SHAPE_SHARES.values()))
    out: list[tuple[GraspObject, float]] = []
    while len(out) < count:
        shape = shapes[int(rng.choice(len(shapes), p=shares / shares.sum()))]
        held = split == "held_out"
        w = rng.uniform(*(HELD_OUT_SIZES if held else _SIZES))  # half width, SoftHand scale
        if not held and HELD_OUT_SIZES[0] <= w <= HELD_OUT_SIZES[1]:
            continue
        if held:
            soft = bool(rng.random() < 0.5)
            solref, solimp = (0.008, 1.0), (0.95, 0.98, 0.005)
        else:
            soft = bool(rng.random() < 0.35)
            solref = (0.02, 1.0) if soft else (0.002, 1.0)
            solimp = (0.9, 0.95, 0.01) if soft else (0.99, 0.999, 0.001)
        geometry = _shape(shape, w * k, rng)
        probe = GraspObject("probe", center=(0.0, 0.0), **geometry)
        half_x, half_z = probe.extent((1.0, 0.0)), probe.extent((0.0, 1.0))
        dx = rng.uniform(-0.004, 0.004) * k
        z = rng.uniform(0.6 * half_z, half_z + 0.012 * k)
        obj = GraspObject(
            f"{split}{len(out)}",
            center=(float(dx), float(z)),
            soft=soft,
            friction=float(rng.uniform(*_FRICTION)),
            solref=solref,
            solimp=solimp,
            length=0.04 * k,
            spacing=float(2 * (half_x + abs(dx) + _CLEARANCE) + spec.thickness),
            **geometry,
        )
        out.append((obj, float(rng.uniform(*spec.forces))))
    return out


def _shape(shape: str, half_width: float, rng) -> dict:
    """The shape keywords of a :class:`GraspObject` of half width ``half_width`` along x
    [m]: a radius, or a box's edges and turn (its aspect and angle drawn)."""
    if shape != "box":
        return {"shape": shape, "radius": float(half_width)}
    angle = float(rng.uniform(-_BOX_ANGLE, _BOX_ANGLE))
    aspect = float(rng.uniform(*_BOX_ASPECT))
    # half extent along x of edges (a, aspect a) turned by angle: a (|cos| + aspect |sin|) / 2
    a = 2 * half_width / (abs(np.cos(angle)) + aspect * abs(np.sin(angle)))
    return {"shape": "box", "size": (float(a), float(aspect * a)), "angle": angle}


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

    spec = gripper_design(design)
    params = spec.actuation()
    rows: dict[str, list] = {k: [] for k in _ARRAYS}
    own = spec.finger()
    with tempfile.TemporaryDirectory() as tmp:
        for i, (obj, f_final) in enumerate(draw_objects(split, runs, seed, design)):
            settings = SimSettings(
                f_final=f_final, ramp_time=1.5, settle_time=0.5, record_every=every
            )
            path = Path(tmp) / "gripper.urdf"
            path.write_text(spec.urdf(obj.spacing))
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
                    rows["shape"].append(obj.shape)
            if progress is not None:
                progress(i + 1, runs)
    m = n = own.m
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
        k: (np.array(v, float) if v else np.zeros(empty.get(k, (0,))))
        for k, v in rows.items()
        if k != "shape"
    }
    arrays["soft"] = arrays["soft"].astype(bool)
    arrays["run"] = arrays["run"].astype(int)
    arrays["shape"] = np.array(rows["shape"], dtype="<U8")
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
