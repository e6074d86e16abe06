"""Contact forces from posture and tendon force, and what the estimate says of itself.

* :mod:`~handmodel.estimation.problem`: :class:`EstimationProblem` (what is solved) and
  :class:`Estimate` (what comes back, with residuals and validity);
* :mod:`~handmodel.estimation.estimator`: :class:`ContactEstimator`, build then solve;
* :mod:`~handmodel.estimation.methods`: one module per method;
* :mod:`~handmodel.estimation.hand`: a whole hand under one tendon;
* :mod:`~handmodel.estimation.streaming`: one sample at a time, preallocated;
* :mod:`~handmodel.estimation.uncertainty`: covariances by linearisation;
* :mod:`~handmodel.estimation.calibration`: identifying the elastic field.
"""

from .calibration import Calibration, calibrate
from .estimator import ContactEstimator
from .hand import HandEstimate, HandEstimator
from .problem import Estimate, EstimationProblem
from .streaming import StreamingEstimator
from .uncertainty import Noise

__all__ = [
    "Calibration",
    "ContactEstimator",
    "Estimate",
    "EstimationProblem",
    "HandEstimate",
    "HandEstimator",
    "Noise",
    "StreamingEstimator",
    "calibrate",
]
