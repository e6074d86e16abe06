"""One-sample-at-a-time ``friction_cone`` and ``located`` for a control loop.

:class:`RelaxedStreamingEstimator` wraps a :class:`~handmodel.ContactEstimator` built
with ``method="friction_cone"`` or ``"located"`` on a finger compiled to a planar
chain. Per sample it computes ``tau = r f - E - G`` and the paper's contact map as
:class:`~handmodel.StreamingEstimator` does (the same buffers and formulas), the
palmar-surface columns as one product of the chain's features with fixed matrices
(:mod:`handmodel.estimation._relaxed_columns`), and solves the sample with the compiled
solver of :mod:`handmodel.estimation.relaxed_solver` on the calling thread. The results
equal the batch :meth:`ContactEstimator.estimate` of the same sample to round-off
(``tests/test_relaxed_kernel.py``); a step's time is measured by
``benchmarks/bench_relaxed.py``. Needs numba (``pip install 'handmodel[fast]'``).

Example::

    est = ContactEstimator(finger, ligament, r, method="located", friction=0.5)
    stream = RelaxedStreamingEstimator(est)
    for q, f in samples:                   # q (n,) [rad], f [N]
        forces = stream.update(q, f)       # (m,) [N], a buffer: copy it to keep it
        stream.location, stream.levels     # where, and which contact model
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InputError, ParameterError
from .estimator import ContactEstimator
from .streaming import StreamingEstimator

__all__ = ["RelaxedStreamingEstimator"]


def _norm(v: np.ndarray) -> float:
    """2-norm of a short vector on Python floats."""
    return math.sqrt(sum(x * x for x in v.tolist()))


_METHODS = ("friction_cone", "located")


class RelaxedStreamingEstimator:
    """Per-sample version of a ``friction_cone`` or ``located`` estimator.

    Args:
        estimator: A :class:`~handmodel.ContactEstimator` with one of those methods, on
            a finger with a compiled planar model.
        warm_start: Start each sample's least squares from the previous sample's
            active sets (of every candidate model), kept only where they pass the KKT
            conditions and solved cold otherwise: the same results, in less time where
            consecutive samples share their contacts.

    Attributes:
        forces: (m,) normal force of each phalanx on the object [N] (a buffer
            overwritten by each :meth:`update`).
        tangential: (m,) tangential force along each segment's tangent [N].
        location: (m,) position ``u`` in [0, 1] on each palmar segment; NaN where the
            phalanx carries no force.
        residual: (n,) ``sum_j J_j^T F_j - tau`` [N m].
        tau: (n,) last ``r f - E - G`` [N m].
        levels: (m,) the chosen model's level of each phalanx (``located``; ``""``:
            not in contact), or ``"friction"`` everywhere (``friction_cone``).
        warm_start: Whether the next :meth:`update` starts from this sample's active
            sets (settable).

    Raises:
        ParameterError: Another method, or ``solver="reference"``.
        FingerError: The finger has no compiled planar model.
        OptionalDependencyError: numba is not installed.
    """

    def __init__(self, estimator: ContactEstimator, *, warm_start: bool = True) -> None:
        if not isinstance(estimator, ContactEstimator) or estimator.method not in _METHODS:
            raise ParameterError(
                "RelaxedStreamingEstimator streams a ContactEstimator built with method in "
                f"{', '.join(_METHODS)}; for 'paper' or 'nnls' use StreamingEstimator"
            )
        from ._compiled_stream_checks import check_compiled_stream
        from .relaxed_solver import _CODES, _NAMES, _full_rank, compiled_reason

        fg = check_compiled_stream(
            estimator, "RelaxedStreamingEstimator", "solver", compiled_reason()
        )
        from . import _relaxed_batch as kernel
        from ._relaxed_columns import PlanarColumns

        self.estimator, self.finger = estimator, fg
        n, m = fg.n, fg.m
        self.n, self.m = n, m
        paper = ContactEstimator(
            fg,
            estimator.elastic,
            estimator.transmission,
            limit_tol=estimator.limit_tol,
            kernel="numpy",
        )
        self._base = StreamingEstimator(paper)
        self._cols = PlanarColumns(fg, estimator.surfaces)
        self._kernel = kernel
        opts = estimator.options
        self._mu = float(opts["friction"] or 0.0)
        if estimator.method == "located":
            from .located import _most_relaxed, contact_models

            groups = contact_models(m, self._mu, opts["criterion"])
            flat = [model for group in groups for model in group]
            top = flat.index(tuple(_most_relaxed(groups, opts["criterion"])))
            starts = np.cumsum([0] + [len(g) for g in groups])
            self._tolerance = float(opts["fit_tolerance"])
        else:
            flat, top, starts = [("friction",) * m], 0, np.zeros(0, np.int64)
            self._tolerance = -1.0
        self._models = np.array([[_CODES[lv] for lv in md] for md in flat], np.int64)
        self._starts = np.asarray(starts, np.int64)
        self._top = int(top)
        self._names = _NAMES
        self._anchor = np.ascontiguousarray(self._cols.anchor, float)
        self._full = _full_rank(self._anchor, self._mu)
        self._rnorm = float(np.linalg.norm(estimator.transmission.r))
        self._last = -1
        # buffers
        self._q = np.zeros((1, n))
        self._tau = np.zeros((1, n))
        self._Na = np.zeros((1, n, m))
        self._Nb = np.zeros((1, n, m))
        self._T = np.zeros((1, n, m))
        self._Fx = np.zeros((1, n, m))
        self._limits = np.zeros(1)
        self._wrench = np.zeros((1, m, 3))
        self._residual = np.zeros((1, n))
        self._chosen = np.zeros(1, np.int64)
        self._status = np.zeros(1, np.int64)
        # each model's stage-1 passive set at the last sample, and whether to start there
        self._state = np.zeros((len(self._models), 4 * m + 1), bool)
        self._warm = np.zeros(2, bool)
        self.warm_start = bool(warm_start)
        self._F = np.zeros((self._cols.chain.K, 1))
        self._out = np.zeros((1, self._cols.M.shape[1]))
        self.forces = np.zeros(m)
        self.tangential = np.zeros(m)
        self.location = np.full(m, np.nan)
        self.residual = self._residual[0]
        self.tau = self._tau[0]
        self.levels = np.full(m, "", dtype=object)
        self._fast = self._compiled_step(estimator)

    def _compiled_step(self, estimator) -> tuple | None:
        """The arguments of the one-call step of
        :func:`handmodel.estimation._relaxed_prepare.stream_step` (the problem built in
        the same compiled call, :mod:`handmodel.estimation.relaxed_fused`), or ``None``
        where the finger needs the NumPy building (each step then builds its problem
        with :class:`~handmodel.StreamingEstimator`)."""
        from ._paper_pack import ELASTIC_GIVEN, elastic_kind
        from .fused import allocate
        from .relaxed_fused import fused_relaxed

        prepared = fused_relaxed(estimator)
        if prepared is None:
            return None
        self._fq, self._ff, self._fg = np.zeros((1, self.n)), np.zeros(1), np.zeros((1, 3))
        gravity = prepared.group.supports(self._fg)
        self._packs = {  # gravity per sample: any g each step
            False: prepared.group.packed(None),
            True: prepared.group.packed(self._fg) if gravity else None,
        }
        self._given = elastic_kind(estimator.elastic) == ELASTIC_GIVEN
        self._E0 = np.zeros((1, self.n))
        self._prepared = prepared
        plain = self._packs[False]
        if plain is None:  # no compiled map without gravity: the NumPy building
            return None
        a = prepared.allocate(1)
        out = allocate(1, plain)
        self._fout = out
        self.tau = out[3][0]
        self._gvec = self._fg[0]
        k = prepared.kernel
        self._step = k.stream_step
        self._codes = (k.BAD_INPUT, k.REDO)
        sizes = np.max([p.sizes for p in self._packs.values() if p is not None], axis=0)
        scr = k._scratch(np.ascontiguousarray(sizes, np.int64), 1)
        tol = self._tolerance
        # everything but the packed parameters of the gravity case, in call order
        return (
            out, scr, prepared.M, np.empty(prepared.M.shape[1]), a["Fx"], a["Na"], a["Nb"],
            a["T"], a["vec"], a["G"], a["ok"], a["bad"],
            np.ascontiguousarray(estimator.transmission.r, float), tol, self._models,
            self._starts, self._top, self._anchor, self._mu, self._full, self._limits,
            self._wrench, self._residual, self._chosen, self._status, self.forces,
            self.tangential, self.location, self._state, self._warm,
        )  # fmt: skip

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
            InputError: Wrong shapes or non-finite values.
            SolverError: The sample's least squares did not converge.
        """
        fast = self._fast
        if fast is not None:
            pk = self._packs[g is not None]
            if pk is not None:
                try:
                    self._fq[0] = q
                    self._ff[0] = f
                    if g is not None:
                        self._gvec[:] = g
                except (TypeError, ValueError) as e:
                    self._base.update(q, f, g)  # raises the InputError naming the input
                    raise InputError(f"q, f or g is not of the finger's shapes ({e})", "q") from e
                if self._ff[0] < 0.0:
                    self._base.update(q, f, g)  # raises the InputError: a tendon cannot push
                E_in = self._prepared.group.elastic_in(self._fq) if self._given else self._E0
                status = self._step(
                    self._fq,
                    self._ff,
                    self._fg,
                    E_in,
                    pk.H,
                    pk.HF,
                    pk.IP,
                    pk.FP,
                    pk.gmode,
                    *fast,
                )
                if status >= 0:
                    return self._finish(status)
                if status == self._codes[0]:
                    self._base.update(q, f, g)  # raises the InputError naming the input
        return self._update_numpy(q, f, g)

    def _update_numpy(self, q, f: float, g) -> np.ndarray:
        """One step with the problem built by NumPy (the fallback of :meth:`update`)."""
        base = self._base
        base.update(q, f, g)  # checks the inputs; A, tau, q into its buffers
        self._q[0] = base._q
        self._tau[0] = base.tau
        self._Fx[0] = base.A
        np.dot(self._cols.chain.features(self._q, self._F).T, self._cols.M, out=self._out)
        if self._tolerance >= 0.0:
            scale = abs(float(f)) * self._rnorm
            self._limits[0] = self._tolerance * max(_norm(base.tau), scale) + 1e-12
        status = self._kernel.stream_step(
            self._out[0],
            self._Na,
            self._Nb,
            self._T,
            self._Fx,
            self._tau,
            self._models,
            self._starts,
            self._top,
            self._anchor,
            self._mu,
            self._full,
            self._limits,
            self._wrench,
            self._residual,
            self._chosen,
            self._status,
            self.forces,
            self.tangential,
            self.location,
            self._state,
            self._warm,
        )
        self.tau[:] = base.tau
        return self._finish(status)

    def _finish(self, status: int) -> np.ndarray:
        """The step's end: the warm-start flag, the status, the levels."""
        self._warm[0] = self.warm_start
        if status != self._kernel.OK:
            from ..exceptions import SolverError

            raise SolverError("non-negative least squares did not converge at this sample")
        chosen = int(self._chosen[0])
        if chosen != self._last:
            self.levels[:] = self._names[self._models[chosen]]
            self._last = chosen
        return self.forces

    @property
    def warm_started(self) -> bool:
        """Whether the last sample's chosen model was solved from the previous sample's
        active set (its KKT conditions held there) rather than from scratch."""
        return bool(self._state[int(self._chosen[0]), -1]) and self._last >= 0
