"""Per-sample contact force estimation for a control loop.

:class:`StreamingEstimator` wraps a :class:`~handmodel.ContactEstimator` whose finger
has a compiled planar model (every planar finger the library loads) and evaluates one
sample at a time with preallocated buffers: the same equations as the batch path
(the contact map ``J_r^T`` from the compiled trigonometric features, gravity, the
elastic field, ``tau = r f - E - G``, and ``lambda = J_r^{-T} tau`` clipped at zero),
written into arrays allocated once, so a call allocates no NumPy array (the small
per-sample arithmetic runs on Python floats, faster than NumPy calls on arrays of three
numbers). The contact map of a serial finger is triangular (coordinate ``i`` moves only
the phalanges distal to it), which the solve exploits by substitution; other square
maps are solved by Gaussian elimination with partial pivoting.

Allocation-free paths: the ``"paper"`` method with a square contact map, no elastic
field, :class:`~handmodel.SoftHandLigament` or :class:`~handmodel.LinearSpring`. Other
elastic fields are called as usual (their own allocations), the ``"nnls"`` method calls
SciPy, a non-square map or an exactly singular sample uses the pseudo-inverse. A sample
with a coordinate at a joint stop is solved with the stop reactions as unknowns, as the
batch path does (:mod:`handmodel.estimation.stops`; SciPy, allocating).

Example::

    stream = StreamingEstimator(ContactEstimator(finger, ligament, transmission))
    for q, f in samples:                 # q (n,) [rad], f [N]
        forces = stream.update(q, f)     # (m,) [N], a view: copy it to keep it
"""

from __future__ import annotations

import math

import numpy as np

from .. import _linalg
from ..exceptions import FingerError, InputError, ParameterError
from ..model.backends.planar import PlanarChain
from ..terms.elastic import LinearSpring, SoftHandLigament
from . import stops
from .estimator import ContactEstimator
from .methods import METHODS

#: The methods that can stream (:attr:`~handmodel.estimation.methods.Method.streamable`).
_METHODS = tuple(name for name, m in METHODS.items() if m.streamable)


