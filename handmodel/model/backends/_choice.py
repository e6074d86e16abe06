"""Private: which backend a finger is built with."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import FingerError, ParameterError
from .base import KinematicsBackend
from .pinocchio import PinocchioBackend
from .planar import PlanarChain, compile_planar

if TYPE_CHECKING:
    from ..finger import Finger

#: The values of the ``backend=`` keyword: ``"auto"`` (the compiled planar chain where
#: the finger compiles, else Pinocchio), ``"planar"`` or ``"pinocchio"``.
BACKENDS = ("auto", "planar", "pinocchio")


def unknown_backend(backend: str) -> ParameterError:
    """The error for a ``backend=`` value that is not one of :data:`BACKENDS`."""
    return ParameterError(f"unknown backend {backend!r}; choose 'auto', 'planar' or 'pinocchio'")


def choose_backend(
    reference: PinocchioBackend,
    axis: np.ndarray,
    backend: str,
    name: str,
    rounding: float = 0.0,
) -> tuple[KinematicsBackend, str]:
    """The backend a finger uses for ``backend="auto"``, and why it is not the planar
    chain (empty when it is).

    Args:
        reference: The finger's Pinocchio backend.
        axis: (3,) flexion axis in the base frame.
        backend: One of :data:`BACKENDS`.
        name: The finger's name, for messages.
        rounding: How far [rad] the file's written precision lets the joint axes stray
            from parallel (:func:`~handmodel.description.precision.axis_rounding`): the
            planar chain admits that much.

    Raises:
        ParameterError: ``backend`` is unknown.
        FingerError: ``backend="planar"`` and the chain does not compile.
    """
    if backend not in BACKENDS:
        raise unknown_backend(backend)
    if backend == "pinocchio":
        return reference, "the finger was built with backend='pinocchio'"
    chain, reason = compile_planar(reference, axis, axis_tol=rounding)
    if chain is not None:
        return chain, ""
    if backend == "planar":
        raise FingerError(
            f"finger {name!r} cannot be compiled to a planar chain ({reason}); build it "
            "with backend='auto' or 'pinocchio'"
        )
    return reference, reason


def select_backend(finger: Finger, backend: str, gravity: bool = False) -> KinematicsBackend:
    """The backend of ``finger`` a call's ``backend=`` keyword names.

    Args:
        finger: The finger.
        backend: One of :data:`BACKENDS`: ``"auto"`` is ``finger.backend`` (its
            reference where gravity is asked for and the planar chain has none).
        gravity: The call evaluates gravity.

    Raises:
        ParameterError: ``backend`` is unknown.
        FingerError: ``backend="planar"`` and the finger has no planar chain (or, with
            ``gravity``, no compiled gravity); the message says why.
    """
    if backend == "auto":
        return finger.reference if gravity and not finger.backend.gravity_ok else finger.backend
    if backend == "pinocchio":
        return finger.reference
    if backend != "planar":
        raise unknown_backend(backend)
    return _planar(finger, gravity)


def _planar(finger: Finger, gravity: bool) -> PlanarChain:
    """``finger``'s planar chain, or a :class:`FingerError` saying why there is none."""
    chain = finger.backend if isinstance(finger.backend, PlanarChain) else None
    if chain is None or (gravity and not chain.gravity_ok):
        reason = finger.planar_reason if chain is None else chain.gravity_reason
        raise FingerError(
            f"finger {finger.name!r} has no compiled planar model ({reason}); "
            "use backend='auto' or 'pinocchio'"
        )
    return chain
