"""A link's URDF geometry: one reader of ``<visual>`` and ``<collision>`` for every client.

:func:`shapes` turns a link's visuals or collisions into :class:`Shape` values (kind,
size, placement in the link frame, colour, mesh file); the finger's phalanx measurement
(:func:`geometry_points`), the viewer's scene and the MuJoCo conversion all read
geometry through it, and mesh files are found through :func:`resolve_uri` and read by
:func:`load_mesh` only.

Frames and units: every transform is the 4x4 placement of the geometry in its link
frame; sizes are in metres (box: full edge lengths; cylinder: radius and length along
its own z; sphere: radius; mesh: the URDF's scale, dimensionless).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import MeshPathError, ParameterError, URDFError
from . import _paths
from . import urdf as _urdf

#: Which geometry :func:`shapes` reads: ``"visual"``, ``"collision"``, or
#: ``"collision_or_visual"`` (the collisions, else the visuals when there are none).
SOURCES = ("visual", "collision", "collision_or_visual")

_BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


@dataclass(frozen=True)
class Shape:
    """One ``<visual>`` or ``<collision>`` element of a link.

    Attributes:
        link: The link it belongs to.
        kind: ``"box"``, ``"cylinder"``, ``"sphere"`` or ``"mesh"``.
        size: Box: (3,) edge lengths [m]; cylinder: (radius, length) [m]; sphere:
            (radius,) [m]; mesh: (3,) scale [-].
        transform: (4, 4) placement in the link frame (``<origin>``) [m].
        rgba: (4,) colour in [0, 1] (the element's material or the named robot
            material), or ``None``.
        uri: For a mesh, the filename as written in the URDF; else ``None``.
    """

    link: str
    kind: str
    size: tuple[float, ...]
    transform: np.ndarray
    rgba: np.ndarray | None = None
    uri: str | None = None


def shapes(robot: _urdf.RobotDescription, link_name: str, source: str = "visual") -> list[Shape]:
    """The shapes of a link's visuals or collisions, in the order of the URDF.

    Args:
        robot: The loaded description.
        link_name: A link of it.
        source: One of :data:`SOURCES`.

    Elements with no geometry the URDF format knows are skipped.

    Raises:
        ParameterError: ``source`` is not one of :data:`SOURCES`.
    """
    if source not in SOURCES:
        raise ParameterError(f"source must be one of {SOURCES}, got {source!r}")
    materials = {m.name: m for m in (robot.urdf.robot.materials or []) if m.name}
    out = []
    for el in _elements(robot.link(link_name), source):
        found = _geometry(el.geometry)
        if found is None:
            continue
        kind, size, uri = found
        T = np.eye(4) if el.origin is None else np.asarray(el.origin, float).copy()
        rgba = _rgba(getattr(el, "material", None), materials)
        out.append(Shape(link_name, kind, size, T, rgba, uri))
    return out


def _elements(link, source: str) -> list:
    """The link's ``<visual>`` or ``<collision>`` elements, as ``source`` says."""
    if source == "visual":
        return list(link.visuals)
    if source == "collision":
        return list(link.collisions)
    return list(link.collisions) or list(link.visuals)


def _geometry(geo) -> tuple[str, tuple[float, ...], str | None] | None:
    """``(kind, size, uri)`` of a ``<geometry>`` (see :class:`Shape`), or ``None`` for
    one the URDF format does not know."""
    if geo.box is not None:
        return "box", tuple(float(s) for s in geo.box.size), None
    if geo.cylinder is not None:
        return "cylinder", (float(geo.cylinder.radius), float(geo.cylinder.length)), None
    if geo.sphere is not None:
        return "sphere", (float(geo.sphere.radius),), None
    if geo.mesh is not None:
        scale = np.ones(3) if geo.mesh.scale is None else np.broadcast_to(geo.mesh.scale, 3)
        return "mesh", tuple(float(s) for s in scale), geo.mesh.filename
    return None


def _rgba(material, materials) -> np.ndarray | None:
    if material is not None and material.color is None and material.name in materials:
        material = materials[material.name]
    if material is not None and material.color is not None and material.color.rgba is not None:
        return np.asarray(material.color.rgba, float)
    return None


