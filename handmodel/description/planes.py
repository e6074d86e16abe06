"""Where a link's body lies across a plane: extents along a direction, and the gap
between the body and the line of action of a planar force.

A planar wrench (a force in the flexion plane and a moment about the flexion axis)
fixes its line of action in that plane but not where along the axis it sits, so the
question "can a force on this body's surface have this line of action?" is whether
the plane through that line and the flexion axis meets the body. :func:`line_gap`
answers it against the link's collision shapes (:func:`handmodel.description.geometry.shapes`):
boxes, cylinders and spheres exactly (their support functions), meshes through their
vertices (exact for the surface they bound: a connected surface that has vertices on
both sides of a plane crosses it).

Frames and units: everything in the link frame, lengths in metres.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from . import urdf as _urdf
from .geometry import Shape, load_mesh, shapes

__all__ = ["extent", "line_gap", "shape_extent"]


def _unit(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n == 0.0:
        raise ParameterError(f"{name} must be a finite non-zero 3-vector, got {v.tolist()}")
    return v / n


def _shapes_of(robot: _urdf.RobotDescription, link: str, source: str) -> list[Shape]:
    """A link's shapes; a clear error where it has none."""
    found = shapes(robot, link, source)
    if not found:
        raise ParameterError(
            f"link {link!r} has no {source.replace('_', ' ')} geometry to measure; add a "
            "<collision> shape to it"
        )
    return found


def shape_extent(robot: _urdf.RobotDescription, shape: Shape, direction) -> tuple[float, float]:
    """``(lowest, highest)`` of ``direction . x`` over the points ``x`` of one shape,
    link frame [m]; ``direction`` is normalised first."""
    w = _unit(direction, "direction")
    R, t = shape.transform[:3, :3], shape.transform[:3, 3]
    centre, wl = float(w @ t), R.T @ w  # the direction in the shape's own frame
    if shape.kind == "box":
        half = float(np.abs(wl) @ (np.asarray(shape.size) / 2))
    elif shape.kind == "cylinder":  # axis along its own z
        r, length = shape.size
        half = abs(wl[2]) * length / 2 + r * float(np.hypot(wl[0], wl[1]))
    elif shape.kind == "sphere":
        half = shape.size[0]
    else:
        vertices, _ = load_mesh(robot, shape)
        along = (vertices @ R.T + t) @ w
        return float(along.min()), float(along.max())
    return centre - half, centre + half


def extent(
    robot: _urdf.RobotDescription, link: str, direction, source: str = "collision_or_visual"
) -> tuple[float, float]:
    """``(lowest, highest)`` of ``direction . x`` over a link's body, link frame [m].

    Args:
        robot: The loaded description.
        link: The link.
        direction: (3,) direction in the link frame (normalised here).
        source: Which geometry (:data:`handmodel.description.geometry.SOURCES`); the
            collision shapes, else the visuals, by default.

    Raises:
        ParameterError: The link has no shape to measure; the message names it.
    """
    found = _shapes_of(robot, link, source)
    spans = np.array([shape_extent(robot, s, direction) for s in found])
    return float(spans[:, 0].min()), float(spans[:, 1].max())


def line_gap(
    robot: _urdf.RobotDescription,
    link: str,
    point,
    direction,
    axis,
    source: str = "collision_or_visual",
) -> float:
    """Distance between a link's body and the plane through a line and an axis [m].

    The line passes through ``point`` along ``direction``; the plane contains it and
    ``axis`` (for a planar force: its line of action and the flexion axis, on which the
    moment leaves the force free to slide). 0 where the plane meets the body: a force
    on the body's surface can have that line of action. With several shapes, the
    smallest gap (the body is their union).

    Args:
        robot: The loaded description.
        link: The link.
        point: (3,) a point of the line, link frame [m].
        direction: (3,) the line's direction, link frame.
        axis: (3,) the axis, link frame; not parallel to ``direction``.
        source: Which geometry, see :func:`extent`.

    Raises:
        ParameterError: ``direction`` parallel to ``axis``, or no geometry on the link.
    """
    d = _unit(direction, "direction")
    a = _unit(axis, "axis")
    normal = np.cross(d, a)
    if np.linalg.norm(normal) < 1e-12:
        raise ParameterError("direction is parallel to axis: they span no plane")
    normal /= np.linalg.norm(normal)
    offset = float(normal @ np.asarray(point, float).reshape(3))
    found = _shapes_of(robot, link, source)
    spans = np.array([shape_extent(robot, s, normal) for s in found])
    gaps = np.maximum(np.maximum(spans[:, 0] - offset, offset - spans[:, 1]), 0.0)
    return float(gaps.min())
