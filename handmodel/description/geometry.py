"""Private helpers: sample points of a link's URDF geometry."""

from __future__ import annotations

import numpy as np

from . import urdf as _urdf


def geometry_points(robot: _urdf.RobotDescription, link_name: str) -> np.ndarray:
    """Points on a link's collision geometry (else its visual geometry), link frame [m].

    Boxes give their corners, cylinders two rings of 32 points, spheres their six
    extreme points, meshes their vertices (when the file can be found through the
    description's package folders; an unreadable mesh contributes nothing).

    Returns:
        (P, 3) points; (0, 3) for a link without usable geometry.
    """
    link = robot.link(link_name)
    pts = []
    for g in list(link.collisions) or list(link.visuals):
        T = np.eye(4) if g.origin is None else np.asarray(g.origin, float)
        geo = g.geometry
        local = None
        if geo.box is not None:
            s = np.asarray(geo.box.size, float) / 2
            local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * s
        elif geo.cylinder is not None:
            r, h = geo.cylinder.radius, geo.cylinder.length / 2
            ang = np.linspace(0, 2 * np.pi, 33)[:-1]
            ring = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
            local = np.vstack([np.column_stack([ring, np.full(32, z)]) for z in (-h, h)])
        elif geo.sphere is not None:
            r = geo.sphere.radius
            local = np.vstack([np.eye(3) * r, -np.eye(3) * r])
        elif geo.mesh is not None:
            local = mesh_vertices(robot, geo.mesh)
        if local is not None and len(local):
            pts.append(local @ T[:3, :3].T + T[:3, 3])
    return np.vstack(pts) if pts else np.zeros((0, 3))


def mesh_vertices(robot: _urdf.RobotDescription, mesh) -> np.ndarray | None:
    """Vertices of a URDF ``<mesh>`` in its own frame, scaled [m]; ``None`` if unreadable."""
    try:
        import trimesh
    except ImportError:  # pragma: no cover - trimesh comes with yourdfpy
        return None
    handler = _urdf._filename_handler(
        robot.package_dirs, None if robot.path is None else robot.path.parent
    )
    try:
        tm = trimesh.load(handler(mesh.filename), force="mesh")
    except Exception:  # a missing or unreadable mesh only removes this source of points
        return None
    scale = np.ones(3) if mesh.scale is None else np.broadcast_to(mesh.scale, 3)
    return np.asarray(tm.vertices) * scale
