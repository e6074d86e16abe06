"""Boxes and spheres in the MuJoCo rig: the objects' geometry (half extents, surface
distance) against brute force, MuJoCo's geoms against it, and each shape settling at
rest with the library's balance closing on MuJoCo's true contact forces, the contacts
on the object's surface."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

from handmodel.sim.mujoco.objects import SHAPES, SIDES, GraspObject, SimSettings  # noqa: E402
from handmodel.sim.mujoco.rig import GripperRig  # noqa: E402

BOX = GraspObject("box", None, (0.001, 0.025), shape="box", size=(0.04, 0.03), angle=0.3)


def _outline(o: GraspObject, k: int = 4000) -> np.ndarray:
    """(k, 2) points on the in-plane outline, built independently of the class: a box's
    corners turned by R_y(angle) (x -> (cos, -sin)), a circle's parametrisation."""
    t = np.linspace(0.0, 1.0, k, endpoint=False)
    if o.shape != "box":
        a = 2 * np.pi * t
        return np.c_[np.cos(a), np.sin(a)] * o.radius + o.center
    sx, sz = o.size
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * [sx / 2, sz / 2]
    seg = np.floor(t * 4).astype(int)
    u = (t * 4 - seg)[:, None]
    local = corners[seg] * (1 - u) + corners[seg + 1] * u
    a = o.angle
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    pts = np.c_[local[:, 0], np.zeros(len(local)), local[:, 1]] @ Ry.T
    return pts[:, [0, 2]] + o.center


@pytest.mark.parametrize(
    "obj",
    [
        BOX,
        GraspObject("sphere", 0.02, (0.0, 0.03), shape="sphere"),
        GraspObject("cyl", 0.015, (0.002, 0.01)),
    ],
    ids=lambda o: o.shape,
)
def test_extent_and_surface_distance_match_brute_force(obj, rng):
    outline = _outline(obj)
    for a in rng.uniform(0, 2 * np.pi, 5):
        d = np.array([np.cos(a), np.sin(a)])
        want = ((outline - obj.center) @ d).max()
        np.testing.assert_allclose(obj.extent(d), want, atol=1e-6)
    on = np.c_[outline[:, 0], np.zeros(len(outline)), outline[:, 1]]
    np.testing.assert_allclose(obj.surface_distance(on), 0.0, atol=1e-12)
    # outside points: the distance to the nearest outline point
    c = np.array(obj.center)
    probe = c + rng.uniform(-0.05, 0.05, size=(20, 2))
    far = np.linalg.norm(probe - c, axis=1) > 0.04
    pts = np.c_[probe[:, 0], np.zeros(20), probe[:, 1]]
    nearest = np.min(np.linalg.norm(probe[:, None] - outline[None], axis=-1), axis=1)
    np.testing.assert_allclose(obj.surface_distance(pts)[far], nearest[far], atol=2e-5)
    assert obj.surface_distance(np.array([c[0], 0.0, c[1]])) < 0  # the centre is inside


def test_mujoco_geoms_are_the_objects():
    """MuJoCo's geom of each shape: its type, its frame (a box's x edge along
    (cos, 0, -sin) of its angle) and, by casting rays from outside toward the centre,
    its surface where :meth:`GraspObject.surface_distance` puts it."""
    objs = {
        "box": BOX,
        "sphere": GraspObject("s", 0.02, (0.001, 0.03), shape="sphere"),
        "cylinder": GraspObject("c", 0.02, (0.001, 0.03)),
    }
    for shape, o in objs.items():
        rig = GripperRig(o)
        m, d = rig.model, rig.data
        mujoco.mj_forward(m, d)
        g = rig._object_geom
        assert m.geom_type[g] == getattr(mujoco.mjtGeom, f"mjGEOM_{shape.upper()}")
        if shape == "box":
            x_axis = d.geom_xmat[g].reshape(3, 3)[:, 0]
            np.testing.assert_allclose(x_axis, [np.cos(o.angle), 0, -np.sin(o.angle)], atol=1e-12)
        centre = np.array([o.center[0], 0.0, o.center[1]])
        geomid = np.zeros(1, np.int32)
        for a in np.linspace(0, 2 * np.pi, 9)[:-1]:
            start = centre + 0.1 * np.array([np.cos(a), 0.0, np.sin(a)])
            vec = centre - start
            dist = mujoco.mj_ray(m, d, start, vec / np.linalg.norm(vec), None, 1, -1, geomid)
            assert geomid[0] == g
            hit = start + dist * vec / np.linalg.norm(vec)
            assert abs(o.surface_distance(hit)) < 1e-9


