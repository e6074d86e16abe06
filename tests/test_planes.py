"""A line of action against a link's body: gaps known by construction, and Fig. 3's
"off the phalanx" judged against the collision boxes."""

import itertools
import math

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import urdf
from handmodel.description.geometry import shapes
from handmodel.description.planes import extent, line_gap
from handmodel.paper import fig3 as paper_fig3

Y = np.array([0.0, 1.0, 0.0])  # the flexion axis of these links


def _robot(*geometries: str):
    body = "".join(
        f'<collision><origin xyz="{xyz}" rpy="{rpy}"/><geometry>{g}</geometry></collision>'
        for g, xyz, rpy in geometries
    )
    text = (
        '<robot name="r"><link name="base"/><link name="body">'
        f'<inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" '
        f'ixz="0" iyz="0"/></inertial>{body}</link><link name="bare"/>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="body"/>'
        '<axis xyz="0 -1 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>'
        '<joint name="k" type="fixed"><parent link="body"/><child link="bare"/></joint></robot>'
    )
    return urdf.load(text, from_string=True)


BOX = ('<box size="0.04 0.016 0.014"/>', "0.02 0 0", "0 0 0")


def test_a_line_along_the_box_at_a_known_height():
    robot = _robot(BOX)
    for dz in (1e-3, 5e-3):
        above = line_gap(robot, "body", [0.0, 0.0, 0.007 + dz], [1, 0, 0], Y)
        below = line_gap(robot, "body", [0.3, 0.0, -0.007 - dz], [-1, 0, 0], Y)
        inside = line_gap(robot, "body", [0.0, 0.0, 0.007 - dz], [1, 0, 0], Y)
        assert above == pytest.approx(dz, abs=1e-15)
        assert below == pytest.approx(dz, abs=1e-15)
        assert inside == 0.0
    # across the box, beyond its end at x = 0.04
    assert line_gap(robot, "body", [0.05, 0, 0], [0, 0, 1], Y) == pytest.approx(0.01)
    assert line_gap(robot, "body", [0.03, 0, 0], [0, 0, 1], Y) == 0.0


def test_oblique_lines_against_a_brute_force_box():
    """The gap of a tilted line equals the smallest distance from a dense grid of the
    box's points (its corners included) to the plane, or 0 where points lie on both
    sides."""
    robot = _robot(('<box size="0.04 0.016 0.014"/>', "0.02 0.001 -0.002", "0 0.3 0"))
    R = np.array(
        [[math.cos(0.3), 0, math.sin(0.3)], [0, 1, 0], [-math.sin(0.3), 0, math.cos(0.3)]]
    )
    axes = [np.linspace(-h, h, 11) for h in (0.02, 0.008, 0.007)]
    pts = np.array(list(itertools.product(*axes))) @ R.T + [0.02, 0.001, -0.002]
    rng = np.random.default_rng(0)
    hits = misses = 0
    for _ in range(40):
        p = rng.uniform(-0.05, 0.08, 3)
        ang = rng.uniform(0, math.pi)
        d = np.array([math.cos(ang), 0.0, math.sin(ang)])
        nrm = np.cross(d, Y)
        dist = (pts - p) @ nrm
        ref = 0.0 if dist.min() <= 0 <= dist.max() else np.abs(dist).min()
        got = line_gap(robot, "body", p, d, Y)
        assert got == pytest.approx(ref, abs=1e-12)
        hits, misses = hits + (ref == 0), misses + (ref > 0)
    assert hits > 3 and misses > 3


def test_cylinder_and_sphere_gaps():
    # a cylinder along the flexion axis (rpy rotates its z onto y): a disc in the plane
    robot = _robot(('<cylinder radius="0.005" length="0.02"/>', "0.01 0 0.003", "1.5707963 0 0"))
    d = np.array([1.0, 0.0, 0.5]) / math.hypot(1, 0.5)
    p = np.array([0.0, 0.0, 0.02])
    nrm = np.cross(d, Y)
    centre = np.array([0.01, 0.0, 0.003])
    expected = max(abs((p - centre) @ nrm) - 0.005, 0.0)
    assert expected > 0
    assert line_gap(robot, "body", p, d, Y) == pytest.approx(expected, abs=1e-9)
    # a cylinder along x: a 2 r x length rectangle across the plane
    robot = _robot(('<cylinder radius="0.004" length="0.03"/>', "0 0 0", "0 1.5707963267948966 0"))
    assert line_gap(robot, "body", [0, 0, 0.006], [1, 0, 0], Y) == pytest.approx(0.002)
    assert line_gap(robot, "body", [0.02, 0, 0], [0, 0, 1], Y) == pytest.approx(0.005)
    robot = _robot(('<sphere radius="0.003"/>', "0.01 0.02 0", "0 0 0"))
    assert line_gap(robot, "body", [0.0, 0.0, 0.01], [1, 0, 0], Y) == pytest.approx(0.007)
    assert extent(robot, "body", [0, 0, 2]) == pytest.approx((-0.003, 0.003))


