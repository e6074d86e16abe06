"""One sample at a time through the compiled ``"paper"`` kernel: a finger or a whole hand.

:class:`CompiledStream` runs the kernel of :mod:`handmodel.estimation.fused` (numba,
``pip install 'handmodel[fast]'``) on one sample per :meth:`~CompiledStream.step`, for
one :class:`~handmodel.ContactEstimator` or every finger of a
:class:`~handmodel.HandEstimator` in a single compiled call. Everything is prepared at
construction (the packed parameters, the output buffers), so a step copies the
posture into a buffer, calls the kernel and returns the forces buffer: no NumPy array
is allocated and nothing is validated twice. Bad input is not missed: a non-finite
posture, force or gravity makes the kernel flag the sample, and a flagged sample (also
an exactly singular map, a close call at a joint stop, overflowing torques) is redone by
the finger's NumPy path, which raises :class:`~handmodel.InputError` for bad input and
solves the others as the batch path does. The results equal the batch estimate's to
round-off (``tests/test_compiled_stream.py``).

Example::

    stream = CompiledStream(hand_estimator)      # or a ContactEstimator
    for q, f in samples:                         # q (hand.n,) [rad], f [N]
        forces = stream.step(q, f, g)            # (m_total,) [N], a buffer: copy to keep
        ok = stream.valid                        # (fingers,) bool, also a buffer
"""

from __future__ import annotations

import numpy as np

from .. import _linalg
from ..exceptions import FingerError, InputError, ParameterError
from .estimator import ContactEstimator
from .fused import _REDO, FusedGroup, allocate, unsupported_reason

__all__ = ["CompiledStream"]


