"""handmodel: contact forces on under-actuated robot hands from posture and motor effort.

The data flow: URDF (:mod:`handmodel.urdf`) -> Pinocchio model with every joint
independent -> coupling projection ``q_full = S q + c`` (:mod:`handmodel.coupling`) ->
planar finger with contacts (:mod:`handmodel.finger`) -> estimator
(:mod:`handmodel.estimator`) -> :class:`Estimate`.
"""

from . import designs, modelfile, sensing, softhand, viz
from .calibration import Calibration, calibrate
from .contact import Contact
from .coupling import Coupling, CouplingRoles, CouplingSplit
from .elastic import CustomField, ElasticField, LinearSpring, SoftHandLigament
from .estimator import ContactEstimator, Estimate, EstimationProblem
from .exceptions import (
    CalibrationError,
    ContactError,
    CouplingError,
    FingerError,
    HandModelError,
    InputError,
    LogFormatError,
    ModelFileError,
    OptionalDependencyError,
    ParameterError,
    PlanarityError,
    SolverError,
    UnknownNameError,
    URDFError,
    ViewerError,
)
from .finger import Finger, Phalanx
from .hand import Hand, HandEstimate, HandEstimator, HandTransmission, SynergyPlugin
from .relaxed import PhalanxSurface
from .sensing import Log, read_log, write_log
from .streaming import StreamingEstimator
from .transmission import Motor, Transmission
from .uncertainty import Noise
from .urdf import Mimic, RobotDescription

__version__ = "0.1.0"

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
    "Finger",
    "FingerError",
    "Hand",
    "HandEstimate",
    "HandEstimator",
    "HandModelError",
    "HandTransmission",
    "InputError",
    "LinearSpring",
    "Log",
    "LogFormatError",
    "Mimic",
    "ModelFileError",
    "Motor",
    "Noise",
    "OptionalDependencyError",
    "ParameterError",
    "Phalanx",
    "PhalanxSurface",
    "PlanarityError",
    "RobotDescription",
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
    "designs",
    "modelfile",
    "read_log",
    "sensing",
    "softhand",
    "viz",
    "write_log",
]
