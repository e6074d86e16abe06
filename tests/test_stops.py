"""Joint stops: a sample with a coordinate on its stop is flagged, re-solved with the
stop reaction as an unknown, and valid only where the torques fix every force."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel import designs
from handmodel.estimation import stops
from handmodel.estimation.streaming import StreamingEstimator
from handmodel.sim import Loads, QuasiStaticSolver

G = (0.0, 0.0, -9.81)
TRUE = np.array([0.6, 0.3])


@pytest.fixture(scope="module")
def openhand() -> hm.Finger:
    return hm.Finger.from_urdf(designs.URDF_DIR / "openhand_finger.urdf")


def _case(finger, k, r, f):
    """The quasi-static equilibrium under the true forces, and the estimator."""
    el = hm.LinearSpring(k)
    eq = QuasiStaticSolver(finger, el, r).equilibrium(
        f, Loads.from_contact_forces(finger, normal=TRUE), g=G
    )
    assert eq.converged and eq.check()
    return eq, hm.ContactEstimator(finger, el, r)


def test_distal_on_its_stop_is_flagged_not_valid(openhand):
    """The issue's case: the distal joint rests on its upper stop. Eq. (19) without the
    stop's reaction returns a wrong answer that looks fine; now the sample is flagged,
    neither force is determined, and the bounds hold the truth."""
    eq, est = _case(openhand, [0.2, 0.2], [0.01, 0.015], 22.0)
    assert eq.at_limit.tolist() == [0, 1]
    assert eq.reaction[1] < 0  # the stop holds the finger back
    p = est.build(eq.q, 22.0, G)
    old = np.linalg.solve(p.A[0], p.tau[0])  # what the plain paper estimate gives
    assert np.all(old > 0) and np.abs(old - TRUE).max() > 0.4  # [0.113, 0.909] N
    res = est.estimate(eq.q, 22.0, G)
    assert res.at_limit.tolist() == [0, 1]
    assert not res.valid
    assert res.determined.tolist() == [False, False]
    lo, hi = res.force_range[:, 0], res.force_range[:, 1]
    assert np.all(lo <= TRUE + 1e-9) and np.all(TRUE <= hi + 1e-9)
    # the reported solution explains the torques with an admissible reaction
    assert res.reaction[0] == 0 and res.reaction[1] <= 0
    np.testing.assert_allclose(res.residual, 0.0, atol=1e-12)
    np.testing.assert_allclose(p.A[0] @ res.forces - res.reaction, p.tau[0], atol=1e-12)


def test_proximal_on_its_stop_distal_force_recovered(openhand):
    """Proximal joint on its upper stop: the distal joint's balance alone fixes the
    distal force (recovered exactly); the proximal force lies in [0, its bound], the
    bound derived independently from the proximal balance with a zero reaction."""
    eq, est = _case(openhand, [0.1, 0.1], [0.012, 0.008], 20.0)
    assert eq.at_limit.tolist() == [1, 0]
    res = est.estimate(eq.q, 20.0, G)
    assert res.at_limit.tolist() == [1, 0]
    assert res.determined.tolist() == [False, True]
    assert not res.valid
    assert res.forces[1] == pytest.approx(TRUE[1], abs=1e-9)
    np.testing.assert_allclose(res.force_range[1], [TRUE[1], TRUE[1]], atol=1e-9)
    A, tau = est.build(eq.q, 20.0, G).A[0], est.build(eq.q, 20.0, G).tau[0]
    bound = (tau[0] - A[0, 1] * TRUE[1]) / A[0, 0]  # reaction <= 0 on an upper stop
    np.testing.assert_allclose(res.force_range[0], [0.0, bound], atol=1e-8)
    assert 0.0 <= TRUE[0] <= bound
    # the true forces and the solver's reaction are one of the solutions
    np.testing.assert_allclose(A @ TRUE - eq.reaction, tau, atol=1e-10)


def test_free_samples_unchanged(openhand):
    """Off the stops nothing changes: exact recovery, determined, zero reaction."""
    eq, est = _case(openhand, [0.3, 0.3], [0.01, 0.008], 8.0)
    assert not eq.at_limit.any()
    res = est.estimate(eq.q, 8.0, G)
    np.testing.assert_allclose(res.forces, TRUE, atol=1e-9)
    assert res.valid and res.determined.all() and not res.at_limit.any()
    np.testing.assert_array_equal(res.reaction, 0.0)
    np.testing.assert_allclose(res.force_range[:, 0], res.forces)


def test_batch_mixes_free_and_stop_samples(openhand):
    el, r = hm.LinearSpring([0.1, 0.1]), [0.012, 0.008]
    f = np.array([8.0, 20.0, 10.0])
    eq = QuasiStaticSolver(openhand, el, r).equilibrium(
        f, Loads.from_contact_forces(openhand, normal=TRUE), g=G
    )
    assert eq.at_limit.any(axis=1).tolist() == [False, True, False]
    for method in ("paper", "nnls"):
        res = hm.ContactEstimator(openhand, el, r, method=method).estimate(eq.q, f, G)
        assert res.valid.tolist() == [True, False, True]
        np.testing.assert_allclose(res.forces[[0, 2]], [TRUE, TRUE], atol=1e-9)
        assert res.forces[1, 1] == pytest.approx(TRUE[1], abs=1e-9)
        # the streaming path agrees sample by sample
        stream = StreamingEstimator(hm.ContactEstimator(openhand, el, r, method=method))
        for s in range(3):
            np.testing.assert_allclose(stream.update(eq.q[s], f[s], G), res.forces[s], atol=1e-9)
            assert stream.valid() == bool(res.valid[s])
            np.testing.assert_array_equal(stream.at_limit(), res.at_limit[s])


def test_other_methods_at_a_stop_are_not_valid(openhand):
    eq, _ = _case(openhand, [0.1, 0.1], [0.012, 0.008], 20.0)
    el, r = hm.LinearSpring([0.1, 0.1]), [0.012, 0.008]
    for method, opts in (("pinv", {}), ("friction_cone", {"friction": 0.5})):
        res = hm.ContactEstimator(openhand, el, r, method=method, **opts).estimate(eq.q, 20.0, G)
        assert res.at_limit.tolist() == [1, 0]
        assert not res.valid and not res.determined.any()


def test_limit_tolerance(openhand):
    """A posture 1 mrad off the stop is free by default and at the stop with
    limit_tol = 2 mrad; a bad tolerance is refused."""
    q = np.array([openhand.upper[0] - 1e-3, 0.5])
    el, r = hm.LinearSpring([0.1, 0.1]), [0.012, 0.008]
    assert not hm.ContactEstimator(openhand, el, r).estimate(q, 5.0).at_limit.any()
    near = hm.ContactEstimator(openhand, el, r, limit_tol=2e-3).estimate(q, 5.0)
    assert near.at_limit.tolist() == [1, 0]
    with pytest.raises(hm.ParameterError, match="limit_tol"):
        hm.ContactEstimator(openhand, el, r, limit_tol=-1.0)


def test_bounds_pinned_by_signs_are_determined():
    """Independent small case: a lower stop whose reaction can only push up. With
    A = [[1, 1], [0, 1]] and tau = (0.5, 0.5), coordinate 0 on its lower stop:
    lambda_1 = 0.5 from row 1, then lambda_0 - rho = 0 with both >= 0 leaves
    lambda_0 in [0, inf): undetermined, no upper bound. With coordinate 1 on its lower
    stop instead, row 0 fixes
    lambda_0 + lambda_1 = 0.5 and lambda_1 - rho = 0.5 gives lambda_1 in [0.5, 0.5]:
    pinned by the signs alone."""
    A = np.array([[[1.0, 1.0], [0.0, 1.0]]])
    tau = np.array([[0.5, 0.5]])
    st = stops.solve_at_stops(A, tau, np.array([[-1, 0]], np.int8))
    assert st.determined.tolist() == [[False, True]]
    assert st.upper[0, 0] == np.inf and st.forces[0, 1] == pytest.approx(0.5)
    st = stops.solve_at_stops(A, tau, np.array([[0, -1]], np.int8))
    assert st.determined.tolist() == [[True, True]]
    np.testing.assert_allclose(st.forces[0], [0.0, 0.5], atol=1e-12)
    assert st.reaction[0, 1] == pytest.approx(0.0, abs=1e-12)
