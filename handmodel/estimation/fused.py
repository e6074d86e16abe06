"""The ``"paper"`` estimate fused into one compiled kernel per finger (optional: numba).

:meth:`ContactEstimator.estimate <handmodel.ContactEstimator.estimate>` with the
``"paper"`` method (eq. 19) on a finger compiled to a planar chain runs, by default
(``kernel="auto"``) when numba is installed (``pip install 'handmodel[fast]'``), one
compiled loop over the samples instead of a sequence of NumPy passes: per sample the
trigonometric features of the chain (:mod:`handmodel.model.backends.planar`), the
contact map ``A = J_r^T`` [m], the contact points and directions (base frame [m]) and
``S^T g_full`` [N m] as sparse dot products of those features with the chain's
coefficient matrices, the elastic field ``E(q)`` [N m] (:class:`~handmodel.SoftHandLigament`
and :class:`~handmodel.LinearSpring` written out; any other field is evaluated by NumPy
first and passed in), ``tau = r f - E - G`` [N m], the joint limits, the closed-form
2-norm condition number of :mod:`handmodel._linalg` (``n <= 3``; NumPy's SVD on the
stored maps for larger fingers), the triangular substitution ``raw = A^-1 tau`` [N],
the clipping, the joint stops (a sample at a stop of a finger with ``n <= 3`` is solved
with the stop reactions as unknowns by :mod:`._stop_kernel`, as
:mod:`handmodel.estimation.stops` solves it) and every flag of
:class:`~handmodel.estimation.problem.Estimate`, written into arrays allocated once per
call; the fields that follow from these without new information (``determined``,
``reaction``, ``force_range``, ``underdetermined``) are built when first read. Blocks of
samples run in parallel on numba's threads (``numba.set_num_threads``).
:class:`FusedGroup` runs several fingers (a hand, :class:`~handmodel.HandEstimator`) in
the same call, and :class:`~handmodel.estimation.compiled_stream.CompiledStream` one
sample at a time without allocating.

The kernel repeats the NumPy path's operations in the same order, so both agree to
round-off (tests: ``tests/test_fused.py``). It is used only where it is exact:

* the ``"paper"`` method without ``noise=``;
* a finger whose :attr:`~handmodel.Finger.backend` is a planar chain, with a square
  contact map whose structure is triangular (every serial finger);
* gravity only where the chain compiles it.

Elsewhere, and for samples whose map is exactly singular or whose substitution
overflows (the NumPy path gives those the pseudo-inverse solution), the NumPy path
runs; so it does for a sample at a joint stop of a finger with more than three
coordinates or a condition number above 1e8, and for the close calls of the stop
solver (a decision within 1e-11 of its threshold, such as exactly zero torques).
``ContactEstimator(..., kernel="numpy")`` forces NumPy, ``kernel="numba"``
requires the compiled kernel (an error says why it cannot be used);
:attr:`ContactEstimator.kernel` and :attr:`ContactEstimator.kernel_reason` tell which
runs and why not the compiled one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .. import _linalg
from ..exceptions import OptionalDependencyError, ParameterError
from ..model.backends.planar import PlanarChain
from ._lazy import LazyEstimate
from ._paper_pack import ELASTIC_GIVEN, MAX_ANGLE, Packed, pack, triangular_order
from .problem import Estimate

if TYPE_CHECKING:
    from .estimator import ContactEstimator

__all__ = [
    "KERNELS",
    "MAX_ANGLE",
    "FusedGroup",
    "FusedPaper",
    "choose_kernel",
    "unsupported_reason",
]

#: Values of ``ContactEstimator(kernel=...)``.
KERNELS = ("auto", "numba", "numpy")

#: Bits of the kernel's per-finger flag (as :mod:`._paper_kernel`).
_REDO, _FAR, _STOP = 1, 2, 4


def unsupported_reason(estimator: ContactEstimator) -> str:
    """Why the fused kernel cannot run this estimator (empty when it can)."""
    fg = estimator.finger
    if estimator.method != "paper":
        return f"the fused kernel computes the 'paper' method, not {estimator.method!r}"
    chain = fg.backend
    if not isinstance(chain, PlanarChain):
        return f"finger {fg.name!r} has no compiled planar model ({fg.planar_reason})"
    if fg.n != fg.m:
        return (
            f"the contact map is not square ({fg.n} coordinates, {fg.m} phalanges): "
            "the paper method takes the pseudo-inverse"
        )
    if triangular_order(chain, fg) is None:
        return "the contact map is not triangular (not a serial chain)"
    return ""


def _kernel_module():
    """The numba kernel module (imports numba)."""
    from . import _paper_kernel

    return _paper_kernel


def choose_kernel(estimator: ContactEstimator, kernel: str) -> tuple[str, str]:
    """The kernel an estimator uses (``"numba"`` or ``"numpy"``) and why not numba.

    Raises:
        ParameterError: ``kernel`` is not one of :data:`KERNELS`, or ``"numba"`` is asked
            for an estimator it cannot run (the message says why).
        OptionalDependencyError: ``"numba"`` is asked for and numba is not installed.
    """
    if kernel not in KERNELS:
        raise ParameterError(f"unknown kernel {kernel!r}; choose one of {', '.join(KERNELS)}")
    if kernel == "numpy":
        return "numpy", "kernel='numpy' was asked for"
    reason = unsupported_reason(estimator)
    if reason:
        if kernel == "numba":
            raise ParameterError(f"kernel='numba' cannot be used: {reason}; use kernel='auto'")
        return "numpy", reason
    try:
        _kernel_module()
    except ImportError as e:  # numba missing, or one that does not load with this numpy
        if kernel == "numba":
            raise OptionalDependencyError("numba", "fast", "kernel='numba'") from e
        return "numpy", f"numba is not available ({e}); pip install 'handmodel[fast]'"
    return "numba", ""


def allocate(N: int, packed: Packed) -> tuple:
    """The kernel's output arrays for ``N`` samples (see :meth:`FusedGroup.run`)."""
    Q, M, NA = packed.widths
    F = len(packed.H)
    return (
        np.empty((N, M)),  # forces [N]
        np.empty((N, M)),  # raw [N]
        np.empty((N, M), np.bool_),  # clipped
        np.empty((N, Q)),  # tau [N m]
        np.empty((N, Q)),  # residual [N m]
        np.empty((N, Q), np.int8),  # at_limit
        np.empty((N, F)),  # condition
        np.empty((N, F), np.bool_),  # ill-conditioned
        np.empty((N, F), np.bool_),  # out of limits
        np.empty((N, F), np.bool_),  # valid
        np.empty((N, F), np.int8),  # flag: redo, beyond a stop
        np.empty((N if NA else 1, NA)),  # maps of fingers with n > 3 [m]
        np.empty((N, Q)),  # stop reactions [N m] (written at stops solved compiled)
        np.empty((N, M, 2)),  # force range [N] (idem)
        np.empty((N, M), np.bool_),  # determined (idem)
    )


