"""The force-range bars of a hand whose fingers share a coordinate, in a real browser:
headless Chromium screenshots of the saved page (nothing fetched from the network),
checked where each bar's middle projects through the viewer's camera."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_browser import around, page_requests, project, screenshot, warm

import handmodel as hm
from handmodel.viz import ForceViewer

pytestmark = pytest.importorskip("test_browser").pytestmark
GRIPPER = Path(__file__).parent / "data" / "one_motor_gripper.urdf"


def purple(img):
    """Pixels of the translucent range colour over the white background."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (b > g + 40) & (r > g + 20) & (b > 120)


def test_ranges_show_where_forces_are_not_determined_arrows_where_they_are(tmp_path):
    hand = hm.Hand.from_urdf(GRIPPER)
    est = hm.SharedHandEstimator(hand, transmission=[1.0])
    q, tau = [0.5], 0.04  # [rad], [N m]: ranges of about 1 N
    free = est.estimate(q, tau)
    held = est.estimate(q, tau, hypothesis=hm.GraspHypothesis())
    assert free.underdetermined and held.valid
    with ForceViewer(hand, serve=False, labels=False) as v:
        v.show(q, free)
        ranges = v.save_html(tmp_path / "ranges.html")
        v.show(q, held)
        arrows = v.save_html(tmp_path / "arrows.html")
    img = screenshot(ranges.as_uri(), tmp_path, "ranges", netlog=tmp_path / "net.json")
    assert page_requests(tmp_path / "net.json") == set()
    s = v.style
    assert warm(img).sum() == 0  # no arrow: no solution picked
    for j in range(4):
        lo, hi = free.force_range[j]
        mid = free.points[j] + s.scale * 0.5 * (lo + hi) * free.directions[j]
        px = project(v, mid)[0]
        n = around(purple(img), px, 4)
        assert n >= 8, f"no range colour at phalanx {j}'s bar ({px.round()}): {n} px"
    img = screenshot(arrows.as_uri(), tmp_path, "arrows")
    assert purple(img).sum() == 0  # every force determined: no range bar
    for j in (1, 3):  # the distal pads carry the grasp
        mid = held.points[j] + 0.6 * s.scale * held.forces[j] * held.directions[j]
        assert around(warm(img), project(v, mid)[0]) >= 8, f"no arrow at phalanx {j}"
