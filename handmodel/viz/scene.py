"""The static part of the viewer's scene: link visuals, the camera, labels and the legend.

Paths are meshcat paths under :data:`ROOT`; every placement is a 4x4 matrix in SI units
in the frame of the path's parent. Link visuals come from the URDF through
:func:`handmodel.description.geometry.shapes` (the one reader of ``<visual>``), meshes
through :func:`~handmodel.description.geometry.load_mesh`. The labels and the legend are
PNG images on thin boxes facing the camera.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..description import geometry
from ..exceptions import URDFError, ViewerError
from .arrows import ArrowStyle, hex_color

#: Root of everything the viewer draws.
ROOT = "/meshcat/handmodel"
#: Default colours of the links without a URDF material, alternating, RGB.
LINK_COLORS = ((0.62, 0.64, 0.68), (0.47, 0.49, 0.53))
#: meshcat's default camera vertical field of view [deg].
CAMERA_FOV = 75.0

#: A scene object: ``(path, meshcat object, 4x4 placement in the parent frame or None)``.
SceneObject = tuple[str, object, "np.ndarray | None"]


# ---------------------------------------------------------------------- link visuals
def link_objects(robot, links: Sequence[str]) -> list[SceneObject]:
    """Every URDF ``<visual>`` of ``links`` as meshcat meshes, ``links/<link>/visual<j>``.

    Links without a material take :data:`LINK_COLORS` in turn.

    Raises:
        ViewerError: A mesh file is missing or unreadable; names the link and the fix.
    """
    from meshcat.geometry import Mesh, MeshPhongMaterial

    out = []
    for i, link in enumerate(links):
        default = LINK_COLORS[i % len(LINK_COLORS)]
        for j, shape in enumerate(geometry.shapes(robot, link, "visual")):
            geo, T = _geometry(robot, shape)
            color = default if shape.rgba is None else shape.rgba[:3]
            opacity = 1.0 if shape.rgba is None else float(shape.rgba[3])
            mat = MeshPhongMaterial(color=hex_color(color), opacity=opacity)
            out.append((f"{ROOT}/links/{link}/visual{j}", Mesh(geo, mat), T))
    return out


def _geometry(robot, shape: geometry.Shape):
    """A shape as a meshcat geometry and its placement in the link frame."""
    from meshcat.geometry import Box, Cylinder, Sphere, TriangularMeshGeometry

    T = np.asarray(shape.transform, float)
    if shape.kind == "box":
        return Box(list(shape.size)), T
    if shape.kind == "cylinder":
        radius, length = shape.size
        Rx = np.eye(4)  # three.js cylinders run along y, URDF ones along z
        Rx[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
        return Cylinder(length, radius=radius), T @ Rx
    if shape.kind == "sphere":
        return Sphere(shape.size[0]), T
    try:
        vertices, faces = geometry.load_mesh(robot, shape)
    except URDFError as e:
        why = str(e).removeprefix(f"link {shape.link!r}: ")
        raise ViewerError(f"link {shape.link!r}: {why}") from e
    return TriangularMeshGeometry(vertices, faces), T


# ---------------------------------------------------------------------- camera
@dataclass(frozen=True)
class CameraView:
    """Where the scene sits and where the camera looks from, in the base frame.

    The scene is drawn rotated by ``rotation`` (base frame to meshcat's frame, whose
    ``z`` is up on screen) so that the flexion axis is horizontal and the camera, on the
    axis, faces the flexion plane whatever the axis: the identity when the axis is
    horizontal in the base frame already, else the smallest rotation that makes it so
    (a vertical axis, e.g. ``z``, is turned onto ``-y``).

    Attributes:
        offset: (3,) the point drawn at meshcat's origin [m].
        camera: (3,) camera position relative to ``offset`` [m], looking at it along the
            flexion axis, ``up`` up.
        centre: (3,) centre of the drawn points' bounding box [m].
        radius: Half the box's diagonal plus half the longest arrow [m].
        right: (3,) unit vector to the right on screen.
        up: (3,) unit vector up on screen (``rotation.T @ z``).
        rotation: (3, 3) the scene's rotation, base frame to meshcat's frame.
    """

    offset: np.ndarray
    camera: np.ndarray
    centre: np.ndarray
    radius: float
    right: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))


def scene_rotation(flexion_axis) -> np.ndarray:
    """(3, 3) the smallest rotation taking ``flexion_axis`` to a horizontal direction
    (``z`` is up on screen): the identity for a horizontal axis, a quarter turn about
    ``x`` onto ``-y`` for ``+-z``.

    Raises:
        ViewerError: The axis is not a finite non-zero vector.
    """
    a = np.asarray(flexion_axis, float).reshape(-1)
    norm = np.linalg.norm(a) if a.shape == (3,) else 0.0
    if not (np.isfinite(norm) and norm > 0):
        raise ViewerError(f"the flexion axis must be a non-zero 3-vector, got {flexion_axis!r}")
    a = a / norm
    if abs(a[2]) < 1e-12:
        return np.eye(3)
    h = np.array([a[0], a[1], 0.0])
    t = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-6 else np.array([0.0, -1.0, 0.0])
    v = np.cross(a, t)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + a @ t)  # Rodrigues: a onto t, a . t >= 0


def camera_view(points, flexion_axis, style: ArrowStyle, legend: bool) -> CameraView:
    """Centre the scene on ``points`` and look at them across the flexion plane.

    Args:
        points: (P, 3) points that must be in view [m].
        flexion_axis: (3,) the first finger's flexion axis, the viewing direction.
        style: The arrows' scale and largest force, for the room they take.
        legend: Leave room on the right for the legend (for a 4:3 window).
    """
    pts = np.asarray(points, float)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    rho = 0.5 * np.linalg.norm(hi - lo) + 0.5 * style.scale * style.max_force
    rotation = scene_rotation(flexion_axis)
    view = np.asarray(flexion_axis, float)
    view = view / np.linalg.norm(view)
    up = rotation.T @ np.array([0.0, 0.0, 1.0])
    right = np.cross(-view, up)
    right /= np.linalg.norm(right)
    tan = np.tan(np.radians(CAMERA_FOV / 2))
    if legend:
        offset = centre + 0.8 * rho * right
        dist = 1.85 * rho / (4 / 3) / tan
    else:
        offset = centre
        dist = 1.1 * rho / tan
    return CameraView(offset, dist * view, centre, float(rho), right, up, rotation)


# ---------------------------------------------------------------------- labels, legend
def label_objects(fingers, link_rotations, view: CameraView, style: ArrowStyle):
    """Phalanx numbers beside each phalanx and the legend panel, facing the camera.

    Args:
        fingers: ``[(name, Finger)]`` in drawing order; phalanges are numbered from 1
            across all of them.
        link_rotations: ``{link: (3, 3)}`` each phalanx link's rotation in the base frame.
        view: The camera (the labels face it).
        style: The colour steps and scale the legend lists.

    Returns:
        ``(objects, legend)``: :data:`SceneObject` values, and the legend node's 4x4
        placement (its panel is ``legend/panel``).
    """
    from meshcat.geometry import Box, ImageTexture, Mesh, MeshBasicMaterial, PngImage

    rho = view.radius
    R = _facing(view.camera / np.linalg.norm(view.camera), view.up)
    out: list[SceneObject] = []
    rows = []
    h = 0.16 * rho
    for number, ph in enumerate((ph for _, f in fingers for ph in f.phalanx_info), 1):
        rows.append(f"{number}: {ph.link}")
        png = _text_png(str(number), (64, 64))
        mat = MeshBasicMaterial(map=ImageTexture(PngImage(png)), transparent=True, side=0)
        T = np.eye(4)
        T[:3, :3] = link_rotations[ph.link].T @ R
        T[:3, 3] = ph.midpoint - ph.normal * 0.22 * rho + ph.axis * 0.02 * rho
        out.append((f"{ROOT}/links/{ph.link}/label", Mesh(Box([h, h, 1e-5]), mat), T))
    png, aspect = _legend_png(legend_lines(style) + rows)
    width = 1.15 * rho
    mat = MeshBasicMaterial(map=ImageTexture(PngImage(png)), transparent=True, side=0)
    out.append((f"{ROOT}/legend/panel", Mesh(Box([width, width / aspect, 1e-5]), mat), None))
    legend = np.eye(4)
    legend[:3, :3] = R
    legend[:3, 3] = view.centre + 1.75 * rho * view.right
    return out, legend


def legend_lines(style: ArrowStyle) -> list:
    """The legend's rows: text, or ``(rgb, text)`` for a colour swatch."""
    lines: list = ["contact force [N]"]
    for level in range(style.levels):
        lo, hi = style.level_range(level)
        text = f"{lo:.2f} - {hi:.2f}" if np.isfinite(hi) else f">= {lo:.2f}"
        lines.append((style.level_color(level), text))
    lines.append((style.true_color, "true / measured"))
    lines.append((style.error_color, "+- 1 std (when known)"))
    lines.append((style.range_color, "range: force not determined"))
    lines.append(f"arrow: {1000 * style.scale:.0f} mm per N")
    return lines


