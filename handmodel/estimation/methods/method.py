"""What an estimation method is: :class:`Method`, its :class:`Option` and :class:`Solution`.

A method turns a built :class:`~handmodel.estimation.problem.EstimationProblem` (the
contact map ``A = J_r^T`` and the torques ``tau = r f - E - G``) into the normal force
of every phalanx. Each method module of :mod:`handmodel.estimation.methods` defines one
:class:`Method`; the package's :data:`~handmodel.estimation.methods.METHODS` registry
collects them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ...exceptions import ParameterError

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["Method", "Option", "Solution"]


@dataclass(frozen=True)
class Option:
    """One keyword option of an estimation method.

    Attributes:
        name: The keyword, as given to :class:`~handmodel.ContactEstimator`.
        summary: One line: what it sets, with its unit.
        default: Its value when not given; ``None`` means "not set" (then ``check`` is
            not called on it).
        check: Validates a given value and returns it normalised (e.g. as ``float``);
            raises :class:`~handmodel.ParameterError` naming the option.
        required: The method cannot run without it (its default is then ``None``).
        hint: For a required option: how to give it, e.g. ``"friction=mu (e.g. 0.5)"``.
    """

    name: str
    summary: str
    default: Any = None
    check: Callable[[Any], Any] | None = None
    required: bool = False
    hint: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ParameterError(f"option name {self.name!r} is not a Python identifier")
        if not self.summary.strip() or "\n" in self.summary:
            raise ParameterError(f"option {self.name!r}: give a one-line summary")
        if self.required and self.default is not None:
            raise ParameterError(f"option {self.name!r} is required: its default must be None")

    def value(self, given: Any = None) -> Any:
        """The validated value of this option, its default when ``given`` is ``None``."""
        value = self.default if given is None else given
        if value is None or self.check is None:
            return value
        return self.check(value)


@dataclass(frozen=True)
class Solution:
    """What a method's ``solve`` returns, batched over the problem's N samples.

    Attributes:
        forces: (N, m) normal force of each phalanx on the object [N], >= 0.
        raw: (N, m) the solution before clipping [N] (``forces`` if nothing is clipped).
        details: The method's own results (an instance of :attr:`Method.details`), or
            ``None``.
        residual: (N, n) ``sum_j J_j^T F_j - tau`` [N m] when the method computes it
            with forces other than the normal ones; ``None``: ``A forces - tau``.
        points: (N, m, 3) contact points in the base frame [m] when the method moves
            them; ``None``: the problem's.
    """

    forces: np.ndarray
    raw: np.ndarray
    details: Any = None
    residual: np.ndarray | None = None
    points: np.ndarray | None = None


#: ``solve(problem, estimator)``: the estimator gives the finger, the transmission, the
#: palmar surfaces and the validated options (:attr:`ContactEstimator.options`).
Solver = Callable[["EstimationProblem", "ContactEstimator"], Solution]

#: ``conditional(problem, estimator, details)``: forces [N] with the discrete choices of
#: a reference estimate (its ``details``) held fixed.
Conditional = Callable[["EstimationProblem", "ContactEstimator", Any], np.ndarray]


@dataclass(frozen=True)
class Method:
    """An estimation method of the registry.

    Attributes:
        name: Its name, the ``method`` argument of :class:`~handmodel.ContactEstimator`.
        summary: One line: what it assumes and how it solves.
        solve: ``solve(problem, estimator) -> Solution``.
        options: The options it takes, with defaults and validation.
        details: The type of :attr:`Solution.details` (and ``Estimate.details``), or
            ``None`` if it has none.
        streamable: :class:`~handmodel.StreamingEstimator` can run it one sample at a time.
        surfaces: It uses the phalanges' palmar surfaces (read when the estimator is
            built, so that bad geometry fails early).
        conditional: For a method that makes a discrete choice per sample (a contact
            model): ``conditional(problem, estimator, details) -> forces`` (N, m) [N]
            with the choice in ``details`` held fixed, used to linearise the estimate
            (:mod:`handmodel.estimation.uncertainty`); ``None`` otherwise.
        stops: Its model is the normal forces at the paper's points (``A = J_r^T``), so
            that a sample with a coordinate at a joint stop is re-solved with the stop's
            reaction as an extra unknown (:mod:`handmodel.estimation.stops`); for the
            other methods such a sample is flagged and never marked valid.
        clips: Its forces are ``[raw]^+``, a solution smooth in the inputs clipped at
            zero afterwards (not a constraint of the solve), so that the uncertainty
            propagates through the clipping in closed form (a rectified Gaussian,
            :mod:`handmodel.estimation.uncertainty`).
        linearisable: Its forces are smooth enough in the inputs to be linearised by
            finite differences (``estimate(..., noise=...)``); a method whose output is a
            Monte Carlo average is not, and states its uncertainty itself.
    """

    name: str
    summary: str
    solve: Solver
    options: tuple[Option, ...] = ()
    details: type | None = None
    streamable: bool = False
    surfaces: bool = False
    conditional: Conditional | None = None
    stops: bool = False
    clips: bool = False
    linearisable: bool = True

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ParameterError(f"method name {self.name!r} is not a Python identifier")
        if not self.summary.strip() or "\n" in self.summary:
            raise ParameterError(f"method {self.name!r}: give a one-line summary")
        if not callable(self.solve):
            raise ParameterError(f"method {self.name!r}: solve must be callable")
        names = [o.name for o in self.options]
        if len(set(names)) != len(names):
            raise ParameterError(f"method {self.name!r} declares an option twice: {names}")
        object.__setattr__(self, "options", tuple(self.options))

    @property
    def option_names(self) -> tuple[str, ...]:
        """Names of the options it takes."""
        return tuple(o.name for o in self.options)

    def option(self, name: str) -> Option | None:
        """Its option called ``name``, ``None`` if it takes none of that name."""
        return next((o for o in self.options if o.name == name), None)

    def configure(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """Its validated options: the ``given`` values, its defaults for the others.

        Raises:
            ParameterError: An option it does not take (naming those it does), a
                required option missing, or an invalid value.
        """
        unknown = sorted(set(given) - set(self.option_names))
        if unknown:
            valid = ", ".join(self.option_names) or "none"
            raise ParameterError(
                f"method {self.name!r} takes no option {unknown[0]!r}; its options: {valid}"
            )
        out = {}
        for opt in self.options:
            out[opt.name] = opt.value(given.get(opt.name))
            if opt.required and out[opt.name] is None:
                raise ParameterError(f'method="{self.name}" needs {opt.hint or opt.name}')
        return out

    def describe(self) -> str:
        """An RST list item: name and summary, then its options with their defaults."""
        lines = [f"* ``{self.name}``: {self.summary}"]
        if self.options:
            lines.append("")
        for o in self.options:
            given = "required" if o.required else f"default ``{o.default!r}``"
            lines.append(f"  * ``{o.name}`` ({given}): {o.summary}")
        return "\n".join(lines)
