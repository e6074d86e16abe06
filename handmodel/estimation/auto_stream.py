"""One-sample-at-a-time ``"auto"`` for a control loop (compiled; needs numba).

:class:`AutoStreamingEstimator` wraps a :class:`~handmodel.ContactEstimator` built with
``method="auto"`` on a finger compiled to a planar chain. Per sample it computes
``tau = r f - E - G`` as :class:`~handmodel.StreamingEstimator` does, the palmar-surface
columns as one product of the chain's features with fixed matrices
(:mod:`handmodel.estimation._relaxed_columns`, as
:class:`~handmodel.estimation.relaxed_stream.RelaxedStreamingEstimator`), and runs the
compiled posterior (:mod:`handmodel.estimation.posterior_compiled`) on that one sample
on the calling thread, into buffers allocated once. Contact probabilities and log
evidence equal the batch :meth:`ContactEstimator.estimate` of the sample to round-off;
the Monte Carlo means are drawn as the batch's (seeded by the sample's torques, whose
last bits may differ from the batch's: then so do the draws).
``benchmarks/bench_auto_speed.py`` times a step.

With a temporal prior (``temporal=TemporalPrior(hazard, dt, "filter")``, or the
estimator's own ``temporal`` option) each step is the causal filter of
:mod:`handmodel.estimation.temporal` instead: the sample's weights from itself and the
samples before it (the NumPy posterior path on the stream's columns;
``benchmarks/bench_temporal.py`` gives its cost per sample); :meth:`reset` starts a
new log.

Example::

    est = ContactEstimator(finger, ligament, r, method="auto")
    stream = AutoStreamingEstimator(est)
    for q, f in samples:                   # q (n,) [rad], f [N]
        forces = stream.update(q, f)       # (m,) [N], a buffer: copy it to keep it
        stream.probability, stream.interval
"""

from __future__ import annotations

import inspect

import numpy as np

from ..exceptions import ParameterError
from .estimator import ContactEstimator
from .relaxed import SurfaceColumns
from .streaming import StreamingEstimator

__all__ = ["AutoStreamingEstimator"]


