"""``"auto"``: the posterior over contact explanations, with a prior learned from simulation.

The solver is :func:`handmodel.estimation.posterior.contact_posterior` (see
:mod:`handmodel.estimation.posterior` for the model, the noise and the marginal
likelihood; :mod:`handmodel.estimation.prior` for the prior). ``forces`` are the
posterior mean, median, geometric median or the estimate of least expected relative
error of the normal forces (option ``point``, by
default the one chosen with the prior: :attr:`ContactPrior.point`); ``details`` a
:class:`PosteriorDetails` with the contact probabilities and credible intervals.

The solver: ``solver="auto"`` (default) runs the compiled posterior
(:mod:`handmodel.estimation.posterior_compiled`) where numba is installed, else the
NumPy reference; ``"compiled"`` or ``"reference"`` chooses.

The prior: ``prior=None`` takes the shipped prior whose finger has the same phalanx
lengths (within 0.5 mm) as the estimator's (the bundled SoftHand finger, or its 20 mm
variant), else :meth:`ContactPrior.uninformative` (ranges only, 1 N force scale); a
design name of :data:`~handmodel.estimation.prior.BUNDLED_PRIORS`, a path to a prior
file or a :class:`~handmodel.estimation.prior.ContactPrior` chooses one. A prior with
posture bins (:mod:`handmodel.estimation.prior_bins`) gives each sample its bin's prior.

The temporal prior: ``temporal=None`` (default) estimates every sample on its own;
a :class:`~handmodel.estimation.temporal.TemporalPrior` (hazard [1/s], sample
interval [s], ``"smooth"`` or ``"filter"``) treats the batch as one log in time order
whose contact explanation persists between samples
(:mod:`handmodel.estimation.temporal`; the NumPy path whatever ``solver`` says; the
samples whose torques are not finite are left out of the chain; not with a prior that
has posture bins).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import HandModelWarning, ParameterError
from ..problem import RelaxedDetails
from ._relaxed import columns
from .method import Method, Option, Solution

if TYPE_CHECKING:
    from ...model.finger import Finger
    from ..estimator import ContactEstimator
    from ..posterior import TorqueNoise
    from ..prior import ContactPrior
    from ..problem import EstimationProblem

__all__ = ["METHOD", "PosteriorDetails", "chosen_prior", "noise_for", "prior_for", "solve"]


@dataclass(frozen=True)
class PosteriorDetails(RelaxedDetails):
    """What ``"auto"`` adds to the relaxed estimators' details (``levels`` is ``None``).

    Attributes:
        probability: (N, m) posterior probability that each phalanx touches.
        interval: (N, m, 2) central credible interval of each normal force [N], of the
            estimator's ``level`` (``ContactEstimator.options["level"]``).
        log_evidence: (N,) log marginal likelihood of the torques under the prior: very
            low values mean no explanation of the prior fits the sample.
        subsets: (N, 2^m) posterior probability of each contact subset (bit ``j``:
            phalanx ``j`` touches).
    """

    probability: np.ndarray | None = None
    interval: np.ndarray | None = None
    log_evidence: np.ndarray | None = None
    subsets: np.ndarray | None = None


def _check_prior(value):
    from ..prior import BUNDLED_PRIORS, ContactPrior

    if isinstance(value, ContactPrior):
        return value
    if isinstance(value, str) and value in BUNDLED_PRIORS:
        return value
    if isinstance(value, (str, Path)) and Path(value).suffix == ".json":
        return ContactPrior.load(value)
    raise ParameterError(
        f"prior must be a ContactPrior, a prior file (.json) or one of "
        f"{', '.join(sorted(BUNDLED_PRIORS))}; got {value!r}"
    )


def _check_noise(value):
    from ..posterior import TorqueNoise

    if isinstance(value, TorqueNoise):
        return value
    try:
        return TorqueNoise(value)
    except (TypeError, ValueError) as e:
        raise ParameterError(
            f"torque_noise must be a TorqueNoise or a standard deviation > 0 [N m], got {value!r}"
        ) from e


def _check_level(value) -> float:
    if not (isinstance(value, (int, float)) and 0 < value < 1):
        raise ParameterError(f"level must be a probability in (0, 1), got {value!r}")
    return float(value)


def _check_draws(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 10:
        raise ParameterError(f"draws must be an integer >= 10, got {value!r}")
    return int(value)


def _check_seed(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ParameterError(f"seed must be an integer >= 0, got {value!r}")
    return int(value)


def _check_solver(value) -> str:
    from ..relaxed_solver import check_solver

    return check_solver(value)


def _check_point(value) -> str:
    from .._point import check_point

    return check_point(value)


def _check_temporal(value):
    from ..temporal import TemporalPrior

    if not isinstance(value, TemporalPrior):
        raise ParameterError(
            "temporal must be a handmodel.estimation.temporal.TemporalPrior(hazard [1/s], "
            f"dt [s], mode) or None (every sample on its own); got {value!r}"
        )
    return value


def chosen_prior(finger: Finger, prior=None) -> tuple[ContactPrior | None, str]:
    """The prior ``"auto"`` uses for ``finger`` and a one-line description of it, for
    reports and file metadata; ``None`` (and its description) where no shipped prior
    matches and the uninformative one is used (:func:`prior_for` warns then).

    Args:
        finger: The finger.
        prior: The estimator's ``prior`` option (validated).
    """
    from ..prior import BUNDLED_PRIORS, ContactPrior, bundled_prior

    if isinstance(prior, ContactPrior):
        return prior, f"the prior given ({prior.source or 'no source stated'})"
    if isinstance(prior, str):
        p = bundled_prior(prior)
        return p, f"shipped prior {prior!r}, as given ({p.source or 'no source stated'})"
    lengths = np.asarray(finger.phalanx_lengths)
    for design in BUNDLED_PRIORS:
        p = _shipped(design)
        if p.lengths is not None and len(p.lengths) == len(lengths):
            if np.all(np.abs(np.asarray(p.lengths) - lengths) <= 5e-4):
                said = f"shipped prior {design!r}, chosen by the finger's phalanx lengths"
                return p, f"{said} ({p.source or 'no source stated'})"
    return None, (
        f"ContactPrior.uninformative({finger.m}): ranges only, 1 N force scale (no "
        "shipped prior has this finger's phalanx lengths)"
    )


def prior_for(finger: Finger, prior=None) -> ContactPrior:
    """The prior ``"auto"`` uses for ``finger`` (see the module docstring)."""
    from ..prior import BUNDLED_PRIORS, ContactPrior

    chosen, _ = chosen_prior(finger, prior)
    if chosen is not None:
        return chosen
    lengths = np.asarray(finger.phalanx_lengths)
    shipped = ", ".join(
        f"{d} {np.round(np.asarray(_shipped(d).lengths) * 1e3, 1).tolist()}"
        for d in BUNDLED_PRIORS
        if _shipped(d).lengths is not None
    )
    warnings.warn(
        f"method='auto' on finger {finger.name!r}: no shipped prior has its phalanx "
        f"lengths ({np.round(lengths * 1e3, 1).tolist()} mm; shipped: {shipped} mm), so "
        f"it uses ContactPrior.uninformative({finger.m}) (ranges only, 1 N force scale); "
        "fit one to simulated grasps of this finger (handmodel.sim.fit_prior) and pass "
        "prior=... for calibrated probabilities",
        HandModelWarning,
        stacklevel=2,
    )
    return ContactPrior.uninformative(finger.m)


def noise_for(prior: ContactPrior, noise: TorqueNoise | None = None) -> TorqueNoise:
    """The torque noise ``"auto"`` uses: ``noise``, else the prior's calibrated one."""
    from ..posterior import TorqueNoise

    return noise or TorqueNoise(prior.noise_std, prior.noise_scales, prior.noise_weights)


