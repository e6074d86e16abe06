"""The fingers' contact posteriors joined by the held object's balance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import urdf
from handmodel.designs import softhand
from handmodel.estimation.held_object import HeldObject, object_rows
from handmodel.estimation.object_posterior import ObjectPosteriorEstimator
from handmodel.estimation.posterior import TorqueNoise
from handmodel.estimation.prior import ContactPrior
from handmodel.exceptions import ParameterError, UnknownNameError
from handmodel.sim.held_contacts import balanced_contacts
from handmodel.sim.mujoco.objects import GRIPPER_URDF
from handmodel.sim.mujoco.record import gripper_fingers

P = softhand.DEFAULTS
PALM_DOWN = np.array([0.0, 0.0, 9.81])
Q = {"left": np.array([0.30, 0.35, 0.40]), "right": np.array([0.35, 0.30, 0.45])}


@pytest.fixture(scope="module")
def estimators():
    fingers = gripper_fingers(urdf.load(GRIPPER_URDF))
    return {k: hm.ContactEstimator(f, P.ligament(), P.r) for k, f in fingers.items()}


def _solve(estimators, grasp, prior, *, balance, noise=1e-7, **kw):
    """The joint posterior on a grasp whose contacts are the prior's candidates: no
    candidate error (``ratio_std = location_std = 0``)."""
    kw = {"ratio_std": 0.0, "location_std": 0.0, **kw}
    est = ObjectPosteriorEstimator(
        estimators,
        HeldObject(grasp.mass, grasp.center),
        priors={k: prior for k in estimators},
        noise={k: TorqueNoise(noise) for k in estimators},
        balance=balance,
        **kw,
    )
    prob = est.build(Q, 1.0, grasp.gravity)
    return est.solve(dataclasses.replace(prob, fingers=grasp.problems))


def _rel(est, true):
    return np.linalg.norm(est - true) / np.linalg.norm(true)


def test_grasp_rows_against_finite_differences_of_the_virtual_work():
    """``B lambda`` paired with a twist ``(v, w)`` of the object is the rate of work of
    the contact forces as the object moves rigidly: d/de sum_k F_k . p_k(e), with
    ``p_k(e) = c + e v + R(e w) (p_k - c)`` (Rodrigues), differentiated numerically."""
    rng = np.random.default_rng(4)
    m = 5
    pts, dirs = rng.normal(0, 0.05, (1, m, 3)), rng.normal(0, 1, (1, m, 3))
    c, lam = rng.normal(0, 0.05, 3), rng.uniform(0.2, 2, m)
    B, b, _ = object_rows(pts, dirs, c[None], np.zeros((1, 3)), None)
    wrench = B[0] @ lam

    def rot(w):
        th = np.linalg.norm(w)
        K = np.cross(np.eye(3), w / th)
        return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K

    def work(e, v, w):
        moved = c + e * v + (rot(e * w) @ (pts[0] - c).T).T
        return np.sum(lam[:, None] * dirs[0] * moved)

    for _ in range(4):
        v, w = rng.normal(size=3), rng.normal(size=3)
        h = 1e-6
        fd = (work(h, v, w) - work(-h, v, w)) / (2 * h)
        assert np.isclose(wrench @ np.concatenate([v, w]), fd, rtol=1e-7, atol=1e-10)
    np.testing.assert_array_equal(b, 0.0)


def test_exact_recovery_when_the_hypotheses_hold(estimators):
    """Contacts at the prior's candidate positions and ratios, forces that balance the
    object exactly, no noise: the forces, their tangential parts and which phalanges
    touch come back, and the balance holds."""
    prior = ContactPrior.uninformative(3, locations=2, ratios=5, friction_range=(0.0, 0.6))
    rng = np.random.default_rng(11)
    done = 0
    for _ in range(6):
        grasp = balanced_contacts(
            estimators, Q, PALM_DOWN, 0.1, rng, touch=0.5, grid=prior, plane_normal=(0, 1, 0)
        )
        assert np.linalg.norm(grasp.balance) < 1e-12
        sol = _solve(estimators, grasp, prior, balance=True, balance_std=(1e-6, 1e-7))
        assert sol.consistent
        np.testing.assert_allclose(sol.forces, grasp.normal, atol=1e-5)
        np.testing.assert_allclose(sol.tangential, grasp.tangential, atol=1e-5)
        np.testing.assert_allclose(sol.balance_residual, 0.0, atol=1e-5)
        np.testing.assert_allclose(sol.probability, grasp.normal > 0, atol=1e-4)
        done += 1
    assert done == 6


def test_the_balance_resolves_fingers_the_torques_cannot(estimators):
    """Every phalanx touches: each finger's 3 torques fit every position and ratio of
    its three contacts exactly, so alone the fingers cannot tell them apart; the
    object's three balance equations pick the true ones. The check fails if the balance
    is dropped (``balance=False``)."""
    prior = ContactPrior.uninformative(3, locations=2, ratios=2, friction_range=(0.3, 0.5))
    rng = np.random.default_rng(5)
    with_b, without = [], []
    for _ in range(4):
        grasp = balanced_contacts(
            estimators, Q, PALM_DOWN, 0.2, rng, touch=1.0, grid=prior, plane_normal=(0, 1, 0)
        )
        kw = {"balance_std": (1e-6, 1e-7), "candidates": 81, "max_explanations": 81**2}
        a = _solve(estimators, grasp, prior, balance=False, **kw)
        b = _solve(estimators, grasp, prior, balance=True, **kw)
        assert not a.consistent  # the fingers alone break the object's balance
        assert b.consistent
        without.append(_rel(a.forces, grasp.normal))
        with_b.append(_rel(b.forces, grasp.normal))
    assert max(with_b) < 1e-4
    assert min(without) > 0.05


def test_without_the_balance_it_is_the_fingers_own_posterior(estimators):
    """``balance=False`` over all the candidates is the per-finger ``auto`` posterior:
    the same contact probabilities (exact sums over the same explanations) and the same
    mean forces up to the draws' Monte Carlo error."""
    rng = np.random.default_rng(2)
    grasp = balanced_contacts(estimators, Q, PALM_DOWN, 0.1, rng, plane_normal=(0, 1, 0))
    est = ObjectPosteriorEstimator(
        estimators, HeldObject(grasp.mass, grasp.center), balance=False, candidates=125
    )
    assert est.candidates == 125
    est.max_explanations = 125**2
    prob = dataclasses.replace(est.build(Q, 1.0, PALM_DOWN), fingers=grasp.problems)
    sol = est.solve(prob)
    assert np.allclose(sol.candidate_mass, 1.0)
    for k, e in estimators.items():
        auto = hm.ContactEstimator(e.finger, P.ligament(), P.r, method="auto", draws=4000)
        ref = auto.solve(grasp.problems[k])
        np.testing.assert_allclose(
            sol.per_finger(sol.probability)[k], ref.details.probability, atol=1e-9
        )
        np.testing.assert_allclose(sol.per_finger()[k], ref.forces, atol=0.05)


