"""Private: an :class:`~handmodel.Estimate` whose derived fields are built on first read.

The compiled ``"paper"`` path (:mod:`handmodel.estimation.fused`) fills the fields it
computes and leaves those that follow from them without new information (off the joint
stops ``determined`` is all True, ``reaction`` zero, ``force_range`` the forces twice)
to be built when first read, so a batch pays for them only if they are used. The
object is an :class:`Estimate` in every other respect; it pickles and copies as a plain
one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from .problem import Estimate

_DEFAULTS = {
    f.name: f.default for f in dataclasses.fields(Estimate) if f.default is not dataclasses.MISSING
}


def _plain(values: dict) -> Estimate:
    return Estimate(**values)


class _Deferred:
    """A field read from the instance, or built by its maker on first read."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return _DEFAULTS[self.name]
        values = obj.__dict__
        if self.name not in values:
            values[self.name] = values["_lazy"][self.name]()
        return values[self.name]

    def __set__(self, obj, value) -> None:
        obj.__dict__[self.name] = value


class LazyEstimate(Estimate):
    """An :class:`Estimate` with some fields computed on first access."""

    points = _Deferred()
    directions = _Deferred()
    determined = _Deferred()
    reaction = _Deferred()
    force_range = _Deferred()
    underdetermined = _Deferred()

    @classmethod
    def of(cls, eager: dict[str, Any], lazy: dict[str, Callable[[], Any]]) -> LazyEstimate:
        """The estimate with the ``eager`` field values and the ``lazy`` field makers
        (every other field at its default)."""
        obj = object.__new__(cls)
        for name, value in {**_DEFAULTS, **eager}.items():
            if name not in lazy:
                object.__setattr__(obj, name, value)
        object.__setattr__(obj, "_lazy", dict(lazy))
        return obj

    def __reduce__(self):
        return (_plain, ({f.name: getattr(self, f.name) for f in dataclasses.fields(self)},))
