"""Force arrows: length from a stated N-to-metre scale, colour by magnitude.

An arrow stands for a force ``F`` [N] applied at a point ``p`` [m] along a unit
direction ``d``: its tail is at ``p``, its tip at ``p + scale * |F| * d``. The unit arrow
is drawn once along meshcat's (three.js's) cylinder axis, local ``+y``, from 0 to 1 m;
:func:`arrow_matrix` stretches it along that axis only, so the thickness does not change
with the force (the head's length does, it is a fixed fraction of the arrow).

Colour comes from a discrete yellow-orange-red ramp of :attr:`ArrowStyle.levels` steps over
``[0, max_force]`` (forces above the top take the last step), so that a legend can list the
steps and a replayed animation shows the same colours as the live view. Forces at or below
:attr:`ArrowStyle.min_force` are hidden.

An uncertain force ``F`` with standard deviation ``s`` [N] also gets an error bar on its
arrow's axis, from ``scale * (|F| - s)`` to ``scale * (|F| + s)`` beyond the tail (it
reaches behind the tail when ``s > |F|``), a thin cylinder ending in two discs across the
arrow, in :attr:`ArrowStyle.error_color` (:func:`unit_error_bar_parts`,
:func:`error_bar_offsets`).

A force the torques do not determine (a hand whose fingers share a coordinate,
:class:`~handmodel.estimation.shared.SharedHandEstimator`) has no arrow: its range, the
least and greatest force ``[lo, hi]`` [N] over every solution, is drawn as a translucent
bar along the contact normal from ``scale * lo`` to ``scale * hi`` beyond the contact
point, with end discs, in :attr:`ArrowStyle.range_color` (an unbounded ``hi`` is drawn
to ``max_force``).

Each phalanx has four arrow nodes (:func:`arrow_objects`): ``estimated`` (one child per
colour step, ``level<k>``, at most one visible), ``true``, ``error`` and ``range``. One
:class:`ArrowState` per drawing target (the live scene, or one animation) knows what each
node shows and turns the next instant into the :class:`Change` values that take it
there; the live view sends them as meshcat commands, an animation as key frames.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError, ParameterError

#: Largest size a style may ask for [m] (and arrow scale [m/N], and the arrow of
#: ``max_force``), and the longest arrow drawn [m]: beyond them the scene's numbers lose
#: all precision (and overflow into NaN), so the force or the scale is wrong.
MAX_SIZE = 1.0e3

#: End points of the estimated-force ramp, RGB in [0, 1]: light yellow to dark red.
RAMP_LOW = (1.0, 0.85, 0.0)
RAMP_MID = (1.0, 0.45, 0.0)
RAMP_HIGH = (0.75, 0.0, 0.0)


def _rgb(value, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any((arr < 0) | (arr > 1)):
        raise ParameterError(f"{name} must be 3 numbers in [0, 1] (RGB), got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class ArrowStyle:
    """How forces become arrows.

    Attributes:
        scale: Arrow length per newton [m/N].
        max_force: Force at the top of the colour ramp [N].
        levels: Number of colour steps over ``[0, max_force]``.
        radius: Shaft radius [m].
        head_radius: Head radius [m].
        head_fraction: Head length as a fraction of the arrow length, in (0, 1).
        min_force: Forces at or below this are hidden [N].
        true_color: RGB of the true or measured force arrows, in [0, 1].
        true_offset: Distance the true-force arrow is drawn beside the estimate, along
            the phalanx [m].
        error_color: RGB of the error bars (force +- one standard deviation), in [0, 1].
        error_radius: Radius of an error bar [m]; its end discs are ``2 * error_radius``
            thick.
        error_cap: Radius of an error bar's end discs [m].
        range_color: RGB of the force-range bars, in [0, 1].
        range_opacity: Opacity of the force-range bars, in (0, 1].
        range_radius: Radius of a force-range bar [m] (its end discs: ``error_cap``).
    """

    scale: float = 0.05
    max_force: float = 1.0
    levels: int = 8
    radius: float = 0.0008
    head_radius: float = 0.002
    head_fraction: float = 0.3
    min_force: float = 1e-6
    true_color: tuple[float, float, float] = (0.1, 0.4, 1.0)
    true_offset: float = 0.005
    error_color: tuple[float, float, float] = (0.0, 0.6, 0.2)
    error_radius: float = 0.0004
    error_cap: float = 0.003
    range_color: tuple[float, float, float] = (0.55, 0.1, 0.85)
    range_opacity: float = 0.45
    range_radius: float = 0.0015

    def __post_init__(self) -> None:
        sizes = ("radius", "head_radius", "error_radius", "error_cap", "range_radius")
        for name in ("scale", "max_force", *sizes):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"ArrowStyle.{name} must be a positive number, got {v!r}")
        for name in ("scale", *sizes):
            if getattr(self, name) > MAX_SIZE:
                raise ParameterError(
                    f"ArrowStyle.{name} must be at most {MAX_SIZE:g} (arrows.MAX_SIZE), got "
                    f"{getattr(self, name)!r}"
                )
        if self.scale * self.max_force > MAX_SIZE:
            raise ParameterError(
                f"ArrowStyle: the arrow of max_force, scale * max_force = "
                f"{self.scale * self.max_force:g} m, exceeds {MAX_SIZE:g} m; lower scale or "
                "max_force"
            )
        if not (np.isfinite(self.min_force) and self.min_force >= 0):
            raise ParameterError(f"ArrowStyle.min_force must be >= 0 [N], got {self.min_force!r}")
        if not 0 < self.head_fraction < 1:
            raise ParameterError(
                f"ArrowStyle.head_fraction must be in (0, 1), got {self.head_fraction!r}"
            )
        if int(self.levels) != self.levels or self.levels < 1:
            raise ParameterError(f"ArrowStyle.levels must be an integer >= 1, got {self.levels!r}")
        if not (np.isfinite(self.true_offset) and abs(self.true_offset) <= MAX_SIZE):
            raise ParameterError(
                f"ArrowStyle.true_offset must be finite, at most {MAX_SIZE:g} m, got "
                f"{self.true_offset!r}"
            )
        object.__setattr__(self, "true_color", _rgb(self.true_color, "ArrowStyle.true_color"))
        object.__setattr__(self, "error_color", _rgb(self.error_color, "ArrowStyle.error_color"))
        object.__setattr__(self, "range_color", _rgb(self.range_color, "ArrowStyle.range_color"))
        if not (np.isfinite(self.range_opacity) and 0 < self.range_opacity <= 1):
            raise ParameterError(
                f"ArrowStyle.range_opacity must be in (0, 1], got {self.range_opacity!r}"
            )

    def level(self, force) -> np.ndarray:
        """Colour step of each force: ``-1`` hidden, else ``0 .. levels - 1``.

        Args:
            force: Force magnitudes [N], any shape.
        """
        f = np.asarray(force, float)
        step = np.floor(f / self.max_force * self.levels).astype(int)
        step = np.clip(step, 0, self.levels - 1)
        return np.where(f > self.min_force, step, -1)

    def level_color(self, level: int) -> tuple[float, float, float]:
        """RGB of colour step ``level`` (the ramp at the step's centre)."""
        return ramp((level + 0.5) / self.levels)

    def level_range(self, level: int) -> tuple[float, float]:
        """Force interval of colour step ``level`` [N] (the last one is open above)."""
        w = self.max_force / self.levels
        hi = np.inf if level == self.levels - 1 else (level + 1) * w
        return level * w, hi

    def length(self, force) -> np.ndarray:
        """Arrow length [m] of forces [N]: ``scale * |force|``."""
        return self.scale * np.abs(np.asarray(force, float))

    def check_drawable(self, force, what: str = "forces") -> None:
        """Raise unless every arrow of ``force`` [N] is at most :data:`MAX_SIZE` long.

        Raises:
            InputError: Naming ``what``, the largest force and the scale.
        """
        f = np.abs(np.asarray(force, float))
        if f.size and not np.max(f) * self.scale <= MAX_SIZE:
            raise InputError(
                f"{what}: a force of {np.max(f):g} N at scale {self.scale:g} m/N makes an arrow "
                f"longer than {MAX_SIZE:g} m, which cannot be drawn; check the forces, or "
                "lower ArrowStyle(scale=...)",
                what,
            )


def ramp(t: float) -> tuple[float, float, float]:
    """The estimated-force colour ramp at ``t`` in [0, 1] (clipped): yellow, orange, red."""
    t = float(np.clip(t, 0.0, 1.0))
    lo, mid, hi = (np.array(c) for c in (RAMP_LOW, RAMP_MID, RAMP_HIGH))
    c = lo + (mid - lo) * (2 * t) if t <= 0.5 else mid + (hi - mid) * (2 * t - 1)
    return (float(c[0]), float(c[1]), float(c[2]))


def hex_color(rgb) -> int:
    """RGB in [0, 1] to the ``0xRRGGBB`` integer meshcat materials take."""
    r, g, b = (round(255 * float(np.clip(v, 0, 1))) for v in rgb)
    return (r << 16) | (g << 8) | b


def frame_with_y(direction) -> np.ndarray:
    """A rotation whose ``y`` column is the unit ``direction`` (x, z completing it)."""
    d = np.asarray(direction, float)
    n = np.linalg.norm(d)
    if not np.isfinite(n) or n < 1e-12:
        raise ParameterError(f"an arrow direction must be a non-zero vector, got {direction!r}")
    y = d / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return np.column_stack([x, y, z])


def arrow_matrix(point, direction, length: float) -> np.ndarray:
    """4x4 placement of the unit arrow: tail at ``point`` [m], along ``direction``,
    ``length`` [m] long (a zero length gives a degenerate but finite matrix)."""
    T = np.eye(4)
    T[:3, :3] = frame_with_y(direction) * np.array([1.0, float(length), 1.0])
    T[:3, 3] = np.asarray(point, float)
    return T


def unit_arrow_parts(style: ArrowStyle):
    """The unit arrow's parts: ``[(name, geometry, offset 4x4)]``, along ``+y`` from
    0 to 1 m: a shaft then a cone-shaped head (meshcat geometries)."""
    from meshcat.geometry import Cylinder

    h = style.head_fraction
    shaft = Cylinder(1.0 - h, radius=style.radius)
    head = Cylinder(h, radiusTop=0.0, radiusBottom=style.head_radius)
    t_shaft, t_head = np.eye(4), np.eye(4)
    t_shaft[1, 3] = (1.0 - h) / 2
    t_head[1, 3] = 1.0 - h / 2
    return [("shaft", shaft, t_shaft), ("head", head, t_head)]


def unit_error_bar_parts(style: ArrowStyle, radius: float | None = None):
    """The error bar's parts ``[(name, geometry)]``, centred on 0 along ``+y``: a bar
    1 m long (``"bar"``, of ``radius``, default ``style.error_radius``) and the discs at
    its low and high ends (``"low"``, ``"high"``), placed by :func:`error_bar_offsets`
    (a force-range bar has the same parts)."""
    from meshcat.geometry import Cylinder

    cap = Cylinder(2 * style.error_radius, radius=style.error_cap)
    bar = Cylinder(1.0, radius=style.error_radius if radius is None else radius)
    return [("bar", bar), ("low", cap), ("high", cap)]


def error_bar_offsets(length: float, half: float) -> dict[str, np.ndarray]:
    """4x4 placements of the error bar's parts in the arrow's frame (tail at 0, along
    ``+y``): the bar from ``length - half`` to ``length + half`` [m], the discs at its
    ends.

    Args:
        length: Arrow length, ``scale * |F|`` [m].
        half: Half the bar's length, ``scale * s`` for a standard deviation ``s`` [m].
    """
    out = {}
    for name, y, sy in (
        ("bar", length, 2 * half),
        ("low", length - half, 1.0),
        ("high", length + half, 1.0),
    ):
        T = np.eye(4)
        T[1, 1] = sy
        T[1, 3] = y
        out[name] = T
    return out


def arrow_objects(style: ArrowStyle) -> Iterator[tuple[str, object, np.ndarray | None]]:
    """The meshcat objects of one phalanx's arrows, all hidden until an update shows them.

    Yields:
        ``(node, mesh, offset)``: the node below the phalanx's arrow root
        (``"estimated/level3/head"``, ``"true/shaft"``, ``"error/bar"``, ...), its
        meshcat mesh, and its fixed 4x4 offset in the node's frame (``None`` for the error
        bar's parts, which :class:`ArrowState` places).
    """
    from meshcat.geometry import Mesh, MeshPhongMaterial

    parts = unit_arrow_parts(style)
    for level in range(style.levels):
        mat = MeshPhongMaterial(color=hex_color(style.level_color(level)))
        for name, geo, T in parts:
            yield f"estimated/level{level}/{name}", Mesh(geo, mat), T
    mat = MeshPhongMaterial(color=hex_color(style.true_color))
    for name, geo, T in parts:
        yield f"true/{name}", Mesh(geo, mat), T
    mat = MeshPhongMaterial(color=hex_color(style.error_color))
    for name, geo in unit_error_bar_parts(style):
        yield f"error/{name}", Mesh(geo, mat), None
    mat = MeshPhongMaterial(
        color=hex_color(style.range_color), transparent=True, opacity=style.range_opacity
    )
    for name, geo in unit_error_bar_parts(style, style.range_radius):
        yield f"range/{name}", Mesh(geo, mat), None


def hidden_nodes(style: ArrowStyle) -> list[str]:
    """The arrow nodes hidden while no force is drawn: every colour step, ``true``,
    ``error``, ``range``."""
    return [*(f"estimated/level{lv}" for lv in range(style.levels)), "true", "error", "range"]


def range_ends(style: ArrowStyle, span) -> tuple[float, float] | None:
    """``(lo, hi)`` [N] of a force range as drawn (``hi`` infinite: ``max_force``), or
    ``None`` when there is none to draw (``None``, ``nan``, or ``hi`` at or below
    ``min_force``)."""
    if span is None:
        return None
    lo, hi = float(span[0]), float(span[1])
    if not (np.isfinite(lo) and hi > style.min_force):
        return None
    return lo, hi if np.isfinite(hi) else max(lo, style.max_force)


@dataclass(frozen=True, eq=False)
class Change:
    """One update of an arrow node: a visibility, or a placement.

    A placement puts the node's origin at ``position`` [m] with the rotation
    ``rotation`` (``None``: unrotated) and stretches it by ``stretch`` along its local
    ``y`` (the arrow's axis).

    Attributes:
        node: Path below the phalanx's arrow root (``"estimated"``, ``"error/high"``, ...).
        visible: The new visibility, or ``None`` for a placement.
        position: (3,) origin in the parent frame [m] (placements only).
        rotation: (3, 3) rotation in the parent frame, or ``None``.
        stretch: Scale along the local ``y`` axis.
    """

    node: str
    visible: bool | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    stretch: float = 1.0

    def matrix(self) -> np.ndarray:
        """The placement as one 4x4 matrix (the ``y`` column stretched)."""
        T = np.eye(4)
        if self.rotation is not None:
            T[:3, :3] = self.rotation
        T[:3, 1] *= self.stretch
        if self.position is not None:
            T[:3, 3] = self.position
        return T


class ArrowState:
    """What every phalanx's arrows show, and the changes to the next instant.

    Args:
        style: How forces become arrows.
        level: Colour step every estimated arrow starts at (``-1``: hidden); ``None``:
            unknown, the first update sets every step's visibility.
        true: Whether every true-force arrow starts visible; ``None``: unknown.
        error: Whether every error bar starts visible; ``None``: unknown.

    The live scene starts with every arrow hidden (the defaults); an animation starts
    unknown, so that its first frame sets what it replays from.
    """

    def __init__(
        self,
        style: ArrowStyle,
        *,
        level: int | None = -1,
        true: bool | None = False,
        error: bool | None = False,
        span: bool | None = False,
    ) -> None:
        self.style = style
        self._start = (level, true, error, span)
        self._levels: dict[str, int | None] = {}
        self._true: dict[str, bool | None] = {}
        self._error: dict[str, bool | None] = {}
        self._span: dict[str, bool | None] = {}

    def clear(self) -> None:
        """Back to the starting state (after the scene was reset to it)."""
        self._levels.clear()
        self._true.clear()
        self._error.clear()
        self._span.clear()

    def update(
        self,
        key: str,
        point,
        direction,
        force: float,
        *,
        std: float | None = None,
        true: float | None = None,
        true_point=None,
        true_direction=None,
        span=None,
    ) -> list[Change]:
        """The changes that draw one phalanx's forces at the next instant.

        Args:
            key: The phalanx's arrow root (one per phalanx).
            point: (3,) tail of the estimated force's arrow [m].
            direction: (3,) unit direction of a positive ``force``.
            force: The estimated force [N]; a negative one points the other way.
            std: Its standard deviation [N], or ``None``: an error bar when positive.
            true: The true or measured force [N], or ``None``.
            true_point: (3,) tail of its arrow [m].
            true_direction: (3,) unit direction of a positive ``true``.
            span: ``(lo, hi)`` [N], the range of a force the torques do not determine,
                drawn along ``direction``; ``None`` or ``nan``: none.
        """
        s = self.style
        out: list[Change] = []
        level = int(s.level(abs(force)))
        rotation = frame_with_y(np.sign(force) * direction) if level >= 0 else None
        bar = bool(level >= 0 and std is not None and std > 0)
        if bar and std is not None:
            out.append(Change("error", position=point, rotation=rotation))
            for name, M in error_bar_offsets(float(s.length(force)), s.scale * std).items():
                out.append(Change(f"error/{name}", position=M[:3, 3], stretch=float(M[1, 1])))
        out += self._visibility(self._error, key, "error", bar, self._start[2])
        if level >= 0:
            out.append(
                Change(
                    "estimated", position=point, rotation=rotation, stretch=float(s.length(force))
                )
            )
        out += self._level_changes(key, level)
        shown = bool(true is not None and abs(true) > s.min_force)
        if shown and true is not None:
            R = frame_with_y(np.sign(true) * np.asarray(true_direction, float))
            out.append(
                Change("true", position=true_point, rotation=R, stretch=float(s.length(true)))
            )
        out += self._visibility(self._true, key, "true", shown, self._start[1])
        ends = range_ends(s, span)
        if ends is not None:
            lo, hi = ends
            R = frame_with_y(direction)
            out.append(Change("range", position=point, rotation=R))
            centre, half = s.scale * 0.5 * (lo + hi), s.scale * 0.5 * (hi - lo)
            for name, M in error_bar_offsets(centre, half).items():
                out.append(Change(f"range/{name}", position=M[:3, 3], stretch=float(M[1, 1])))
        out += self._visibility(self._span, key, "range", ends is not None, self._start[3])
        return out

    @staticmethod
    def _visibility(known: dict, key: str, node: str, visible: bool, start) -> list[Change]:
        if known.get(key, start) == visible:
            return []
        known[key] = visible
        return [Change(node, visible=visible)]

    def _level_changes(self, key: str, level: int) -> list[Change]:
        previous = self._levels.get(key, self._start[0])
        if previous == level:
            return []
        self._levels[key] = level
        return [
            Change(f"estimated/level{lv}", visible=lv == level)
            for lv in range(self.style.levels)
            if previous is None or lv in (previous, level)
        ]