def test_wrong_mass_is_flagged(estimators):
    prior = ContactPrior.uninformative(3, locations=2, ratios=3, friction_range=(0.0, 0.6))
    grasp = balanced_contacts(
        estimators, Q, PALM_DOWN, 0.1, np.random.default_rng(3), grid=prior, plane_normal=(0, 1, 0)
    )
    good = _solve(estimators, grasp, prior, balance=True, noise=1e-4)
    heavy = dataclasses.replace(grasp, mass=0.5)
    bad = _solve(estimators, heavy, prior, balance=True, noise=1e-4)
    assert good.consistent and not bad.consistent
    assert np.linalg.norm(bad.balance_residual) > 10 * np.linalg.norm(good.balance_residual)


def test_bad_options(estimators):
    held = HeldObject(0.1, (0.0, 0.0, 0.03))
    with pytest.raises(ParameterError, match="balance_std"):
        ObjectPosteriorEstimator(estimators, held, balance_std=(0.0, 1e-3))
    with pytest.raises(ParameterError, match="balance_std"):
        ObjectPosteriorEstimator(estimators, held, balance_std=(1.0,))
    with pytest.raises(ParameterError, match="ratio_std"):
        ObjectPosteriorEstimator(estimators, held, ratio_std=-0.1)
    with pytest.raises(ParameterError, match="candidates"):
        ObjectPosteriorEstimator(estimators, held, candidates=0)
    with pytest.raises(ParameterError, match="draws"):
        ObjectPosteriorEstimator(estimators, held, draws=3)
    with pytest.raises(UnknownNameError, match="thumb"):
        ObjectPosteriorEstimator(estimators, held, priors={"thumb": None})
    with pytest.raises(ParameterError, match="phalanges"):
        ObjectPosteriorEstimator(estimators, held, priors={"left": ContactPrior.uninformative(2)})
    with pytest.raises(ParameterError, match="TorqueNoise"):
        ObjectPosteriorEstimator(estimators, held, noise={"left": 1e-3})
    with pytest.raises(ParameterError, match="HeldObject"):
        ObjectPosteriorEstimator(estimators, 0.1)
    with pytest.raises(ParameterError, match="mass"):
        balanced_contacts(estimators, Q, PALM_DOWN, -1.0, np.random.default_rng(0))


