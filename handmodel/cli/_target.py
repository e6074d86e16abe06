"""What ``--model`` describes, a finger or a whole hand, behind one interface.

Every command that takes ``--model`` loads it with :func:`load_target`, which decides
once: a model file with a ``[hand]`` table (or a URDF that is not one finger) is a hand,
anything else one finger. A :class:`Target` is then a list of fingers either way (one
for a finger), so estimating, calibrating and drawing follow one code path: the hand's
vectors (coordinates, phalanges, the model file's ``[transmission]`` and ``[elastic]``)
are the fingers' concatenated, fingers in order.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import require
from ..exceptions import FingerError, ModelFileError

#: The package each ``--filter`` needs (``None``: nothing beyond NumPy).
FILTER_PACKAGES = {"vqf": "vqf", "ahrs": "ahrs", "mahony": None}


def require_sensing(command: str, filter_name: str) -> None:
    """Check, before any work, that the ``sensing`` extra's package for the chosen IMU
    filter is installed.

    Raises:
        OptionalDependencyError: It is not (the message gives the pip command).
    """
    package = FILTER_PACKAGES.get(filter_name)
    if package is not None:
        require(
            package,
            "sensing",
            f"handmodel {command} (--filter {filter_name}; --filter mahony needs nothing more)",
        )


@dataclass(frozen=True)
class Target:
    """A finger or a whole hand, as fingers in order.

    Attributes:
        path: The ``--model`` argument.
        model: The model file, or ``None`` for a plain URDF.
        fingers: ``{name: Finger}`` (one entry for a single finger).
        hand: The :class:`~handmodel.model.hand.Hand`, or ``None`` for a single finger.
    """

    path: str
    model: Any
    fingers: Mapping[str, Any]
    hand: Any = None

    @property
    def drawn(self):
        """What the viewer draws: the hand, or the finger."""
        return self.hand if self.hand is not None else next(iter(self.fingers.values()))

    @property
    def n(self) -> int:
        """Coordinates of every finger together."""
        return sum(f.n for f in self.fingers.values())

    @property
    def m(self) -> int:
        """Phalanges of every finger together."""
        return sum(f.m for f in self.fingers.values())

    @property
    def phalanges(self) -> tuple[str, ...]:
        """Every phalanx link, fingers in order."""
        return tuple(p for f in self.fingers.values() for p in f.phalanges)

    def _slices(self, size: str) -> dict[str, slice]:
        ends = np.cumsum([0, *(getattr(f, size) for f in self.fingers.values())])
        return {k: slice(int(a), int(b)) for k, a, b in zip(self.fingers, ends[:-1], ends[1:])}

    @property
    def coordinate_slices(self) -> dict[str, slice]:
        """``{finger: slice}`` of each finger's coordinates in the concatenated vector."""
        return self._slices("n")

    @property
    def phalanx_slices(self) -> dict[str, slice]:
        """``{finger: slice}`` of each finger's phalanges in the concatenated vector."""
        return self._slices("m")

    @property
    def lower(self) -> np.ndarray:
        return np.concatenate([f.lower for f in self.fingers.values()])

    @property
    def upper(self) -> np.ndarray:
        return np.concatenate([f.upper for f in self.fingers.values()])

    def describe_fingers(self) -> str:
        """``thumb:2 index:3 ...``: the phalanges of each finger, for file metadata."""
        return " ".join(f"{k}:{f.m}" for k, f in self.fingers.items())

    def from_relative_angles(self, theta: np.ndarray) -> np.ndarray:
        """(N, n) coordinates [rad] from (N, m) relative phalanx angles [rad]."""
        theta = np.atleast_2d(theta)
        ps = self.phalanx_slices
        return np.concatenate(
            [
                np.atleast_2d(f.from_relative_angles(theta[:, ps[k]]))
                for k, f in self.fingers.items()
            ],
            axis=1,
        )

    def estimators(self, method: str = "paper", **options) -> dict[str, Any]:
        """``{finger: ContactEstimator}`` from the model file's terms.

        Raises:
            ModelFileError: A plain URDF (no terms), or the file lacks ``[elastic]`` or
                ``[transmission]``.
        """
        if self.model is None:
            raise ModelFileError(
                f"{self.path} is a URDF: estimating needs a model file (TOML) with "
                "[transmission] and [elastic]"
            )
        if self.hand is not None:
            return dict(self.model.hand_estimator(method, hand=self.hand, **options).estimators)
        ((name, finger),) = self.fingers.items()
        return {name: self.model.estimator(method, finger=finger, **options)}


