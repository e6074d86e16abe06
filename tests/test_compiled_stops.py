"""Joint stops in the compiled ``"paper"`` kernel: the same stop reactions, forces,
force ranges and flags as the NumPy path (scipy's NNLS and HiGHS), on every shipped
design, random chains, postures on, near and beyond the stops, batch and stream."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog, nnls
from test_fused import FINGERS, _assert_same, _fields

import handmodel as hm
from handmodel import modelfile
from handmodel.designs import softhand_hand
from handmodel.estimation import fused
from handmodel.estimation.compiled_stream import CompiledStream

pytest.importorskip("numba")

TOL = 1e-12
SMALL = [(k, fi) for k, fi in FINGERS if fi.n == fi.m and fi.n <= 3]
SMALL_IDS = [k for k, _ in SMALL]


def test_flag_bits_are_the_kernels():
    from handmodel.estimation import _paper_kernel as k

    assert (fused._REDO, fused._FAR, fused._STOP) == (k.REDO, k.FAR, k.STOP)


def _stop_postures(finger: hm.Finger, rng, count: int, tol: float) -> np.ndarray:
    """Postures with coordinates on their lower or upper limits, within ``tol`` of them,
    just beyond, or free (each coordinate drawn independently)."""
    lo = np.where(np.isfinite(finger.lower), finger.lower, -1.0)
    hi = np.where(np.isfinite(finger.upper), finger.upper, 1.0)
    q = rng.uniform(lo, hi, (count, finger.n))
    pick = rng.integers(0, 6, q.shape)
    q = np.where(pick == 0, lo, q)
    q = np.where(pick == 1, hi, q)
    q = np.where(pick == 2, lo + rng.uniform(0, tol, q.shape), q)
    q = np.where(pick == 3, hi - rng.uniform(0, tol, q.shape), q)
    return np.where(pick == 4, lo - rng.uniform(0, 2 * tol, q.shape), q)


def _flags(est: hm.ContactEstimator, q, f, g) -> np.ndarray:
    """The kernel's per-sample flag bits for this estimator."""
    group = fused.FusedGroup([est])
    gs = None if g is None else np.asarray(g, float)
    pk = group.packed(gs)
    out = fused.allocate(len(q), pk)
    group.run(np.ascontiguousarray(q, float), np.asarray(f, float), gs, pk, out)
    return out[10][:, 0]


@pytest.mark.parametrize(("name", "finger"), SMALL, ids=SMALL_IDS)
def test_stops_compiled_equal_numpy(name, finger, rng):
    """Every field of the compiled estimate equals the NumPy path's (flags exactly,
    numbers to 1e-12 of their scale), and the kernel solves most samples at a stop
    itself (the rest are close calls it hands to NumPy)."""
    n = finger.n
    tol = 1e-4
    q = _stop_postures(finger, rng, 150, tol)
    f = rng.uniform(0.0, 8.0, len(q))
    f[::5] = 0.0  # an open hand: no tendon force
    g = (0.3, -2.0, -9.81) if finger.backend.gravity_ok else None
    solved = at_stop = 0
    for field in _fields(n):
        fast = hm.ContactEstimator(finger, field, np.full(n, 0.01), limit_tol=tol)
        slow = hm.ContactEstimator(finger, field, np.full(n, 0.01), limit_tol=tol, kernel="numpy")
        assert fast.kernel == "numba", fast.kernel_reason
        a, b = fast.estimate(q, f, g), slow.estimate(q, f, g)
        _assert_same(a, b)
        fl = _flags(fast, q, f, g)
        at_stop += int(np.sum(np.any(a.at_limit != 0, axis=1) & ((fl & fused._FAR) == 0)))
        solved += int(np.sum((fl & fused._STOP) != 0))
        # the solved rows really are at a stop, with reactions of the stops' signs
        rows = np.flatnonzero(fl & fused._STOP)
        assert np.all(np.any(a.at_limit[rows] != 0, axis=1))
        assert np.all(a.reaction[rows] * a.at_limit[rows] <= 0)
        assert np.all(a.forces[rows] >= 0)
    assert at_stop > 0 and solved >= 0.8 * at_stop, (solved, at_stop)