class FusedGroup:
    """The compiled ``"paper"`` estimate of several estimators in one call.

    The fingers' coordinates are consecutive columns of one (N, sum n) array, their
    phalanges consecutive columns of the outputs, in the order given; one tendon force
    and one gravity for all (a hand's fingers share its palm frame).

    Args:
        estimators: :class:`~handmodel.ContactEstimator` s the kernel supports
            (:func:`unsupported_reason` empty for each).

    Attributes:
        warm_stops: The stop solver bounds the forces of a sample at a joint stop from
            the bases that proved the previous sample's bounds, checked by the
            optimality conditions (True, the default), or by enumerating every basis
            (False: the former path, for comparison; the results are the same to
            round-off).
    """

    def __init__(self, estimators: Sequence[ContactEstimator]) -> None:
        self._k = _kernel_module()
        self.warm_stops = True
        self.estimators = tuple(estimators)
        self._source = [self._key(e) for e in self.estimators]
        self._packs: dict = {}
        self.offsets = []  # (q offset, phalanx offset) of each finger
        qo = mo = 0
        for e in self.estimators:
            self.offsets.append((qo, mo))
            qo, mo = qo + e.finger.n, mo + e.finger.m
        self.n, self.m = qo, mo

    @staticmethod
    def _key(e: ContactEstimator) -> tuple:
        return (e.finger, e.elastic, e.transmission)

    def matches(self, estimators: Sequence[ContactEstimator]) -> bool:
        """Whether this kernel was prepared for these estimators' fingers, elastic
        fields and transmissions (a copy with one of them replaced needs a new one)."""
        now = [self._key(e) for e in estimators]
        return len(now) == len(self._source) and all(
            x is y for a, b in zip(self._source, now) for x, y in zip(a, b)
        )

    def supports(self, gs: np.ndarray | None) -> bool:
        """Whether a call with this gravity runs here (gravity needs the compiled map)."""
        return gs is None or all(e.finger.backend.gravity_ok for e in self.estimators)

    def packed(self, gs: np.ndarray | None) -> Packed:
        """The packed parameters for this gravity (``None``, (3,) or per sample (N, 3))."""
        thresholds = tuple((e.max_condition, e.clip_tol, e.limit_tol) for e in self.estimators)
        gkey = b"" if gs is None else (gs.tobytes() if gs.ndim == 1 else b"per-sample")
        key = (gkey, thresholds)
        pk = self._packs.get(key)
        if pk is None:
            if len(self._packs) > 16:
                self._packs.clear()
            pk = self._packs[key] = pack(self.estimators, gs)
        return pk

    def elastic_in(self, q: np.ndarray) -> np.ndarray:
        """(N, n) or (1, n): the fields the kernel does not write out, by NumPy [N m]."""
        given = [i for i, e in enumerate(self.estimators) if _given(e)]
        if not given:
            return np.zeros((1, self.n))
        E = np.zeros((len(q), self.n))
        for i in given:
            qo, n = self.offsets[i][0], self.estimators[i].finger.n
            E[:, qo : qo + n] = self.estimators[i]._elastic(q[:, qo : qo + n])
        return E

    def run(self, q, f, gs, packed: Packed, out: tuple) -> int:
        """Evaluate the kernel into ``out`` (:func:`allocate`); the number of flagged
        (sample, finger) pairs (to redo by NumPy, or beyond a stop)."""
        g2 = gs if packed.gmode == 3 else np.zeros((1, 3))
        pk = packed
        E_in = self.elastic_in(q)
        return self._k.paper_batch(
            q, f, g2, E_in, pk.H, pk.HF, pk.IP, pk.FP, pk.gmode, pk.sizes, out,
            bool(self.warm_stops),
        )  # fmt: skip

    def estimates(self, q: np.ndarray, f: np.ndarray, gs: np.ndarray | None) -> list[Estimate]:
        """One batched :class:`Estimate` per estimator for validated samples.

        Args:
            q: (N, sum n) coordinates [rad], finite, fingers in order.
            f: (N,) tendon forces [N], finite.
            gs: Gravity [m/s^2]: ``None``, (3,) or (N, 3), finite.
        """
        q = np.ascontiguousarray(q, dtype=float)
        f = np.ascontiguousarray(f, dtype=float)
        gs = None if gs is None else np.ascontiguousarray(gs, dtype=float)
        pk = self.packed(gs)
        N = len(q)
        out = allocate(N, pk)
        flagged = self.run(q, f, gs, pk, out)
        forces, raw, clipped, tau, resid, at, cond, ill, ool, valid, flag, A_out = out[:12]
        stop_out = out[12:]
        frames = _Frames(self._k, q, pk, N, self.offsets)
        results: list[Estimate] = []
        aoff = 0
        for i, est in enumerate(self.estimators):
            n, m = est.finger.n, est.finger.m
            qo, mo = self.offsets[i]
            sq, sm = slice(qo, qo + n), slice(mo, mo + m)
            fields = dict(
                forces=forces[:, sm],
                raw=raw[:, sm],
                tau=tau[:, sq],
                residual=resid[:, sq],
                condition=cond[:, i],
                ill_conditioned=ill[:, i],
                out_of_limits=ool[:, i],
                clipped=clipped[:, sm],
                valid=valid[:, i],
                at_limit=at[:, sq],
            )
            if n > 3:  # no closed form: the batched SVD of the NumPy path
                c = _linalg.condition(A_out[:, aoff : aoff + n * m].reshape(N, n, m))
                aoff += n * m
                cond[:, i] = c
                ill[:, i] = c > est.max_condition
                valid[:, i] = ~ill[:, i] & ~ool[:, i] & np.all(np.isfinite(forces[:, sm]), axis=1)
            far = redo = sub = stopped = None
            if flagged:
                fl = flag[:, i]
                far = (fl & _FAR) != 0
                rows = np.flatnonzero(fl & _STOP)
                stopped = (rows, sq, sm, stop_out) if len(rows) else None
                # exactly singular or overflowing samples (the pseudo-inverse, as NumPy),
                # samples at a joint stop (the stop reactions as unknowns), samples whose
                # torques overflow and postures beyond MAX_ANGLE go through NumPy
                redo = np.flatnonzero(fl & _REDO)
                if len(redo):
                    g_sub = gs[redo] if gs is not None and gs.ndim == 2 else gs
                    sub = est.solve(est.build(q[redo, sq], f[redo], g_sub))
                    for name, arr in fields.items():
                        arr[redo] = getattr(sub, name)
            lazy = _derived(N, n, m, fields["forces"], far, redo, sub, stopped)
            lazy["points"] = frames.maker(i, 0, redo, sub)
            lazy["directions"] = frames.maker(i, 1, redo, sub)
            results.append(LazyEstimate.of(dict(method="paper", **fields), lazy))
        return results


