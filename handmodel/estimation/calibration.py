"""Identify the ligament parameters k and P from a free closure (paper eq. 28, Fig. 9).

In a free closure (no contact) the finger balances ``r f = E(q) + G(q)`` at every
sample, so the parameters minimise::

    C(k, P) = sum_i || r f_i - E_{k,P}(q_i) - G(q_i) ||^2           [N^2 m^2]

Two methods:

* ``"lattice"``, the paper's: the cost on an exhaustive lattice of
  ``k in [0, 30]^3`` N/mm (the paper's "Nmm/rad", i.e. ``[0, 30000]`` N/m here) times
  ``P in [0, 3]^3``, then a bounded gradient method (scipy's L-BFGS-B, finite-difference
  gradient) from the best lattice point. The cost is treated as a black box. The lattice
  is much coarser than the paper's, to keep it tractable: ``lattice=(n_k, n_P)`` points
  per axis and joint, ``(n_k n_P)^n`` in all (default 4 x 4: 4096 for three joints).
* ``"fast"``: exploit the structure. ``E`` is diagonal, so the cost is a sum of one term
  per joint; and with ``u_i(h) = 4 R_i^2 [cos(beta_i) - cos(beta_i + h)] sin(beta_i + h)
  tanh(ks h)`` and ``v_i(h) = 4 R_i^2 sin(beta_i + h) tanh(ks h)``::

      E_i = k_i u_i(h_i) + (k_i P_i) v_i(h_i)

  is *linear* in ``(k_i, w_i = k_i P_i)``. Each joint is then a two-variable linear
  least-squares problem over the convex polygon ``k_lo <= k <= k_hi``,
  ``P_lo k <= w <= P_hi k``, solved exactly: the unconstrained optimum if it is
  feasible, else the best point of the polygon's edges (each a one-dimensional
  quadratic). No search, no iteration: the global optimum of the same cost.

By default every sample enters the cost, as eq. 28 is printed. Optionally
(``min_angle``) samples near a joint's lower limit are left out of that joint's fit:
``min_angle="auto"`` drops half angles below ``3 / ks``, where the heuristic joint-limit
factor ``tanh(ks h)`` is below 99.5 % and its slope ``ks`` turns a 0.1 degree posture
error into a large torque error; the residuals are still reported for every sample.

Units: k [N/m], P [-], R [m], beta [rad], ks [1/rad], torques [N m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_batch, as_tendon_force
from ..exceptions import CalibrationError, ParameterError
from ..terms.elastic import SoftHandLigament
from ..terms.transmission import Transmission
from ._fit_report import FitReport

METHODS = ("fast", "lattice")
#: The paper's lattice bounds, SI: k in [0, 30] N/mm, P in [0, 3].
K_BOUNDS = (0.0, 30000.0)
P_BOUNDS = (0.0, 3.0)


@dataclass(frozen=True)
class Calibration(FitReport):
    """Fitted ligament parameters and how well they explain the log.

    Attributes:
        method: ``"fast"`` or ``"lattice"``.
        elastic: The fitted :class:`~handmodel.terms.elastic.SoftHandLigament`.
        k: (n,) stiffness [N/m].
        P: (n,) pre-stretch [-].
        cost: Final cost ``sum ||r f - E - G||^2`` over the samples used [N^2 m^2].
        joint_cost: (n,) the cost's share per joint [N^2 m^2].
        residuals: (N, n) ``r f - E(q) - G(q)`` at the fit, every sample [N m].
        target: (N, n) ``r f - G(q)``, the torque the ligaments must supply [N m].
        model: (N, n) ``E(q)`` at the fit [N m].
        at_bound: (n,) whether a joint's optimum lies on the bounds.
        evaluations: Cost evaluations used (lattice points + refinement; fast: 0).
        k_bounds: The search bounds of the stiffness [N/m].
        P_bounds: The search bounds of the pre-stretch [-].
        lattice: Points per axis (lattice method), else ``None``.
        used: (N, n) which samples entered each joint's cost.
    """

    method: str
    elastic: SoftHandLigament
    k: np.ndarray
    P: np.ndarray
    cost: float
    joint_cost: np.ndarray
    residuals: np.ndarray
    target: np.ndarray
    model: np.ndarray
    at_bound: np.ndarray
    evaluations: int
    k_bounds: tuple[float, float]
    P_bounds: tuple[float, float]
    lattice: tuple[int, int] | None = None
    used: np.ndarray | None = None

    def check(self, rtol: float = 1e-9) -> bool:
        """Self-consistency: the residuals are target minus the fitted field's torque
        and the reported cost is their sum of squares."""
        sq = float(np.sum(self.residuals**2 * self._used()))
        ok_cost = np.isclose(self.cost, sq, rtol=rtol, atol=1e-300)
        ok_res = np.allclose(self.target - self.model, self.residuals, rtol=0, atol=1e-15)
        ok_joint = np.isclose(float(np.sum(self.joint_cost)), self.cost, rtol=rtol, atol=1e-300)
        return bool(ok_cost and ok_res and ok_joint)

    def summary(self) -> str:
        """A short plain-text report (the paper's units beside SI)."""
        lines = [
            f"calibration ({self.method}) on {len(self.residuals)} samples "
            f"({', '.join(str(int(v)) for v in self._used().sum(axis=0))} used per joint)",
            "k [N/m]      " + "  ".join(f"{v:10.4f}" for v in self.k),
            "k [N/mm]     " + "  ".join(f"{v / 1e3:10.6f}" for v in self.k),
            "P [-]        " + "  ".join(f"{v:10.6f}" for v in self.P),
            "rms [N mm]   " + "  ".join(f"{v * 1e3:10.6f}" for v in self.rms),
            f"cost {self.cost:.6e} N^2 m^2, max error {self.max_error * 1e3:.4g} N mm",
        ]
        if np.any(self.at_bound):
            lines.append("on the bounds: joints " + str(np.flatnonzero(self.at_bound).tolist()))
        return "\n".join(lines)


# ---------------------------------------------------------------------- helpers
class _Basis:
    """The q-dependent factors of the ligament torque, computed once."""

    def __init__(self, h: np.ndarray, R: np.ndarray, beta: np.ndarray, ks: float) -> None:
        s = np.sin(beta + h) * np.tanh(ks * h)
        c4 = 4 * R**2
        self.u = c4 * (np.cos(beta) - np.cos(beta + h)) * s  # (N, n)
        self.v = c4 * s

    def torque(self, k: np.ndarray, P: np.ndarray) -> np.ndarray:
        """(L, n) parameter sets -> (L, N, n) torques [N m]."""
        k = np.asarray(k)[..., None, :]
        P = np.asarray(P)[..., None, :]
        return k * (self.u + P * self.v)


def _bounds(b, name: str, lo_min: float) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in b)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be (low, high), got {b!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo_min <= lo < hi):
        raise ParameterError(f"{name} must satisfy {lo_min} <= low < high, got {b!r}")
    return lo, hi


