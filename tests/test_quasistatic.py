"""The quasi-static forward model: balance, signs, limits, Newton matrix, failures."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand
from handmodel.sim import Equilibrium, Loads, QuasiStaticSolver

G = (0.0, 0.0, -9.81)


@pytest.fixture(scope="module")
def finger():
    return softhand.finger()


@pytest.fixture(scope="module")
def solver(finger):
    p = softhand.DEFAULTS
    return QuasiStaticSolver(finger, p.ligament(), p.r)


def _balance(finger, q, f, lam, g=G):
    """Independent residual from the core API: r f - E - G - J_r^T lambda [N m]."""
    p = softhand.DEFAULTS
    E = p.ligament().torque(q)
    grav = finger.gravity(q, g)
    A = finger.reduced_jacobian(q)
    return np.asarray(p.r) * f[:, None] - E - grav - np.einsum("nij,nj->ni", A, lam)


def test_equilibrium_residuals_below_1e10(finger, solver, rng):
    N = 60
    lam = rng.uniform(0.0, 0.4, (N, 3))
    f = rng.uniform(5.0, 12.0, N)
    eq = solver.equilibrium(f, Loads.from_contact_forces(finger, lam), g=G)
    assert eq.converged.all() and eq.check().all()
    res = _balance(finger, eq.q, f, lam)
    free = eq.at_limit == 0
    assert np.abs(res[free]).max() < 1e-10
    # where a joint rests on its lower stop, the net force pushes into it
    assert np.all(res[eq.at_limit < 0] <= 1e-10)
    assert np.all(res[eq.at_limit > 0] >= -1e-10)
    assert eq.interior.sum() >= N // 3  # the sample is not all stops


def test_paper_estimator_recovers_normal_forces_exactly(finger, solver, rng):
    N = 40
    lam = rng.uniform(0.0, 0.3, (N, 3))
    f = rng.uniform(6.0, 12.0, N)
    eq = solver.equilibrium(f, Loads.from_contact_forces(finger, lam), g=G)
    keep = eq.converged & eq.interior
    assert keep.sum() >= 10
    p = softhand.DEFAULTS
    est = hm.ContactEstimator(finger, p.ligament(), p.r).estimate(eq.q[keep], f[keep], g=G)
    assert np.abs(est.forces - lam[keep]).max() < 1e-9


def test_wrench_generalised_force_equals_virtual_work(finger):
    """Dead force F at a point and a pure moment M: Q = d(F . p + M theta)/dq, by central
    differences of positions from the core kinematics (no Newton code involved)."""
    solver = QuasiStaticSolver(finger, None, np.zeros(3))
    q = np.array([0.2, 0.35, 0.5])
    k, point = 1, np.array([0.004, 0.001, 0.003])
    F = np.array([0.3, -0.2, -0.7])
    M = 0.004
    base_force = np.zeros((3, 3))
    base_force[k] = F
    moment = np.zeros(3)
    moment[k] = M
    pts = np.array([c.point for c in finger.contacts])
    pts[k] = point
    loads = Loads.create(finger, 0.0, pts, moment, base_force)
    Q = solver.residual(q, 0.0, loads)

    def work(qq):
        p, _ = finger.point_jacobian(qq, k, point)
        theta = np.cumsum(finger.relative_angles(qq))[k]  # absolute angle about the axis
        return F @ p[0] + M * theta

    h = 1e-6
    fd = np.array([(work(q + h * e) - work(q - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(Q, fd, rtol=1e-7, atol=1e-12)


def test_contact_loads_match_the_reduced_jacobian(finger):
    solver = QuasiStaticSolver(finger, None, np.zeros(3))
    q = np.array([0.3, 0.1, 0.6])
    lam = np.array([0.2, 0.5, 0.1])
    Q = solver.residual(q, 0.0, Loads.from_contact_forces(finger, lam))
    np.testing.assert_allclose(Q, -finger.reduced_jacobian(q) @ lam, atol=1e-15)


def test_gravity_term_matches_pinocchio(finger):
    solver = QuasiStaticSolver(finger, None, np.zeros(3))
    q = np.array([[0.1, 0.5, 0.7], [0.6, 0.2, 0.3]])
    g = np.array([[0.0, 0.0, -9.81], [3.0, -1.0, 5.0]])
    np.testing.assert_allclose(solver.residual(q, 0.0, None, g), -finger.gravity(q, g), atol=1e-14)


def test_newton_matrix_matches_central_differences(finger, solver, rng):
    q = rng.uniform(0.1, 0.7, (4, 3))
    f = rng.uniform(4.0, 10.0, 4)
    force = rng.normal(0.0, 0.4, (4, 3, 3))
    loads = Loads.create(finger, force, moment=rng.normal(0, 2e-3, (4, 3)))
    J = solver.jacobian(q, f, loads, G)
    h = 1e-6
    fd = np.empty_like(J)
    for b in range(3):
        e = h * np.eye(3)[b]
        fd[:, :, b] = (
            solver.residual(q + e, f, loads, G) - solver.residual(q - e, f, loads, G)
        ) / (2 * h)
    scale = np.abs(fd).max()
    assert np.abs(J - fd).max() < 1e-5 * scale


def test_free_closure_balances_tendon_and_springs(finger, solver):
    f = np.array([2.0, 4.0, 6.0, 8.0])
    eq = solver.free_closure(f)
    assert eq.converged.all() and eq.interior.all()
    p = softhand.DEFAULTS
    res = np.asarray(p.r) * f[:, None] - p.ligament().torque(eq.q)
    assert np.abs(res).max() < 1e-10
    assert np.all(np.diff(eq.q, axis=0) > 0)  # more tendon force, more flexion


def test_joint_limits_are_respected(finger, solver):
    # no tendon and a push on every phalanx: the finger opens onto its lower stops
    f = np.array([0.0, 50.0])
    lam = np.array([[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]])
    eq = solver.equilibrium(f, Loads.from_contact_forces(finger, lam), q0=[0.4, 0.4, 0.4])
    assert eq.converged.all() and eq.check().all()
    np.testing.assert_array_equal(eq.at_limit[0], [-1, -1, -1])
    np.testing.assert_allclose(eq.q[0], finger.lower)
    assert np.all(eq.reaction[0] > 0)  # the stops push the finger closed
    # a very strong tendon closes the finger onto its upper stops
    np.testing.assert_array_equal(eq.at_limit[1], [1, 1, 1])
    np.testing.assert_allclose(eq.q[1], finger.upper)
    assert np.all(eq.reaction[1] < 0)
    assert np.all((eq.q >= finger.lower) & (eq.q <= finger.upper))


def test_non_convergence_is_reported(finger):
    # a spring force that jumps across zero at q = 0.3: no posture balances the tendon
    def jump(q):
        return 0.01 * np.sign(q - 0.3)

    field = hm.CustomField(jump, 3, jacobian=lambda q: np.zeros((len(q), 3, 3)))
    solver = QuasiStaticSolver(finger, field, np.full(3, 0.001), max_iter=5)
    eq = solver.free_closure(np.array([5.0, 5.0]), q0=[0.2, 0.25, 0.35])
    assert not eq.converged.any()
    assert not eq.check().any()
    # too few iterations is reported as well
    p = softhand.DEFAULTS
    short = QuasiStaticSolver(finger, p.ligament(), p.r, max_iter=1)
    eq = short.free_closure(np.array([4.0, 10.0]))
    assert not eq.converged.any() and np.all(eq.iterations == 1)


def test_single_case_shapes_and_self_check(finger, solver):
    eq = solver.equilibrium(8.0, Loads.from_contact_forces(finger, [0.5, 0.0, 0.3]), g=G)
    assert isinstance(eq, Equilibrium)
    assert eq.q.shape == (3,) and eq.residual.shape == (3,)
    assert eq.check() is True and bool(eq.converged)
    # the demo's posture, found by this solver
    np.testing.assert_allclose(
        np.degrees(finger.relative_angles(eq.q)), [31.94, 41.87, 59.33], atol=5e-3
    )


def test_contact_force_round_trip(finger, rng):
    lam, t, M = rng.normal(size=(3, 5, 3))
    loads = Loads.from_contact_forces(finger, lam, t, M)
    back = loads.on_object(finger)
    for a, b in zip(back, (lam, t, M)):
        np.testing.assert_allclose(a, b, atol=1e-15)


def test_bad_input_raises_library_errors(finger, solver):
    with pytest.raises(hm.InputError, match="force"):
        Loads.create(finger, np.zeros((2, 4, 3)))
    with pytest.raises(hm.InputError, match="loads hold 2 cases"):
        solver.equilibrium(np.ones(3), Loads.zeros(finger, 2))
    with pytest.raises(hm.InputError, match="non-finite"):
        solver.equilibrium(np.nan)
    with pytest.raises(hm.ParameterError, match="moment arms"):
        QuasiStaticSolver(finger, None, [0.01, 0.01])


def test_gravity_of_mass_off_the_phalanges_falls_back_to_pinocchio():
    from handmodel.description import urdf

    text = softhand.finger_urdf(3)
    virt = '<link name="softhand_finger_middle_virtual_link"/>'
    assert virt in text
    heavy = (
        '<link name="softhand_finger_middle_virtual_link"><inertial>'
        '<origin xyz="0.005 0 0" rpy="0 0 0"/><mass value="0.02"/>'
        '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>'
        "</inertial></link>"
    )
    fg = hm.Finger.from_description(urdf.load(text.replace(virt, heavy), from_string=True))
    solver = QuasiStaticSolver(fg, None, np.zeros(3))
    assert not solver._gravity_from_bodies
    q = np.array([[0.2, 0.4, 0.6]])
    np.testing.assert_allclose(solver.residual(q, 0.0, None, G), -fg.gravity(q, G), atol=1e-15)
    springy = QuasiStaticSolver(fg, hm.LinearSpring(0.02, -0.2), np.full(3, 0.005))
    eq = springy.equilibrium(np.array([0.5, 2.0]), None, G)
    assert eq.converged.all() and eq.check().all()
    res = springy.residual(eq.q, [0.5, 2.0], None, G)
    expected = 0.005 * np.array([[0.5], [2.0]]) - 0.02 * (eq.q + 0.2) - fg.gravity(eq.q, G)
    np.testing.assert_allclose(res, expected, atol=1e-15)
    assert np.abs(expected[eq.at_limit == 0]).max() < 1e-10
    assert np.all(expected[eq.at_limit < 0] < 0)  # held open by the stops


def test_hard_random_loads_converge_or_say_so(finger, solver):
    """Follower and dead forces, moments, gravity in any direction, random starts: the
    non-conservative, partly unstable cases need the continuation fallback; whatever is
    reported converged is an equilibrium when rechecked from scratch."""
    rng = np.random.default_rng(3)
    N = 400
    loads = Loads.create(
        finger,
        rng.normal(0, 1.0, (N, 3, 3)),
        rng.uniform(-0.01, 0.02, (N, 3, 3)),
        rng.normal(0, 5e-3, (N, 3)),
        rng.normal(0, 0.5, (N, 3, 3)),
    )
    f = rng.uniform(0, 20, N)
    g = rng.normal(0, 9.81, (N, 3))
    eq = solver.equilibrium(f, loads, g=g, q0=rng.uniform(0, np.pi / 4, (N, 3)))
    assert eq.converged.mean() > 0.9
    np.testing.assert_array_equal(eq.check(), eq.converged)
    ok = eq.converged
    R = solver.residual(eq.q[ok], f[ok], loads.take(np.flatnonzero(ok)), g[ok])
    assert np.abs(np.where(eq.at_limit[ok] == 0, R, 0.0)).max() < 1e-10
    assert np.all(np.where(eq.at_limit[ok] < 0, R, -1.0) <= 1e-12)
    assert np.all(np.where(eq.at_limit[ok] > 0, R, 1.0) >= -1e-12)


def test_the_simulation_modules_export_one_object_each():
    """Loads, the problem types and the solver live in their own modules; the package
    and the solver's module give the same objects."""
    from handmodel import sim
    from handmodel.sim import loads, problem, quasistatic

    assert sim.Loads is loads.Loads is quasistatic.Loads
    assert sim.Equilibrium is problem.Equilibrium is quasistatic.Equilibrium
    assert sim.EquilibriumProblem is problem.EquilibriumProblem
    assert sim.QuasiStaticSolver is quasistatic.QuasiStaticSolver
    assert callable(quasistatic.equilibrium)


def test_the_demo_equilibrium_helper_balances_the_contact_forces(finger):
    """``equilibrium()`` returns a posture where ``r f - E - G = J_r^T lambda``
    (``reduced_jacobian(q) @ lambda``)."""
    from handmodel.sim.quasistatic import equilibrium

    params = softhand.DEFAULTS
    lam = np.array([0.5, 0.0, 0.3])
    g = (0.0, 0.0, -9.81)
    q = equilibrium(finger, params.ligament(), params.r, 8.0, lam, g)
    tau = np.asarray(params.r) * 8.0 - params.ligament().torque(q) - finger.gravity(q, g)
    np.testing.assert_allclose(tau, finger.reduced_jacobian(q) @ lam, atol=1e-10)
