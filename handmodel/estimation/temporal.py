"""A temporal prior for ``"auto"``: consecutive samples of a log share their contact explanation.

**Model.** A hidden Markov model over the contact explanations of
:mod:`handmodel.estimation.posterior` (the hypotheses ``h``: a touching subset and its
candidate positions, ratios and force scales, with prior probabilities ``pi(h)`` from
the :class:`~handmodel.estimation.prior.ContactPrior`). Between two samples ``dt``
[s] apart the explanation is kept, unless a *redraw* happens, which draws it afresh
from ``pi`` (possibly the same one again); redraws are a Poisson process of rate
``hazard`` [1/s], so per sample::

    P(h_t = h' | h_{t-1} = h) = (1 - rho) [h' = h] + rho pi(h'),   rho = 1 - exp(-hazard dt)

(a log at 1 kHz and the same log at 100 Hz mean the same thing: ten steps of
``1 - rho`` at ``dt`` are one step at ``10 dt``). ``h_1 ~ pi``. Given the explanation,
each sample's torques are independent of the other samples' with the per-sample
likelihood ``p(tau_t | h)`` of :mod:`handmodel.estimation.posterior` (its normal forces
integrated out: the forces are drawn afresh each sample, only *which phalanges touch
and where* persists). ``hazard = inf`` (``rho = 1``) is the per-sample posterior.

**Inference.** Log domain throughout (each step normalised: no underflow on long logs):

* *filtering* (causal, for streams): ``p(h_t | tau_1..t)`` by the forward recursion
  ``pred_t = (1 - rho) post_{t-1} + rho pi``, ``post_t ~ pred_t p(tau_t | h)``;
* *smoothing* (whole logs): ``p(h_t | tau_1..T)`` by forward-backward,
  ``beta_t(h) = (1 - rho) p(tau_{t+1} | h) beta_{t+1}(h) + rho sum_h' pi(h') p(tau_{t+1}
  | h') beta_{t+1}(h')``, ``p(h_t | tau) ~ post_t beta_t``.

Both cost O(H) per sample over H hypotheses. The outputs are those of the per-sample
posterior (:class:`~handmodel.estimation.posterior.Posterior`) with its hypothesis
weights replaced by the filtered or smoothed ones: contact probabilities and subset
probabilities exactly, posterior means and credible intervals from draws (the
per-sample posterior of the forces given each explanation, weighted by the temporal
weights). ``log_evidence`` is the one-step predictive ``log p(tau_t | tau_1..t-1)``
(the per-sample log evidence when ``rho = 1``); the log's own is its sum.

**Pruning.** The per-sample posterior gives weight 0 to the (noise component,
hypothesis) pairs below ``e^-10`` of a component's best under the prior ``pi``; under
the temporal prior a hypothesis can be far more probable than ``pi`` says, so the
margin is widened to what keeps every pruned pair below ``e^-10`` of the best under
the filtered (``10 + log(1 + (1 - rho) / (rho pi_min))``) or smoothed (twice that
log) weights too, whatever the other samples are (``rho = 1``: the per-sample margin;
``rho = 0``: nothing pruned). :func:`forward` and :func:`backward` are the recursions
on given log likelihoods, for any hypothesis set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.special import logsumexp

from ..exceptions import ParameterError, SolverError
from ._hypotheses import groups
from .posterior import _PRUNE, Posterior, _chunks, _fit_mixture, _posterior
from .prior import ContactPrior
from .relaxed import SurfaceColumns
from .torque_noise import TorqueNoise

__all__ = [
    "MODES",
    "TemporalFilter",
    "TemporalPrior",
    "backward",
    "forward",
    "hypothesis_log_prior",
    "smooth",
    "temporal_posterior",
]

#: What a :class:`TemporalPrior` computes: causal ``"filter"`` or whole-log ``"smooth"``.
MODES = ("filter", "smooth")


@dataclass(frozen=True)
class TemporalPrior:
    """The sticky explanation of a log (module docstring).

    Attributes:
        hazard: Rate of redraws of the contact explanation [1/s], >= 0 (``inf``: every
            sample redrawn, the per-sample posterior; ``0``: one explanation for the
            whole log).
        dt: Interval between two samples [s], > 0.
        mode: ``"filter"`` (each sample from itself and the ones before: a stream) or
            ``"smooth"`` (from the whole log).
    """

    hazard: float
    dt: float
    mode: str = "smooth"

    def __post_init__(self) -> None:
        h = self.hazard
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not h >= 0:
            raise ParameterError(
                f"TemporalPrior.hazard must be a rate >= 0 [1/s] (inf: per-sample), got {h!r}"
            )
        d = self.dt
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not (0 < d < math.inf):
            raise ParameterError(
                f"TemporalPrior.dt must be the sample interval > 0 [s], got {d!r}"
            )
        if self.mode not in MODES:
            raise ParameterError(
                f"TemporalPrior.mode must be one of {', '.join(MODES)}, got {self.mode!r}"
            )

    @property
    def redraw(self) -> float:
        """``rho``: the probability of a redraw between two samples, ``1 - exp(-hazard dt)``."""
        if math.isinf(self.hazard):
            return 1.0
        return float(-math.expm1(-self.hazard * self.dt))

    def prune(self, log_prior: np.ndarray) -> float:
        """The pruning margin (log) that keeps pruned pairs below ``e^-10`` of the best
        under this prior's weights (module docstring); ``log_prior`` (H,)."""
        rho = self.redraw
        if rho <= 0.0:
            return math.inf
        finite = log_prior[np.isfinite(log_prior)]
        pi_min = float(np.exp(finite.min()))
        times = 2.0 if self.mode == "smooth" else 1.0
        return _PRUNE + times * math.log1p((1.0 - rho) / (rho * pi_min))