def _fit_joint(y, u, v, kb, Pb, name):
    """Exact bounded least squares of y ~ k u + w v over the (k, w) polygon."""
    uu, uv, vv = u @ u, u @ v, v @ v
    uy, vy, yy = u @ y, v @ y, y @ y
    H = np.array([[uu, uv], [uv, vv]])
    b = np.array([uy, vy])
    scale = max(uu, vv)
    det = uu * vv - uv * uv
    if scale <= 0 or det <= 1e-12 * scale * scale:
        raise CalibrationError(
            f"joint {name!r}: k and P cannot be told apart from this log (the joint does "
            "not move through a range of angles); record a closure that sweeps every joint"
        )

    def cost(x):
        return float(yy - 2 * b @ x + x @ H @ x)

    def feasible(x, tol=1e-12):
        k, w = x
        return kb[0] - tol * max(1, kb[1]) <= k <= kb[1] + tol * max(1, kb[1]) and Pb[
            0
        ] * k - tol * max(1, abs(k)) <= w <= Pb[1] * k + tol * max(1, abs(k))

    x = np.linalg.solve(H, b)
    if feasible(x):
        return x, cost(x), False
    V = [
        np.array([kb[0], Pb[0] * kb[0]]),
        np.array([kb[1], Pb[0] * kb[1]]),
        np.array([kb[1], Pb[1] * kb[1]]),
        np.array([kb[0], Pb[1] * kb[0]]),
    ]
    best, best_cost = None, np.inf
    for a, c in zip(V, V[1:] + V[:1]):
        d = c - a
        dHd = d @ H @ d
        t = 0.0 if dHd <= 0 else float(np.clip((b @ d - d @ H @ a) / dHd, 0.0, 1.0))
        p = a + t * d
        cp = cost(p)
        if cp < best_cost:
            best, best_cost = p, cp
    return best, best_cost, True


