"""The stop solver's warm start (``handmodel.estimation._stop_bounds``): the force bounds
from the previous sample's bases, checked by the optimality conditions, equal those of
enumerating every basis (and the NumPy path's) on streams that go on and off the stops,
shuffled, from deliberately wrong records, through the whole kernel on every shipped
design, held joints and random chains, batch and stream."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog
from test_compiled_stops import SMALL, SMALL_IDS, _augmented, _random_augmented
from test_fused import _assert_same, _fields

import handmodel as hm
from handmodel.estimation import fused, stops
from handmodel.estimation.compiled_stream import CompiledStream

pytest.importorskip("numba")

from handmodel.estimation import _stop_bounds as sb
from handmodel.estimation import _stop_kernel as sk

TOL = 1e-12


class _Solver:
    """:func:`~handmodel.estimation._stop_kernel.stop_sample` with its own scratch and a
    warm-start row kept from call to call (``warm=False``: enumeration only)."""

    def __init__(self, warm: bool) -> None:
        self.wf = np.zeros(sk.STOP_F)
        self.wi = np.zeros(sk.STOP_I, np.int64)
        self.row = np.zeros(sb.WARM_W, np.int64)
        if not warm:
            self.row[0] = -1

    def __call__(self, A, at, tau):
        n = len(tau)
        out = [np.zeros(n) for _ in range(5)] + [np.zeros(n, bool)]
        x, react, resid, lo, hi, det = out
        status = sk.stop_sample(
            np.ascontiguousarray(A, float).ravel(), n, np.asarray(tau, float),
            np.asarray(at, np.int8), x, react, resid, lo, hi, det, self.wf, self.wi, self.row,
        )  # fmt: skip
        return status, out


def _same_outputs(a, b) -> None:
    """Forces, reactions, residuals and bounds to 1e-12 of their scale; ``det`` exactly."""
    *nums_a, det_a = a
    *nums_b, det_b = b
    scale = max(1.0, *(float(np.abs(v[np.isfinite(v)]).max(initial=0.0)) for v in nums_b))
    for u, v in zip(nums_a, nums_b):
        np.testing.assert_array_equal(np.isinf(u), np.isinf(v))
        fin = np.isfinite(v)
        np.testing.assert_allclose(u[fin], v[fin], rtol=0, atol=TOL * scale)
    np.testing.assert_array_equal(det_a, det_b)


def _as_numpy(A, at, tau):
    """The NumPy path's answer in the kernel's output order."""
    ref = stops.solve_at_stops(A[None], tau[None], at[None])
    return [
        ref.forces[0], ref.reaction[0], ref.residual[0], ref.lower[0], ref.upper[0],
        ref.determined[0],
    ]  # fmt: skip


def _stream(rng, n: int, count: int):
    """A slowly moving finger at and off its stops: a triangular map drifting, torques
    oscillating through zero, stop codes that change every few tens of samples (free
    samples are not stop samples: one coordinate then stays on its stop)."""
    A, at, _ = _random_augmented(rng, n)
    drift = rng.normal(0, 0.002, A.shape) * (A != 0)
    freq = rng.uniform(0.02, 0.15, n)
    phase = rng.uniform(0, 2 * np.pi, n)
    amp = rng.uniform(0.02, 0.1, n)
    out = []
    for t in range(count):
        if rng.random() < 0.05:
            at = at.copy()
            at[rng.integers(n)] = rng.choice([-1, 0, 1])
            if not at.any():
                at[rng.integers(n)] = -1
        tau = amp * np.sin(freq * t + phase) + 0.01 * np.cos(0.3 * freq * t)
        out.append((A + drift * np.sin(0.05 * t), at.copy(), tau))
    return out


def _warm_hit(A, at, tau, resid, row) -> bool:
    """Whether the warm start alone proves every bound of this sample (from a copy of
    the row as it was before the sample)."""
    n = len(tau)
    if row[0] != 1 or not np.array_equal(row[1 : 1 + n], at):
        return False
    M = _augmented(A, at)
    M3 = np.zeros((3, 6))
    M3[:n, : M.shape[1]] = M
    fit = tau + resid
    b = fit / (float(np.abs(fit).max()) or 1.0)
    lo, hi, unb = np.zeros(3), np.zeros(3), np.zeros(3, np.int64)
    wf, wi = np.zeros(sb.BOUNDS_F), np.zeros(sb.BOUNDS_I, np.int64)
    st = sb.bounds_warm(M3, n, M.shape[1], b, lo, hi, unb, wf, wi, row.copy())
    return st == sb.SOLVED


@pytest.mark.parametrize("order", ["in time", "shuffled"])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_warm_start_equals_enumeration_on_streams(n, order, rng):
    """On a stream going on and off the stops (and the same samples shuffled), the warm
    solver returns what enumerating every basis returns, status and outputs; where only
    it solves (a close call in a basis it did not need), it equals the NumPy path; in
    time order most samples are solved by the warm start alone."""
    samples = _stream(rng, n, 600)
    if order == "shuffled":
        samples = [samples[i] for i in rng.permutation(len(samples))]
    warm, full = _Solver(True), _Solver(False)
    hits = solved = only_warm = 0
    for A, at, tau in samples:
        before = warm.row.copy()
        sw, ow = warm(A, at, tau)
        sf, of = full(A, at, tau)
        if sf == sk.SOLVED:
            assert sw == sk.SOLVED
            _same_outputs(ow, of)
            solved += 1
            hits += _warm_hit(A, at, tau, of[2], before)
        elif sw == sk.SOLVED:  # the enumeration met a close call the warm start skipped
            only_warm += 1
            _same_outputs(ow, _as_numpy(A, at, tau))
    assert solved >= 0.9 * len(samples), solved
    assert only_warm <= 0.02 * len(samples), only_warm
    if order == "in time":
        assert hits >= 0.6 * solved, (hits, solved)


def _bases(nv: int, n: int):
    return [list(c) + [nv] * (3 - n) for c in itertools.combinations(range(nv), n)]


def _row(at, basis) -> np.ndarray:
    """A warm-start row made for codes ``at`` whose every record is ``basis``."""
    row = np.full(sb.WARM_W, -1, np.int64)
    row[0] = 1
    row[1 : 1 + len(at)] = at
    for j in range(3):
        a = 4 + 9 * j
        row[a : a + 3] = row[a + 3 : a + 6] = row[a + 6 : a + 9] = basis
    return row


def _least(M, b, n) -> np.ndarray:
    """Least ``x_j`` (j < n) over ``{x >= 0 : M x = b}`` by HiGHS."""
    lo = np.zeros(n)
    for j in range(n):
        c = np.zeros(M.shape[1])
        c[j] = 1.0
        lo[j] = linprog(c, A_eq=M, b_eq=b, bounds=(0, None), method="highs").x[j]
    return lo


@pytest.mark.parametrize("n", [1, 2, 3])
def test_wrong_warm_start_is_corrected(n, rng):
    """Records that prove nothing (every basis of the augmented map in turn, and
    records made for other stop codes) change no result: the optimality check rejects a
    feasible basis whose vertex does not give some phalanx its least force (checked
    here by HiGHS) and the enumeration runs instead."""
    rejected = 0
    for _ in range(25):
        A, at, tau = _random_augmented(rng, n)
        ref_status, ref = _Solver(False)(A, at, tau)
        if ref_status != sk.SOLVED:
            continue
        M = _augmented(A, at)
        nv = M.shape[1]
        fit = tau + ref[2]
        b = fit / (float(np.abs(fit).max()) or 1.0)
        true_lo = _least(M, b, n)
        other = at.copy()
        other[0] = 1 if at[0] != 1 else -1
        for basis in _bases(nv, n):
            for codes in (at, other):
                solver = _Solver(True)
                solver.row[:] = _row(codes, basis)
                status, out = solver(A, at, tau)
                assert status == sk.SOLVED
                _same_outputs(out, ref)
            # the check alone, on a feasible vertex that is not every least force's
            B = M[:, basis[:n]]
            if abs(np.linalg.det(B)) < 1e-9:
                continue
            v = np.zeros(nv)
            v[basis[:n]] = np.linalg.solve(B, b)
            scale = max(1.0, float(np.abs(v).max()))
            if v.min() < -1e-9 * scale:
                continue
            if np.any(v[:n] > true_lo + 1e-9 * scale):
                M3 = np.zeros((3, 6))
                M3[:n, :nv] = M
                lo, hi, unb = np.zeros(3), np.zeros(3), np.zeros(3, np.int64)
                wf, wi = np.zeros(sb.BOUNDS_F), np.zeros(sb.BOUNDS_I, np.int64)
                row = _row(at, basis)
                assert sb.bounds_warm(M3, n, nv, b, lo, hi, unb, wf, wi, row) == sb.FALLBACK
                rejected += 1
    if n > 1:
        assert rejected > 0


def _trajectory(finger: hm.Finger, rng, count: int) -> np.ndarray:
    """Postures that rest on the stops for runs of samples and leave them: each
    coordinate a sinusoid clipped to its limits (within the stop tolerance)."""
    lo = np.where(np.isfinite(finger.lower), finger.lower, -1.0)
    hi = np.where(np.isfinite(finger.upper), finger.upper, 1.0)
    t = np.arange(count)[:, None]
    s = 0.5 + 0.6 * np.sin(rng.uniform(0.04, 0.1, finger.n) * t + rng.uniform(0, 6, finger.n))
    return lo + (hi - lo) * np.clip(s, 0.0, 1.0)


@pytest.mark.parametrize(("name", "finger"), SMALL, ids=SMALL_IDS)
def test_warm_kernel_on_a_trajectory_equals_numpy(name, finger, rng):
    """A finger moving on and off its stops, through the compiled kernel with warm
    starts (batch, one block carrying its rows; the shuffled samples; one step at a
    time): every field equals the NumPy path's, and the batch equals the enumeration's."""
    n = finger.n
    q = _trajectory(finger, rng, 120)
    f = 3.0 + 3.0 * np.sin(0.07 * np.arange(len(q)))
    g = (0.3, -2.0, -9.81) if finger.backend.gravity_ok else None
    field = _fields(n)[1]
    fast = hm.ContactEstimator(finger, field, np.full(n, 0.01), limit_tol=1e-4)
    slow = hm.ContactEstimator(finger, field, np.full(n, 0.01), limit_tol=1e-4, kernel="numpy")
    ref = slow.estimate(q, f, g)
    assert np.any(ref.at_limit != 0) and np.any(np.all(ref.at_limit == 0, axis=1))
    _assert_same(fast.estimate(q, f, g), ref)
    gs = None if g is None else np.asarray(g, float)
    group = fused.FusedGroup([fast])
    warm_est = group.estimates(q, f, gs)[0]
    group.warm_stops = False
    _assert_same(warm_est, group.estimates(q, f, gs)[0])
    perm = rng.permutation(len(q))
    _assert_same(fast.estimate(q[perm], f[perm], g), slow.estimate(q[perm], f[perm], g))
    stream = CompiledStream(fast)
    for s in range(len(q)):
        stream.step(q[s], f[s], g)
        scale = max(1.0, float(np.abs(ref.forces[s]).max()))
        for fld in ("forces", "reaction", "residual"):
            np.testing.assert_allclose(
                getattr(stream, fld), getattr(ref, fld)[s], rtol=0, atol=TOL * scale
            )
        np.testing.assert_allclose(stream.force_range, ref.force_range[s], atol=TOL * scale)
        np.testing.assert_array_equal(stream.determined, ref.determined[s])
        assert stream.valid[0] == ref.valid[s]


def test_stream_without_warm_starts_is_the_same(rng):
    """``CompiledStream(warm_stops=False)`` (the enumeration at every step) gives the
    warm stream's results."""
    finger = next(fi for _, fi in SMALL if fi.n == 3)
    est = hm.ContactEstimator(finger, None, np.full(3, 0.01), limit_tol=1e-4)
    q = _trajectory(finger, rng, 120)
    f = 2.0 + np.sin(0.1 * np.arange(len(q)))
    a, b = CompiledStream(est), CompiledStream(est, warm_stops=False)
    for s in range(len(q)):
        a.step(q[s], f[s])
        b.step(q[s], f[s])
        for fld in ("forces", "reaction", "residual", "force_range"):
            u, v = getattr(a, fld), getattr(b, fld)
            np.testing.assert_allclose(
                u, v, rtol=0, atol=TOL * max(1.0, np.abs(v[np.isfinite(v)]).max(initial=0))
            )
        np.testing.assert_array_equal(a.determined, b.determined)