def test_two_shapes_are_a_union_not_their_span():
    robot = _robot(
        ('<box size="0.01 0.01 0.01"/>', "0 0 0", "0 0 0"),
        ('<box size="0.01 0.01 0.01"/>', "0.05 0 0", "0 0 0"),
    )
    # a vertical plane through x = 0.025 lies between the two boxes
    assert line_gap(robot, "body", [0.025, 0, 0], [0, 0, 1], Y) == pytest.approx(0.02)
    assert line_gap(robot, "body", [0.05, 0, 0], [0, 0, 1], Y) == 0.0


def test_bad_lines_and_bare_links():
    robot = _robot(BOX)
    with pytest.raises(hm.ParameterError, match="parallel"):
        line_gap(robot, "body", [0, 0, 0], [0, 2, 0], Y)
    with pytest.raises(hm.ParameterError, match="non-zero"):
        line_gap(robot, "body", [0, 0, 0], [0, 0, 0], Y)
    with pytest.raises(hm.ParameterError, match="link 'bare' has no collision geometry"):
        line_gap(robot, "bare", [0, 0, 0], [1, 0, 0], Y, source="collision")


@pytest.fixture(scope="module")
def fig3():
    return paper_fig3.fig3_case()


def test_fig3_gaps_against_the_boxes_in_the_base_frame(fig3):
    """Independently of the link-frame computation: the naive line of action, built in
    the base frame from the wrench, against the eight corners of each collision box
    placed by the kinematics; and the axis crossing of the pinv method lies on it."""
    fg, q = fig3.finger, fig3.q
    origins, rotations, _ = fg.kinematics(q)
    pts = fg.contact_points(q)
    n = fg.contact_directions(q)
    a = fg.flexion_axis
    corners = np.array(list(itertools.product((-1, 1), repeat=3)), float)
    for k in range(3):
        Fu, Fn, M = fig3.pinv_wrenches[k]
        u = rotations[0, k] @ fg.phalanx_directions[k]
        F = Fu * u + Fn * n[k]
        # a point on the line: a . ((x - c) x F) = M
        crossing = pts[k] + fig3.pinv_offset[k] * u
        assert a @ np.cross(crossing - pts[k], F) == pytest.approx(M, abs=1e-15)
        box = shapes(fg.robot, fg.phalanges[k], "collision")[0]
        local = corners * np.asarray(box.size) / 2 + box.transform[:3, 3]
        world = local @ rotations[0, k].T + origins[0, k]
        nrm = np.cross(F, a) / np.linalg.norm(F)
        dist = (world - crossing) @ nrm
        ref = 0.0 if dist.min() <= 0 <= dist.max() else np.abs(dist).min()
        assert fig3.pinv_gap[k] == pytest.approx(ref, abs=1e-12)
        assert fig3.pinv_off_phalanx[k] == (ref > 0)


def test_fig3_proximal_naive_force_is_normal_so_its_gap_is_the_overshoot(fig3):
    """By construction the proximal naive force has no component along the phalanx, so
    its line of action is perpendicular to the phalanx: it misses the box by how far
    the axis crossing lies past the phalanx end."""
    Fu, Fn, _ = fig3.pinv_wrenches[0]
    assert abs(Fu) < 1e-12 * abs(Fn)
    assert fig3.pinv_gap[0] == pytest.approx(fig3.pinv_offset[0] - fig3.L / 2, abs=1e-12)


def test_fig3_verdict_depends_on_the_moment_scale():
    """lc <= L/4: every naive line meets its phalanx; lc = L (the default): the two small
    forces miss, the dominant distal one meets its body; lc >= 2 L: all three miss."""
    rows = {round(r["lc_m"], 6): r for r in paper_fig3.fig3_lc_sweep((0.005, 0.01, 0.04, 0.08))}
    for lc in (0.005, 0.01):
        assert not np.any(rows[lc]["off_phalanx"])
    assert list(rows[0.04]["off_phalanx"]) == [True, True, False]
    assert np.all(rows[0.08]["off_phalanx"])
    # the axis criterion calls the distal force off already at lc = L
    assert np.all(rows[0.04]["off_axis"])
    default = paper_fig3.fig3_case()
    assert default.lc == default.L
    np.testing.assert_array_equal(default.pinv_off_phalanx, rows[0.04]["off_phalanx"])
    with pytest.raises(hm.ParameterError, match="lc must be > 0"):
        paper_fig3.fig3_case(lc=0.0)
