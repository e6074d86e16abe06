"""handmodel: contact forces on under-actuated robot hands from posture and motor effort.

The data flow: URDF (:mod:`handmodel.urdf`) -> Pinocchio model with every joint
independent -> coupling projection ``q_full = S q + c`` (:mod:`handmodel.coupling`) ->
planar finger with contacts (:mod:`handmodel.finger`) -> estimator
(:mod:`handmodel.estimator`) -> :class:`Estimate`.
"""

from . import softhand
from .contact import Contact
from .coupling import Coupling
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
from .transmission import Motor, Transmission
from .urdf import Mimic, RobotDescription

__version__ = "0.1.0"

__all__ = [
    "CalibrationError",
    "Contact",
    "ContactError",
    "ContactEstimator",
    "Coupling",
    "CouplingError",
    "CustomField",
    "ElasticField",
    "Estimate",
    "EstimationProblem",
    "Finger",
    "FingerError",
    "HandModelError",
    "InputError",
    "LinearSpring",
    "LogFormatError",
    "Mimic",
    "ModelFileError",
    "Motor",
    "OptionalDependencyError",
    "ParameterError",
    "Phalanx",
    "PlanarityError",
    "RobotDescription",
    "SoftHandLigament",
    "SolverError",
    "Transmission",
    "URDFError",
    "UnknownNameError",
    "ViewerError",
    "__version__",
    "softhand",
]