def hypothesis_log_prior(prior: ContactPrior) -> np.ndarray:
    """(H,) log prior probabilities of the hypotheses, in the posterior's order."""
    return np.concatenate([g.log_prior for g in groups(prior)]).astype(float)


def _log_rates(rho: float) -> tuple[float, float]:
    """``log(1 - rho)`` and ``log rho`` (``-inf`` at the ends)."""
    stay = math.log1p(-rho) if rho < 1.0 else -math.inf
    move = math.log(rho) if rho > 0.0 else -math.inf
    return stay, move


def _lse(a: np.ndarray) -> float:
    """``log sum exp`` of a 1-D array (``-inf`` if every entry is): SciPy's, without its
    per-call overhead, for the per-sample loops."""
    top = a.max()
    if top == -np.inf:
        return -math.inf
    return float(top + math.log(np.exp(a - top).sum()))


def forward(
    loglik: np.ndarray, log_prior: np.ndarray, rho: float, start: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Causal filtering of the sticky chain (module docstring), in log.

    Args:
        loglik: (N, H) ``log p(tau_t | h)`` of each sample and hypothesis.
        log_prior: (H,) ``log pi(h)``.
        rho: Redraw probability per sample, in [0, 1].
        start: (H,) log filtered weights of the sample before the first, or ``None``:
            the first sample's predicted weights are the prior.

    Returns:
        (N, H) log ``p(h_t | tau_1..t)`` (each row log-normalised) and (N,) the
        predictive ``log p(tau_t | tau_1..t-1)``.

    Raises:
        SolverError: A sample no hypothesis with weight explains (all ``-inf``).
    """
    stay, move = _log_rates(rho)
    N, H = loglik.shape
    post = np.empty((N, H))
    pred_ll = np.empty(N)
    prev = start
    with np.errstate(invalid="ignore"):
        for t in range(N):
            pred = log_prior if prev is None else np.logaddexp(stay + prev, move + log_prior)
            a = pred + loglik[t]
            c = _lse(a)
            if not np.isfinite(c):
                raise SolverError(
                    f"sample {t}: no contact explanation the temporal prior allows explains "
                    "its torques (every weight is 0); raise the hazard"
                )
            post[t] = a - c
            pred_ll[t] = c
            prev = post[t]
    return post, pred_ll


def backward(loglik: np.ndarray, log_prior: np.ndarray, rho: float) -> np.ndarray:
    """(N, H) log of the backward messages ``beta_t(h)``, each row scaled to max 0
    (module docstring; ``loglik`` (N, H), ``log_prior`` (H,), ``rho`` in [0, 1])."""
    stay, move = _log_rates(rho)
    N, H = loglik.shape
    beta = np.zeros((N, H))
    with np.errstate(invalid="ignore"):
        for t in range(N - 2, -1, -1):
            x = loglik[t + 1] + beta[t + 1]
            b = np.logaddexp(stay + x, move + _lse(log_prior + x))
            beta[t] = b - b.max()
    return beta


def smooth(loglik: np.ndarray, log_prior: np.ndarray, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward-backward: (N, H) log ``p(h_t | tau_1..T)`` (rows log-normalised) and the
    (N,) predictive log likelihoods of :func:`forward`."""
    post, pred_ll = forward(loglik, log_prior, rho)
    g = post + backward(loglik, log_prior, rho)
    return g - logsumexp(g, axis=1, keepdims=True), pred_ll


def _loglik(lw: np.ndarray, log_prior: np.ndarray) -> np.ndarray:
    """(Nc, H) ``log p(tau | h)`` from the per-sample log weights ``lw`` (Nc, C H) of the
    (component, hypothesis) pairs (``log w_c + log p_c(tau | h) + log pi(h)``)."""
    H = len(log_prior)
    per = logsumexp(lw.reshape(len(lw), -1, H), axis=1)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(per), per - log_prior, -np.inf)


