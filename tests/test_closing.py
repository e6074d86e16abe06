"""The closing side: default contact normals on the side each finger closes toward.

Every squeeze here is a quasi-static balance built independently of the library's
contact map: the torques ``tau = sum_k lambda_k n_k . dp_k/dq`` come from the test's own
planar kinematics (generated finger) or from central differences of the contact points
(third-party files), with the pushing side fixed by the geometry of the grasp (the side
the finger moves into, the other pad, the palm). The springs are set so that
``r f - E(q) = tau``; the estimator must return ``lambda``, not 0 N with ``valid=True``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import urdf as _urdf
from handmodel.exceptions import ParameterError, UnknownNameError
from handmodel.model.closing import Closing, decide, facing_vote, limit_vote

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "hands" / "third_party"
LENGTHS = (0.04, 0.03, 0.02)  # [m]


def _needs(folder: str) -> Path:
    path = SHARED / folder
    if not path.is_dir():
        pytest.skip(f"needs ../shared/hands/third_party/{folder} (absent)")
    return path


def _finger_urdf(lower: float, upper: float) -> str:
    """Three pin joints about z, phalanges along x, boxes as geometry."""
    links, joints, parent, x = ['<link name="base"/>'], [], "base", 0.0
    for i, L in enumerate(LENGTHS):
        links.append(
            f'<link name="p{i}"><visual><origin xyz="{L / 2} 0 0"/><geometry>'
            f'<box size="{L} 0.01 0.01"/></geometry></visual><inertial><mass value="0.01"/>'
            '<inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'
            "</link>"
        )
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="p{i}"/>'
            f'<origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint>'
        )
        parent, x = f"p{i}", L
    tip = (
        f'<link name="tip"/><joint name="tip_joint" type="fixed"><parent link="p2"/>'
        f'<child link="tip"/><origin xyz="{LENGTHS[-1]} 0 0"/></joint>'
    )
    return f'<robot name="g">{"".join(links)}{"".join(joints)}{tip}</robot>'


def _planar_tau(q, lam, side: float) -> np.ndarray:
    """Generalised forces of normal forces at the midpoints, pushing toward the side the
    finger moves into when its angles change by ``side`` (the test's own kinematics)."""
    theta = np.cumsum(q)
    joints, mids, normals = [np.zeros(2)], [], []
    for L, t in zip(LENGTHS, theta):
        u = np.array([np.cos(t), np.sin(t)])
        mids.append(joints[-1] + 0.5 * L * u)
        normals.append(side * np.array([-u[1], u[0]]))  # side * (z x u)
        joints.append(joints[-1] + L * u)
    tau = np.zeros(3)
    for k in range(3):
        for i in range(k + 1):
            r = mids[k] - joints[i]
            tau[i] += lam[k] * normals[k] @ np.array([-r[1], r[0]])  # n . (z x r)
    return tau


def _recover(finger, q, tau):
    """The paper's estimate where ``r f - E(q) = tau`` (no gravity)."""
    n = finger.n
    spring = hm.LinearSpring([1.0] * n, np.asarray(q) + tau)  # E = -tau
    est = hm.ContactEstimator(finger, spring, [0.01] * n)
    return est.estimate(q, f=0.0)


def _fd_tau(finger, q, lam, h=1e-6) -> np.ndarray:
    """``sum_k lambda_k n_k . dp_k/dq`` by central differences of the contact points."""
    q = np.asarray(q, float)
    n_dir = finger.contact_directions(q)
    tau = np.zeros(finger.n)
    for i in range(finger.n):
        dq = np.zeros(finger.n)
        dq[i] = h
        dp = (finger.contact_points(q + dq) - finger.contact_points(q - dq)) / (2 * h)
        tau[i] = np.sum(lam * np.einsum("kj,kj->k", n_dir, dp))
    return tau


# ---------------------------------------------------------------------- the rules
def test_limit_vote_reads_the_asymmetry_of_the_ranges():
    assert limit_vote([0.0, 0.0], [2.4, 0.8]) == 1
    assert limit_vote([-1.5], [0.0]) == -1
    assert limit_vote([-0.7], [0.7]) == 0  # symmetric: undecided
    assert limit_vote([-np.inf], [np.inf]) == 0
    assert limit_vote([-0.75], [0.7]) == 0  # off centre by 3 % of the range only


def test_facing_vote_and_the_order_of_the_rules():
    pts = np.array([[0.0, -0.05, 0.0]])
    assert facing_vote(pts, np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.05, 0.0]])) == 1
    assert facing_vote(pts, np.array([[0.0, -1.0, 0.0]]), np.array([[0.0, 0.05, 0.0]])) == -1
    assert facing_vote(pts, np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.05, 0.0]])) == 0
    lo, hi = [-1.5], [0.0]
    assert decide(None, lo, hi) == Closing(-1, "limits")
    assert decide(None, lo, hi, synergy=1) == Closing(1, "synergy")
    assert decide(Closing(1, "given"), lo, hi, synergy=-1) == Closing(1, "given")
    assert decide(None, [-1.0], [1.0], facing=-1) == Closing(-1, "facing")
    assert decide(None, [-1.0], [1.0]) == Closing(1, "default")