def resolve_uri(robot: _urdf.RobotDescription, uri: str, link: str | None = None) -> Path:
    """The file a mesh ``filename`` names: ``package://`` through the description's
    ``package_dirs`` (else the URDF's folder), relative paths against the URDF's folder.

    Only files inside the URDF's folder, its ``package_dirs`` and its ``allow_paths``
    (symbolic links followed) are returned, see :func:`~handmodel.description.urdf.load`.

    Args:
        robot: The loaded description.
        uri: The filename as written in the URDF.
        link: The link whose geometry names it, for messages.

    Raises:
        MeshPathError: The path leaves those folders; the message names the link, the
            path and the fix.
        URDFError: The file does not exist; the message lists where it was looked for.
    """
    base = None if robot.path is None else robot.path.parent
    path = _paths.resolve(uri, base, robot.package_dirs, robot.allow_paths, link)
    if not path.is_file():
        dirs = ", ".join(robot.package_dirs) or "(none given)"
        who = f"link {link!r}: " if link else ""
        raise URDFError(
            f"{who}mesh {uri!r} not found (looked for {path}; package_dirs: {dirs}); pass "
            "package_dirs=[folder containing the package] when loading the model"
        )
    return path


def load_mesh(robot: _urdf.RobotDescription, shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (scaled, in the mesh's own frame) [m] and triangle faces of a mesh shape.

    Raises:
        ParameterError: The shape is not a mesh.
        URDFError: The file cannot be found or read.
    """
    import trimesh

    if shape.kind != "mesh" or shape.uri is None:
        raise ParameterError(f"shape of kind {shape.kind!r} is not a mesh; give a mesh shape")
    path = resolve_uri(robot, shape.uri, shape.link)
    try:
        tm = trimesh.load(str(path), force="mesh")
    except Exception as e:  # trimesh raises assorted types on unreadable files
        raise URDFError(f"link {shape.link!r}: cannot read mesh {path} ({e})") from e
    if not isinstance(tm, trimesh.Trimesh):
        raise URDFError(f"link {shape.link!r}: mesh {path} holds no triangle mesh")
    return np.asarray(tm.vertices) * np.asarray(shape.size), np.asarray(tm.faces)


def shape_points(robot: _urdf.RobotDescription, shape: Shape) -> np.ndarray:
    """(P, 3) points spanning a shape, in the link frame [m]: a box's corners, two rings of
    32 points of a cylinder, a sphere's six extreme points, a mesh's vertices."""
    if shape.kind == "box":
        local = _BOX_CORNERS * (np.asarray(shape.size) / 2)
    elif shape.kind == "cylinder":
        r, h = shape.size[0], shape.size[1] / 2
        ang = np.linspace(0, 2 * np.pi, 33)[:-1]
        ring = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        local = np.vstack([np.column_stack([ring, np.full(32, z)]) for z in (-h, h)])
    elif shape.kind == "sphere":
        r = shape.size[0]
        local = np.vstack([np.eye(3) * r, -np.eye(3) * r])
    else:
        local, _ = load_mesh(robot, shape)
    T = shape.transform
    return local @ T[:3, :3].T + T[:3, 3]


def geometry_points(robot: _urdf.RobotDescription, link_name: str) -> np.ndarray:
    """Points on a link's collision geometry (else its visual geometry), link frame [m].

    Boxes give their corners, cylinders two rings of 32 points, spheres their six
    extreme points, meshes their vertices (an unreadable or missing mesh contributes
    nothing: this only measures a phalanx).

    Raises:
        MeshPathError: A mesh path leaves the folders the model may read.

    Returns:
        (P, 3) points; (0, 3) for a link without usable geometry.
    """
    pts = []
    for shape in shapes(robot, link_name, "collision_or_visual"):
        try:
            local = shape_points(robot, shape)
        except MeshPathError:
            raise
        except (URDFError, ImportError):
            continue
        if len(local):
            pts.append(local)
    return np.vstack(pts) if pts else np.zeros((0, 3))
