"""The bundled SoftHand-like hand (urdf/softhand_hand.urdf + .toml): generated from code,
laid out as the published hand, its projections equal to Pinocchio's full model and to
finite differences, and its contact forces recovered exactly where H1*/H2* hold.

Every test here runs in a user's clone (no ../shared); the one comparison with the
published URDF skips without it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import HANDS, ROOT, requires_hands

import handmodel as hm
from handmodel import modelfile
from handmodel.designs import softhand_hand
from handmodel.estimation.hand import HandEstimator
from handmodel.sim.quasistatic import equilibrium

URDF = ROOT / "urdf" / "softhand_hand.urdf"
TOML = ROOT / "urdf" / "softhand_hand.toml"
FINGERS = ("thumb", "index", "middle", "ring", "little")
G = np.array([0.0, 0.0, -9.81])


@pytest.fixture(scope="module")
def model():
    return modelfile.load(TOML)


@pytest.fixture(scope="module")
def hand(model):
    return model.hand()


def _rpy(r, p, y):
    """URDF rpy, written out: Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def test_bundled_files_are_the_generators_output(tmp_path):
    assert URDF.read_text() == softhand_hand.hand_urdf()
    assert TOML.read_text() == softhand_hand.model_file_text()
    paths = softhand_hand.write_hand(tmp_path)
    assert [p.read_text() for p in paths] == [URDF.read_text(), TOML.read_text()]
    assert hm.designs.softhand_hand is softhand_hand
    from handmodel._data import bundled

    assert bundled("softhand_hand.toml").read_text() == TOML.read_text()


def test_five_fingers_one_synergy(hand):
    assert tuple(hand.fingers) == FINGERS
    assert [hand[k].m for k in FINGERS] == [2, 3, 3, 3, 3]
    assert hand.n == 14 and hand.locked == {"softhand_hand_synergy_joint": 0.0}
    assert hand.synergy_joints == ("softhand_hand_synergy_joint",)
    ratios = hand.synergy_ratios()
    for k in FINGERS:
        np.testing.assert_allclose(
            ratios[k], softhand_hand.SYNERGY_RATIOS[k], rtol=1e-8
        )  # 9 digits
        f = hand[k]
        assert f.planar_reason == ""  # compiled, checked against Pinocchio when built
        # rolling joints: both halves of each joint turn by the coordinate
        S = f.coupling.S
        assert np.count_nonzero(S) == 2 * f.n and set(S[S != 0]) == {1.0}


def test_masses_are_abs_boxes(hand):
    rho, d = softhand_hand.DENSITY, hm.softhand.DEFAULTS
    w, t = 0.016, 0.014
    for k in FINGERS:
        f = hand[k]
        want = [rho * (d.L + d.D) * w * t] * (f.m - 1) + [rho * (d.L + d.D / 2) * w * t]
        np.testing.assert_allclose(f.masses, want, rtol=1e-8)
    palm = hand.model.inertias[0]  # the universe holds the fixed palm's inertia
    _, (sx, sy, sz) = softhand_hand.PALM_BOX
    assert palm.mass == pytest.approx(rho * sx * sy * sz, rel=1e-9)


def test_finger_bases_are_the_published_frames(hand):
    """Each finger's first joint sits where the published hand's first flexion joint
    does (numbers of MOUNTS, composed here with a written-out rpy)."""
    data = hand.model.createData()
    pin.forwardKinematics(hand.model, data, hand.full_configuration(np.zeros(hand.n)))
    for k in FINGERS:
        xyz, rpy, off, off_rpy = (np.asarray(v) for v in softhand_hand.MOUNTS[k])
        R = _rpy(*rpy) @ _rpy(*off_rpy)
        p = xyz + _rpy(*rpy) @ off
        jid = hand.model.getJointId(f"softhand_hand_{k}_proximal_joint")
        # the file prints 12 significant digits
        np.testing.assert_allclose(data.oMi[jid].translation, p, atol=1e-12)
        np.testing.assert_allclose(data.oMi[jid].rotation, R, atol=1e-10)


