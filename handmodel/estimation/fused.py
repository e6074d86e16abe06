"""The ``"paper"`` estimate fused into one compiled kernel per finger (optional: numba).

:meth:`ContactEstimator.estimate <handmodel.ContactEstimator.estimate>` with the
``"paper"`` method (eq. 19) on a finger compiled to a planar chain runs, by default
(``kernel="auto"``) when numba is installed (``pip install 'handmodel[fast]'``), one
compiled loop over the samples instead of a sequence of NumPy passes: per sample the
trigonometric features of the chain (:mod:`handmodel.model.backends.planar`), the
contact map ``A = J_r^T`` [m], the contact points and directions (base frame [m]) and
``S^T g_full`` [N m] as sparse dot products of those features with the chain's
coefficient matrices, the elastic field ``E(q)`` [N m] (:class:`~handmodel.SoftHandLigament`
and :class:`~handmodel.LinearSpring` written out; any other field is evaluated by NumPy
first and passed in), ``tau = r f - E - G`` [N m], the joint limits, the closed-form
2-norm condition number of :mod:`handmodel._linalg` (``n <= 3``; NumPy's SVD on the
stored maps for larger fingers), the triangular substitution ``raw = A^-1 tau`` [N],
the clipping and every flag of :class:`~handmodel.estimation.problem.Estimate`. Blocks
of samples run in parallel on numba's threads (``numba.set_num_threads``).

The kernel repeats the NumPy path's operations in the same order, so both agree to
round-off (tests: ``tests/test_fused.py``). It is used only where it is exact:

* the ``"paper"`` method without ``noise=``;
* a finger whose :attr:`~handmodel.Finger.backend` is a planar chain, with a square
  contact map whose structure is triangular (every serial finger);
* gravity only where the chain compiles it.

Elsewhere, and for samples whose map is exactly singular or whose substitution
overflows (the NumPy path gives those the pseudo-inverse solution), the NumPy path
runs. ``ContactEstimator(..., kernel="numpy")`` forces NumPy, ``kernel="numba"``
requires the compiled kernel (an error says why it cannot be used);
:attr:`ContactEstimator.kernel` and :attr:`ContactEstimator.kernel_reason` tell which
runs and why not the compiled one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _linalg
from ..exceptions import OptionalDependencyError, ParameterError
from ..model.backends.planar import PlanarChain
from ..terms.elastic import LinearSpring, SoftHandLigament
from . import stops
from .problem import Estimate

if TYPE_CHECKING:
    from .estimator import ContactEstimator

__all__ = ["KERNELS", "FusedPaper", "choose_kernel", "unsupported_reason"]

#: Values of ``ContactEstimator(kernel=...)``.
KERNELS = ("auto", "numba", "numpy")

#: Slack of the joint-limit check [rad], as :meth:`Finger.within_limits`.
_LIMIT_TOL = 1e-9


def unsupported_reason(estimator: ContactEstimator) -> str:
    """Why the fused kernel cannot run this estimator (empty when it can)."""
    fg = estimator.finger
    if estimator.method != "paper":
        return f"the fused kernel computes the 'paper' method, not {estimator.method!r}"
    chain = fg.backend
    if not isinstance(chain, PlanarChain):
        return f"finger {fg.name!r} has no compiled planar model ({fg.planar_reason})"
    if fg.n != fg.m:
        return (
            f"the contact map is not square ({fg.n} coordinates, {fg.m} phalanges): "
            "the paper method takes the pseudo-inverse"
        )
    if _order(chain, fg) is None:
        return "the contact map is not triangular (not a serial chain)"
    return ""


def _order(chain: PlanarChain, finger) -> bool | None:
    """``True`` for an upper, ``False`` for a lower triangular map, ``None`` if neither."""
    pattern = np.asarray(
        chain.contact_matrices(finger.contact_points_local, finger.contact_directions_local)[
            "pattern"
        ]
    )
    if not np.any(np.tril(pattern, -1)):
        return True
    if not np.any(np.triu(pattern, 1)):
        return False
    return None


def _kernel_module():
    """The numba kernel module (imports numba)."""
    from . import _paper_kernel

    return _paper_kernel


def choose_kernel(estimator: ContactEstimator, kernel: str) -> tuple[str, str]:
    """The kernel an estimator uses (``"numba"`` or ``"numpy"``) and why not numba.

    Raises:
        ParameterError: ``kernel`` is not one of :data:`KERNELS`, or ``"numba"`` is asked
            for an estimator it cannot run (the message says why).
        OptionalDependencyError: ``"numba"`` is asked for and numba is not installed.
    """
    if kernel not in KERNELS:
        raise ParameterError(f"unknown kernel {kernel!r}; choose one of {', '.join(KERNELS)}")
    if kernel == "numpy":
        return "numpy", "kernel='numpy' was asked for"
    reason = unsupported_reason(estimator)
    if reason:
        if kernel == "numba":
            raise ParameterError(f"kernel='numba' cannot be used: {reason}; use kernel='auto'")
        return "numpy", reason
    try:
        _kernel_module()
    except ImportError as e:  # numba missing, or one that does not load with this numpy
        if kernel == "numba":
            raise OptionalDependencyError("numba", "fast", "kernel='numba'") from e
        return "numpy", f"numba is not available ({e}); pip install 'handmodel[fast]'"
    return "numba", ""


#: Postures beyond this angle [rad] are left to the NumPy path (see :meth:`FusedPaper.estimate`).
MAX_ANGLE = 1e6


class FusedPaper:
    """The compiled ``"paper"`` estimate of one estimator (see the module docstring).

    Args:
        estimator: A :class:`~handmodel.ContactEstimator` the kernel supports
            (:func:`unsupported_reason` is empty).
    """

    def __init__(self, estimator: ContactEstimator) -> None:
        self._k = _kernel_module()
        self._source = (estimator.finger, estimator.elastic, estimator.transmission)
        fg = estimator.finger
        chain = fg.backend
        if not isinstance(chain, PlanarChain):
            raise ParameterError(f"the fused kernel cannot run: {unsupported_reason(estimator)}")
        self.chain = chain
        self.n, self.m = fg.n, fg.m
        mats = chain.contact_matrices(fg.contact_points_local, fg.contact_directions_local)
        self._base = [mats["A"], mats["points"], mats["directions"]]
        self._csr: dict = {}
        self._inc = np.ascontiguousarray(chain._inc, dtype=float).reshape(-1, self.n)
        self._steps = np.array(chain._steps, dtype=np.int64).reshape(-1, 3)
        maps = fg._maps
        self._St = np.ascontiguousarray(maps.St, dtype=float)
        self._c0 = np.ascontiguousarray(maps.c, dtype=float)
        self._lo = np.ascontiguousarray(maps.joint_lower - _LIMIT_TOL, dtype=float)
        self._hi = np.ascontiguousarray(maps.joint_upper + _LIMIT_TOL, dtype=float)
        self._upper = bool(_order(chain, fg))
        self._r = np.ascontiguousarray(estimator.transmission.r, dtype=float)
        self._elastic_setup(estimator.elastic)

    def _elastic_setup(self, field) -> None:
        k, n = self._k, self.n
        zeros = np.zeros(n)
        self._e: tuple[np.ndarray, ...] = (zeros, zeros, zeros, zeros)
        self._ks = 0.0
        if field is None:
            self._ekind = k.ELASTIC_NONE
        elif type(field) is SoftHandLigament:
            self._ekind = k.ELASTIC_LIGAMENT
            bracket = np.cos(field.beta) + field.P  # as SoftHandLigament._torque
            c4 = 4 * field.k * field.R**2
            # the increment of the chain that is coordinate i alone: its cosine and
            # sine give cos(beta + q_i) and sin(beta + q_i) by angle addition
            unit = np.full(n, -1.0)
            for i in range(n):
                hit = np.flatnonzero(np.all(self._inc == np.eye(n)[i], axis=1))
                if len(hit):
                    unit[i] = hit[0]
            self._e = tuple(
                np.ascontiguousarray(np.broadcast_to(v, (n,)), dtype=float)
                for v in (bracket, field.beta, c4, unit)
            )
            self._ks = float(field.ks)
        elif type(field) is LinearSpring:
            self._ekind = k.ELASTIC_LINEAR
            self._e = tuple(
                np.ascontiguousarray(np.broadcast_to(v, (n,)), dtype=float)
                for v in (field.k, field.q0, zeros, zeros)
            )
        else:  # any other field: evaluated by NumPy, passed in
            self._ekind = k.ELASTIC_GIVEN

    def _matrix(self, gs: np.ndarray | None) -> tuple[tuple, int]:
        """The combined coefficients as CSR by column, and the gravity component count."""
        if gs is None:
            key, gcomp = b"", 0
        elif gs.ndim == 1:
            key, gcomp = gs.tobytes(), 1
        else:
            key, gcomp = b"per-sample", 3
        csr = self._csr.get(key)
        if csr is None:
            blocks = list(self._base)
            if gs is not None:
                G = self.chain.gravity_matrix
                if gcomp == 1:  # folded as the planar chain folds it
                    blocks.append(np.einsum("kcn,c->kn", G, gs))
                else:
                    blocks.append(G.reshape(self.chain.K, 3 * self.n))
            M = np.concatenate(blocks, axis=1)
            cols, rows = np.nonzero(M.T)  # column-major: rows ascending per column
            colptr = np.zeros(M.shape[1] + 1, dtype=np.int64)
            np.cumsum(np.bincount(cols, minlength=M.shape[1]), out=colptr[1:])
            csr = (colptr, rows.astype(np.int64), np.ascontiguousarray(M.T[cols, rows]))
            if len(self._csr) > 16:
                self._csr.clear()
            self._csr[key] = csr
        return csr, gcomp

    def matches(self, estimator: ContactEstimator) -> bool:
        """Whether this kernel was prepared for the estimator's finger, elastic field
        and transmission (a copy with one of them replaced needs a new one)."""
        now = (estimator.finger, estimator.elastic, estimator.transmission)
        return all(a is b for a, b in zip(self._source, now))

    def supports(self, gs: np.ndarray | None) -> bool:
        """Whether a call with this gravity runs here (gravity needs the compiled map)."""
        return gs is None or self.chain.gravity_ok

    def estimate(
        self, est: ContactEstimator, q: np.ndarray, f: np.ndarray, gs: np.ndarray | None
    ) -> Estimate:
        """The batched :class:`Estimate` of validated samples.

        Args:
            est: The estimator (:meth:`matches` it): its thresholds, and its NumPy path
                for the samples redone there.
            q: (N, n) coordinates [rad], finite.
            f: (N,) tendon forces [N], finite.
            gs: Gravity [m/s^2]: ``None``, (3,) or (N, 3), finite.
        """
        k = self._k
        N, n, m = len(q), self.n, self.m
        (colptr, rows, vals), gcomp = self._matrix(gs)
        q = np.ascontiguousarray(q, dtype=float)
        f = np.ascontiguousarray(f, dtype=float)
        g2 = np.ascontiguousarray(gs, dtype=float) if gcomp == 3 else np.zeros((1, 3))
        E_in = est._elastic(q) if self._ekind == k.ELASTIC_GIVEN else np.zeros((1, n))
        forces, raw = np.empty((N, m)), np.empty((N, m))
        tau, resid = np.empty((N, n)), np.empty((N, n))
        cond = np.empty(N)
        points, dirs = np.empty((N, m, 3)), np.empty((N, m, 3))
        clipped = np.empty((N, m), dtype=np.bool_)
        flags = np.empty(N, dtype=np.int64)
        A_out = np.empty((N if n > 3 else 0, n, m))
        k.paper_batch(
            q, f, g2, E_in, self._inc, self._steps, colptr, rows, vals, m, gcomp,
            self._ekind, *self._e, self._ks, self._r, self._St, self._c0, self._lo,
            self._hi, self._upper, est.max_condition, est.clip_tol,
            forces, raw, tau, resid, cond, points, dirs, clipped, flags, A_out,
        )  # fmt: skip
        ill = (flags & 1) != 0
        out_of_limits = (flags & 2) != 0
        valid = (flags & 4) != 0
        if n > 3:  # no closed form: the batched SVD of the NumPy path
            cond = _linalg.condition(A_out)
            ill = cond > est.max_condition
            valid = ~ill & ~out_of_limits & np.all(np.isfinite(forces), axis=1)
        result = dict(
            forces=forces,
            raw=raw,
            tau=tau,
            residual=resid,
            condition=cond,
            ill_conditioned=ill,
            out_of_limits=out_of_limits,
            clipped=clipped,
            valid=valid,
            points=points,
            directions=dirs,
        )
        at = stops.at_limit(q, est.finger.lower, est.finger.upper, est.limit_tol)
        result.update(
            at_limit=at,
            determined=np.ones((N, m), bool),
            reaction=np.zeros((N, n)),
            force_range=np.stack([forces, forces], axis=-1),
            underdetermined=np.zeros(N, bool),
        )
        with np.errstate(over="ignore", invalid="ignore"):
            sound = np.isfinite(np.sum(tau * tau, axis=1)) & np.isfinite(_linalg.norms(resid))
        # exactly singular or overflowing samples (the pseudo-inverse, as NumPy), samples
        # at a joint stop (the stop reactions as unknowns) and samples whose torques
        # overflow are redone by the NumPy path, which handles them
        on_stop = np.any(at != 0, axis=1)
        far = on_stop & stops.beyond(q, est.finger.lower, est.finger.upper, est.limit_tol)
        result["determined"][far] = False  # beyond a stop: out of limits, not re-solved
        # postures beyond MAX_ANGLE [rad] (where the trigonometric features keep no
        # precision; the NumPy path flags their overflow) go through the NumPy path too
        huge = np.abs(q).max(axis=1, initial=0.0) > MAX_ANGLE
        redo = np.flatnonzero(((flags & 8) != 0) | (on_stop & ~far) | ~sound | huge)
        if len(redo):
            g_sub = gs[redo] if gs is not None and gs.ndim == 2 else gs
            sub = est.solve(est.build(q[redo], f[redo], g_sub))
            for name, arr in result.items():
                arr[redo] = getattr(sub, name)
        return Estimate(method="paper", **result)