class CompiledStream:
    """Preallocated one-sample steps of the compiled ``"paper"`` estimate.

    Args:
        estimator: A :class:`~handmodel.ContactEstimator` or a
            :class:`~handmodel.HandEstimator` whose fingers all run the compiled kernel
            (``kernel == "numba"``).
        warm_stops: At a joint stop, bound each force from the bases that proved the
            previous step's bounds, checked by the optimality conditions, enumerating
            every basis only when they no longer prove them (True, the default); False:
            enumerate at every step (the former path; the same results to round-off).

    Attributes:
        names: The fingers, in the order of the buffers.
        forces: (m_total,) last normal forces of every phalanx, fingers in order [N].
        raw: (m_total,) last solution before clipping [N].
        tau: (n_total,) last ``r f - E - G`` [N m].
        residual: (n_total,) last ``J_r^T forces - tau`` [N m].
        condition: (fingers,) last condition numbers of the contact maps.
        valid: (fingers,) last per-finger validity (as :attr:`Estimate.valid`).
        out_of_limits: (fingers,) a joint of the finger is outside its URDF limits.
        at_limit: (n_total,) int8 joint-stop codes (as :attr:`Estimate.at_limit`).
        reaction: (n_total,) last stop reactions [N m] (0 off the stops).
        force_range: (m_total, 2) last least and greatest force of each phalanx [N].
        determined: (m_total,) whether the last torques fix each phalanx's force.

    A finger at a joint stop (``n <= 3``) is solved in the compiled code as
    :mod:`handmodel.estimation.stops` solves it (the stop reactions as unknowns), so the
    step stays fast on an open hand resting on its stops; the few close calls are
    redone by the NumPy path. The stop solver keeps, per finger, the bases that proved
    the last step's force bounds (:mod:`handmodel.estimation._stop_bounds`): a hint
    only, every step's result is checked and is the same whatever came before.

    Every attribute is a buffer overwritten by the next :meth:`step`.

    Raises:
        ParameterError: Not an estimator, or a finger the kernel cannot run (the
            message names it and says why).
    """

    def __init__(self, estimator, warm_stops: bool = True) -> None:
        from .hand import HandEstimator

        if isinstance(estimator, ContactEstimator):
            ests = {estimator.finger.name: estimator}
            self._hand = None
        elif isinstance(estimator, HandEstimator):
            ests = dict(estimator.estimators)
            self._hand = estimator.hand
        else:
            raise ParameterError(
                "CompiledStream needs a ContactEstimator or a HandEstimator, got "
                f"{type(estimator).__name__}"
            )
        for name, e in ests.items():
            if e.kernel != "numba":
                why = unsupported_reason(e) or e.kernel_reason
                raise ParameterError(
                    f"finger {name!r} cannot be streamed by the compiled kernel ({why}); "
                    "use StreamingEstimator or ContactEstimator.estimate"
                )
        self.names = tuple(ests)
        self._ests = list(ests.values())
        self._group = group = FusedGroup(self._ests)
        self._gravity_ok = group.supports(np.zeros((1, 3)))
        self._pk_none = group.packed(None)
        self._pk_g = group.packed(np.zeros((1, 3))) if self._gravity_ok else None
        self._q = np.zeros((1, group.n))
        self._f = np.zeros(1)
        self._g = np.zeros((1, 3))
        self._out = allocate(1, self._pk_none)
        self._large = any(e.finger.n > 3 for e in self._ests)
        self._given = any(_given(e) for e in self._ests)
        self._E0 = np.zeros((1, group.n))
        o = self._out
        self.forces, self.raw = o[0][0], o[1][0]
        self.tau, self.residual = o[3][0], o[4][0]
        self.condition, self.out_of_limits, self.valid = o[6][0], o[8][0], o[9][0]
        self._ill, self._flag = o[7][0], o[10][0]
        self.at_limit, self.reaction = o[5][0], o[12][0]
        self.force_range, self.determined = o[13][0], o[14][0]
        self._step = group._k.paper_step
        self._warm = np.zeros((len(self._ests), group._k.WARM_W), np.int64)
        if not warm_stops:
            self._warm[:, 0] = -1
        self._columns = None
        if self._hand is not None:
            order = np.concatenate([np.arange(self._hand.n)[self._hand.slices[k]] for k in ests])
            if not np.array_equal(order, np.arange(self._hand.n)):
                self._columns = order

    def step(self, q, f: float, g=None) -> np.ndarray:
        """Estimate one sample.

        Args:
            q: (n_total,) coordinates [rad]: the finger's, or the hand vector.
            f: Tendon force [N].
            g: (3,) gravity in the base (palm) frame [m/s^2]; ``None``: no gravity.

        Returns:
            (m_total,) normal force of each phalanx on the object [N]: the buffer
            :attr:`forces`, overwritten by the next call.

        Raises:
            InputError: Wrong shapes, non-finite values, or ``f < 0``.
            FingerError: Gravity is given but not compiled for every finger.
        """
        for name, v in (("q", q), ("g", g)):
            if isinstance(v, np.ndarray) and v.dtype.kind not in "biuf":
                raise InputError(
                    f"{name} must hold real numbers, got an array of dtype {v.dtype}", name
                )
        try:
            self._q[0] = q if self._columns is None else np.asarray(q)[self._columns]
            self._f[0] = f
            if g is not None:
                self._g[0] = g
        except (TypeError, ValueError, IndexError) as e:
            raise InputError(
                f"q must be {self._q.shape[1]} numbers [rad], f one number [N] and g None or "
                f"3 numbers [m/s^2]; got q={q!r}, f={f!r}, g={g!r} ({e})",
                "q",
            ) from e
        if self._f[0] < 0.0:  # NaN and inf: the kernel's own check
            raise InputError(
                f"f is negative ({self._f[0]:.6g} N): a tendon pulls and cannot push; give "
                "f >= 0 [N] (0: a slack tendon)",
                "f",
            )
        if g is None:
            pk = self._pk_none
        elif self._pk_g is None:
            raise FingerError(
                "gravity is not compiled for every finger; estimate with the batch path"
            )
        else:
            pk = self._pk_g
        o = self._out
        E_in = self._group.elastic_in(self._q) if self._given else self._E0
        flagged = self._step(
            self._q, self._f, self._g, E_in, pk.H, pk.HF, pk.IP, pk.FP, pk.gmode, pk.sizes,
            o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11],
            o[12], o[13], o[14], self._warm,
        )  # fmt: skip
        if self._large:
            self._large_maps()
        if flagged:
            self._redo(g)
        return self.forces

    def _large_maps(self) -> None:
        """Condition numbers of fingers with more than three coordinates (NumPy's SVD)."""
        aoff = 0
        for i, e in enumerate(self._ests):
            n = e.finger.n
            if n > 3:
                A = self._out[11][:, aoff : aoff + n * n].reshape(1, n, n)
                aoff += n * n
                c = float(_linalg.condition(A)[0])
                self.condition[i] = c
                self._ill[i] = c > e.max_condition
                mo = self._group.offsets[i][1]
                finite = bool(np.all(np.isfinite(self.forces[mo : mo + n])))
                self.valid[i] = not self._ill[i] and not self.out_of_limits[i] and finite

    def _redo(self, g) -> None:
        """The flagged fingers of the last sample by their NumPy path (validates)."""
        for i, e in enumerate(self._ests):
            if not self._flag[i] & _REDO:  # not STOP (solved compiled) nor FAR
                continue
            qo, mo = self._group.offsets[i]
            n, m = e.finger.n, e.finger.m
            sub = e.solve(e.build(self._q[:, qo : qo + n], self._f, g))
            self.forces[mo : mo + m] = sub.forces[0]
            self.raw[mo : mo + m] = sub.raw[0]
            self.tau[qo : qo + n] = sub.tau[0]
            self.residual[qo : qo + n] = sub.residual[0]
            self.condition[i] = sub.condition[0]
            self._ill[i] = sub.ill_conditioned[0]
            self.out_of_limits[i] = sub.out_of_limits[0]
            self.valid[i] = sub.valid[0]
            if sub.reaction is None or sub.force_range is None or sub.determined is None:
                raise FingerError(
                    f"finger {e.finger.name!r}: the reference path returned no stop fields"
                )
            self.reaction[qo : qo + n] = sub.reaction[0]
            self.force_range[mo : mo + m] = sub.force_range[0]
            self.determined[mo : mo + m] = sub.determined[0]


def _given(e: ContactEstimator) -> bool:
    from ._paper_pack import ELASTIC_GIVEN, elastic_kind

    return elastic_kind(e.elastic) == ELASTIC_GIVEN
