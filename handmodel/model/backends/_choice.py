"""Private: which backend a finger is built with."""

from __future__ import annotations

import numpy as np

from ...exceptions import FingerError, ParameterError
from .base import KinematicsBackend
from .pinocchio import PinocchioBackend
from .planar import compile_planar

#: The values of the ``backend=`` keyword: ``"auto"`` (the compiled planar chain where
#: the finger compiles, else Pinocchio), ``"planar"`` or ``"pinocchio"``.
BACKENDS = ("auto", "planar", "pinocchio")


def unknown_backend(backend: str) -> ParameterError:
    """The error for a ``backend=`` value that is not one of :data:`BACKENDS`."""
    return ParameterError(f"unknown backend {backend!r}; choose 'auto', 'planar' or 'pinocchio'")


def choose_backend(
    reference: PinocchioBackend, axis: np.ndarray, backend: str, name: str
) -> tuple[KinematicsBackend, str]:
    """The backend a finger uses for ``backend="auto"``, and why it is not the planar
    chain (empty when it is).

    Args:
        reference: The finger's Pinocchio backend.
        axis: (3,) flexion axis in the base frame.
        backend: One of :data:`BACKENDS`.
        name: The finger's name, for messages.

    Raises:
        ParameterError: ``backend`` is unknown.
        FingerError: ``backend="planar"`` and the chain does not compile.
    """
    if backend not in BACKENDS:
        raise unknown_backend(backend)
    if backend == "pinocchio":
        return reference, "the finger was built with backend='pinocchio'"
    chain, reason = compile_planar(reference, axis)
    if chain is not None:
        return chain, ""
    if backend == "planar":
        raise FingerError(
            f"finger {name!r} cannot be compiled to a planar chain ({reason}); build it "
            "with backend='auto' or 'pinocchio'"
        )
    return reference, reason