def test_candidate_error_covariance_against_perturbed_contacts():
    """The balance rows' covariance from ratios and positions off the candidates', by
    Monte Carlo: draw the true ratios ``gamma + e_g`` and positions ``u + e_u``, rebuild
    every contact's direction and point, and take the rows ``B n`` of the perturbed
    grasp (``object_rows`` from scratch) at fixed forces."""
    from handmodel.estimation._object_joint import balance_rows

    rng = np.random.default_rng(8)
    m = 4
    a, seg = rng.normal(0, 0.03, (m, 3)), rng.normal(0, 0.02, (m, 3))
    nrm = rng.normal(size=(m, 3))
    tan = np.cross(nrm, rng.normal(size=(m, 3)))
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    gam, u = rng.uniform(-0.5, 0.5, m), rng.uniform(0.1, 0.9, m)
    n = rng.uniform(0.3, 2.0, m)
    touching = np.array([True, True, False, True])
    c, w = rng.normal(0, 0.02, 3), np.array([0.0, 0.0, 1.0])
    rs, ls = 0.2, 0.1
    B, b, model = balance_rows(
        (a + u[:, None] * seg)[None], (nrm + gam[:, None] * tan)[None], tan[None], seg[None],
        touching[None], n[None], c, w, None, True, rs, ls,
    )  # fmt: skip
    S = 20000
    eg, eu = rng.normal(0, rs, (S, m)), rng.normal(0, ls, (S, m))
    pts = a + (u + eu)[..., None] * seg
    dirs = nrm + (gam + eg)[..., None] * tan
    Bs, _, _ = object_rows(pts, dirs, np.broadcast_to(c, (S, 3)), np.zeros((S, 3)), None)
    rows = np.einsum("srm,m->sr", Bs, n * touching)
    np.testing.assert_allclose(b[0], np.concatenate([-w, np.zeros(3)]))
    np.testing.assert_allclose(rows.mean(axis=0), B[0] @ n, atol=0.02 * np.abs(rows).max())
    emp = np.cov(rows.T)
    scale = np.sqrt(np.outer(np.diag(emp), np.diag(emp)))
    np.testing.assert_allclose(model[0] / scale, emp / scale, atol=0.04)


def test_center_from_contacts_is_exact_on_a_round_object():
    from handmodel.estimation.held_object import center_from_contacts

    rng = np.random.default_rng(6)
    c = np.array([0.01, -0.02, 0.05])
    dirs = rng.normal(size=(4, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pts = c + 0.03 * dirs  # on a 30 mm sphere; normals point inward or out alike
    signs = np.array([1.0, -1.0, 1.0, -1.0])[:, None]
    np.testing.assert_allclose(center_from_contacts(pts, signs * dirs), c, atol=1e-14)
    # a cylinder along y: contacts anywhere along the axis, the centre in their plane
    ang = rng.uniform(0, 2 * np.pi, 3)
    radial = np.stack([np.cos(ang), np.zeros(3), np.sin(ang)], axis=1)
    along = np.array([[0, 0.004, 0], [0, 0.004, 0], [0, 0.004, 0]])
    got = center_from_contacts(c + 0.025 * radial + along, -radial, (0, 1, 0))
    np.testing.assert_allclose(got, c + along[0], atol=1e-14)
    with pytest.raises(ParameterError, match="parallel"):
        center_from_contacts(pts[:2], np.array([[1.0, 0, 0], [1.0, 0, 0]]))
    with pytest.raises(hm.exceptions.InputError, match="zero"):
        center_from_contacts(pts[:2], np.zeros((2, 3)))
