"""Orientation filters over a whole log: one call, every IMU.

Three filters estimate each IMU's orientation (quaternion ``[w, x, y, z]``, IMU frame to
an inertial frame with z up) from its gyroscope and accelerometer:

* ``"vqf"`` (default): VQF (Laidig and Seel 2023, the ``vqf`` package), offline variant:
  compiled, acausal, with gyroscope bias estimation. Needs a constant sample rate. Its
  *rest* bias estimation is switched off here (:data:`VQF_PARAMS`): a finger closing
  slowly turns at well under the rest threshold (2 deg/s), so VQF takes the motion for
  gyroscope bias and the joint angles drift by degrees; with it off (motion bias
  estimation kept) VQF is the most accurate of the three on synthetic closures with
  noise and bias, and about 25x faster than the Mahony filter here, hence the default
  (numbers: ``benchmarks/bench_filters.py``).
* ``"mahony"``: the paper's passive complementary filter, eq. (27)
  (:class:`~handmodel.sensing.mahony.MahonyFilter`), vectorised over IMUs; any sample
  times. By default it also estimates the gyroscope bias (Mahony's integral term,
  ``k_I = 0.3``), which eq. (27) as printed does not have.
* ``"ahrs"``: the ``ahrs`` package's Mahony filter, for comparison (pure Python, slow).
  By default it runs eq. (27) as printed: the first-order step ``A + A (delta + Omega)
  dt`` with the proportional correction only (``k_P = 1``, ``k_I = 0``).

``ahrs`` refuses ``k_I = 0`` (and ``k_P = 0``): its constructor requires both gains to
be positive (``ahrs.utils.core._assert_numerical_positive_variable``). Its update step
reads the gains from the filter's ``k_P`` and ``k_I`` attributes at every call, so the
filter is built with its default gains and the requested ones (any values >= 0) are
then set on those attributes; with ``k_I = 0`` its bias estimate stays at zero and the
step is eq. (27) exactly. One difference remains, ``ahrs``' own: a sample whose
gyroscope reads exactly zero on all three axes leaves the orientation unchanged (no
gravity correction on that step), which a noisy gyroscope does not produce.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._validation import check_finite
from ..exceptions import InputError, OptionalDependencyError, ParameterError
from .mahony import MahonyFilter
from .quaternion import gravity_quat

DEFAULT_FILTER = "vqf"

#: VQF settings used unless overridden (see the module docstring).
VQF_PARAMS = {"restBiasEstEnabled": False}

#: Largest relative deviation of a sample interval from the mean that VQF accepts.
RATE_TOLERANCE = 0.01

#: Integral gain [rad/s^2] of each Mahony filter when not given: this package's filter
#: estimates the gyroscope bias; ``ahrs`` runs eq. (27) as printed.
DEFAULT_K_I = {"mahony": 0.3, "ahrs": 0.0}


def _readings(time, gyr, acc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(time, float)
    g = np.asarray(gyr, float)
    a = np.asarray(acc, float)
    if g.ndim == 2:
        g, a = g[:, None], a[:, None]
    if g.ndim != 3 or g.shape[-1] != 3 or a.shape != g.shape or t.shape != g.shape[:1]:
        raise InputError(
            f"expected time (N,), gyr and acc (N, K, 3); got {t.shape}, {np.shape(gyr)}, "
            f"{np.shape(acc)}",
            "gyr",
        )
    check_finite(g, "gyr")
    check_finite(a, "acc")
    check_finite(t, "time")
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise InputError("time must have >= 2 samples and increase strictly", "time")
    return t, g, a


def orientations(
    time,
    gyr,
    acc,
    method: str = DEFAULT_FILTER,
    *,
    k_P: float = 1.0,
    k_I: float | None = None,
    vqf_params: dict | None = None,
    progress=None,
) -> np.ndarray:
    """Orientation of every IMU at every sample.

    Args:
        time: (N,) sample times [s].
        gyr: (N, K, 3) body rates [rad/s].
        acc: (N, K, 3) specific force [m/s^2].
        method: ``"vqf"``, ``"mahony"`` or ``"ahrs"``.
        k_P: Proportional gain of the Mahony filters [rad/s].
        k_I: Integral gain of the Mahony filters [rad/s^2]; ``None``: 0.3 for
            ``"mahony"``, 0 for ``"ahrs"`` (eq. 27 as printed), :data:`DEFAULT_K_I`.
        vqf_params: VQF parameters (``vqf.VQF`` names), on top of :data:`VQF_PARAMS`.
        progress: Optional callback ``progress(samples_done)`` (Mahony).

    Returns:
        (N, K, 4) quaternions.

    Raises:
        ParameterError: Unknown method, or a negative or non-finite gain.
        InputError: Bad shapes; for VQF, a sample rate that is not constant.
        OptionalDependencyError: ``vqf`` or ``ahrs`` not installed.
    """
    if method not in FILTERS:
        raise ParameterError(f"unknown filter {method!r}; choose one of {', '.join(FILTERS)}")
    t, g, a = _readings(time, gyr, acc)
    if k_I is None:
        k_I = DEFAULT_K_I.get(method, 0.0)
    MahonyFilter(k_P, k_I)  # the gains' checks, for both Mahony filters
    options = {"k_P": k_P, "k_I": k_I, "vqf_params": vqf_params, "progress": progress}
    return _RUNNERS[method](t, g, a, **options)


def _mahony(t, gyr, acc, *, k_P, k_I, progress, **_) -> np.ndarray:
    """This package's Mahony filter (eq. 27)."""
    dt = np.diff(t)
    q, _bias = MahonyFilter(k_P, k_I).run(
        gyr, acc, np.concatenate([[dt[0]], dt]), progress=progress
    )
    return q


