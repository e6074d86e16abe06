"""Real hands load right: held joints keep their mimic followers, planarity at the held
configuration, tolerances scaled to the file, contradictory limits, tips, names.

Checked against an independent reading of the URDF (``tests/_urdf_reference.py``:
xml.etree, own mimic composition and forward kinematics) and by finite differences.
The files are in ``../shared/hands`` (skipped, naming the folder, where it is absent).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from _urdf_reference import Reference

import handmodel as hm
from handmodel.description.precision import axis_rounding, written_rounding
from handmodel.description.tree import finger_names
from handmodel.exceptions import HandModelError, LimitsWarning

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "hands"
THIRD = SHARED / "third_party"
FILES = {
    "barrett_bh280": "bh280.urdf",
    "dex_leap_right": "leap_hand_right.urdf",
    "dex_dclaw": "dclaw_gripper.urdf",
    "robotiq_2f85": "robotiq_arg2f_85.urdf",
    "robotiq_2f140": "robotiq_arg2f_140.urdf",
}
needs_shared = pytest.mark.skipif(
    not THIRD.is_dir(), reason=f"needs the shared hand files in {THIRD} (absent)"
)


def _path(label: str) -> Path:
    return THIRD / label / FILES[label]


def _hand(label: str, **kw) -> hm.Hand:
    return hm.Hand.from_urdf(_path(label), package_dirs=[str(THIRD / label)], **kw)


def _check_against_reference(hand: hm.Hand, ref: Reference, given: dict, rng) -> None:
    """Contact points from the reference's own mimic composition and kinematics; the
    contact Jacobian and gravity by central differences (gravity of the reference's
    potential energy)."""
    g = np.array([0.5, -3.0, -9.81])
    for name, finger in hand.fingers.items():
        # the compiled chain states the error it admits (rounded axes): use that bound
        tol = max(1e-9, getattr(finger.backend, "admitted", 0.0))
        mass = float(sum(i.mass for i in finger.model.inertias))
        q = rng.uniform(0.05, 0.5, finger.n)
        values = ref.values({**given, **dict(zip(finger.coordinate_names, q))})
        pts = finger.contact_points(q)
        for k, c in enumerate(finger.contacts):
            want = ref.point(c.link, finger.contact_points_local[k], values)
            np.testing.assert_allclose(pts[k], want, atol=tol, err_msg=f"{name} {c.link}")
        _, _, jac = finger.contact_frames(q)
        h = 1e-6
        for i in range(finger.n):
            dq = np.zeros(finger.n)
            dq[i] = h
            fd = (finger.contact_points(q + dq) - finger.contact_points(q - dq)) / (2 * h)
            np.testing.assert_allclose(jac[0][:, :, i], fd, atol=1e-8, err_msg=name)
        grav = finger.gravity(q, g)
        fd_g = np.zeros(finger.n)
        for i in range(finger.n):
            dq = np.zeros(finger.n)
            dq[i] = h
            up = ref.values({**given, **dict(zip(finger.coordinate_names, q + dq))})
            dn = ref.values({**given, **dict(zip(finger.coordinate_names, q - dq))})
            fd_g[i] = (ref.potential(up, g) - ref.potential(dn, g)) / (2 * h)
        np.testing.assert_allclose(grav, fd_g, atol=1e-7 + 10 * mass * tol, err_msg=name)


# ---------------------------------------------------------------- every shared file
@needs_shared
@pytest.mark.parametrize("label", sorted(FILES))
def test_third_party_file_loads_right_or_says_why(label, rng):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)
        try:
            hand = _hand(label)
        except HandModelError as e:
            # a refusal is the library's own error and names a joint or link
            assert re.search(r"'[^']+'", str(e)), str(e)
            return
    ref = Reference(_path(label))
    _check_against_reference(hand, ref, {}, rng)
    for j, v in hand.locked.items():  # every held joint at its true (URDF) value
        assert v == pytest.approx(ref.values(dict(hand.locked))[j], abs=1e-12), j
        assert hand.held_reasons[j], j


@needs_shared
@pytest.mark.parametrize(
    "label, given",
    [
        ("barrett_bh280", {"bh_j11_joint": 0.4}),
        ("dex_dclaw", {"joint_f1_0": 0.3, "joint_f2_0": -0.2, "joint_f3_0": 0.1}),
    ],
)
def test_held_masters_at_non_zero_values_move_their_followers(label, given, rng):
    hand = _hand(label, locked=given)
    ref = Reference(_path(label))
    truth = ref.values(given)
    for j in hand.locked:
        assert hand.locked[j] == pytest.approx(truth[j], abs=1e-12), j
    _check_against_reference(hand, ref, given, rng)


@needs_shared
def test_bh280_spread_follower_follows_and_is_reported():
    hand = _hand("barrett_bh280", locked={"bh_j11_joint": 0.4})
    # bh_j21_joint mimics bh_j11_joint (x1): held with it, at its value
    assert hand.locked["bh_j21_joint"] == pytest.approx(0.4)
    assert "bh_j11_joint" in hand.held_reasons["bh_j21_joint"]
    f = hand.fingers["finger_2"]
    assert f.held["bh_j21_joint"] == pytest.approx(0.4)
    with pytest.raises(hm.CouplingError, match="bh_j21_joint") as info:
        _hand("barrett_bh280", locked={"bh_j21_joint": 0.4})
    fix = re.search(r"locked=(\{.*\})", str(info.value)).group(1)
    assert _hand("barrett_bh280", locked=eval(fix)).locked["bh_j21_joint"] == pytest.approx(0.4)


@needs_shared
def test_bh280_tip_from_geometry_not_the_frame_on_the_axis():
    hand = _hand("barrett_bh280")
    for f in hand.fingers.values():
        distal = f.phalanx_info[-1]
        assert distal.length > 0.02  # the tip mesh, not bh_finger_*4_link at the origin
    assert set(hand.fingers) == {"finger_1", "finger_2", "finger_3"}


# ---------------------------------------------------------------- planarity, held
@needs_shared
def test_leap_knuckle_flexes_with_the_abduction_held():
    hand = _hand("dex_leap_right")
    assert list(hand.fingers) == ["index", "middle", "ring", "thumb"]
    assert hand["index"].coordinate_names == ("1", "2", "3")
    assert "abduction" in hand.held_reasons["0"]
    assert "0" in hand["index"].held
    # held away from zero, the knuckle axis is no longer parallel: held, and said so
    tilted = _hand("dex_leap_right", locked={"0": 0.3})
    assert tilted["index"].coordinate_names == ("2", "3")
    assert "off the flexion axis" in tilted.held_reasons["1"]
    assert tilted.held_reasons["0"] == "held by the caller (locked=)"


@needs_shared
@pytest.mark.parametrize("label", ["dex_leap_right", "dex_dclaw"])
def test_rounded_axes_stay_on_the_planar_path(label):
    hand = _hand(label)
    for name, f in hand.fingers.items():
        assert f.backend.name == "planar", (name, f.planar_reason)
        err = f.backend.check_error
        assert max(err["origins"], err["jacobians"]) <= f.backend.admitted
        # the error it admits is measured: the same bound holds away from the check's postures
        q = np.random.default_rng(3).uniform(-1.0, 1.0, (50, f.n))
        a = f.contact_problem(q).A
        b = f.contact_problem(q, backend="pinocchio").A
        assert np.abs(a - b).max() <= f.backend.admitted


def test_rounded_axis_variant_of_a_bundled_finger(rng):
    """A generated variant, rounded as real files are: the middle joint's frame turned by
    ``rpy="1.57079 0 0"`` (its axis written ``0 0 1``) and turned back by the next
    joint's ``-1.57079``: its axis is 3.3e-6 rad off the others. It stays planar and on
    the compiled path, within the error the chain states."""
    from handmodel import softhand

    text = softhand.finger_urdf(3)
    blocks = re.findall(r"<joint.*?</joint>", text, re.S)
    mid = next(b for b in blocks if 'name="softhand_finger_middle_joint"' in b)
    nxt = next(b for b in blocks if 'name="softhand_finger_middle_joint_mimic"' in b)
    text = text.replace(
        mid, mid.replace('rpy="0 0 0"', 'rpy="1.57079 0 0"').replace('xyz="0 -1 0"', 'xyz="0 0 1"')
    )
    text = text.replace(nxt, nxt.replace('rpy="0 0 0"', 'rpy="-1.57079 0 0"'))
    finger = hm.Finger.from_description(hm.description.load(text, from_string=True))
    assert finger.backend.name == "planar", finger.planar_reason
    assert axis_rounding(finger.robot, finger.joints) >= 1e-5
    q = rng.uniform(0, 0.7, (20, finger.n))
    d = finger.reduced_jacobian(q) - finger.reduced_jacobian(q, backend="pinocchio")
    assert 0 < np.abs(d).max() <= finger.backend.admitted


def test_written_rounding_rule():
    assert written_rounding("1.57079") == pytest.approx(5e-6)
    assert written_rounding("-8.8281E-17") == pytest.approx(5e-21)
    assert written_rounding("0") == 0.0 and written_rounding("-1.0") == 0.0


# ---------------------------------------------------------------- limits
@needs_shared
def test_2f85_contradictory_follower_limits_warn_and_are_ignored():
    robot = hm.description.load(_path("robotiq_2f85"))
    with pytest.warns(LimitsWarning, match="left_inner_finger_joint.*finger_joint") as rec:
        f = hm.Finger.from_description(robot, chain=["finger_joint", "left_inner_finger_joint"])
    assert rec[0].message.joint == "left_inner_finger_joint"
    assert rec[0].message.master == "finger_joint"
    assert (f.lower[0], f.upper[0]) == (0.0, 0.8)  # the master's range stands
    assert f.within_limits([0.5])


def test_consistent_follower_limits_do_not_warn(tmp_path):
    from test_model_errors import _chain

    path = _chain(tmp_path, mimic_c='<mimic joint="j2" multiplier="2"/>')
    with warnings.catch_warnings():
        warnings.simplefilter("error", LimitsWarning)
        hm.Finger.from_urdf(path)


# ---------------------------------------------------------------- fixes that work
def test_planarity_fix_works_as_written(tmp_path):
    from test_model_errors import _chain

    path = _chain(tmp_path, axis_c="0 1 0")
    with pytest.raises(hm.PlanarityError, match="'j3'") as info:
        hm.Finger.from_urdf(path)
    fix = re.search(r"locked=(\{[^}]*\})", str(info.value)).group(1)
    finger = hm.Finger.from_urdf(path, locked=eval(fix))
    assert finger.coordinate_names == ("j1", "j2") and finger.held == {"j3": 0.0}


def test_branching_fix_chain_is_accepted_by_from_urdf(tmp_path):
    from test_model_errors import _joint, _urdf, _write

    text = _urdf(_joint("j1", "base", "a"), _joint("j2", "base", "b"), links=("base", "a", "b"))
    path = _write(tmp_path, text)
    with pytest.raises(hm.FingerError, match=r"chain=\[") as info:
        hm.Finger.from_urdf(path)
    assert "Hand.from_urdf" in str(info.value)
    finger = hm.Finger.from_urdf(path, chain=["j1"], tip=(0.02, 0.0, 0.0))
    assert finger.joints == ("j1",)


def test_hand_errors_suggest_the_hand_keywords():
    from handmodel.model._hand_fingers import hand_fix as _hand_fix

    msg = "give tip=..., or pass tip=(0.02, 0, 0); give phalanges=['a']"
    out = _hand_fix(msg, "index")
    assert "tips={'index': ...}" in out and "tips={'index': (0.02, 0, 0)}" in out
    assert "phalanges={'index': ['a']}" in out


# ---------------------------------------------------------------- names
@pytest.mark.parametrize(
    "chains, want",
    [
        ([["rh_FFJ3", "rh_FFJ2"], ["rh_THJ2", "rh_THJ1"]], ["index", "thumb"]),
        (
            [["left_a_joint", "left_b_joint"], ["right_a_joint", "right_b_joint"]],
            ["left", "right"],
        ),
        ([["joint_f1_1", "joint_f1_2"], ["joint_f2_1", "joint_f2_2"]], ["f1", "f2"]),
        (
            [["bh_j12_joint", "bh_j13_joint"], ["bh_j22_joint", "bh_j23_joint"]],
            ["finger_1", "finger_2"],
        ),
        ([["a", "b"], ["c", "d"]], ["finger0", "finger1"]),
    ],
)
def test_finger_names_from_the_file(chains, want):
    assert finger_names(chains) == want
