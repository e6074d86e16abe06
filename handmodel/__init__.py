"""handmodel: contact forces on under-actuated robot hands from posture and motor effort.

The data flow, one subpackage a step:

* :mod:`handmodel.description`: what the URDF says (tree, geometry, couplings);
* :mod:`handmodel.model`: the finger and hand as mechanisms (coupling projection
  ``q_full = S q + c``, contacts, kinematics backends);
* :mod:`handmodel.terms`: the physics terms of the balance (elastic field,
  transmission; gravity comes from the model);
* :mod:`handmodel.estimation`: the estimators and what they return (:class:`Estimate`);
* :mod:`handmodel.viz`, :mod:`handmodel.cli`, :mod:`handmodel.sensing`: the viewer, the
  command line, the sensor logs;
* :mod:`handmodel.sim` and :mod:`handmodel.paper`: the forward models and the paper's
  reproductions, beside the library.

The exceptions are imported with the package; every other name and subpackage on first
use, so ``import handmodel`` loads neither numpy nor Pinocchio nor any optional extra.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .exceptions import (
    CalibrationError,
    ContactError,
    CouplingError,
    FingerError,
    HandModelError,
    InputError,
    LogFormatError,
    MeshPathError,
    ModelFileError,
    OptionalDependencyError,
    OutputError,
    ParameterError,
    PlanarityError,
    SolverError,
    UnknownNameError,
    URDFError,
    ViewerError,
)

if TYPE_CHECKING:  # pragma: no cover
    __version__: str
    from . import description, designs, modelfile, paper, sensing, sim, viz
    from .description.tree import Phalanx
    from .description.urdf import Mimic, RobotDescription
    from .designs import softhand
    from .estimation.calibration import Calibration, calibrate
    from .estimation.estimator import ContactEstimator
    from .estimation.fit_elastic import FieldCalibration, calibrate_elastic
    from .estimation.hand import HandEstimate, HandEstimator
    from .estimation.problem import Estimate, EstimationProblem
    from .estimation.relaxed import PhalanxSurface
    from .estimation.shared import GraspHypothesis, SharedHandEstimator
    from .estimation.streaming import StreamingEstimator
    from .estimation.uncertainty import Noise
    from .model.contact import Contact
    from .model.coupling import Coupling
    from .model.finger import Finger
    from .model.hand import Hand
    from .model.plugins import SynergyPlugin
    from .model.roles import CouplingRoles, CouplingSplit
    from .sensing import Log, read_log, write_log
    from .sim import QuasiStaticSolver
    from .terms.elastic import CustomField, ElasticField, LinearSpring, SoftHandLigament
    from .terms.transmission import HandTransmission, Motor, Transmission
    from .viz import ForceViewer


def _installed_version() -> str:
    """The version of the installed distribution, or ``0+unknown`` when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("handmodel")
    except PackageNotFoundError:  # a checkout on sys.path without an install
        return "0+unknown"


#: ``handmodel.__version__``: the installed distribution's version (``pyproject.toml``),
#: PEP 440, read from the metadata on first use (``importlib.metadata`` is slow to import).

