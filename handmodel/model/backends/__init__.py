"""Kinematics backends: how a finger's contact frames, Jacobian and gravity are evaluated.

One protocol, one module per implementation:

* :mod:`~handmodel.model.backends.base`: the :class:`KinematicsBackend` protocol and the
  :class:`ContactProblem` it returns;
* :mod:`~handmodel.model.backends.pinocchio`: :class:`PinocchioBackend`, Pinocchio one
  sample at a time, the reference every compiled chain is checked against;
* :mod:`~handmodel.model.backends.planar`: :class:`PlanarChain`, a planar chain compiled
  once into trigonometric features, vectorised over samples.

A :class:`~handmodel.Finger` builds its reference backend and, where the chain compiles,
its planar one (``Finger.backend``, ``Finger.reference``, ``Finger.planar_reason``).
"""

from ._choice import BACKENDS
from .base import ContactProblem, KinematicsBackend
from .pinocchio import PinocchioBackend
from .planar import PlanarChain, compile_planar

__all__ = [
    "BACKENDS",
    "ContactProblem",
    "KinematicsBackend",
    "PinocchioBackend",
    "PlanarChain",
    "compile_planar",
]