@requires_hands()
def test_finger_bases_match_the_published_urdf(hand):
    """Against the published file itself: its inner-joint frames at zero posture equal
    ours (positions to the printed 1e-9 m, rotations to its 1e-6 rounded angles)."""
    pub = hm.Hand.from_urdf(
        HANDS / "soft_hand_description" / "soft_hand.urdf", package_dirs=[str(HANDS)]
    )
    data, pdata = hand.model.createData(), pub.model.createData()
    pin.forwardKinematics(hand.model, data, hand.full_configuration(np.zeros(hand.n)))
    pin.forwardKinematics(pub.model, pdata, pub.full_configuration(np.zeros(pub.n)))
    palm = pub.model.frames[pub.model.getFrameId("soft_hand_palm_link")].placement
    for k in FINGERS:
        ours = data.oMi[hand.model.getJointId(f"softhand_hand_{k}_proximal_joint")]
        theirs = palm.actInv(pdata.oMi[pub.model.getJointId(f"soft_hand_{k}_inner_joint")])
        np.testing.assert_allclose(ours.translation, theirs.translation, atol=1e-9)
        np.testing.assert_allclose(ours.rotation, theirs.rotation, atol=1e-5)


def _pinocchio_reference(hand, k, q):
    """``J_full S`` (normal rows at the contacts) and ``S^T g_full`` from Pinocchio's
    full model, one sample: the independent route."""
    f = hand[k]
    model = hand.model.copy()
    model.gravity = pin.Motion(np.r_[G, 0, 0, 0])
    data = model.createData()
    qf = hand.full_configuration(q)
    pin.computeJointJacobians(model, data, qf)
    pin.updateFramePlacements(model, data)
    S = hand.coupling.S[:, hand.slices[k]]
    rows = []
    for link, c in zip(f.phalanges, f.contacts):
        oMf = data.oMf[model.getFrameId(link)]
        jid = model.frames[model.getFrameId(link)].parentJoint
        J6 = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)
        p = oMf.act(np.asarray(c.point))
        Jv = J6[:3] - pin.skew(p - data.oMi[jid].translation) @ J6[3:]
        rows.append((oMf.rotation @ np.asarray(c.direction)) @ Jv @ S)
    g_full = pin.computeGeneralizedGravity(model, data, qf)
    return np.array(rows).T, S.T @ g_full


def test_projections_equal_pinocchio_full_model(hand, rng):
    for _ in range(3):
        q = rng.uniform(0, np.pi / 4, hand.n)
        A, Gr = hand.reduced_jacobians(q), hand.gravity(q, G)
        for k in FINGERS:
            J_ref, g_ref = _pinocchio_reference(hand, k, q)
            np.testing.assert_allclose(A[k], J_ref, atol=1e-14)
            np.testing.assert_allclose(Gr[k], g_ref, atol=1e-14)


def test_projections_equal_finite_differences(hand, rng):
    """``J_r^T[i, j] = d (n_j . p_j) / d q_i`` (direction held) and ``g = dV/dq`` with V
    Pinocchio's potential energy, by central differences."""
    model = hand.model.copy()
    model.gravity = pin.Motion(np.r_[G, 0, 0, 0])
    data = model.createData()
    q = rng.uniform(0.1, 0.6, hand.n)
    h = 1e-6

    def points(qq):
        pin.framesForwardKinematics(model, data, hand.full_configuration(qq))
        out = {}
        for k in FINGERS:
            f = hand[k]
            out[k] = [
                (data.oMf[model.getFrameId(link)].act(np.asarray(c.point)),
                 data.oMf[model.getFrameId(link)].rotation @ np.asarray(c.direction))
                for link, c in zip(f.phalanges, f.contacts)
            ]  # fmt: skip
        return out

    def energy(qq):
        return pin.computePotentialEnergy(model, data, hand.full_configuration(qq))

    at = points(q)
    A, Gr = hand.reduced_jacobians(q), hand.gravity(q, G)
    for k in FINGERS:
        fd = np.zeros_like(A[k])
        gd = np.zeros(hand[k].n)
        for i, col in enumerate(range(hand.n)[hand.slices[k]]):
            e = np.zeros(hand.n)
            e[col] = h
            plus, minus = points(q + e)[k], points(q - e)[k]
            for j, (_, n) in enumerate(at[k]):
                fd[i, j] = n @ (plus[j][0] - minus[j][0]) / (2 * h)
            gd[i] = (energy(q + e) - energy(q - e)) / (2 * h)
        np.testing.assert_allclose(A[k], fd, atol=1e-9)
        np.testing.assert_allclose(Gr[k], gd, atol=1e-9)