#: Every name but the exceptions is imported on first use (numpy, Pinocchio and the
#: optional extras load only when something needs them): name -> (module, attribute,
#: or None for the module itself).
_LAZY: dict[str, tuple[str, str | None]] = {
    "Calibration": ("handmodel.estimation.calibration", "Calibration"),
    "FieldCalibration": ("handmodel.estimation.fit_elastic", "FieldCalibration"),
    "Contact": ("handmodel.model.contact", "Contact"),
    "ContactEstimator": ("handmodel.estimation.estimator", "ContactEstimator"),
    "Coupling": ("handmodel.model.coupling", "Coupling"),
    "CouplingRoles": ("handmodel.model.roles", "CouplingRoles"),
    "CouplingSplit": ("handmodel.model.roles", "CouplingSplit"),
    "CustomField": ("handmodel.terms.elastic", "CustomField"),
    "ElasticField": ("handmodel.terms.elastic", "ElasticField"),
    "Estimate": ("handmodel.estimation.problem", "Estimate"),
    "EstimationProblem": ("handmodel.estimation.problem", "EstimationProblem"),
    "Finger": ("handmodel.model.finger", "Finger"),
    "ForceViewer": ("handmodel.viz", "ForceViewer"),
    "GraspHypothesis": ("handmodel.estimation.shared", "GraspHypothesis"),
    "Hand": ("handmodel.model.hand", "Hand"),
    "HandEstimate": ("handmodel.estimation.hand", "HandEstimate"),
    "HandEstimator": ("handmodel.estimation.hand", "HandEstimator"),
    "HandTransmission": ("handmodel.terms.transmission", "HandTransmission"),
    "LinearSpring": ("handmodel.terms.elastic", "LinearSpring"),
    "Log": ("handmodel.sensing", "Log"),
    "Mimic": ("handmodel.description.urdf", "Mimic"),
    "Motor": ("handmodel.terms.transmission", "Motor"),
    "Noise": ("handmodel.estimation.uncertainty", "Noise"),
    "Phalanx": ("handmodel.description.tree", "Phalanx"),
    "PhalanxSurface": ("handmodel.estimation.relaxed", "PhalanxSurface"),
    "QuasiStaticSolver": ("handmodel.sim", "QuasiStaticSolver"),
    "RobotDescription": ("handmodel.description.urdf", "RobotDescription"),
    "SharedHandEstimator": ("handmodel.estimation.shared", "SharedHandEstimator"),
    "SoftHandLigament": ("handmodel.terms.elastic", "SoftHandLigament"),
    "StreamingEstimator": ("handmodel.estimation.streaming", "StreamingEstimator"),
    "SynergyPlugin": ("handmodel.model.plugins", "SynergyPlugin"),
    "Transmission": ("handmodel.terms.transmission", "Transmission"),
    "calibrate": ("handmodel.estimation.calibration", "calibrate"),
    "calibrate_elastic": ("handmodel.estimation.fit_elastic", "calibrate_elastic"),
    "description": ("handmodel.description", None),
    "designs": ("handmodel.designs", None),
    "modelfile": ("handmodel.modelfile", None),
    "paper": ("handmodel.paper", None),
    "read_log": ("handmodel.sensing", "read_log"),
    "sensing": ("handmodel.sensing", None),
    "sim": ("handmodel.sim", None),
    "softhand": ("handmodel.designs.softhand", None),
    "viz": ("handmodel.viz", None),
    "write_log": ("handmodel.sensing", "write_log"),
}


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()[name] = version = _installed_version()
        return version
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'handmodel' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names (what ``__all__`` and the lazy table hold) and dunders, without
    this module's own imports."""
    private = {"Any", "TYPE_CHECKING", "annotations", "importlib"}
    return sorted((set(globals()) - private) | set(_LAZY) | {"__version__"})


__all__ = [
    "Calibration",
    "CalibrationError",
    "Contact",
    "ContactError",
    "ContactEstimator",
    "Coupling",
    "CouplingError",
    "CouplingRoles",
    "CouplingSplit",
    "CustomField",
    "ElasticField",
    "Estimate",
    "EstimationProblem",
    "FieldCalibration",
    "Finger",
    "FingerError",
    "ForceViewer",
    "GraspHypothesis",
    "Hand",
    "HandEstimate",
    "HandEstimator",
    "HandModelError",
    "HandTransmission",
    "InputError",
    "LinearSpring",
    "Log",
    "LogFormatError",
    "MeshPathError",
    "Mimic",
    "ModelFileError",
    "Motor",
    "Noise",
    "OptionalDependencyError",
    "OutputError",
    "ParameterError",
    "Phalanx",
    "PhalanxSurface",
    "PlanarityError",
    "QuasiStaticSolver",
    "RobotDescription",
    "SharedHandEstimator",
    "SoftHandLigament",
    "SolverError",
    "StreamingEstimator",
    "SynergyPlugin",
    "Transmission",
    "URDFError",
    "UnknownNameError",
    "ViewerError",
    "__version__",
    "calibrate",
    "calibrate_elastic",
    "description",
    "designs",
    "modelfile",
    "paper",
    "read_log",
    "sensing",
    "sim",
    "softhand",
    "viz",
    "write_log",
]