@pytest.mark.parametrize("bad", [0, 2, 0.5, "left", True, None])
def test_closing_must_be_plus_or_minus_one(tmp_path, bad):
    path = tmp_path / "f.urdf"
    path.write_text(_finger_urdf(-1.5, 0.0))
    if bad is None:
        assert hm.Finger.from_urdf(path, closing=bad).closing.source == "limits"
        return
    with pytest.raises(ParameterError, match="closing must be \\+1"):
        hm.Finger.from_urdf(path, closing=bad)


# ---------------------------------------------------------------------- generated finger
def test_a_finger_closing_toward_negative_angles_recovers_a_real_squeeze(tmp_path):
    path = tmp_path / "negative.urdf"
    path.write_text(_finger_urdf(-1.5, 0.0))
    finger = hm.Finger.from_urdf(path)
    assert finger.closing == Closing(-1, "limits")
    q = np.array([-0.4, -0.5, -0.3])
    lam = np.array([0.5, 0.0, 0.3])  # [N]
    tau = _planar_tau(q, lam, side=-1.0)
    res = _recover(finger, q, tau)
    assert res.valid
    np.testing.assert_allclose(res.forces, lam, atol=1e-9)
    # the normals are the side the finger moves into: -(z x u)
    theta = np.cumsum(q)
    expected = np.stack([np.sin(theta), -np.cos(theta), 0 * theta], axis=1)
    np.testing.assert_allclose(finger.contact_directions(q), expected, atol=1e-12)
    # the old default (+1) reads the squeeze as a pull: no force at all
    wrong = _recover(hm.Finger.from_urdf(path, closing=+1), q, tau)
    assert hm.Finger.from_urdf(path, closing=+1).closing == Closing(1, "given")
    np.testing.assert_allclose(wrong.forces, 0.0, atol=1e-12)


def test_a_positive_closing_finger_keeps_its_normals(tmp_path):
    path = tmp_path / "positive.urdf"
    path.write_text(_finger_urdf(0.0, 1.5))
    finger = hm.Finger.from_urdf(path)
    assert finger.closing == Closing(1, "limits")
    q = np.array([0.3, 0.6, 0.2])
    lam = np.array([0.2, 0.4, 0.1])
    res = _recover(finger, q, _planar_tau(q, lam, side=1.0))
    np.testing.assert_allclose(res.forces, lam, atol=1e-9)


def test_the_closing_side_is_shown_by_info(tmp_path, capsys):
    from handmodel.cli import main

    path = tmp_path / "negative.urdf"
    path.write_text(_finger_urdf(-1.5, 0.0))
    assert main(["info", str(path)]) == 0
    assert "closes toward negative angles (closing -1 (limits)" in capsys.readouterr().out