def test_open_hand_on_its_lower_stops_stays_compiled(rng):
    """The bundled SoftHand resting open on its lower limits: every finger is solved in
    the kernel, batch and stream equal the NumPy path, and no step is redone."""
    he = modelfile.load(softhand_hand.BUNDLED_MODEL).hand_estimator()
    hand = he.hand
    lo = np.concatenate([f.lower for f in hand.fingers.values()])
    N = 60
    q = np.tile(lo, (N, 1))
    q[N // 2 :] += rng.uniform(0, 0.4, (N - N // 2, hand.n)) * (
        rng.random((N - N // 2, hand.n)) < 0.5
    )
    f = rng.uniform(0.0, 3.0, N)
    g = np.array([0.0, 0.0, -9.81])
    stream = CompiledStream(he)
    for name, est in he.estimators.items():
        sl = hand.slices[name]
        slow = hm.ContactEstimator(est.finger, est.elastic, est.transmission, kernel="numpy")
        ref = slow.estimate(q[:, sl], f, g)
        _assert_same(est.estimate(q[:, sl], f, g), ref)
        assert not np.any(_flags(est, q[:, sl], f, g) & fused._REDO)
        est_stream = CompiledStream(est)
        for s in range(N):
            est_stream.step(q[s, sl], f[s], g)
            assert not np.any(est_stream._flag & fused._REDO)
            scale = max(1.0, float(np.abs(ref.forces).max()))
            for fld in ("forces", "reaction", "residual"):
                np.testing.assert_allclose(
                    getattr(est_stream, fld), getattr(ref, fld)[s], rtol=0, atol=TOL * scale
                )
            np.testing.assert_allclose(
                est_stream.force_range, ref.force_range[s], atol=TOL * scale
            )
            np.testing.assert_array_equal(est_stream.determined, ref.determined[s])
            np.testing.assert_array_equal(est_stream.at_limit, ref.at_limit[s])
            assert est_stream.valid[0] == ref.valid[s]
    # the whole hand's stream against its batch
    batch = he.estimate(q, f, g)
    for s in range(N):
        stream.step(q[s], f[s], g)
        for k, name in enumerate(stream.names):
            e = batch[name] if not hasattr(batch, "fingers") else batch.fingers[name]
            assert stream.valid[k] == e.valid[s]


def _random_augmented(rng, n: int):
    """A random triangular map (n, n) [m], stop codes with at least one stop, torques."""
    A = np.triu(rng.normal(0, 0.05, (n, n)))
    A[np.diag_indices(n)] = rng.uniform(0.01, 0.05, n) * rng.choice([-1, 1], n)
    if rng.random() < 0.5:
        A = A.T.copy()
    at = rng.choice(np.array([-1, 0, 1], np.int8), n)
    if not at.any():
        at[rng.integers(n)] = -1
    tau = rng.normal(0, 0.1, n)
    tau[rng.random(n) < 0.2] = 0.0
    return A, at, tau


def _augmented(A, at):
    idx = np.flatnonzero(at)
    C = np.zeros((len(A), len(idx)))
    C[idx, np.arange(len(idx))] = at[idx]
    return np.hstack([A, C])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_nnls_steps_are_scipys(n, rng):
    """The kernel's active-set steps give scipy's NNLS solution, also where the solution
    is not unique (scipy's choice among them), whenever it does not hand back."""
    from handmodel.estimation._stop_kernel import SOLVED, _nnls

    solved = generic = 0
    for _ in range(300):
        A, at, tau = _random_augmented(rng, n)
        M = _augmented(A, at)
        M3 = np.zeros((3, 6))
        M3[:n, : M.shape[1]] = M
        x = np.zeros(6)
        generic += bool(np.all(tau != 0))
        if _nnls(M3, n, M.shape[1], tau, x) != SOLVED:
            continue
        solved += 1
        ref, _ = nnls(M, tau)
        np.testing.assert_allclose(x[: M.shape[1]], ref, rtol=0, atol=TOL * max(1, abs(ref).max()))
    assert solved >= 0.95 * generic  # exactly zero torques are mostly handed back


@pytest.mark.parametrize("n", [1, 2, 3])
def test_force_bounds_by_vertices_are_highs_linear_programmes(n, rng):
    """The least and greatest force over the non-negative solutions, from the basic
    solutions and rays, equal HiGHS's two linear programmes (and their unboundedness)."""
    from handmodel.estimation._stop_kernel import SOLVED, _bounds

    checked = unbounded = 0
    for _ in range(200):
        A, at, _ = _random_augmented(rng, n)
        M = _augmented(A, at)
        x0 = np.abs(rng.normal(size=M.shape[1])) * (rng.random(M.shape[1]) < 0.7)
        b = M @ x0
        M3 = np.zeros((3, 6))
        M3[:n, : M.shape[1]] = M
        lo, hi, unb = np.zeros(3), np.zeros(3), np.zeros(3, bool)
        if _bounds(M3, n, M.shape[1], b, lo, hi, unb) != SOLVED:
            continue
        checked += 1
        for j in range(n):
            c = np.zeros(M.shape[1])
            c[j] = 1.0
            rlo = linprog(c, A_eq=M, b_eq=b, bounds=(0, None), method="highs")
            rhi = linprog(-c, A_eq=M, b_eq=b, bounds=(0, None), method="highs")
            assert rlo.status == 0
            scale = max(1.0, abs(rlo.x).max())
            assert abs(lo[j] - rlo.x[j]) <= TOL * scale
            assert unb[j] == (rhi.status == 3)
            unbounded += bool(unb[j])
            if not unb[j]:
                assert abs(hi[j] - rhi.x[j]) <= TOL * max(scale, abs(rhi.x).max())
            # the given solution lies within the bounds
            assert lo[j] - 1e-12 * scale <= x0[j] <= (np.inf if unb[j] else hi[j] + 1e-12 * scale)
    assert checked >= 180 and unbounded > 0
