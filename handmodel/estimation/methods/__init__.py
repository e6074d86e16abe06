"""The estimation methods, one module each, and their registry :data:`METHODS`.

Each module defines one :class:`~handmodel.estimation.methods.method.Method`: its name,
a summary, the options it takes (defaults and validation), the type of the details it
returns and whether it can stream. :class:`~handmodel.ContactEstimator` validates its
``method`` and options here and dispatches its solve to the method. Adding a method is
one module and one line in ``_MODULES`` below.

The registered methods and their options:

"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...exceptions import ParameterError
from . import auto, friction_cone, located, nnls, paper, pinv, resultant
from .method import Method, Option, Solution

__all__ = [
    "METHODS",
    "Method",
    "Option",
    "Solution",
    "get_method",
    "method_names",
    "resolve_options",
]

_MODULES = (auto, friction_cone, located, nnls, paper, pinv, resultant)

#: Every registered method by name.
METHODS: dict[str, Method] = {
    m.name: m for m in sorted((x.METHOD for x in _MODULES), key=lambda m: m.name)
}


def method_names() -> tuple[str, ...]:
    """Names of the registered methods, sorted."""
    return tuple(sorted(METHODS))


def get_method(name: str) -> Method:
    """The registered method called ``name``.

    Raises:
        ParameterError: No such method (the message names the registered ones).
    """
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise ParameterError(
            f"unknown method {name!r}; choose one of {', '.join(method_names())}"
        ) from None


def _known_options() -> dict[str, Option]:
    """Every option some method takes, by name (the first method declaring it)."""
    out: dict[str, Option] = {}
    for m in METHODS.values():
        for o in m.options:
            out.setdefault(o.name, o)
    return dict(sorted(out.items()))


def resolve_options(method: Method, given: Mapping[str, Any]) -> dict[str, Any]:
    """The validated options of an estimator using ``method``.

    Options of other methods are accepted and validated too (an estimator can be built
    with one set of options and any method), but unused; every option any method takes
    is in the result, with this method's default or else the declaring method's.

    Args:
        method: The estimator's method.
        given: The options passed by name (``None`` values: not given).

    Raises:
        ParameterError: An option no method takes (naming the valid ones), a required
            option missing, or an invalid value.
    """
    known = _known_options()
    unknown = sorted(set(given) - set(known))
    if unknown:
        own = ", ".join(method.option_names) or "none"
        raise ParameterError(
            f"unknown option {unknown[0]!r}; valid options: {', '.join(known)} "
            f"(method {method.name!r} takes: {own})"
        )
    values = {k: v for k, v in given.items() if v is not None}
    out = method.configure({k: v for k, v in values.items() if k in method.option_names})
    for name, opt in known.items():
        if name not in out:
            out[name] = opt.value(values.get(name))
    return dict(sorted(out.items()))


if __doc__ is not None:  # the listing below cannot drift from the registry
    __doc__ += "\n\n".join(m.describe() for m in METHODS.values()) + "\n"
