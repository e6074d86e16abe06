"""The viewer and ``handmodel view`` on a hand whose fingers share a coordinate: the
hand vector (a shared coordinate once) or ``{finger: q}``; forces the torques determine
as arrows, the others as range bars from their least to their greatest force.

Expected placements come from the fingers' own kinematics and the estimate's contact
points and normals; the range ends from the force ranges' closed form (one equation,
``lambda >= 0``: each force in ``[0, tau / a_k]``), not from the drawing code.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_viewer import ROOT, commands, prop, transform

import handmodel as hm
from handmodel.cli import main as cli_main
from handmodel.viz import ArrowStyle, ForceViewer

DATA = Path(__file__).parent / "data"
GRIPPER = DATA / "one_motor_gripper.urdf"
MODEL = DATA / "one_motor_gripper.toml"


@pytest.fixture(scope="module")
def gripper():
    return hm.Hand.from_urdf(GRIPPER)


def _estimator(hand, **kw):
    return hm.SharedHandEstimator(hand, transmission=[1.0], **kw)


def _range_ends(viewer, base):
    """Base-frame centres of a range bar's low and high discs [m]."""
    T = transform(viewer, f"{base}/range")
    low = T @ transform(viewer, f"{base}/range/low") @ [0, 0, 0, 1]
    high = T @ transform(viewer, f"{base}/range/high") @ [0, 0, 0, 1]
    return low[:3], high[:3]


def test_the_hand_vector_and_the_mapping_draw_the_same(gripper):
    ones = np.ones(4)  # [N], an arrow on every phalanx

    def tails(v):
        return {
            (name, k): transform(v, f"{ROOT}/forces/{name}/{k}/estimated")[:3, 3]
            for name, f in gripper.fingers.items()
            for k in range(f.m)
        }

    with ForceViewer(gripper, serve=False) as v:
        v.show([0.6], ones)
        a = tails(v)
        v.show([0.1], ones)
        v.show({"left": [0.6], "right": [0.6]}, ones)
        b = tails(v)
        # every arrow's tail at its contact point by the finger's own kinematics
        for name, f in gripper.fingers.items():
            pts = f.contact_frames(np.array([[0.6]]))[0][0]
            for k in range(f.m):
                np.testing.assert_array_equal(a[name, k], b[name, k])
                np.testing.assert_allclose(a[name, k], pts[k], atol=1e-12)
        with pytest.raises(hm.InputError, match="'motor_joint' is shared by fingers"):
            v.show({"left": [0.6], "right": [0.5]})
        with pytest.raises(hm.InputError):
            v.show([0.6, 0.6])  # the concatenation of the fingers' q is not the hand's


def test_determined_forces_are_arrows_the_others_range_bars(gripper):
    est = _estimator(gripper)
    q, tau = [0.5], 0.3
    res = est.estimate(q, tau)
    assert res.underdetermined and not np.any(res.determined)
    a = est.build(q, tau).A[0, 0]  # one equation a . lambda = tau
    s = ArrowStyle()
    with ForceViewer(gripper, serve=False) as v:
        v.show(q, res)
        j = 0
        for name, f in gripper.fingers.items():
            for k in range(f.m):
                base = f"{ROOT}/forces/{name}/{k}"
                assert prop(v, f"{base}/range", "visible") is True
                for lv in range(s.levels):  # no arrow: no solution picked
                    assert prop(v, f"{base}/estimated/level{lv}", "visible") is False
                low, high = _range_ends(v, base)
                p, n = res.points[j], res.directions[j]
                np.testing.assert_allclose(low, p, atol=1e-12)  # base frame
                want = p + s.scale * (tau / a[j]) * n
                np.testing.assert_allclose(high, want, atol=1e-12)
                j += 1
        # with the grasp hypothesis every force is determined: arrows, no range
        hyp = est.estimate(q, tau, hypothesis=hm.GraspHypothesis())
        assert hyp.valid
        v.show(q, hyp)
        for name, f in gripper.fingers.items():
            for k in range(f.m):
                assert prop(v, f"{ROOT}/forces/{name}/{k}/range", "visible") is False
        distal = f"{ROOT}/forces/left/1/estimated"
        tip = transform(v, distal) @ [0, 1, 0, 1]
        want = hyp.points[1] + s.scale * hyp.vectors[1]
        np.testing.assert_allclose(tip[:3], want, atol=1e-12)


def test_force_ranges_are_validated(gripper):
    with ForceViewer(gripper, serve=False) as v:
        with pytest.raises(hm.InputError, match="lo <= hi"):
            v.show([0.5], np.zeros(4), force_range=[[1, 0], [0, 1], [0, 1], [0, 1]])
        with pytest.raises(hm.InputError, match="force_range"):
            v.show([0.5], np.zeros(4), force_range=[[0, 1]] * 3)
        # nan rows: no bar; an unbounded one is drawn up to max_force
        v.show([0.5], np.zeros(4), force_range=[[np.nan, np.nan], [0, np.inf], [0, 1], [0, 1]])
        assert prop(v, f"{ROOT}/forces/left/0/range", "visible") is False
        assert prop(v, f"{ROOT}/forces/left/1/range", "visible") is True


def test_view_command_replays_a_shared_hands_forces_file(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text(
        "time [s],force [N],motor_joint [rad]\n"
        + "\n".join(f"{0.05 * i},{20 + i},{0.2 + 0.1 * i}" for i in range(5))
    )
    forces = tmp_path / "forces.csv"
    est = ["estimate", "--model", str(MODEL), "--log", str(log), "--out", str(forces)]
    assert cli_main(est) == 0
    page = tmp_path / "page.html"
    view = ["view", "--model", str(MODEL), "--no-serve", "--out", str(page)]
    assert cli_main([*view, "--log", str(forces)]) == 0
    assert "5 frames, 0.05 s apart" in capsys.readouterr().out
    cmds = commands(page.read_text())
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    paths = {a["path"] for a in anims[0]["animations"]}
    assert any(p.endswith("/range/high") for p in paths)  # the ranges are animated
    # the sensor log itself, estimated on the way, and the static view
    assert cli_main([*view, "--log", str(log), "--grasp"]) == 0
    assert cli_main(view) == 0


def test_view_refuses_the_hypothesis_for_a_hand_sharing_nothing(capsys):
    from handmodel._data import bundled

    finger = bundled("softhand_finger.toml")
    assert cli_main(["view", "--model", str(finger), "--no-serve", "--out", "x.html", "--grasp"])
    assert "--grasp: only for a hand whose fingers share a coordinate" in capsys.readouterr().err