class StreamingEstimator:
    """One-sample-at-a-time version of a :class:`~handmodel.ContactEstimator`.

    Args:
        estimator: The estimator to stream, with a streamable method
            (:attr:`~handmodel.estimation.methods.Method.streamable`: ``"paper"``,
            ``"nnls"``).

    Attributes:
        forces: (m,) last estimated normal forces [N] (a buffer overwritten by each
            :meth:`update`).
        raw: (m,) last solution before clipping [N].
        tau: (n,) last ``r f - E - G`` [N m].
        A: (n, m) last contact map ``J_r^T`` [m].
        elastic: (n,) last elastic term ``E(q)`` [N m].
        gravity: (n,) last gravity term ``G(q)`` [N m] (zeros without gravity).

    Raises:
        ParameterError: The estimator's method is not streamable.
        FingerError: The finger has no compiled planar model.
    """

    def __init__(self, estimator: ContactEstimator) -> None:
        if not isinstance(estimator, ContactEstimator):
            raise ParameterError(
                f"StreamingEstimator needs a ContactEstimator, got {type(estimator).__name__}"
            )
        if not METHODS[estimator.method].streamable:
            raise ParameterError(
                f"method {estimator.method!r} cannot be streamed; build the estimator with "
                f"method in {', '.join(_METHODS)}"
            )
        fg = estimator.finger
        chain = fg.backend
        if not isinstance(chain, PlanarChain):
            raise FingerError(
                f"finger {fg.name!r} has no compiled planar model ({fg.planar_reason}); "
                "stream it with ContactEstimator.estimate one sample at a time instead"
            )
        self.estimator = estimator
        self.finger = fg
        n, m, L = fg.n, fg.m, chain.L
        self.n, self.m = n, m
        mats = chain.contact_matrices(fg.contact_points_local, fg.contact_directions_local)
        nm = n * m
        blocks = [mats["A"]]
        self._has_gravity = chain.gravity_ok
        if chain.gravity_ok:
            blocks.append(chain.gravity_matrix.reshape(chain.K, 3 * n))
        self._M = np.ascontiguousarray(np.concatenate(blocks, axis=1))
        self._levels = np.ascontiguousarray(chain.levels)
        self._L = L
        # buffers
        self._q = np.zeros(n)
        self._phi = np.zeros(L)
        self._F = np.ones(chain.K)
        self._b = np.zeros(self._M.shape[1])  # [Jx, Jy, Dx, Dy] (n m each), [G] (3 n)
        self.A = np.zeros((n, m))
        self._A2 = self.A.reshape(nm)
        self.tau = np.zeros(n)
        self.elastic = np.zeros(n)
        self.gravity = np.zeros(n)
        self.raw = np.zeros(m)
        self.forces = np.zeros(m)
        self._rf = np.array(estimator.transmission.r, float).tolist()
        self._lo = [lo + estimator.limit_tol for lo in np.asarray(fg.lower, float).tolist()]
        self._hi = [hi - estimator.limit_tol for hi in np.asarray(fg.upper, float).tolist()]
        self._determined = True
        self._square = n == m
        pattern = np.asarray(mats["pattern"])
        if self._square and not np.any(np.tril(pattern, -1)):
            self._order = "upper"
        elif self._square and not np.any(np.triu(pattern, 1)):
            self._order = "lower"
        else:
            self._order = ""
        self._setup_elastic(estimator.elastic)

    # ------------------------------------------------------------------ elastic
    def _setup_elastic(self, field) -> None:
        n = self.n
        self._field = field
        self._kind = "none"
        if field is None:
            return
        one = np.ones(n)
        if isinstance(field, SoftHandLigament):
            self._kind = "ligament"
            self._c4 = (one * (4.0 * field.k * field.R**2)).tolist()
            self._beta = (one * field.beta).tolist()
            self._cb = (one * np.cos(field.beta)).tolist()
            self._P = (one * field.P).tolist()
            self._ks = float(field.ks)
        elif isinstance(field, LinearSpring):
            self._kind = "linear"
            self._k = (one * field.k).tolist()
            self._q0 = (one * field.q0).tolist()
        else:
            self._kind = "generic"

    def _elastic_values(self, q: list) -> list:
        """``E(q)`` [N m] as floats (the formulas of the fields, one coordinate at a time)."""
        if self._kind == "ligament":
            out = []
            cos, sin, tanh, ks = math.cos, math.sin, math.tanh, self._ks
            for h, c4, b, cb, P in zip(q, self._c4, self._beta, self._cb, self._P):
                out.append(c4 * (cb - cos(b + h) + P) * sin(b + h) * tanh(ks * h))
            return out
        if self._kind == "linear":
            return [k * (h - h0) for h, k, h0 in zip(q, self._k, self._q0)]
        if self._kind == "generic":
            E = np.asarray(self._field.torque(self._q), float)
            if E.shape != (self.n,) or not np.all(np.isfinite(E)):
                raise InputError(
                    f"the elastic field returned {E!r} at q = {q}; it must give "
                    f"{self.n} finite torques [N m]",
                    "q",
                )
            return E.tolist()
        return [0.0] * self.n

    # ------------------------------------------------------------------ update
    @staticmethod
    def _floats(value, size: int, name: str) -> list:
        try:
            out = value.tolist() if isinstance(value, np.ndarray) else [float(v) for v in value]
        except (TypeError, ValueError) as e:
            raise InputError(f"{name} must be {size} numbers, got {value!r}", name) from e
        if len(out) != size or (out and isinstance(out[0], list)):
            raise InputError(
                f"{name} must have shape ({size},) for one sample, got {value!r}", name
            )
        for v in out:
            if not math.isfinite(v):
                raise InputError(f"{name} holds a non-finite value: {out}", name)
        return out

    def update(self, q, f: float, g=None) -> np.ndarray:
        """Estimate the contact forces of one sample.

        Args:
            q: (n,) independent coordinates [rad].
            f: Tendon force [N].
            g: (3,) gravity in the base frame [m/s^2]; ``None``: no gravity.

        Returns:
            (m,) normal force of each phalanx on the object [N], >= 0: the buffer
            :attr:`forces`, overwritten by the next call (copy it to keep it).

        Raises:
            InputError: Wrong shapes, non-finite values, or ``f < 0``.
            FingerError: Gravity is given but not compiled for this finger.
        """
        n, m = self.n, self.m
        qf = self._floats(q, n, "q")
        try:
            f = float(f)
        except (TypeError, ValueError) as e:
            raise InputError(f"f must be one number [N], got {f!r}", "f") from e
        if not math.isfinite(f):
            raise InputError(f"f must be finite, got {f}", "f")
        if f < 0:
            raise InputError(
                f"f is negative ({f:.6g} N): a tendon pulls and cannot push; give f >= 0 "
                "[N] (0: a slack tendon)",
                "f",
            )
        self._q[:] = qf
        L, F = self._L, self._F
        if L:
            np.dot(self._levels, self._q, out=self._phi)
            np.cos(self._phi, out=F[1 : 1 + L])
            np.sin(self._phi, out=F[1 + L :])
        np.dot(F, self._M, out=self._b)
        b = self._b.tolist()
        nm = n * m
        # A[i, k] = Jx Dx + Jy Dy, row-major over (i, k)
        flat = [b[j] * b[2 * nm + j] + b[nm + j] * b[3 * nm + j] for j in range(nm)]
        self._A2[:] = flat
        E = self._elastic_values(qf)
        if g is not None:
            if not self._has_gravity:
                raise FingerError(
                    f"finger {self.finger.name!r}: gravity is not compiled for it; "
                    "estimate with ContactEstimator.estimate"
                )
            gx, gy, gz = self._floats(g, 3, "g")
            o = 4 * nm
            G = [gx * b[o + i] + gy * b[o + n + i] + gz * b[o + 2 * n + i] for i in range(n)]
        else:
            G = [0.0] * n
        tau = [r * f - e - gi for r, e, gi in zip(self._rf, E, G)]
        self.tau[:] = tau
        self.elastic[:] = E
        self.gravity[:] = G
        if self.estimator.method == "nnls":
            from scipy.optimize import nnls

            x, _ = nnls(self.A, self.tau)
            self.raw[:] = x
        else:
            x = self._solve_square(flat, tau) if self._square else None
            if x is None:
                x = (np.linalg.pinv(self.A) @ self.tau).tolist()
            self.raw[:] = x
        np.maximum(self.raw, 0.0, out=self.forces)
        self._determined = True
        if any(h <= lo or h >= hi for h, lo, hi in zip(qf, self._lo, self._hi)):
            self._solve_at_stop()
        return self.forces

    def at_limit(self) -> np.ndarray:
        """(n,) int8 joint-stop codes of the last posture (``Estimate.at_limit``)."""
        fg, tol = self.finger, self.estimator.limit_tol
        return stops.at_limit(self._q[None], fg.lower, fg.upper, tol)[0]

    def _solve_at_stop(self) -> None:
        """Re-solve the last sample with its stop reactions as unknowns (beyond a stop by
        more than ``limit_tol``: out of limits, not re-solved, as in the batch path)."""
        fg = self.finger
        if stops.beyond(self._q, fg.lower, fg.upper, self.estimator.limit_tol)[0]:
            self._determined = False
            return
        st = stops.solve_at_stops(self.A[None], self.tau[None], self.at_limit()[None])
        self.raw[:] = st.forces[0]
        self.forces[:] = st.forces[0]
        self._determined = bool(np.all(st.determined))

    def _solve_square(self, flat: list, t: list) -> list | None:
        """``A^-1 tau`` on Python floats (``None`` if a pivot is exactly zero)."""
        n = self.n
        x = [0.0] * n
        if self._order == "upper":
            if n == 3:  # the three-phalanx finger, written out
                a00, a01, a02, _, a11, a12, _, _, a22 = flat
                if a00 == 0.0 or a11 == 0.0 or a22 == 0.0:
                    return None
                x2 = t[2] / a22
                x1 = (t[1] - a12 * x2) / a11
                return [(t[0] - a01 * x1 - a02 * x2) / a00, x1, x2]
            for i in range(n - 1, -1, -1):
                d = flat[i * n + i]
                if d == 0.0:
                    return None
                s = t[i]
                for j in range(i + 1, n):
                    s -= flat[i * n + j] * x[j]
                x[i] = s / d
            return x
        if self._order == "lower":
            for i in range(n):
                d = flat[i * n + i]
                if d == 0.0:
                    return None
                s = t[i]
                for j in range(i):
                    s -= flat[i * n + j] * x[j]
                x[i] = s / d
            return x
        a = [flat[i * n : (i + 1) * n] for i in range(n)]
        # Gaussian elimination with partial pivoting
        rows = [[*a[i], t[i]] for i in range(n)]
        for k in range(n):
            p = max(range(k, n), key=lambda i: abs(rows[i][k]))
            if rows[p][k] == 0.0:
                return None
            rows[k], rows[p] = rows[p], rows[k]
            pk = rows[k]
            for i in range(k + 1, n):
                ri = rows[i]
                lik = ri[k] / pk[k]
                if lik:
                    for j in range(k, n + 1):
                        ri[j] -= lik * pk[j]
        for i in range(n - 1, -1, -1):
            ri = rows[i]
            s = ri[n]
            for j in range(i + 1, n):
                s -= ri[j] * x[j]
            x[i] = s / ri[i]
        return x

    # ------------------------------------------------------------------ checks
    def condition(self) -> float:
        """Condition number of the last contact map (computed on demand)."""
        return float(_linalg.condition(self.A[None])[0])

    def within_limits(self, tol: float = 1e-9) -> bool:
        """Whether every finger joint of the last posture is within its URDF limits."""
        return bool(self.finger.within_limits(self._q, tol))

    def valid(self) -> bool:
        """The last sample is well conditioned, square, within limits, finite and, at a
        joint stop, every force determined (the batch :attr:`Estimate.valid`)."""
        return (
            self._determined
            and self._square
            and self.condition() <= self.estimator.max_condition
            and self.within_limits()
            and bool(np.all(np.isfinite(self.forces)))
        )