def fit_ligament(
    q,
    target,
    *,
    R,
    beta,
    ks: float = 80.0,
    method: str = "fast",
    k_bounds=K_BOUNDS,
    P_bounds=P_BOUNDS,
    lattice: tuple[int, int] = (4, 4),
    names=None,
    used=None,
    chunk: int | None = None,
    progress=None,
) -> Calibration:
    """Fit ``E_{k,P}(q) ~ target`` (the core of :func:`calibrate`).

    Args:
        q: (N, n) half angles [rad].
        target: (N, n) torque the ligaments must supply, ``r f - G(q)`` [N m].
        R: Known envelope radius of the ligaments [m].
        beta: Known attachment angle of the ligaments [rad].
        ks: Known sharpness of the joint-limit factor [1/rad].
        method: ``"fast"`` or ``"lattice"``.
        k_bounds: Bounds on every k [N/m].
        P_bounds: Bounds on every P [-].
        lattice: Lattice points per axis (n_k, n_P), lattice method.
        names: Coordinate names for messages.
        used: (N, n) bools, the samples that enter each joint's cost (default all).
        chunk: Lattice points per vectorised block (default: about 2e7 numbers).
        progress: Callback ``progress(done, total)`` during the lattice.

    Raises:
        ParameterError: Bad method, bounds or shapes.
        CalibrationError: The log does not determine the parameters.
    """
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    q, y, mask = _samples(q, target, used, names)
    n = q.shape[1]
    kb = _bounds(k_bounds, "k_bounds", 0.0)
    Pb = _bounds(P_bounds, "P_bounds", -np.inf)
    template = SoftHandLigament(np.ones(n), np.zeros(n), R, beta, ks)
    if template.size not in (1, n):
        raise ParameterError(f"R and beta must have 1 or {n} values")
    Rv = np.broadcast_to(template.R, (n,))
    bv = np.broadcast_to(template.beta, (n,))
    basis = _Basis(q, Rv, bv, template.ks)
    names = list(names) if names is not None else [f"joint {i + 1}" for i in range(n)]
    evaluations = 0
    lat = None
    if method == "fast":
        k, P, at = _fast(basis, y, mask, kb, Pb, names)
    else:
        k, P, evaluations = _lattice(basis, y, mask, kb, Pb, lattice, chunk, progress)
        at = (
            np.isclose(k, kb[0], atol=1e-9 * kb[1])
            | np.isclose(k, kb[1], rtol=1e-9)
            | np.isclose(P, Pb[0], atol=1e-9)
            | np.isclose(P, Pb[1], atol=1e-9)
        )
        lat = (int(lattice[0]), int(lattice[1]))
    k = np.clip(k, *kb)
    P = np.clip(P, *Pb)
    elastic = template.with_parameters(k=k, P=P)
    model = elastic.torque(q)
    res = y - model
    joint_cost = np.sum(res**2 * mask, axis=0)
    return Calibration(
        method=method,
        elastic=elastic,
        k=np.asarray(elastic.k),
        P=np.asarray(elastic.P),
        cost=float(joint_cost.sum()),
        joint_cost=joint_cost,
        residuals=res,
        target=y,
        model=model,
        at_bound=np.asarray(at, bool),
        evaluations=evaluations,
        k_bounds=kb,
        P_bounds=Pb,
        lattice=lat,
        used=mask,
    )


