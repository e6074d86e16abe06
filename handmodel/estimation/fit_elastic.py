"""Calibrate any elastic field from a free closure: exact where it is linear, else
nonlinear least squares.

In a free closure (no contact) the finger balances ``r f = E(q) + G(q)`` at every
sample off the joint stops, so the field's parameters ``p`` minimise::

    C(p) = sum_{i, s used} (r_i f_s - G_i(q_s) - E_i(q_s; p))^2          [N^2 m^2]

:func:`calibrate_elastic` takes a *template* field (its parameters are the starting
point or ignored) and fits by the field's structure:

* :class:`~handmodel.terms.elastic.LinearSpring`, ``E_i = k_i (q_i - q0_i) = k_i q_i
  - c_i``: linear in ``(k_i, c_i = k_i q0_i)``, so each joint is an exact two-column
  linear least squares, ``q0_i = c_i / k_i`` (method ``"linear"``); with ``fixed=("q0",)``
  only ``k`` is fitted, with ``fixed=("k",)`` only ``q0``.
* :class:`~handmodel.terms.elastic.SoftHandLigament`: linear in ``(k_i, k_i P_i)``, the
  exact bounded fit of :func:`~handmodel.estimation.calibration.fit_ligament` (method
  ``"ligament"``; ``R``, ``beta``, ``ks`` are the template's).
* :class:`~handmodel.terms.elastic.CustomField` with declared ``params``: scipy's
  ``least_squares`` (trust-region reflective, optional bounds) from the declared values
  (method ``"least_squares"``). Parameters the log cannot tell apart (a rank-deficient
  Jacobian at the fit) raise :class:`~handmodel.exceptions.CalibrationError`.

Samples where a coordinate is within ``limit_tol`` of a limit are left out of that
coordinate's balance (its stop may carry a reaction; :mod:`handmodel.estimation.stops`);
for the ligament, optionally, also those below ``min_angle`` (``"auto"``: ``3 / ks``,
where its joint-limit factor is steep; default: none, as in eq. 28). Residuals are
reported for every sample.

Units: q [rad], torques [N m]; LinearSpring k [N m/rad], q0 [rad].
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import CalibrationError, ParameterError
from ..terms.elastic import CustomField, LinearSpring, SoftHandLigament
from ._fit_report import FitReport
from .calibration import fit_inputs
from .stops import at_limit

__all__ = ["FieldCalibration", "calibrate_elastic", "fit_elastic"]


@dataclass(frozen=True)
class FieldCalibration(FitReport):
    """A fitted elastic field and how well it explains the log.

    Attributes:
        method: ``"linear"``, ``"ligament"`` or ``"least_squares"``.
        elastic: The fitted field, of the template's type.
        parameters: ``{name: value}`` of the fitted field (in its own units).
        fitted: Names of the parameters the fit changed (the others were held).
        cost: ``sum ||r f - G - E||^2`` over the samples used [N^2 m^2].
        residuals: (N, n) ``r f - G(q) - E(q)`` at the fit, every sample [N m].
        target: (N, n) ``r f - G(q)`` [N m].
        model: (N, n) ``E(q)`` at the fit [N m].
        used: (N, n) which samples entered each coordinate's balance.
        evaluations: Residual evaluations (``"least_squares"``; 0 for the exact fits).
    """

    method: str
    elastic: Any
    parameters: Mapping[str, np.ndarray]
    fitted: tuple[str, ...]
    cost: float
    residuals: np.ndarray
    target: np.ndarray
    model: np.ndarray
    used: np.ndarray | None
    evaluations: int = 0

    def check(self, rtol: float = 1e-9) -> bool:
        """Self-consistency: residuals are target minus the field's torque, the model
        is the fitted field's torque, and the cost their sum of squares."""
        q_model = np.allclose(self.target - self.model, self.residuals, rtol=0, atol=1e-15)
        sq = float(np.sum(self.residuals**2 * self._used()))
        return bool(q_model and np.isclose(self.cost, sq, rtol=rtol, atol=1e-300))

    def summary(self) -> str:
        """A short plain-text report."""
        used = ", ".join(str(int(v)) for v in self._used().sum(axis=0))
        lines = [
            f"calibration ({self.method}) on {len(self.residuals)} samples ({used} used "
            f"per joint); fitted: {', '.join(self.fitted)}"
        ]
        for name, v in self.parameters.items():
            lines.append(f"{name:<12} " + "  ".join(f"{x:12.6g}" for x in np.ravel(v)))
        lines.append("rms [N mm]   " + "  ".join(f"{v * 1e3:12.6g}" for v in self.rms))
        lines.append(f"cost {self.cost:.6e} N^2 m^2, max error {self.max_error * 1e3:.4g} N mm")
        return "\n".join(lines)