def test_estimate_is_exact_on_quasi_static_equilibria(model, hand, rng):
    """The bundled model file's ligaments and moment arms, one tendon force for all
    fingers, normal forces at the midpoints: the solver finds each finger's posture,
    the hand estimator returns the forces."""
    f = 8.0
    est = model.hand_estimator(hand=hand)
    lam = {k: rng.uniform(0.1, 0.5, hand[k].m) for k in FINGERS}
    q = {
        k: equilibrium(hand[k], e.elastic, e.transmission, f, lam[k], G)
        for k, e in est.estimators.items()
    }
    for method in ("paper", "nnls"):
        res = model.hand_estimator(method, hand=hand).estimate(q, f, G)
        for k in FINGERS:
            np.testing.assert_allclose(res[k].forces, lam[k], rtol=1e-8)
            assert res[k].valid
    # one hand vector gives the same as {finger: q}
    np.testing.assert_allclose(est.estimate(hand.join_q(q), f, G).forces, res.forces, atol=1e-12)


def test_estimate_is_exact_for_forces_solved_in_the_balance(hand, rng):
    """Any posture: springs chosen so that ``r f - E - G = J_r^T lambda`` for known
    forces (the balance solved for the spring), the estimate returns lambda."""
    q = rng.uniform(0.1, 0.7, hand.n)
    tr = hand.transmission(0.004)
    lam = {k: rng.uniform(0.2, 2.0, hand[k].m) for k in FINGERS}
    A, Gr, qs = hand.reduced_jacobians(q), hand.gravity(q, G), hand.split_q(q)
    need = {k: A[k] @ lam[k] + Gr[k] for k in FINGERS}
    f = 2.0 * max(np.max(need[k] / tr[k].r) for k in FINGERS)
    springs = {k: hm.LinearSpring((tr[k].r * f - need[k]) / qs[k]) for k in FINGERS}
    est = HandEstimator(hand, springs, tr).estimate(q, f, G)
    for k in FINGERS:
        np.testing.assert_allclose(est[k].forces, lam[k], rtol=1e-9)


def test_model_file_terms_run_over_the_hand_coordinates(model, hand):
    est = model.hand_estimator(hand=hand)
    d = hm.softhand.DEFAULTS
    for k, e in est.estimators.items():
        m = hand[k].n
        np.testing.assert_array_equal(e.elastic.k, d.k[:m])
        np.testing.assert_array_equal(e.transmission.r, d.r[:m])


def test_hand_model_file_terms_of_the_wrong_size_are_named(tmp_path):
    text = TOML.read_text().replace("r = [", "r = [0.001, ", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('urdf = "softhand_hand.urdf"', f'urdf = "{URDF}"'))
    with pytest.raises(hm.ModelFileError, match=r"\[transmission\] r has 15 values.*14"):
        modelfile.load(bad).hand_estimator()


def test_generator_rejects_bad_input():
    with pytest.raises(hm.ParameterError, match="L must be > 0"):
        softhand_hand.hand_urdf(L=0.0)
    with pytest.raises(hm.ParameterError, match="synergy needs 3 ratios"):
        hm.designs.planar_finger_urdf([0.01] * 3, synergy=("s", (1.0,)))
    with pytest.raises(hm.ParameterError, match="cannot also mimic the synergy"):
        hm.designs.planar_finger_urdf(
            [0.01, 0.01], couplings=[None, (0, 1.0, 0.0)], synergy=("s", (1.0, 1.0))
        )


def test_readme_whole_hand_section_runs_verbatim_outside_the_checkout(tmp_path, monkeypatch):
    """The README's first code block under "Bring your own hand", run as written from a
    folder with nothing beside it (no ../shared)."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Bring your own hand") :]
    block = section[section.index("```python\n") + 10 :]
    block = block[: block.index("```")]
    assert "softhand_hand.BUNDLED_URDF" in block and "../shared" not in block
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md (Bring your own hand)", "exec"), {})
