"""The sensing chain: IMUs and motor current to posture and tendon force, logs in and out.

* :mod:`~handmodel.sensing.mahony`: the paper's passive complementary filter (eq. 27).
* :mod:`~handmodel.sensing.filters`: one call to filter every IMU of a log (VQF,
  Mahony, ``ahrs``).
* :mod:`~handmodel.sensing.quaternion`: batched unit quaternions ``[w, x, y, z]`` (on
  scipy's ``Rotation``).
* :mod:`~handmodel.sensing.imu`: joint angles and gravity from IMU orientations.
* :mod:`~handmodel.sensing.synthetic`: the readings a known motion produces, and
  free-closure postures.
* :mod:`~handmodel.sensing.logs`: the CSV/NPZ log format.
* :mod:`~handmodel.sensing.chain`: a whole log to ``q``, ``f`` and ``g``.
"""

from .chain import Measurements, measurements
from .filters import DEFAULT_FILTER, FILTERS, orientations
from .imu import Posture, joint_angles
from .logs import Log, read_log, read_table, write_log, write_table
from .mahony import MahonyFilter
from .quaternion import twist_angle
from .synthetic import (
    SyntheticIMU,
    free_closure,
    imu_readings,
    loaded_trajectory,
    motor_current,
    synthetic_log,
)
from .tables import DEFAULT_LIMITS, TableLimits

__all__ = [
    "DEFAULT_FILTER",
    "DEFAULT_LIMITS",
    "FILTERS",
    "Log",
    "MahonyFilter",
    "Measurements",
    "Posture",
    "SyntheticIMU",
    "TableLimits",
    "free_closure",
    "imu_readings",
    "joint_angles",
    "loaded_trajectory",
    "measurements",
    "motor_current",
    "orientations",
    "read_log",
    "read_table",
    "synthetic_log",
    "twist_angle",
    "write_log",
    "write_table",
]