def _samples(q, target, used, names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked (N, n) coordinates [rad], target torques [N m] and the mask of samples
    each joint's cost uses (at least 2 per joint)."""
    q = np.asarray(q, float)
    if q.ndim != 2:
        raise ParameterError(f"q must be (N, n), got shape {q.shape}")
    N, n = q.shape
    y, _ = as_batch(target, n, "target")
    if len(y) != N:
        raise ParameterError(f"target has {len(y)} samples, q has {N}")
    if N < 2:
        raise CalibrationError(f"a calibration needs samples along a closure; got {N}")
    mask = np.ones((N, n), bool) if used is None else np.asarray(used, bool)
    if mask.shape != (N, n):
        raise ParameterError(f"used must have shape ({N}, {n}), got {mask.shape}")
    for i in range(n):
        if mask[:, i].sum() < 2:
            label = names[i] if names is not None else f"joint {i + 1}"
            raise CalibrationError(
                f"joint {label!r}: fewer than 2 samples left to fit (the closure stays near "
                "the joint's lower limit); record a closure that flexes every joint, or "
                "lower min_angle"
            )
    return q, y, mask


def _fast(basis, y, mask, kb, Pb, names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The structured fit, joint by joint: k [N/m], P [-] and whether each is at a bound."""
    n = y.shape[1]
    k = np.empty(n)
    P = np.empty(n)
    at = np.zeros(n, bool)
    for i in range(n):
        s = mask[:, i]
        u, v = basis.u[s, i], basis.v[s, i]
        (ki, wi), _, at[i] = _fit_joint(y[s, i], u, v, kb, Pb, names[i])
        k[i] = ki
        P[i] = wi / ki if ki > 0 else Pb[0]
    return k, P, at


def _lattice_shape(lattice) -> tuple[int, int]:
    """Points per axis (n_k, n_P), at least 2 each."""
    try:
        nk, nP = (int(v) for v in lattice)
    except (TypeError, ValueError):
        raise ParameterError(f"lattice must be (n_k, n_P), got {lattice!r}") from None
    if nk < 2 or nP < 2:
        raise ParameterError(f"lattice needs >= 2 points per axis, got {lattice!r}")
    return nk, nP


def _lattice(basis, y, mask, kb, Pb, lattice, chunk, progress):
    """The paper's method: the best point of the (n_k n_P)^n lattice, refined by
    L-BFGS-B; k [N/m], P [-] and the number of cost evaluations."""
    nk, nP = _lattice_shape(lattice)
    N, n = y.shape
    kv = np.linspace(*kb, nk)
    Pv = np.linspace(*Pb, nP)
    per_joint = np.array([(a, b) for a in kv for b in Pv])  # (nk nP, 2)
    total = len(per_joint) ** n
    block = chunk or max(1, int(2e7 // (N * n)))
    best_cost, best_idx = np.inf, 0
    # mixed-radix enumeration of the n-joint lattice
    radix = len(per_joint)
    for start in range(0, total, block):
        idx = np.arange(start, min(start + block, total))
        digits = (idx[:, None] // radix ** np.arange(n)[None, :]) % radix  # (L, n)
        kk = per_joint[digits, 0]
        PP = per_joint[digits, 1]
        r = (y[None] - basis.torque(kk, PP)) * mask
        c = np.einsum("lij,lij->l", r, r)
        j = int(np.argmin(c))
        if c[j] < best_cost:
            best_cost, best_idx = float(c[j]), int(idx[j])
        if progress is not None:
            progress(min(start + block, total), total)
    digits = (best_idx // radix ** np.arange(n)) % radix
    x0 = np.concatenate([per_joint[digits, 0] / 1e3, per_joint[digits, 1]])  # k in N/mm
    x, count = _refine(basis, y, mask, kb, Pb, x0, max(best_cost, 1e-300))
    return x[:n] * 1e3, x[n:], total + count


def _refine(basis, y, mask, kb, Pb, x0, scale) -> tuple[np.ndarray, int]:
    """L-BFGS-B from the lattice point ``x0`` = (k [N/mm], P), the cost divided by
    ``scale``; the better of the two and the number of cost evaluations."""
    from scipy.optimize import minimize

    n = y.shape[1]
    count = [0]

    def f(x):
        count[0] += 1
        r = (y - basis.torque(x[:n] * 1e3, x[n:])) * mask
        return float(np.sum(r * r)) / scale

    bounds = [(kb[0] / 1e3, kb[1] / 1e3)] * n + [Pb] * n
    sol = minimize(
        f,
        x0,
        method="L-BFGS-B",
        bounds=bounds,
        options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 20000, "maxfun": 200000},
    )
    x = sol.x if f(sol.x) <= f(x0) else x0
    return x, count[0]


def fit_inputs(finger, q, f, transmission, g):
    """Validated ``(q (N, n) [rad], f (N,) [N], Transmission, G (N, n) [N m])`` of a
    free-closure fit (``G`` zeros without gravity).

    Raises:
        InputError: Wrong shapes or non-finite values.
        ParameterError: Moment arms that do not match the finger's coordinates.
    """
    arr, _ = as_batch(q, finger.n, "q")
    fs = as_tendon_force(f, len(arr))
    tr = transmission if isinstance(transmission, Transmission) else Transmission(transmission)
    if tr.n != finger.n:
        raise ParameterError(
            f"transmission has {tr.n} moment arms, the finger {finger.n} coordinates"
        )
    G = np.zeros_like(arr) if g is None else finger.gravity(arr, g)
    return arr, fs, tr, G


def calibrate(
    finger,
    q,
    f,
    transmission,
    *,
    R,
    beta,
    ks: float = 80.0,
    g=(0.0, 0.0, -9.81),
    method: str = "fast",
    k_bounds=K_BOUNDS,
    P_bounds=P_BOUNDS,
    lattice: tuple[int, int] = (4, 4),
    min_angle: float | str | None = None,
    progress=None,
) -> Calibration:
    """Identify the SoftHand ligament stiffness k and pre-stretch P from a free closure.

    Args:
        finger: The :class:`~handmodel.model.finger.Finger` (for ``G(q)``).
        q: (N, n) coordinates along the closure [rad] (half angles for rolling joints).
        f: (N,) tendon force [N] (``motor.force(current)``).
        transmission: Moment arms r [m] or a :class:`Transmission`.
        R: Envelope radius [m], one or per joint (known by design).
        beta: Ligament attachment angle [rad], one or per joint.
        ks: Joint-limit factor sharpness [1/rad].
        g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None`` for none.
        method: ``"fast"`` (exact, structured) or ``"lattice"`` (the paper's).
        k_bounds: Search bounds of the stiffness [N/m] (default the paper's lattice).
        P_bounds: Search bounds of the pre-stretch [-] (default the paper's lattice).
        lattice: Points per axis for the lattice method.
        min_angle: ``None`` (default): every sample, eq. 28 as printed. A number
            [rad]: leave samples with a coordinate below it out of that joint's fit;
            ``"auto"``: below ``3 / ks``.
        progress: Callback ``progress(done, total)`` (lattice).

    Returns:
        A :class:`Calibration`.

    Raises:
        ParameterError, CalibrationError, InputError: Bad arguments or an
            uninformative log.
    """
    arr, fs, tr, G = fit_inputs(finger, q, f, transmission, g)
    target = tr.torque(fs) - G
    if isinstance(min_angle, str):
        if min_angle != "auto":
            raise ParameterError(f"min_angle must be a number, 'auto' or None, got {min_angle!r}")
        min_angle = 3.0 / float(ks)
    used = None if min_angle is None else arr > float(min_angle)
    return fit_ligament(
        arr,
        target,
        R=R,
        beta=beta,
        ks=ks,
        method=method,
        k_bounds=k_bounds,
        P_bounds=P_bounds,
        lattice=lattice,
        names=finger.coordinate_names,
        used=used,
        progress=progress,
    )
