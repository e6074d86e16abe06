"""Priors by posture: one :class:`~handmodel.estimation.prior.ContactPrior` per region of
the finger's posture space, for the ``"auto"`` estimator.

Where a finger's phalanges touch, how inclined their forces are and how hard they press
depend on what it holds, and what it holds shows in its posture (a small object closes
the finger more than a large one). A :class:`PostureBins` splits the posture space into
``B`` bins, the cells of the centres ``c_b`` in the standardised posture
``z = (q - mean) / scale`` (a sample belongs to the bin of the nearest centre,
Euclidean in ``z``), each with its own prior fitted on the simulated grasps of that
cell (:func:`handmodel.sim.fit_prior.fit_prior`, option ``bins``). The posterior of a
sample is that of its bin's prior (:func:`binned_posterior`): the model of
:mod:`handmodel.estimation.posterior`, with a prior that depends on the posture (the
posture is taken as known: the bins condition on it, they are not a likelihood of it).

A :class:`~handmodel.estimation.prior.ContactPrior` carries its bins in
:attr:`~handmodel.estimation.prior.ContactPrior.bins` (the batch estimate and the
per-sample stream of ``"auto"`` use them); the prior itself (the one fitted on every
sample) is what the estimators that do not split by posture use (the object balance).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import ParameterError

if TYPE_CHECKING:
    from .posterior import Posterior
    from .prior import ContactPrior
    from .relaxed import SurfaceColumns

__all__ = ["PostureBins", "binned_posterior"]


@dataclass(frozen=True, eq=False)
class PostureBins:
    """Bins of the posture space, each with its own prior (module docstring).

    Attributes:
        centres: (B, n) bin centres in the standardised posture ``(q - mean) / scale`` [-].
        mean: (n,) posture the standardisation subtracts [rad].
        scale: (n,) posture scale it divides by [rad] (> 0).
        priors: The ``B`` priors, one per bin (the same number of phalanges).
    """

    centres: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    priors: tuple[ContactPrior, ...]

    def __post_init__(self) -> None:
        from .prior import ContactPrior

        c = np.array(self.centres, dtype=float)
        if c.ndim != 2 or c.shape[0] < 1 or not np.all(np.isfinite(c)):
            raise ParameterError(
                f"PostureBins.centres must be a finite (B, n) array, got shape {c.shape}"
            )
        B, n = c.shape
        mean = np.array(self.mean, dtype=float)
        scale = np.array(self.scale, dtype=float)
        if mean.shape != (n,) or not np.all(np.isfinite(mean)):
            raise ParameterError(f"PostureBins.mean must be ({n},) finite [rad], got {mean}")
        if scale.shape != (n,) or not np.all(np.isfinite(scale)) or not np.all(scale > 0):
            raise ParameterError(f"PostureBins.scale must be ({n},) values > 0 [rad], got {scale}")
        priors = tuple(self.priors)
        if len(priors) != B or not all(isinstance(p, ContactPrior) for p in priors):
            raise ParameterError(
                f"PostureBins.priors must be {B} ContactPriors (one per centre), got "
                f"{len(priors)} items"
            )
        if len({p.phalanges for p in priors}) != 1:
            raise ParameterError("PostureBins.priors must all be for the same number of phalanges")
        if any(p.bins is not None for p in priors):
            raise ParameterError("PostureBins.priors must not have bins of their own")
        for name, a in (("centres", c), ("mean", mean), ("scale", scale)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "priors", priors)

    @property
    def coordinates(self) -> int:
        """Number of posture coordinates n."""
        return self.centres.shape[1]

    def assign(self, q: np.ndarray) -> np.ndarray:
        """(N,) bin of each posture ``q`` (N, n) [rad]: the nearest centre.

        Raises:
            ParameterError: Postures of another number of coordinates.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != self.coordinates:
            raise ParameterError(
                f"the prior's posture bins are for {self.coordinates} coordinates, the "
                f"postures have {q.shape[1]}"
            )
        z = (q - self.mean) / self.scale
        d2 = ((z[:, None, :] - self.centres[None]) ** 2).sum(axis=-1)
        return d2.argmin(axis=1)

    def to_dict(self) -> dict:
        """A JSON-ready mapping (SI units)."""
        return {
            "centres": self.centres.tolist(),
            "mean_rad": self.mean.tolist(),
            "scale_rad": self.scale.tolist(),
            "priors": [p.to_dict() for p in self.priors],
        }

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "prior") -> PostureBins:
        """The bins of :meth:`to_dict`'s mapping.

        Raises:
            ParameterError: A key missing or a value malformed (naming it and ``where``).
        """
        from .prior import ContactPrior

        try:
            priors = tuple(
                ContactPrior.from_dict(p, where=f"{where}, bin {i}")
                for i, p in enumerate(data["priors"])
            )
            return cls(data["centres"], data["mean_rad"], data["scale_rad"], priors)
        except KeyError as e:
            raise ParameterError(f"{where}: bins: missing key {e.args[0]!r}") from None
        except TypeError as e:
            raise ParameterError(f"{where}: bins: malformed value: {e}") from e


def _rows(cols: SurfaceColumns, idx: np.ndarray) -> SurfaceColumns:
    """The columns of the samples ``idx``."""
    return dataclasses.replace(
        cols,
        **{
            f.name: getattr(cols, f.name)[idx]
            for f in dataclasses.fields(cols)
            if f.name != "anchor"
        },
    )


def binned_posterior(
    run,
    cols: SurfaceColumns,
    tau: np.ndarray,
    q: np.ndarray,
    prior: ContactPrior,
    noise,
    **kw: Any,
) -> Posterior:
    """``run(cols, tau, prior, noise, **kw)`` (a posterior solver:
    :func:`~handmodel.estimation.posterior.contact_posterior` or
    :func:`~handmodel.estimation.posterior_compiled.compiled_posterior`), with each
    sample's bin's prior where ``prior`` has :attr:`~ContactPrior.bins` (by the
    postures ``q`` (N, n) [rad]); the samples of one bin in one call, the results in
    the samples' order (each sample's draws depend on its own torques only, so they
    are those of a call on it alone)."""
    bins = prior.bins
    if bins is None:
        return run(cols, tau, prior, noise, **kw)
    labels = bins.assign(q)
    parts = []
    for b in np.unique(labels):
        idx = np.flatnonzero(labels == b)
        parts.append((idx, run(_rows(cols, idx), tau[idx], bins.priors[b], noise, **kw)))
    first = parts[0][1]
    if len(parts) == 1:
        return first
    N = len(tau)
    out = {}
    for f in dataclasses.fields(first):
        value = getattr(first, f.name)
        if isinstance(value, np.ndarray) and value.ndim >= 1:
            full = np.empty((N, *value.shape[1:]), dtype=value.dtype)
            for idx, post in parts:
                full[idx] = getattr(post, f.name)
            out[f.name] = full
    return dataclasses.replace(first, **out)
