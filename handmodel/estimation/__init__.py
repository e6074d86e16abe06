"""Contact forces from posture and tendon force, and what the estimate says of itself.

* :mod:`~handmodel.estimation.problem`: :class:`EstimationProblem` (what is solved) and
  :class:`Estimate` (what comes back, with residuals and validity);
* :mod:`~handmodel.estimation.estimator`: :class:`ContactEstimator`, build then solve;
* :mod:`~handmodel.estimation.methods`: one module per method and their registry
  (:data:`METHODS`, :func:`method_names`);
* :mod:`~handmodel.estimation.hand`: a whole hand under one tendon;
* :mod:`~handmodel.estimation.shared`: fingers that share coordinates (one motor across
  fingers), one balance for the whole hand;
* :mod:`~handmodel.estimation.streaming`: one sample at a time, preallocated;
* :mod:`~handmodel.estimation.uncertainty`: covariances by linearisation, error bars
  through the clipping at zero, or sampled;
* :mod:`~handmodel.estimation.calibration`: identifying the SoftHand ligament (eq. 28);
* :mod:`~handmodel.estimation.fit_elastic`: calibrating any elastic field;
* :mod:`~handmodel.estimation.stops`: samples on a joint stop.
"""

from .calibration import Calibration, calibrate
from .estimator import ContactEstimator
from .fit_elastic import FieldCalibration, calibrate_elastic
from .hand import HandEstimate, HandEstimator
from .methods import METHODS, method_names
from .problem import Estimate, EstimationProblem, PinvDetails, RelaxedDetails, ResultantDetails
from .shared import GraspHypothesis, SharedDetails, SharedHandEstimator
from .streaming import StreamingEstimator
from .uncertainty import ForceUncertainty, Noise

__all__ = [
    "METHODS",
    "Calibration",
    "ContactEstimator",
    "Estimate",
    "EstimationProblem",
    "FieldCalibration",
    "ForceUncertainty",
    "GraspHypothesis",
    "HandEstimate",
    "HandEstimator",
    "Noise",
    "PinvDetails",
    "RelaxedDetails",
    "ResultantDetails",
    "SharedDetails",
    "SharedHandEstimator",
    "StreamingEstimator",
    "calibrate",
    "calibrate_elastic",
    "method_names",
]
