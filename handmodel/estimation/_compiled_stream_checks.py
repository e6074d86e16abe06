"""Private: what a compiled per-sample stream asks of its estimator (shared by
:mod:`handmodel.estimation.relaxed_stream` and :mod:`handmodel.estimation.auto_stream`)."""

from __future__ import annotations

from ..exceptions import FingerError, OptionalDependencyError, ParameterError
from ..model.backends.planar import PlanarChain


def check_compiled_stream(estimator, stream: str, what: str, reason: str):
    """The estimator's finger, if ``stream`` can run it compiled.

    Args:
        estimator: The :class:`~handmodel.ContactEstimator` to stream.
        stream: The stream's class name (for the messages).
        what: What it runs compiled (``"solver"``, ``"posterior"``).
        reason: Why the compiled path cannot run here (empty when it can).

    Raises:
        ParameterError: ``solver="reference"``.
        OptionalDependencyError: numba is not installed.
        FingerError: The finger has no compiled planar model.
    """
    if estimator.options["solver"] == "reference":
        raise ParameterError(
            f"{stream} runs the compiled {what}; build the estimator with solver='auto' "
            "or 'compiled'"
        )
    if reason:
        raise OptionalDependencyError("numba", "fast", stream)
    fg = estimator.finger
    if not isinstance(fg.backend, PlanarChain):
        raise FingerError(
            f"finger {fg.name!r} has no compiled planar model ({fg.planar_reason}); "
            "estimate it with ContactEstimator.estimate one sample at a time instead"
        )
    return fg