def _shipped(design: str) -> ContactPrior:
    from ..prior import bundled_prior

    cached = _SHIPPED.get(design)
    if cached is None:
        cached = _SHIPPED[design] = bundled_prior(design)
    return cached


_SHIPPED: dict[str, ContactPrior] = {}


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """Posterior mean forces, contact probabilities and credible intervals."""
    from ..posterior import contact_posterior
    from ..posterior_compiled import compiled_posterior, resolve
    from ..prior_bins import binned_posterior

    opts = estimator.options
    prior = prior_for(estimator.finger, opts["prior"])
    noise = noise_for(prior, opts["torque_noise"])
    cols = columns(problem, estimator)
    draw = {
        "level": opts["level"],
        "draws": opts["draws"],
        "seed": opts["seed"],
        "point": opts["point"] or prior.point,
    }
    if opts["temporal"] is not None:
        from ..temporal import temporal_posterior

        if prior.bins is not None:
            raise ParameterError(
                "temporal=... needs one prior for every posture; this prior has posture "
                "bins (ContactPrior.bins): pass a prior without bins, or temporal=None"
            )
        post = temporal_posterior(cols, problem.tau, prior, noise, opts["temporal"], **draw)
    else:
        run = compiled_posterior if resolve(opts["solver"]) == "compiled" else contact_posterior
        post = binned_posterior(run, cols, problem.tau, problem.q, prior, noise, **draw)
    # the torques of the forces returned, at the points returned (for the mean: the
    # posterior mean torque, as forces * location is E[n u])
    where = np.where(np.isfinite(post.location), post.location, cols.anchor[None, :])
    residual = (
        np.einsum("nik,nk->ni", cols.Na, post.forces * (1 - where))
        + np.einsum("nik,nk->ni", cols.Nb, post.forces * where)
        + np.einsum("nik,nk->ni", cols.T, post.tangential)
        - problem.tau
    )
    points = cols.a + where[..., None] * (cols.b - cols.a)
    details = PosteriorDetails(
        tangential=post.tangential,
        tangents=cols.tangents,
        location=post.location,
        levels=None,
        probability=post.probability,
        interval=post.interval,
        log_evidence=post.log_evidence,
        subsets=post.subsets,
    )
    return Solution(
        forces=post.forces, raw=post.forces, details=details, residual=residual, points=points
    )