def calibrate_elastic(
    finger,
    q,
    f,
    transmission,
    elastic,
    *,
    g=(0.0, 0.0, -9.81),
    limit_tol: float = 1e-6,
    min_angle: float | str | None = None,
    fixed: tuple[str, ...] = (),
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> FieldCalibration:
    """Fit the parameters of ``elastic`` to a free closure of ``finger``.

    Args:
        finger: The :class:`~handmodel.model.finger.Finger` (for ``G(q)`` and its limits).
        q: (N, n) coordinates along the closure [rad].
        f: (N,) tendon force [N].
        transmission: Moment arms r [m] or a :class:`Transmission`.
        elastic: The template field: a :class:`LinearSpring`, a
            :class:`SoftHandLigament` (its R, beta, ks known), or a :class:`CustomField`
            with declared ``params`` (the starting point).
        g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None`` for none.
        limit_tol: Samples with a coordinate within this of a limit [rad] are left out
            of that coordinate's balance.
        min_angle: Ligament only: leave samples below this [rad] out; ``"auto"``:
            ``3 / ks``; ``None`` (default): keep them (eq. 28).
        fixed: Parameter names held at the template's values (LinearSpring: ``"k"`` or
            ``"q0"``; CustomField: any declared name).
        bounds: CustomField: ``{name: (low, high)}`` for ``least_squares``.

    Raises:
        ParameterError: Bad arguments or an unknown parameter name.
        CalibrationError: The log does not determine the parameters, or the field has
            no parameters to fit.
    """
    arr, fs, tr, G = fit_inputs(finger, q, f, transmission, g)
    used = at_limit(arr, finger.lower, finger.upper, limit_tol) == 0
    if isinstance(elastic, SoftHandLigament) and min_angle is not None:
        if isinstance(min_angle, str):
            if min_angle != "auto":
                raise ParameterError(
                    f"min_angle must be a number, 'auto' or None, got {min_angle!r}"
                )
            min_angle = 3.0 / elastic.ks
        used &= arr > float(min_angle)
    return fit_elastic(
        elastic,
        arr,
        tr.torque(fs) - G,
        used=used,
        fixed=fixed,
        bounds=bounds,
        names=finger.coordinate_names,
    )


def fit_elastic(
    elastic, q, target, *, used=None, fixed=(), bounds=None, names=None
) -> FieldCalibration:
    """Fit ``E(q; p) ~ target`` (the core of :func:`calibrate_elastic`).

    Args:
        elastic: The template field.
        q: (N, n) coordinates [rad].
        target: (N, n) torque the field must supply, ``r f - G(q)`` [N m].
        used: (N, n) bools, the samples that enter each coordinate's balance.
        fixed, bounds: As in :func:`calibrate_elastic`.
        names: Coordinate names for messages.
    """
    from .calibration import _samples, fit_ligament

    q, y, mask = _samples(q, target, used, names)
    names = list(names) if names is not None else [f"joint {i + 1}" for i in range(q.shape[1])]
    fixed = tuple(fixed)
    evaluations = 0
    fitted: LinearSpring | SoftHandLigament | CustomField
    if isinstance(elastic, LinearSpring):
        _known(fixed, ("k", "q0"), "LinearSpring")
        fitted = _fit_springs(elastic, q, y, mask, fixed, names)
        method, names_fit = "linear", tuple(p for p in ("k", "q0") if p not in fixed)
    elif isinstance(elastic, SoftHandLigament):
        if fixed or bounds:
            raise ParameterError(
                "the ligament fit takes no fixed= or bounds= (its k and P are fitted, "
                "R, beta, ks are the template's); use calibrate() for bounds on k and P"
            )
        cal = fit_ligament(q, y, R=elastic.R, beta=elastic.beta, ks=elastic.ks, used=mask)
        fitted, method, names_fit = cal.elastic, "ligament", ("k", "P")
    elif isinstance(elastic, CustomField):
        if not elastic.parameters:
            raise CalibrationError(
                "this CustomField declares no parameters; declare them as "
                "CustomField(func, n, params={name: initial value}) with func(q, **params)"
            )
        _known(fixed, tuple(elastic.parameters), "this CustomField")
        fitted, evaluations = _fit_custom(elastic, q, y, mask, fixed, bounds or {})
        method = "least_squares"
        names_fit = tuple(p for p in elastic.parameters if p not in fixed)
    else:
        raise CalibrationError(
            f"cannot calibrate a {type(elastic).__name__}: give a LinearSpring, a "
            "SoftHandLigament or a CustomField with declared params"
        )
    model = np.asarray(fitted.torque(q), float)
    res = y - model
    return FieldCalibration(
        method=method,
        elastic=fitted,
        parameters=_parameters(fitted),
        fitted=names_fit,
        cost=float(np.sum(res**2 * mask)),
        residuals=res,
        target=y,
        model=model,
        used=mask,
        evaluations=evaluations,
    )


def _known(fixed: tuple[str, ...], names: tuple[str, ...], what: str) -> None:
    bad = [p for p in fixed if p not in names]
    if bad:
        raise ParameterError(f"{what} has no parameter {bad[0]!r}; its parameters: {names}")
    if set(fixed) >= set(names):
        raise ParameterError(f"fixed= holds every parameter of {what}: nothing to fit")


def _parameters(field) -> dict[str, np.ndarray]:
    if isinstance(field, LinearSpring):
        return {"k": np.asarray(field.k), "q0": np.asarray(field.q0)}
    if isinstance(field, SoftHandLigament):
        return {"k": np.asarray(field.k), "P": np.asarray(field.P)}
    return dict(field.parameters)


def _fit_springs(template: LinearSpring, q, y, mask, fixed, names) -> LinearSpring:
    """Each joint's exact least squares of ``y ~ k q - c``, ``q0 = c / k``."""
    n = q.shape[1]
    k0 = np.broadcast_to(template.k, (n,))
    r0 = np.broadcast_to(template.q0, (n,))
    k, q0 = np.array(k0, float), np.array(r0, float)
    for i in range(n):
        s = mask[:, i]
        qi, yi = q[s, i], y[s, i]
        if "q0" in fixed:
            d = qi - r0[i]
            if d @ d <= 1e-24:
                raise CalibrationError(f"joint {names[i]!r}: no sample away from the rest angle")
            k[i] = (d @ yi) / (d @ d)
        elif "k" in fixed:
            if k0[i] <= 0:
                raise CalibrationError(f"joint {names[i]!r}: k = 0 does not determine q0")
            q0[i] = float(np.mean(qi - yi / k0[i]))
        else:
            spread = float(np.ptp(qi))
            if spread <= 1e-9:
                raise CalibrationError(
                    f"joint {names[i]!r}: k and q0 cannot be told apart from this log (the "
                    "joint does not move); record a closure that sweeps every joint, or "
                    "hold q0 with fixed=('q0',)"
                )
            M = np.column_stack([qi, -np.ones_like(qi)])
            (k[i], c), *_ = np.linalg.lstsq(M, yi, rcond=None)
            if k[i] <= 0:
                raise CalibrationError(
                    f"joint {names[i]!r}: the best spring has k = {k[i]:.4g} N m/rad <= 0 "
                    "(the joint's torque does not rise with its angle in this log); check "
                    "the moment arms and that the log is a free closure"
                )
            q0[i] = c / k[i]
        if k[i] < 0:
            raise CalibrationError(f"joint {names[i]!r}: fitted k = {k[i]:.4g} N m/rad < 0")
    return LinearSpring(k, q0)


def _fit_custom(template: CustomField, q, y, mask, fixed, bounds):
    """scipy ``least_squares`` over the free declared parameters; the fitted field and
    the number of residual evaluations."""
    from scipy.optimize import least_squares

    free = [p for p in template.parameters if p not in fixed]
    unknown = [p for p in bounds if p not in template.parameters]
    if unknown:
        raise ParameterError(
            f"bounds name {unknown[0]!r}, not a parameter of this CustomField; its "
            f"parameters: {tuple(template.parameters)}"
        )
    shapes = [template.parameters[p].shape for p in free]
    sizes = [int(np.prod(s)) for s in shapes]
    x0 = np.concatenate([template.parameters[p].ravel() for p in free])
    lo = np.concatenate(
        [np.full(z, bounds.get(p, (-np.inf, np.inf))[0]) for p, z in zip(free, sizes)]
    )
    hi = np.concatenate(
        [np.full(z, bounds.get(p, (-np.inf, np.inf))[1]) for p, z in zip(free, sizes)]
    )
    if np.any(lo >= hi):
        raise ParameterError(f"bounds must satisfy low < high, got {dict(bounds)}")
    x0 = np.clip(x0, lo, hi)
    w = mask.astype(float)
    scale = max(float(np.sqrt(np.mean(y[mask] ** 2))), 1e-300)

    def unpack(x):
        parts = np.split(x, np.cumsum(sizes)[:-1])
        return {p: v.reshape(s) for p, v, s in zip(free, parts, shapes)}

    def residual(x):
        E = template.with_parameters(**unpack(x))._eval(q)
        return ((y - E) * w).ravel() / scale

    try:
        sol = least_squares(
            residual, x0, bounds=(lo, hi), x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
    except (ValueError, FloatingPointError) as e:
        raise CalibrationError(f"least squares failed on the CustomField: {e}") from e
    sv = np.linalg.svd(sol.jac, compute_uv=False)
    if len(sv) < len(x0) or sv[-1] <= 1e-6 * sv[0]:
        raise CalibrationError(
            f"the parameters {free} cannot be told apart from this log (the fit's "
            "Jacobian has a condition number above 1e6); hold some with fixed=(...) or "
            "record a closure that sweeps every joint"
        )
    return template.with_parameters(**unpack(sol.x)), int(sol.nfev)
