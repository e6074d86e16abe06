"""The problem of a ``friction_cone`` or ``located`` estimate built in compiled code.

:meth:`ContactEstimator.estimate` with one of those methods (the compiled solver,
:mod:`handmodel.estimation.relaxed_solver`) builds its problem here when the finger
runs the fused ``"paper"`` kernel (a compiled planar chain with a square, triangular
contact map, :func:`handmodel.estimation.fused.unsupported_reason`): one compiled pass
(:mod:`handmodel.estimation._relaxed_prepare`) computes per sample what
:meth:`ContactEstimator.build` and the palmar-surface columns
(:mod:`handmodel.estimation._relaxed_columns`) compute with NumPy: the contact map,
``tau = r f - E - G``, the condition number, the limit and stop tests, the surface
columns and frames. The solve and the flags are then those of
:meth:`ContactEstimator.solve`, so the estimate is the NumPy-built one's to round-off
(``tests/test_relaxed_fused.py``); samples the NumPy path decides (postures beyond
``MAX_ANGLE``, overflowing torques) send the whole batch there. Its speed is measured
by ``benchmarks/bench_relaxed.py``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .. import _linalg
from .problem import EstimationProblem
from .relaxed import SurfaceColumns

__all__ = ["FusedRelaxed", "PreparedProblem", "fused_relaxed"]

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class PreparedProblem(EstimationProblem):
    """An :class:`EstimationProblem` that carries its palmar-surface columns.

    Attributes:
        columns: The surface columns at ``q``
            (:class:`~handmodel.estimation.relaxed.SurfaceColumns`).
        columns_q: The ``q`` they were computed at (a problem whose ``q`` or ``A`` was
            replaced computes its columns again).
    """

    columns: SurfaceColumns | None = None
    columns_q: np.ndarray | None = None

    def prepared_columns(self) -> SurfaceColumns | None:
        """The carried columns if they are this problem's, else ``None``."""
        c = self.columns
        if c is None or self.columns_q is not self.q or c.fixed is not self.A:
            return None
        return c


class FusedRelaxed:
    """The compiled problem building of one relaxed estimator.

    Args:
        estimator: A :class:`~handmodel.ContactEstimator` with method
            ``"friction_cone"`` or ``"located"``.

    Attributes:
        reason: Why the compiled building cannot run this estimator (empty when it can).
    """

    def __init__(self, estimator) -> None:
        from .estimator import ContactEstimator
        from .fused import FusedGroup, unsupported_reason

        self._source = self._key(estimator)
        fg = estimator.finger
        twin = ContactEstimator(
            fg,
            estimator.elastic,
            estimator.transmission,
            max_condition=estimator.max_condition,
            clip_tol=estimator.clip_tol,
            limit_tol=estimator.limit_tol,
        )
        self.reason = unsupported_reason(twin) or twin.kernel_reason
        if self.reason:
            return
        from . import _relaxed_prepare
        from ._relaxed_columns import PlanarColumns

        self.kernel = _relaxed_prepare
        self.group = FusedGroup([twin])
        cols = PlanarColumns(fg, estimator.surfaces)
        own = dict(
            fg.backend.contact_matrices(fg.contact_points_local, fg.contact_directions_local)
        )
        self.M = np.ascontiguousarray(
            np.concatenate([cols.M, own["points"], own["directions"]], axis=1)
        )
        self.anchor = cols.anchor
        self.n, self.m = fg.n, fg.m

    @staticmethod
    def _key(e) -> tuple:
        return (
            e.finger,
            e.elastic,
            e.transmission,
            e.surfaces,
            e.max_condition,
            e.clip_tol,
            e.limit_tol,
        )

    def matches(self, estimator) -> bool:
        """Whether this was prepared for the estimator's finger, fields and thresholds."""
        now = self._key(estimator)
        return all(a is b or (isinstance(a, float) and a == b) for a, b in zip(self._source, now))

    def allocate(self, N: int) -> dict:
        """The compiled pass's arrays for ``N`` samples."""
        n, m = self.n, self.m
        return dict(
            Fx=np.empty((N, n, m)),
            Na=np.empty((N, n, m)),
            Nb=np.empty((N, n, m)),
            T=np.empty((N, n, m)),
            vec=np.empty((N, 6, m, 3)),
            G=np.empty((N, n)),
            ok=np.empty(N, np.bool_),
            bad=np.empty(N, np.bool_),
        )

    def problem(self, estimator, q, f, gs, single: bool = False) -> PreparedProblem | None:
        """The problem of validated samples, or ``None`` where the NumPy path must
        build it (a sample beyond ``MAX_ANGLE`` or with overflowing torques, or gravity
        the finger's compiled chain has no map for).

        Args:
            q: (N, n) coordinates [rad], finite; f: (N,) tendon forces [N], finite.
            gs: Gravity [m/s^2]: ``None``, (3,) or (N, 3), finite.
            single: The input was one sample.
        """
        from .fused import allocate

        if not self.group.supports(gs):  # gravity without its compiled map
            return None
        q = np.ascontiguousarray(q, dtype=float)
        f = np.ascontiguousarray(f, dtype=float)
        gs = None if gs is None else np.ascontiguousarray(gs, dtype=float)
        pk = self.group.packed(gs)
        N = len(q)
        out = allocate(N, pk)
        a = self.allocate(N)
        g2 = gs if pk.gmode == 3 else np.zeros((1, 3))
        bad = self.kernel.prepare_batch(
            q, f, g2, self.group.elastic_in(q), pk.H, pk.HF, pk.IP, pk.FP, pk.gmode,
            pk.sizes, self.M, out, a["Fx"], a["Na"], a["Nb"], a["T"], a["vec"], a["G"],
            a["ok"], a["bad"],
        )  # fmt: skip
        if bad:
            return None
        tau, vec, A = out[3], a["vec"], a["Fx"]
        cond = out[6][:, 0] if self.n <= 3 else _linalg.condition(A)
        cols = SurfaceColumns(
            Na=a["Na"],
            Nb=a["Nb"],
            T=a["T"],
            fixed=A,
            a=vec[:, 0],
            b=vec[:, 1],
            normals=vec[:, 2],
            tangents=vec[:, 3],
            anchor=self.anchor,
        )
        G = a["G"]
        return PreparedProblem(
            q=q,
            f=f,
            A=A,
            tau=tau,
            elastic=estimator.transmission.torque(f) - tau - G,
            gravity=G,
            points=vec[:, 4],
            directions=vec[:, 5],
            condition=cond,
            within_limits=a["ok"],
            single=single,
            columns=cols,
            columns_q=q,
        )


def fused_relaxed(estimator) -> FusedRelaxed | None:
    """The estimator's compiled problem building, if it runs here: the relaxed
    methods with the compiled solver on a finger the fused kernel supports."""
    from .relaxed_solver import compiled_reason

    if not estimator._method.surfaces or estimator.method not in ("friction_cone", "located"):
        return None
    if estimator.options["solver"] == "reference" or compiled_reason():
        return None
    hit = _CACHE.get(estimator)
    if hit is None or not hit.matches(estimator):
        hit = _CACHE[estimator] = FusedRelaxed(estimator)
    return None if hit.reason else hit