class AutoStreamingEstimator:
    """Per-sample version of an ``"auto"`` estimator.

    Args:
        estimator: A :class:`~handmodel.ContactEstimator` with ``method="auto"`` (solver
            ``"auto"`` or ``"compiled"``), on a finger with a compiled planar model.
        temporal: A :class:`~handmodel.estimation.temporal.TemporalPrior` of mode
            ``"filter"`` (a stream is causal), or ``None``: the estimator's ``temporal``
            option (``None`` there too: every sample on its own).

    Attributes:
        forces: (m,) posterior point estimate (mean, median or geometric median: the
            ``point`` option) of the normal force of each phalanx on the object [N] (a
            buffer overwritten by each :meth:`update`).
        tangential: (m,) the same point estimate of the tangential force along each
            segment [N].
        probability: (m,) posterior probability that each phalanx touches.
        interval: (m, 2) central credible interval of each normal force [N].
        subsets: (2^m,) posterior probability of each contact subset (bit mask).
        tau: (n,) last ``r f - E - G`` [N m].

    Raises:
        ParameterError: Another method, ``solver="reference"``, or a smoothing temporal
            prior.
        FingerError: The finger has no compiled planar model.
        OptionalDependencyError: numba is not installed.
    """

    def __init__(self, estimator: ContactEstimator, temporal=None) -> None:
        if not isinstance(estimator, ContactEstimator) or estimator.method != "auto":
            raise ParameterError(
                "AutoStreamingEstimator streams a ContactEstimator built with method='auto'"
            )
        from . import posterior_compiled as pc
        from ._compiled_stream_checks import check_compiled_stream

        fg = check_compiled_stream(
            estimator, "AutoStreamingEstimator", "posterior", pc.compiled_reason()
        )
        from ._relaxed_columns import PlanarColumns
        from .methods.auto import noise_for, prior_for
        from .posterior import contact_posterior

        self.estimator, self.finger = estimator, fg
        n, m = fg.n, fg.m
        self.n, self.m = n, m
        paper = ContactEstimator(
            fg, estimator.elastic, estimator.transmission, limit_tol=estimator.limit_tol
        )
        self._base = StreamingEstimator(paper)
        self._cols = PlanarColumns(fg, estimator.surfaces)
        opts = estimator.options
        prior = prior_for(fg, opts["prior"])
        noise = noise_for(prior, opts["torque_noise"])
        comps = noise.components(n)
        self._bins = prior.bins  # priors by posture: each sample its bin's
        each = prior.bins.priors if prior.bins is not None else (prior,)
        self._hyps = [pc.hypothesis_arrays(p).kernel_tuple() for p in each]
        self._std = np.ascontiguousarray(np.stack([c[0] for c in comps]), float)
        self._logw = np.array([c[1] for c in comps])
        top = int(inspect.signature(contact_posterior).parameters["top"].default)
        point = opts["point"] or prior.point
        self._opts = pc.kernel_options(opts["draws"], top, opts["seed"], opts["level"], point)
        self._run = pc._kernel().run_serial
        from ._relaxed_batch import _surface_maps

        self._maps = _surface_maps  # the columns from the feature products
        # buffers
        self._q = np.zeros((1, n))
        self._tau = np.zeros((1, n))
        self._B = np.zeros((1, n, 3 * m))
        self._Na, self._Nb, self._T = (np.zeros((1, n, m)) for _ in range(3))
        self._F = np.zeros((self._cols.chain.K, 1))
        self._out = np.zeros((1, self._cols.M.shape[1]))
        self._outs = (
            np.zeros((1, m)),
            np.zeros((1, m)),
            np.zeros((1, 3 * m)),
            np.zeros((1, m, 2)),
            np.zeros((1, 2**m)),
            np.zeros(1),
            np.zeros(1),
        )
        self.forces = self._outs[0][0]
        self.tangential = self._outs[1][0]
        self.interval = self._outs[3][0]
        self.subsets = self._outs[4][0]
        self.probability = np.zeros(m)
        self.tau = self._tau[0]
        self._masks = np.arange(2**m)
        self._filter = _temporal_filter(temporal or opts["temporal"], prior, noise, opts, top)

    @property
    def log_evidence(self) -> float:
        """Log marginal likelihood of the last sample's torques under the prior."""
        return float(self._outs[5][0])

    def update(self, q, f: float, g=None) -> np.ndarray:
        """Estimate the contact forces of one sample.

        Args:
            q: (n,) independent coordinates [rad].
            f: Tendon force [N].
            g: (3,) gravity in the base frame [m/s^2]; ``None``: no gravity.

        Returns:
            (m,) point estimate of the normal force of each phalanx on the object [N]: the
            buffer :attr:`forces`, overwritten by the next call (copy it to keep it).

        Raises:
            InputError: Wrong shapes or non-finite values.
        """
        base = self._base
        base.update(q, f, g)  # checks the inputs; tau, q into its buffers
        self._q[0] = base._q
        self._tau[0] = base.tau
        np.dot(self._cols.chain.features(self._q, self._F).T, self._cols.M, out=self._out)
        m = self.m
        self._maps(self._out[0], self._Na, self._Nb, self._T)
        B = self._B[0]
        B[:, :m], B[:, m : 2 * m], B[:, 2 * m :] = self._Na[0], self._Nb[0], self._T[0]
        if self._filter is not None:
            return self._filtered()
        hyp = self._hyps[0 if self._bins is None else int(self._bins.assign(self._q)[0])]
        self._run(self._B, self._tau, hyp, self._std, self._logw, self._opts, self._outs)
        sub = self.subsets
        for j in range(m):
            self.probability[j] = min(max(float(sub[(self._masks >> j) & 1 == 1].sum()), 0.0), 1.0)
        return self.forces

    def reset(self) -> None:
        """Start a new log: the temporal filter forgets the samples before (no effect
        without a temporal prior)."""
        if self._filter is not None:
            self._filter.reset()

    def _filtered(self) -> np.ndarray:
        """The temporal filter's step on the columns and torques in the buffers."""
        z = np.zeros((1, self.m, 3))
        cols = SurfaceColumns(
            self._Na, self._Nb, self._T, np.zeros_like(self._Na), z, z, z, z, z[0, :, 0]
        )
        post = self._filter.update(cols, self._tau)
        self.forces[:], self.tangential[:] = post.forces[0], post.tangential[0]
        self.probability[:], self.interval[:] = post.probability[0], post.interval[0]
        self.subsets[:] = post.subsets[0]
        self._outs[5][0] = post.log_evidence[0]  # the log_evidence property's
        return self.forces


def _temporal_filter(temporal, prior, noise, opts, top: float):
    """The stream's :class:`~handmodel.estimation.temporal.TemporalFilter`, or ``None``."""
    if temporal is None:
        return None
    from .temporal import TemporalFilter, TemporalPrior

    if not isinstance(temporal, TemporalPrior):
        raise ParameterError(f"temporal must be a TemporalPrior or None, got {temporal!r}")
    if temporal.mode != "filter":
        raise ParameterError(
            "AutoStreamingEstimator is causal: give TemporalPrior(hazard, dt, mode='filter') "
            "(smoothing needs the whole log: ContactEstimator.estimate with temporal=...)"
        )
    if prior.bins is not None:
        raise ParameterError(
            "temporal=... needs one prior for every posture; this prior has posture bins "
            "(ContactPrior.bins): pass a prior without bins, or temporal=None"
        )
    return TemporalFilter(
        prior,
        noise,
        temporal,
        level=opts["level"],
        draws=opts["draws"],
        top=int(top),
        seed=opts["seed"],
        point=opts["point"] or prior.point,
    )