def test_a_model_file_sets_the_closing_side(tmp_path):
    from handmodel import modelfile

    (tmp_path / "f.urdf").write_text(_finger_urdf(-1.0, 1.0))
    (tmp_path / "f.toml").write_text('[model]\nurdf = "f.urdf"\nclosing = -1\n')
    assert modelfile.load(tmp_path / "f.toml").finger().closing == Closing(-1, "given")
    (tmp_path / "g.toml").write_text('[model]\nurdf = "f.urdf"\n')
    assert modelfile.load(tmp_path / "g.toml").finger().closing == Closing(1, "default")


# ---------------------------------------------------------------------- third-party files
def test_robotiq_2f140_pads_push_toward_each_other_and_a_squeeze_is_recovered():
    folder = _needs("robotiq_2f140")
    robot = _urdf.load(folder / "robotiq_arg2f_140.urdf", [str(folder)])
    chains = {
        "left_inner_finger": ["finger_joint", "left_inner_finger_joint"],
        "right_inner_finger": ["right_outer_knuckle_joint", "right_inner_finger_joint"],
    }
    for pad, chain in chains.items():
        finger = hm.Finger.from_description(robot, chain=chain, phalanges=[pad], name=pad)
        for q in ([0.2], [0.5]):
            p, n = finger.contact_points(q)[0], finger.contact_directions(q)[0]
            assert p[1] * n[1] < 0, pad  # toward the other pad, across y = 0
            lam = np.array([2.0])
            res = _recover(finger, q, _fd_tau(finger, q, lam))
            assert res.valid
            np.testing.assert_allclose(res.forces, lam, rtol=1e-6)


def test_bh280_fingers_close_toward_the_palm_and_a_squeeze_is_recovered():
    from handmodel.description.geometry import geometry_points

    folder = _needs("barrett_bh280")
    robot = _urdf.load(folder / "bh280.urdf", [str(folder)])
    tips = {}
    for label in ("bh_finger_33_link", "bh_finger_13_link", "bh_finger_23_link"):
        pts = geometry_points(robot, label)
        tips[label] = pts[np.argmax(np.linalg.norm(pts[:, :2], axis=1))]
    hand = hm.Hand.from_description(robot, tips=tips[next(iter(tips))].tolist())
    distal = {k: [f.phalanges[-1]] for k, f in hand.fingers.items()}
    pads = hm.Hand.from_description(
        robot, tips=tips["bh_finger_33_link"].tolist(), phalanges=distal
    )
    for name, finger in hand.fingers.items():
        assert finger.closing == Closing(1, "limits"), name
        # straight out at zero: the normals face +z, the side the palm faces
        assert np.all(finger.contact_directions(np.zeros(finger.n))[:, 2] > 0.8), name
        one = pads.fingers[name]  # one coordinate, one phalanx: the torque fixes it
        for q in ([0.4], [1.0]):
            lam = np.array([1.5])
            res = _recover(one, q, _fd_tau(one, q, lam))
            assert res.valid, name
            np.testing.assert_allclose(res.forces, lam, rtol=1e-6)


def test_a_hand_takes_closing_per_finger():
    folder = _needs("barrett_bh280")
    path = folder / "bh280.urdf"
    hand = hm.Hand.from_urdf(path, tips=(-0.045, 0.0, 0.0), closing={"finger_3": -1})
    assert hand.fingers["finger_3"].closing == Closing(-1, "given")
    assert hand.fingers["finger_1"].closing == Closing(1, "limits")
    n0 = hand.fingers["finger_3"].contact_directions([0.0])
    assert np.all(n0[:, 2] < -0.99)
    with pytest.raises(UnknownNameError, match="finger 'thumb'"):
        hm.Hand.from_urdf(path, tips=(-0.045, 0.0, 0.0), closing={"thumb": 1})
    with pytest.raises(ParameterError, match="closing\\['finger_1'\\]"):
        hm.Hand.from_urdf(path, tips=(-0.045, 0.0, 0.0), closing={"finger_1": 3})
