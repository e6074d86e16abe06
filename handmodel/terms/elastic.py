"""Elastic fields ``E(q)``: the generalised force the joints' springs exert [N m].

Sign: ``E(q)`` is the generalised force the springs oppose flexion with, as in the
paper's balance ``J^T f_ext = r f - E(q) - G(q)``; it is positive when the springs pull
the finger open. Fields are evaluated on the independent coordinates ``q`` [rad] (for a
rolling joint, the half angle), batched over samples: ``q`` (n,) or (N, n).

Each field provides ``torque(q)`` and ``stiffness(q) = dE/dq`` (diagonal for the fields
here, returned as (..., n, n)), which the quasi-static solver needs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_batch
from ..exceptions import ParameterError


@runtime_checkable
class ElasticField(Protocol):
    """What the estimator and solvers need of an elastic field."""

    def torque(self, q) -> np.ndarray:
        """Generalised spring force [N m], shape of ``q``."""

    def stiffness(self, q) -> np.ndarray:
        """``dE/dq`` [N m/rad], (n, n) or (N, n, n)."""


def _params(**named) -> dict[str, np.ndarray]:
    """Broadcast per-coordinate parameters to one length; reject non-finite values."""
    arrays = {}
    for k, v in named.items():
        a = np.atleast_1d(np.asarray(v, dtype=float))
        if a.ndim != 1:
            raise ParameterError(f"{k} must be a scalar or a 1-D array, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"{k} holds a non-finite value: {a}")
        arrays[k] = a
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
    except ValueError:
        raise ParameterError(
            "parameters have inconsistent lengths: "
            + ", ".join(f"{k}: {len(a)}" for k, a in arrays.items())
        ) from None
    out = {}
    for k, a in arrays.items():
        b = np.array(np.broadcast_to(a, shape))
        b.setflags(write=False)
        out[k] = b
    return out


class _Diagonal:
    """Shared batching for fields whose i-th torque depends on q_i only."""

    size: int

    def _torque(self, q: np.ndarray) -> np.ndarray:
        """``E(q)`` for q (N, n) [rad] -> (N, n) [N m]; each field defines it."""
        raise NotImplementedError

    def _dtorque(self, q: np.ndarray) -> np.ndarray:
        """``dE_i/dq_i`` for q (N, n) [rad] -> (N, n) [N m/rad]; each field defines it."""
        raise NotImplementedError

    def _q(self, q) -> tuple[np.ndarray, bool]:
        n = self.size if self.size > 1 else np.shape(q)[-1] if np.ndim(q) else 1
        return as_batch(q, n, "q")

    def torque(self, q) -> np.ndarray:
        arr, single = self._q(q)
        out = self._torque(arr)
        return out[0] if single else out

    def stiffness(self, q) -> np.ndarray:
        arr, single = self._q(q)
        d = self._dtorque(arr)
        out = d[..., :, None] * np.eye(arr.shape[1])
        return out[0] if single else out

    def diagonal_stiffness(self, q) -> np.ndarray:
        """``dE_i/dq_i`` [N m/rad], shape of ``q``."""
        arr, single = self._q(q)
        out = self._dtorque(arr)
        return out[0] if single else out


@dataclass(frozen=True)
class SoftHandLigament(_Diagonal):
    """The SoftHand's elastic ligaments, paper eq. (25) in master coordinates.

    For the half angle ``h_i`` of rolling joint ``i``::

        E_i(h) = 4 k_i R_i^2 [cos(beta_i) - cos(beta_i + h_i) + P_i]
                 sin(beta_i + h_i) tanh(ks h_i)

    which is ``dU/dh_i`` for ``U = k_i dl_i^2 / 2`` with the elongation
    ``dl_i = 2 R_i [cos(beta_i) - cos(beta_i + h_i) + P_i]`` (the sign that makes the
    ligament stretch as the finger flexes), times the heuristic joint-limit factor
    ``tanh(ks h_i)``.

    Units: the paper states k in "Nmm/rad", but E = 4 k R^2 x (dimensionless) is a
    torque, so k is a linear stiffness: the paper's k in N/mm is ``1e3 x`` that value in
    N/m here. P is dimensionless (in units of 2R). ks is per radian.

    Attributes:
        k: Ligament stiffness per coordinate [N/m].
        P: Pre-stretch [-].
        R: Envelope radius of the finger [m].
        beta: Angle of the ligament attachment to the horizontal [rad].
        ks: Sharpness of the joint-limit factor [1/rad] (paper: 80).
    """

    k: np.ndarray
    P: np.ndarray
    R: np.ndarray
    beta: np.ndarray
    ks: float = 80.0
    size: int = field(init=False, repr=False)

    if TYPE_CHECKING:  # the constructor takes array-likes; __post_init__ stores arrays

        def __init__(
            self, k: ArrayLike, P: ArrayLike, R: ArrayLike, beta: ArrayLike, ks: float = 80.0
        ) -> None: ...

    def __post_init__(self) -> None:
        p = _params(k=self.k, P=self.P, R=self.R, beta=self.beta)
        if np.any(p["k"] < 0):
            raise ParameterError(f"ligament stiffness k must be >= 0 [N/m], got {p['k']}")
        if np.any(p["R"] <= 0):
            raise ParameterError(f"envelope radius R must be > 0 [m], got {p['R']}")
        if not np.isfinite(self.ks) or self.ks <= 0:
            raise ParameterError(f"ks must be a positive number [1/rad], got {self.ks}")
        for k, v in p.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "ks", float(self.ks))
        object.__setattr__(self, "size", len(p["k"]))

    def elongation(self, q) -> np.ndarray:
        """Ligament elongation ``dl_i`` [m], shape of ``q``."""
        arr, single = self._q(q)
        out = 2 * self.R * (np.cos(self.beta) - np.cos(self.beta + arr) + self.P)
        return out[0] if single else out

    def _torque(self, h: np.ndarray) -> np.ndarray:
        b = h + self.beta
        out = np.cos(b)
        np.subtract(np.cos(self.beta) + self.P, out, out=out)  # the bracket
        np.sin(b, out=b)
        out *= b
        np.multiply(h, self.ks, out=b)
        np.tanh(b, out=b)
        out *= b
        out *= 4 * self.k * self.R**2
        return out

    def _dtorque(self, h: np.ndarray) -> np.ndarray:
        c = 4 * self.k * self.R**2
        b = self.beta + h
        bracket = np.cos(self.beta) - np.cos(b) + self.P
        t = np.tanh(self.ks * h)
        return c * (
            np.sin(b) ** 2 * t
            + bracket * np.cos(b) * t
            + bracket * np.sin(b) * self.ks * (1 - t * t)
        )

    def with_parameters(self, k=None, P=None) -> SoftHandLigament:
        """A copy with new stiffness and/or pre-stretch (used by calibration)."""
        return SoftHandLigament(
            self.k if k is None else k, self.P if P is None else P, self.R, self.beta, self.ks
        )


@dataclass(frozen=True)
class LinearSpring(_Diagonal):
    """Independent torsional springs ``E_i = k_i (q_i - q0_i)``.

    Attributes:
        k: Stiffness per coordinate [N m/rad].
        q0: Rest angle per coordinate [rad].
    """

    k: np.ndarray
    # The default is an array-like like any argument: __post_init__ stores an array.
    q0: np.ndarray = 0.0  # type: ignore[assignment]
    size: int = field(init=False, repr=False)

    if TYPE_CHECKING:  # the constructor takes array-likes; __post_init__ stores arrays

        def __init__(self, k: ArrayLike, q0: ArrayLike = 0.0) -> None: ...

    def __post_init__(self) -> None:
        p = _params(k=self.k, q0=self.q0)
        if np.any(p["k"] < 0):
            raise ParameterError(f"spring stiffness k must be >= 0 [N m/rad], got {p['k']}")
        object.__setattr__(self, "k", p["k"])
        object.__setattr__(self, "q0", p["q0"])
        object.__setattr__(self, "size", len(p["k"]))

    def _torque(self, q: np.ndarray) -> np.ndarray:
        return self.k * (q - self.q0)

    def _dtorque(self, q: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.k, q.shape).copy()


@dataclass(frozen=True, eq=False)
class CustomField:
    """A user-defined field from a function.

    Attributes:
        func: ``func(q) -> E`` for q of shape (N, n), returning (N, n) [N m]; with
            declared ``params``, ``func(q, **params)``.
        n: Number of coordinates.
        jacobian: Optional ``jacobian(q) -> (N, n, n)`` [N m/rad] (``jacobian(q,
            **params)`` with ``params``); by default central finite differences with
            step ``step``.
        step: Finite-difference step [rad].
        params: Optional ``{name: initial value}`` (numbers or arrays, in the units
            ``func`` expects): the parameters calibration fits
            (:func:`~handmodel.estimation.fit_elastic.calibrate_elastic`). Read back as
            read-only float arrays; :meth:`with_parameters` gives a copy with new values.

    Example::

        CustomField(lambda q, k, q0: k * (q - q0) ** 3, n=2, params={"k": [1, 1], "q0": 0.0})
    """

    func: Callable[..., np.ndarray]
    n: int
    jacobian: Callable[..., np.ndarray] | None = None
    step: float = 1e-6
    params: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if not callable(self.func):
            raise ParameterError("CustomField needs a callable func(q) -> E")
        if int(self.n) < 1:
            raise ParameterError(f"n must be >= 1, got {self.n}")
        if self.params is None:
            return
        if not isinstance(self.params, Mapping) or not self.params:
            raise ParameterError(
                f"params must be a non-empty mapping {{name: initial value}}, got {self.params!r}"
            )
        out = {}
        for name, value in self.params.items():
            if not (isinstance(name, str) and name.isidentifier()):
                raise ParameterError(f"parameter name {name!r} is not a Python identifier")
            a = np.array(value, dtype=float)
            if not np.all(np.isfinite(a)):
                raise ParameterError(f"parameter {name!r} holds a non-finite value: {a}")
            a.setflags(write=False)
            out[name] = a
        object.__setattr__(self, "params", MappingProxyType(out))

    @property
    def parameters(self) -> Mapping[str, np.ndarray]:
        """The declared parameters (read-only arrays); empty if none were declared."""
        return self.params if self.params is not None else MappingProxyType({})

    def with_parameters(self, **values) -> CustomField:
        """A copy with new values of declared parameters (same shapes).

        Raises:
            ParameterError: An undeclared name or a changed shape.
        """
        current = dict(self.parameters)
        for name, v in values.items():
            if name not in current:
                declared = ", ".join(current) or "none"
                raise ParameterError(
                    f"CustomField has no parameter {name!r}; declared: {declared}"
                )
            a = np.asarray(v, dtype=float)
            if a.shape != current[name].shape:
                raise ParameterError(
                    f"parameter {name!r} has shape {current[name].shape}, got {a.shape}"
                )
            current[name] = a
        return replace(self, params=current)

    def _kwargs(self) -> dict[str, np.ndarray]:
        return dict(self.params) if self.params is not None else {}

    def _eval(self, arr: np.ndarray) -> np.ndarray:
        out = np.asarray(self.func(arr, **self._kwargs()), dtype=float)
        if out.shape != arr.shape:
            raise ParameterError(
                f"the custom field returned shape {out.shape} for q of shape {arr.shape}"
            )
        return out

    def torque(self, q) -> np.ndarray:
        arr, single = as_batch(q, self.n, "q")
        out = self._eval(arr)
        return out[0] if single else out

    def stiffness(self, q) -> np.ndarray:
        arr, single = as_batch(q, self.n, "q")
        if self.jacobian is not None:
            out = np.asarray(self.jacobian(arr, **self._kwargs()), dtype=float)
        else:
            out = np.empty((len(arr), self.n, self.n))
            for i in range(self.n):
                d = np.zeros(self.n)
                d[i] = self.step
                out[:, :, i] = (self._eval(arr + d) - self._eval(arr - d)) / (2 * self.step)
        return out[0] if single else out


def field_size(elastic) -> int:
    """Number of coordinates a field is defined for (1 means it broadcasts)."""
    return int(getattr(elastic, "size", getattr(elastic, "n", 1)))