def _given(e: ContactEstimator) -> bool:
    from ._paper_pack import elastic_kind

    return elastic_kind(e.elastic) == ELASTIC_GIVEN


class _Frames:
    """The contact points and directions of a batch, computed on first read."""

    def __init__(self, k, q, packed: Packed, N: int, offsets) -> None:
        self._args = (k, q, packed, N)
        self._offsets = offsets
        self._arrays = None

    def maker(self, i: int, which: int, redo, sub):
        """Finger ``i``'s points (``which = 0``) or directions (1), redone rows patched."""

        def make():
            if self._arrays is None:
                k, q, pk, N = self._args
                M = pk.widths[1]
                self._arrays = (np.empty((N, M, 3)), np.empty((N, M, 3)))
                k.frames_batch(q, pk.H, pk.IP, pk.FP, pk.sizes, *self._arrays)
            mo = self._offsets[i][1]
            m = int(self._args[2].H[i, 1])
            arr = self._arrays[which][:, mo : mo + m]
            if sub is not None:
                arr[redo] = sub.points if which == 0 else sub.directions
            return arr

        return make


def _derived(N, n, m, forces, far, redo, sub, stopped) -> dict:
    """Makers of the fields that follow from the others (off the stops: every force
    determined, no reaction, ``force_range`` the forces twice); rows at a stop solved by
    the kernel (``stopped``: rows, column slices, its stop outputs) and rows redone by
    NumPy patched."""

    def patch(arr, name):
        if stopped is not None:
            rows, sq, sm, (react, rng, det) = stopped
            arr[rows] = {
                "reaction": lambda: react[rows, sq],
                "force_range": lambda: rng[rows, sm],
                "determined": lambda: det[rows, sm],
            }[name]()
        if sub is not None:
            arr[redo] = getattr(sub, name)
        return arr

    def determined():
        d = np.ones((N, m), bool)
        if far is not None:
            d[far] = False  # beyond a stop: out of limits, not re-solved
        return patch(d, "determined")

    return {
        "determined": determined,
        "reaction": lambda: patch(np.zeros((N, n)), "reaction"),
        "force_range": lambda: patch(np.stack([forces, forces], axis=-1), "force_range"),
        "underdetermined": lambda: np.zeros(N, bool),
    }


class FusedPaper(FusedGroup):
    """The compiled ``"paper"`` estimate of one estimator (see the module docstring).

    Args:
        estimator: A :class:`~handmodel.ContactEstimator` the kernel supports
            (:func:`unsupported_reason` is empty).
    """

    def __init__(self, estimator: ContactEstimator) -> None:
        super().__init__([estimator])

    def matches(self, estimator: ContactEstimator) -> bool:  # type: ignore[override]
        """Whether this kernel was prepared for the estimator's finger, elastic field
        and transmission (a copy with one of them replaced needs a new one)."""
        return super().matches([estimator])

    def estimate(
        self, est: ContactEstimator, q: np.ndarray, f: np.ndarray, gs: np.ndarray | None
    ) -> Estimate:
        """The batched :class:`Estimate` of validated samples (see :meth:`estimates`).

        Args:
            est: The estimator (:meth:`matches` it).
        """
        self.estimators = (est,)  # its current thresholds
        return self.estimates(q, f, gs)[0]