METHOD = Method(
    name="auto",
    summary="posterior over contact explanations (which phalanges, where, how inclined) "
    "with a prior learned from simulated grasps: mean forces, contact probabilities, "
    "credible intervals",
    solve=solve,
    options=(
        Option(
            "prior",
            "ContactPrior, prior file (.json) or shipped design name (None: by the finger)",
            check=_check_prior,
        ),
        Option(
            "torque_noise",
            "TorqueNoise or torque noise std [N m] (None: the prior's calibrated value)",
            check=_check_noise,
        ),
        Option("level", "probability of the credible intervals", 0.9, check=_check_level),
        Option("draws", "posterior draws per sample", 200, check=_check_draws),
        Option("seed", "seed of the posterior draws", 0, check=_check_seed),
        Option(
            "solver",
            '"auto" (compiled where numba is installed), "compiled" or "reference" '
            "(NumPy): the same probabilities and evidence to round-off, Monte Carlo means "
            "from other random draws",
            default="auto",
            check=_check_solver,
        ),
        Option(
            "point",
            "point estimate of the forces: mean, median, geomedian or relative (None: the "
            "prior's)",
            check=_check_point,
        ),
        Option(
            "temporal",
            "TemporalPrior (hazard [1/s], dt [s], smooth or filter): the batch is one log "
            "whose contact explanation persists (None: every sample on its own)",
            check=_check_temporal,
        ),
    ),
    details=PosteriorDetails,
    surfaces=True,
    linearisable=False,
)