def _spaced(o: GraspObject, clearance: float = 0.0005, thickness: float = 0.014):
    import dataclasses

    return dataclasses.replace(
        o, spacing=2 * (o.extent((1, 0)) + abs(o.center[0]) + clearance) + thickness
    )


@pytest.mark.parametrize(
    "obj",
    [
        GraspObject("box", None, (0.0, 0.01), shape="box", size=(0.04, 0.04), angle=0.4),
        GraspObject("sphere", 0.02, (0.0, 0.02), shape="sphere"),
    ],
    ids=lambda o: o.shape,
)
def test_each_shape_settles_in_balance_with_contacts_on_its_surface(obj):
    """At rest, ``r f - E(q) - G(q) = sum_j J_j^T F_j`` with MuJoCo's true contact forces
    (the library's balance, as for the cylinders), on both fingers; every contact point
    lies on the object's surface (within the stiff contact's penetration); the forces
    push the object inward (against its outward normal; at a box corner, against the
    corner's diagonal)."""
    obj = _spaced(obj)
    rec = GripperRig(obj, SimSettings(f_final=6.0, ramp_time=1.5, settle_time=0.5)).run()
    assert rec.at_rest and not rec.limit_active[-1]
    rf = float(np.linalg.norm(np.asarray(softhand.DEFAULTS.r) * rec.f[-1]))
    for side in SIDES:
        assert np.linalg.norm(rec.balance(side)) < 1e-3 * rf, side
    F, P = rec.force[-1], rec.point[-1]
    on = np.isfinite(P[..., 0])
    assert on.sum() >= 2  # both fingers touch it
    d = obj.surface_distance(P[on])
    assert np.all(np.abs(d) < 1e-5), d
    # the outward normal by finite differences of the surface distance
    h = 1e-7
    grad = np.stack(
        [
            (obj.surface_distance(P[on] + h * e) - obj.surface_distance(P[on] - h * e)) / (2 * h)
            for e in np.eye(3)
        ],
        axis=-1,
    )
    push = -np.einsum("kc,kc->k", F[on], grad)
    assert np.all(push > 0.05)


def test_bad_shapes_are_refused():
    with pytest.raises(hm.ParameterError, match="shape must be one of cylinder, box, sphere"):
        GraspObject("x", 0.01, (0.0, 0.02), shape="cone")
    with pytest.raises(hm.ParameterError, match="box has no radius"):
        GraspObject("x", 0.01, (0.0, 0.02), shape="box", size=(0.02, 0.02))
    with pytest.raises(hm.ParameterError, match=r"box needs size=\(x, z\)"):
        GraspObject("x", None, (0.0, 0.02), shape="box")
    with pytest.raises(hm.ParameterError, match="edges > 0"):
        GraspObject("x", None, (0.0, 0.02), shape="box", size=(0.02, -0.01))
    with pytest.raises(hm.ParameterError, match="angle must be a finite"):
        GraspObject("x", None, (0.0, 0.02), shape="box", size=(0.02, 0.01), angle=np.nan)
    with pytest.raises(hm.ParameterError, match="size=.* is a box's"):
        GraspObject("x", 0.01, (0.0, 0.02), shape="sphere", size=(0.02, 0.01))
    with pytest.raises(hm.ParameterError, match="angle turns a box"):
        GraspObject("x", 0.01, (0.0, 0.02), angle=0.3)
    with pytest.raises(hm.ParameterError, match="radius must be > 0"):
        GraspObject("x", None, (0.0, 0.02), shape="sphere")
    with pytest.raises(hm.ParameterError, match="center must be"):
        GraspObject("x", 0.01)
    with pytest.raises(hm.ParameterError, match="no diameter"):
        _ = BOX.diameter
    assert SHAPES == ("cylinder", "box", "sphere")