def _facing(look: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation of a label plane (its local z) facing along ``look``, local y ``up``."""
    z = look / np.linalg.norm(look)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()


def _png(img) -> bytes:
    import io

    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def _text_png(text: str, size: tuple[int, int]) -> bytes:
    """A number in a white disc, PNG bytes."""
    from PIL import Image, ImageDraw

    img = Image.new("RGBA", size, (255, 255, 255, 0))
    d = ImageDraw.Draw(img)
    d.ellipse(
        [1, 1, size[0] - 2, size[1] - 2],
        fill=(255, 255, 255, 230),
        outline=(60, 60, 60, 255),
        width=2,
    )
    font = _font(int(size[1] * 0.6))
    d.text((size[0] / 2, size[1] / 2), text, fill=(20, 20, 20, 255), font=font, anchor="mm")
    return _png(img)


def _legend_png(lines) -> tuple[bytes, float]:
    """The legend image (PNG bytes) and its width / height."""
    from PIL import Image, ImageDraw

    row, width = 26, 460
    img = Image.new("RGBA", (width, row * len(lines) + 12), (255, 255, 255, 235))
    d = ImageDraw.Draw(img)
    font = _font(18)
    y = 6
    for item in lines:
        if isinstance(item, tuple):
            rgb, text = item
            fill = (*tuple(round(255 * c) for c in rgb), 255)
            d.rectangle([8, y + 4, 34, y + row - 6], fill=fill)
            d.text((44, y + 2), text, fill=(20, 20, 20, 255), font=font)
        else:
            d.text((8, y + 2), item, fill=(20, 20, 20, 255), font=font)
        y += row
    return _png(img), img.width / img.height