#: Files people pass as ``--model`` by mistake, and what they are.
_NOT_MODELS = {
    ".csv": "log or forces file (CSV)",
    ".npz": "log (NPZ)",
    ".bag": "ROS bag",
    ".mcap": "ROS 2 bag",
    ".json": "JSON file",
    ".png": "image",
}


def check_model_path(path: Path) -> None:
    """Refuse, by its suffix, a file that is not a model (a log, a bag, an image).

    Raises:
        ModelFileError: It is one (the message says what it looks like).
    """
    kind = _NOT_MODELS.get(path.suffix.lower())
    if kind is not None:
        raise ModelFileError(
            f"{path}: a {kind}, not a model; give a model file (.toml) or a URDF (.urdf, .xacro)"
        )


def load_target(path: str, package_dirs=(), params: str | None = None) -> Target:
    """Load ``--model``: a model file (``.toml``) or a URDF.

    Args:
        path: The file.
        package_dirs: Folders for ``package://`` paths of a URDF.
        params: A parameters file (``handmodel calibrate``) whose ``[elastic]`` replaces
            the model file's.

    Raises:
        ModelFileError: The model file is invalid, or ``params`` is given with a URDF.
        URDFError, FingerError: The URDF cannot be read, or is neither a finger nor a
            hand.
    """
    p = Path(path)
    if p.suffix.lower() == ".toml":
        from .. import modelfile

        model = modelfile.load(p)
        if params:
            model = model.with_elastic(modelfile.load_params(params)["elastic"])
        if model.hand_table is not None:
            hand = model.hand()
            return Target(str(path), model, dict(hand.fingers), hand)
        finger = model.finger()
        return Target(str(path), model, {finger.name: finger})
    check_model_path(p)
    if params:
        raise ModelFileError(
            f"--params needs a model file (TOML), not the URDF {path}: the parameters "
            "replace its [elastic] table"
        )
    from ..description import urdf as _urdf
    from ..model.finger import Finger
    from ..model.hand import Hand

    robot = _urdf.load(p, list(package_dirs) or None)
    try:
        finger = Finger.from_description(robot, name=robot.urdf.robot.name)
    except FingerError:
        hand = Hand.from_description(robot)
        return Target(str(path), None, dict(hand.fingers), hand)
    return Target(str(path), None, {finger.name: finger})


# ---------------------------------------------------------------------- estimates
@dataclass(frozen=True)
class Combined:
    """Every finger's batched estimate, phalanges concatenated in finger order.

    Attributes:
        forces, raw: (N, m) [N].
        valid: (N,) every finger's estimate valid.
        consistent: (N,) every finger's forces explain its torques
            (:attr:`~handmodel.estimation.problem.Estimate.consistent`).
        ill_conditioned, out_of_limits, at_limit, clipped: (N,) any finger flagged
            (``at_limit``: a coordinate on a joint stop).
        condition: (N,) the largest condition number of the fingers.
        residual: (N,) norm of every finger's residual together [N m].
    """

    forces: np.ndarray
    raw: np.ndarray
    valid: np.ndarray
    consistent: np.ndarray
    ill_conditioned: np.ndarray
    out_of_limits: np.ndarray
    at_limit: np.ndarray
    clipped: np.ndarray
    condition: np.ndarray
    residual: np.ndarray


def estimate(target: Target, estimators: Mapping[str, Any], q, f, g) -> Combined:
    """Estimate every finger on its slice of ``q`` (N, n) under the one tendon force
    ``f`` (N,) [N] and gravity ``g`` (N, 3) [m/s^2]."""
    cs = target.coordinate_slices
    parts = [estimators[k].estimate(q[:, cs[k]], f, g=g) for k in target.fingers]

    def cat(name):
        return np.concatenate([np.atleast_2d(getattr(e, name)) for e in parts], axis=1)

    def each(name, reduce):
        return reduce([np.atleast_1d(np.asarray(getattr(e, name))) for e in parts], axis=0)

    return Combined(
        forces=cat("forces"),
        raw=cat("raw"),
        valid=each("valid", np.all),
        consistent=each("consistent", np.all),
        ill_conditioned=each("ill_conditioned", np.any),
        out_of_limits=each("out_of_limits", np.any),
        at_limit=np.any(cat("at_limit") != 0, axis=1),
        clipped=np.any(cat("clipped"), axis=1),
        condition=each("condition", np.max),
        residual=np.linalg.norm(cat("residual"), axis=1),
    )


def measure(target: Target, log, filt: str, g_base, motor, progress=None):
    """The log's :class:`~handmodel.sensing.chain.Measurements` for every finger,
    concatenated (see :func:`handmodel.sensing.hand.measurements`)."""
    from ..sensing.hand import measurements

    return measurements(
        target.fingers, log, motor=motor, g_base=g_base, filter=filt, progress=progress
    )