def _sample_period(t: np.ndarray) -> float:
    """The constant sample period [s] of ``t``, which VQF needs."""
    dt = np.diff(t)
    Ts = float(np.mean(dt))
    dev = float(np.max(np.abs(dt - Ts)) / Ts)
    if dev > RATE_TOLERANCE:
        row = int(np.argmax(np.abs(dt - Ts))) + 1
        raise InputError(
            f"VQF needs a constant sample rate; interval before sample {row} deviates "
            f"{100 * dev:.1f}% from the mean {Ts:.6g} s; resample the log or use "
            "--filter mahony",
            "time",
        )
    return Ts


def _vqf(t, gyr, acc, *, vqf_params, **_) -> np.ndarray:
    """VQF, offline, one IMU at a time."""
    try:
        from vqf import offlineVQF
    except ImportError as e:
        raise OptionalDependencyError("vqf", "sensing", "the VQF filter") from e
    Ts = _sample_period(t)
    params = {**VQF_PARAMS, **(vqf_params or {})}
    out = np.empty((*gyr.shape[:2], 4))
    for k in range(gyr.shape[1]):
        try:
            res = offlineVQF(
                np.ascontiguousarray(gyr[:, k]), np.ascontiguousarray(acc[:, k]), None, Ts, params
            )
        except (TypeError, ValueError, KeyError) as e:
            raise ParameterError(f"VQF rejected its parameters {params}: {e}") from e
        out[:, k] = res["quat6D"]
    return out


def _ahrs_mahony(Mahony, k_P: float, k_I: float, frequency: float):
    """An ``ahrs`` Mahony filter with gains ``k_P``, ``k_I`` >= 0 (zero allowed).

    Built with ``ahrs``' default gains, which its constructor accepts, then the given
    gains set on the attributes its update step reads (see the module docstring).
    """
    try:
        f = Mahony(frequency=frequency)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"ahrs' Mahony filter refused frequency {frequency} Hz: {e}") from e
    f.k_P, f.k_I = float(k_P), float(k_I)
    return f


def _ahrs(t, gyr, acc, *, k_P, k_I, **_) -> np.ndarray:
    """The ``ahrs`` package's Mahony filter, one sample and one IMU at a time."""
    try:
        from ahrs.filters import Mahony
    except ImportError as e:
        raise OptionalDependencyError("ahrs", "sensing", "the ahrs Mahony filter") from e
    dt = np.diff(t)
    out = np.empty((*gyr.shape[:2], 4))
    for k in range(gyr.shape[1]):
        f = _ahrs_mahony(Mahony, k_P, k_I, 1.0 / float(np.mean(dt)))
        q = gravity_quat(acc[0, k])
        out[0, k] = q
        for n in range(1, len(t)):
            q = f.updateIMU(q, gyr[n, k], acc[n, k], dt=float(dt[n - 1]))
            out[n, k] = q
    return out


#: Filter name -> runner ``(time, gyr, acc, **options) -> (N, K, 4)``.
_RUNNERS: dict[str, Callable[..., np.ndarray]] = {"vqf": _vqf, "mahony": _mahony, "ahrs": _ahrs}

#: The filter names :func:`orientations` accepts.
FILTERS = tuple(_RUNNERS)