def _reweigh(lw: np.ndarray, log_post: np.ndarray) -> np.ndarray:
    """The pairs' log weights with the hypotheses' posterior ``log_post`` (Nc, H): each
    hypothesis's mass split over the noise components as its likelihood is."""
    Nc, CH = lw.shape
    H = log_post.shape[1]
    pairs = lw.reshape(Nc, -1, H)
    per = logsumexp(pairs, axis=1, keepdims=True)
    with np.errstate(invalid="ignore"):
        out = np.where(np.isfinite(per), pairs - per + log_post[:, None, :], -np.inf)
    return out.reshape(Nc, CH)


def _options(level, draws, top, seed, point) -> dict:
    return {"level": level, "draws": draws, "top": top, "seed": seed, "point": point}


def temporal_posterior(
    cols: SurfaceColumns,
    tau: np.ndarray,
    prior: ContactPrior,
    noise: TorqueNoise,
    temporal: TemporalPrior,
    *,
    level: float = 0.9,
    draws: int = 200,
    top: int = 48,
    seed: int = 0,
    point: str = "mean",
) -> Posterior:
    """The filtered or smoothed posterior of a log's samples, in time order (module
    docstring; arguments as :func:`~handmodel.estimation.posterior.contact_posterior`'s,
    and ``temporal``: the hazard, sample interval and mode).

    Raises:
        ParameterError: A prior for another number of phalanges, or bad options.
        SolverError: A sample no allowed explanation explains.
    """
    if not isinstance(temporal, TemporalPrior):
        raise ParameterError(f"temporal must be a TemporalPrior, got {temporal!r}")
    if temporal.mode == "filter":
        return TemporalFilter(
            prior,
            noise,
            temporal,
            level=level,
            draws=draws,
            top=top,
            seed=seed,
            point=point,
        ).update(cols, tau)
    log_prior = hypothesis_log_prior(prior)
    prune = temporal.prune(log_prior)
    N = len(tau)
    loglik = np.empty((N, len(log_prior)))
    for sl in _chunks(N, prior, noise):  # first pass: the likelihoods of the whole log
        fits = _fit_mixture(cols, sl, tau[sl], prior, noise, prune)
        loglik[sl] = _loglik(np.concatenate([f.log_weight for f in fits], axis=1), log_prior)
    log_post, pred_ll = smooth(loglik, log_prior, temporal.redraw)
    post = _posterior(
        cols,
        tau,
        prior,
        noise,
        **_options(level, draws, top, seed, point),
        prune=prune,
        reweigh=lambda sl, lw: _reweigh(lw, log_post[sl]),
    )
    return replace(post, log_evidence=pred_ll)


class TemporalFilter:
    """Causal filtering of a log given in pieces (chunks or single samples): each
    :meth:`update` continues from the last sample of the previous one, so a log in
    chunks gives what the whole log does.

    Args:
        prior, noise: As :func:`temporal_posterior`'s.
        temporal: The hazard and sample interval (its ``mode`` is ignored: filtering).
        level, draws, top, seed, point: The draws' options
            (:func:`~handmodel.estimation.posterior.contact_posterior`).

    Attributes:
        state: (H,) log ``p(h_t | tau_1..t)`` of the last sample, or ``None`` before
            the first.
    """

    def __init__(
        self,
        prior: ContactPrior,
        noise: TorqueNoise,
        temporal: TemporalPrior,
        *,
        level: float = 0.9,
        draws: int = 200,
        top: int = 48,
        seed: int = 0,
        point: str = "mean",
    ) -> None:
        if not isinstance(temporal, TemporalPrior):
            raise ParameterError(f"temporal must be a TemporalPrior, got {temporal!r}")
        self.prior, self.noise = prior, noise
        self.temporal = replace(temporal, mode="filter")
        self._opts = _options(level, draws, top, seed, point)
        self._log_prior = hypothesis_log_prior(prior)
        self._prune = self.temporal.prune(self._log_prior)
        self.state: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the past: the next sample starts from the prior."""
        self.state = None

    def update(self, cols: SurfaceColumns, tau: np.ndarray) -> Posterior:
        """The filtered posterior of the next samples ``tau`` (N, n) [N m], in time order.

        Raises:
            ParameterError: A prior for another number of phalanges, or bad options.
            SolverError: A sample no allowed explanation explains.
        """
        rho = self.temporal.redraw
        N = len(tau)
        pred_ll = np.empty(N)

        def reweigh(sl, lw):
            log_post, pred_ll[sl] = forward(
                _loglik(lw, self._log_prior), self._log_prior, rho, self.state
            )
            if len(log_post):
                self.state = log_post[-1].copy()
            return _reweigh(lw, log_post)

        state = self.state
        try:
            post = _posterior(
                cols,
                tau,
                self.prior,
                self.noise,
                **self._opts,
                prune=self._prune,
                reweigh=reweigh,
            )
        except BaseException:
            self.state = state  # a failed piece leaves the filter where it was
            raise
        return replace(post, log_evidence=pred_ll)
