"""The browser viewer: a finger or hand with its contact forces, live or as one HTML page.

Scene (meshcat paths under ``/meshcat/handmodel``, SI units, the base frame of the URDF
root link shifted so that the finger's centre is at meshcat's origin):

* ``links/<link>``: each link frame placed by Pinocchio's forward kinematics of
  ``finger.full_configuration(q)``; its URDF ``<visual>`` shapes below it (boxes,
  cylinders, spheres, meshes with ``package://`` paths resolved through the finger's
  ``package_dirs``).
* ``forces/<finger>/<k>/estimated``: the force phalanx ``k`` exerts on the object, an
  arrow with its tail at the contact point, along the contact direction, of length
  ``style.scale * |F|`` [m/N] and coloured by magnitude (see :mod:`.arrows`); hidden
  when the force is zero. ``.../true`` is the true or measured force in
  ``style.true_color``, drawn ``style.true_offset`` beside it along the phalanx.
  ``.../error``: when the force's standard deviation ``s`` [N] is known, an error bar on
  the estimated arrow's axis from ``style.scale * (|F| - s)`` to ``style.scale * (|F| + s)``
  beyond the contact point, with end discs, in ``style.error_color``; hidden when the
  force is zero or ``s`` is unknown or zero.
* ``labels``: the phalanx numbers beside each phalanx and a legend (colour steps in N,
  the arrow scale, which number is which link).

Live updates go to a meshcat server bound to the loopback interface
(:class:`~handmodel.viz.server.MeshcatServer`). Every command is also kept in an
in-process :class:`~handmodel.viz.server.SceneRecord`, so :meth:`ForceViewer.save_html`
works with or without a server, and after the server went away.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..exceptions import InputError, UnknownNameError, ViewerError
from .arrows import (
    ArrowStyle,
    arrow_matrix,
    error_bar_offsets,
    frame_with_y,
    hex_color,
    unit_arrow_parts,
    unit_error_bar_parts,
)
from .server import Connection, MeshcatServer, SceneRecord

ROOT = "/meshcat/handmodel"
#: Default colours of the finger's links without a URDF material, alternating, RGB.
LINK_COLORS = ((0.62, 0.64, 0.68), (0.47, 0.49, 0.53))
#: meshcat's default camera vertical field of view [deg].
CAMERA_FOV = 75.0


class ViewerWarning(UserWarning):
    """The viewer lost its server; drawing goes on in the in-process scene record."""


def _fingers(obj) -> list[tuple[str, object]]:
    fingers = getattr(obj, "fingers", None)
    if fingers is None:
        if not hasattr(obj, "full_configuration") or not hasattr(obj, "contact_frames"):
            raise ViewerError(
                f"ForceViewer needs a Finger or a hand with a .fingers mapping, got "
                f"{type(obj).__name__}"
            )
        return [(getattr(obj, "name", "finger"), obj)]
    if not isinstance(fingers, Mapping) or not fingers:
        raise ViewerError("a hand's .fingers must be a non-empty mapping {name: Finger}")
    items = list(fingers.items())
    model = items[0][1].model
    for name, f in items[1:]:
        if f.model is not model:
            raise ViewerError(
                f"finger {name!r} does not share the hand's Pinocchio model; build the "
                "fingers from one URDF (Finger.from_description with the same robot)"
            )
    return [(str(k), f) for k, f in items]


class ForceViewer:
    """A finger or hand and its contact forces in the browser, through meshcat.

    Args:
        finger: A :class:`~handmodel.Finger`, or a hand: any object with a ``.fingers``
            mapping ``{name: Finger}`` whose fingers share one Pinocchio model.
        host: Interface the live server listens on; the default is reachable from this
            machine only.
        port: HTTP port of the live server; ``None`` takes the first free one from 7000.
        serve: Start a live server. With ``False`` the scene is only recorded, for
            :meth:`save_html`.
        style: Arrow scale [m/N], colour steps, sizes: an :class:`ArrowStyle`.
        labels: Draw phalanx numbers and a legend.
        timeout: Seconds any request to the server may take [s].

    Attributes:
        url: The live page (``None`` without a server).
        offset: (3,) the base-frame point drawn at meshcat's origin [m].
        camera: (3,) camera position relative to that point, in the base frame [m]; the
            camera looks at the point with the base frame's ``z`` up.
        connected: Whether live updates still reach the server.

    Raises:
        ViewerError: The port is busy, or the server cannot start; a mesh file is missing.
    """

    def __init__(
        self,
        finger,
        host: str = "127.0.0.1",
        port: int | None = None,
        *,
        serve: bool = True,
        style: ArrowStyle | None = None,
        labels: bool = True,
        timeout: float = 2.0,
    ) -> None:
        import pinocchio as pin

        self._pin = pin
        self.fingers = _fingers(finger)
        self._hand = finger if hasattr(finger, "fingers") else None
        first = self.fingers[0][1]
        self.robot = first.robot
        self.model = first.model
        self.data = self.model.createData()
        self.style = style or ArrowStyle()
        self.labels = bool(labels)
        self._record = SceneRecord()
        self._server: MeshcatServer | None = None
        self._conn: Connection | None = None
        self._reported = False
        self._closed = False
        self._levels: dict[tuple[str, int], int] = {}
        self._true_shown: dict[tuple[str, int], bool] = {}
        self._error_shown: dict[tuple[str, int], bool] = {}
        self._animated = False
        self._links = [lk for lk in self.robot.links if self.robot.link(lk).visuals]
        self._fids = [self.model.getFrameId(lk, pin.BODY) for lk in self._links]
        self.url: str | None = None
        if serve:
            self._server = MeshcatServer(host, port)
            self._conn = Connection(self._server.zmq_url, timeout)
            self.url = self._server.web_url
        try:
            self._build_scene()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ plumbing
    @property
    def connected(self) -> bool:
        """Whether live updates still reach the server (``False`` without one)."""
        return self._conn is not None

    def browsers(self) -> int:
        """Number of browser pages connected to the live server now (0 without one).

        Answers at once (meshcat's own ``wait()`` blocks until a browser connects)."""
        if self._conn is None:
            return 0
        try:
            return int(self._conn.request([b"clients"]).decode())
        except ViewerError as e:
            self._lost(str(e))
            return 0

    def _send(self, cmd: dict) -> None:
        import umsgpack

        if self._closed:
            raise ViewerError("the viewer is closed; create a new ForceViewer")
        frames = [cmd["type"].encode(), cmd["path"].encode(), umsgpack.packb(cmd)]
        self._record.handle(frames)
        if self._conn is None:
            return
        if self._server is not None and not self._server.running:
            self._lost("the meshcat server process has exited")
            return
        try:
            self._conn.request(frames)
        except ViewerError as e:
            self._lost(str(e))

    def _lost(self, why: str) -> None:
        if self._conn is not None:
            self._conn.close()
        self._conn = None
        if not self._reported:
            self._reported = True
            warnings.warn(
                f"live view lost ({why}); the scene is still recorded for save_html()",
                ViewerWarning,
                stacklevel=4,
            )

    def _object(self, path: str, obj) -> None:
        self._send({"type": "set_object", "object": obj.lower(), "path": path})

    def _transform(self, path: str, T: np.ndarray) -> None:
        self._send({"type": "set_transform", "path": path, "matrix": T.T.reshape(-1).tolist()})

    def _property(self, path: str, key: str, value) -> None:
        self._send({"type": "set_property", "path": path, "property": key, "value": value})

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        from meshcat.geometry import Mesh, MeshPhongMaterial

        self._property("/Background", "top_color", [1.0, 1.0, 1.0])
        self._property("/Background", "bottom_color", [1.0, 1.0, 1.0])
        self._property("/Grid", "visible", False)
        self._property("/Axes", "visible", False)
        for i, link in enumerate(self._links):
            default = LINK_COLORS[i % len(LINK_COLORS)]
            for j, (geometry, T, rgba) in enumerate(_visuals(self.robot, link)):
                color = default if rgba is None else rgba[:3]
                opacity = 1.0 if rgba is None else float(rgba[3])
                mat = MeshPhongMaterial(color=hex_color(color), opacity=opacity)
                path = f"{ROOT}/links/{link}/visual{j}"
                self._object(path, Mesh(geometry, mat))
                self._transform(path, T)
        s = self.style
        parts = unit_arrow_parts(s)
        for fname, f in self.fingers:
            for k in range(f.m):
                base = f"{ROOT}/forces/{fname}/{k}"
                for level in range(s.levels):
                    mat = MeshPhongMaterial(color=hex_color(s.level_color(level)))
                    node = f"{base}/estimated/level{level}"
                    for name, geo, T in parts:
                        self._object(f"{node}/{name}", Mesh(geo, mat))
                        self._transform(f"{node}/{name}", T)
                    self._property(node, "visible", False)
                mat = MeshPhongMaterial(color=hex_color(s.true_color))
                for name, geo, T in parts:
                    self._object(f"{base}/true/{name}", Mesh(geo, mat))
                    self._transform(f"{base}/true/{name}", T)
                self._property(f"{base}/true", "visible", False)
                mat = MeshPhongMaterial(color=hex_color(s.error_color))
                for name, geo in unit_error_bar_parts(s):
                    self._object(f"{base}/error/{name}", Mesh(geo, mat))
                self._property(f"{base}/error", "visible", False)
        q0 = [np.clip(0.5 * (f.lower + f.upper), -1.0, 1.0) for _, f in self.fingers]
        q0 = [np.where(np.isfinite(q), q, 0.0) for q in q0]
        self._place_camera(q0)
        self._place_links(self._full(q0))
        if self.labels:
            self._draw_labels()

    def _place_camera(self, q0) -> None:
        """Centre the scene on the finger and look at it across its flexion plane."""
        pin = self._pin
        pts = []
        for q in ([np.zeros(f.n) for _, f in self.fingers], q0):
            pin.framesForwardKinematics(self.model, self.data, self._full(q))
            pts += [self.data.oMf[i].translation.copy() for i in self._fids]
            for (_, f), qf in zip(self.fingers, q):
                pts += list(f.contact_points(qf))
        pts = np.array(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre = 0.5 * (lo + hi)
        rho = 0.5 * np.linalg.norm(hi - lo) + 0.5 * self.style.scale * self.style.max_force
        axis = self.fingers[0][1].flexion_axis
        view = axis if abs(axis[2]) < 0.9 else np.array([0.0, -1.0, 0.0])
        view = view / np.linalg.norm(view)
        right = np.cross(-view, np.array([0.0, 0.0, 1.0]))
        right /= np.linalg.norm(right)
        tan = np.tan(np.radians(CAMERA_FOV / 2))
        if self.labels:  # room on the right for the legend, for a 4:3 window
            self.offset = centre + 0.8 * rho * right
            dist = 1.85 * rho / (4 / 3) / tan
        else:
            self.offset = centre
            dist = 1.1 * rho / tan
        self._centre, self._rho, self._right = centre, rho, right
        self.camera = dist * view
        root = np.eye(4)
        root[:3, 3] = -self.offset
        self._transform(ROOT, root)
        self.set_camera(self.camera)

    def set_camera(self, position) -> None:
        """Put the camera at ``position`` [m] (base frame axes, relative to
        :attr:`offset`), looking at :attr:`offset` with ``z`` up."""
        p = np.asarray(position, float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"camera position must be 3 finite numbers [m], got {position!r}")
        self.camera = p
        # meshcat's camera sits in a frame rotated +90 deg about x (three.js is y-up)
        self._property("/Cameras/default/rotated/<object>", "position", [p[0], p[2], -p[1]])

    def _draw_labels(self) -> None:
        from meshcat.geometry import Box, ImageTexture, Mesh, MeshBasicMaterial, PngImage

        rho = self._rho
        look = self.camera / np.linalg.norm(self.camera)
        R = _facing(look)
        number = 0
        rows = []
        for _fname, f in self.fingers:
            for _k, ph in enumerate(f.phalanx_info):
                number += 1
                rows.append(f"{number}: {ph.link}")
                h = 0.16 * rho
                png = _text_png(str(number), (64, 64))
                mat = MeshBasicMaterial(map=ImageTexture(PngImage(png)), transparent=True, side=0)
                path = f"{ROOT}/links/{ph.link}/label"
                self._object(path, Mesh(Box([h, h, 1e-5]), mat))
                T = np.eye(4)
                Rl = self._link_rotation(ph.link)
                T[:3, :3] = Rl.T @ R
                T[:3, 3] = ph.midpoint - ph.normal * 0.22 * rho + ph.axis * 0.02 * rho
                self._transform(path, T)
        s = self.style
        lines = ["contact force [N]"]
        for level in range(s.levels):
            lo, hi = s.level_range(level)
            lines.append(
                (
                    s.level_color(level),
                    f"{lo:.2f} - {hi:.2f}" if np.isfinite(hi) else f">= {lo:.2f}",
                )
            )
        lines.append((s.true_color, "true / measured"))
        lines.append((s.error_color, "+- 1 std (when known)"))
        lines.append(f"arrow: {1000 * s.scale:.0f} mm per N")
        lines += rows
        png, aspect = _legend_png(lines)
        width = 1.15 * rho
        mat = MeshBasicMaterial(map=ImageTexture(PngImage(png)), transparent=True, side=0)
        self._object(f"{ROOT}/legend/panel", Mesh(Box([width, width / aspect, 1e-5]), mat))
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = self._centre + 1.75 * rho * self._right
        self._transform(f"{ROOT}/legend", T)

    def _link_rotation(self, link: str) -> np.ndarray:
        pin = self._pin
        fid = self.model.getFrameId(link, pin.BODY)
        return self.data.oMf[fid].rotation.copy()

    # ------------------------------------------------------------------ inputs
    def _split(self, value, what: str, sizes: Sequence[int]) -> list[np.ndarray]:
        names = [n for n, _ in self.fingers]
        if isinstance(value, Mapping):
            missing = [n for n in names if n not in value]
            for key in value:
                if key not in names:
                    raise UnknownNameError("finger", str(key), names, f"in {what}")
            if missing:
                raise InputError(f"{what} has no entry for finger(s) {', '.join(missing)}", what)
            parts = [value[n] for n in names]
        elif len(self.fingers) == 1:
            parts = [value]
        else:
            arr = np.asarray(value, float).reshape(-1)
            if arr.size != sum(sizes):
                raise InputError(
                    f"{what} for a hand must be {{finger: values}} or {sum(sizes)} numbers "
                    f"(fingers {', '.join(names)} in order), got {arr.size}",
                    what,
                )
            parts = np.split(arr, np.cumsum(sizes)[:-1])
        out = []
        for p, size, name in zip(parts, sizes, names):
            arr = np.asarray(getattr(p, "forces", p), float)
            if arr.ndim == 2 and arr.shape[0] == 1:
                arr = arr[0]
            if arr.shape != (size,) or not np.all(np.isfinite(arr)):
                raise InputError(
                    f"{what} of finger {name!r} must be {size} finite numbers, got shape "
                    f"{arr.shape}",
                    what,
                )
            out.append(arr)
        return out

    def _full(self, qs: Sequence[np.ndarray]) -> np.ndarray:
        """The model configuration from each finger's coordinates."""
        if self._hand is not None and hasattr(self._hand, "full_configuration"):
            try:
                return np.asarray(self._hand.full_configuration(np.concatenate(qs)), float)
            except Exception:  # a hand-like object with another signature: combine below
                pass
        first = self.fingers[0][1]
        full = np.array(first.coupling.c, float)
        for (_, f), q in zip(self.fingers, qs):
            moved = np.any(np.abs(f.S) > 0, axis=1)
            full[moved] = f.full_configuration(q)[moved]
        return full

    def _place_links(self, full: np.ndarray) -> None:
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, full)
        for link, fid in zip(self._links, self._fids):
            self._transform(f"{ROOT}/links/{link}", self.data.oMf[fid].homogeneous)

    def _arrows(self, qs, forces, true_forces, estimates, stds=None) -> list:
        """Per finger, per phalanx: (point, direction, along, force, true force, std)."""
        out = []
        for i, (fname, f) in enumerate(self.fingers):
            q = qs[i]
            est = estimates[i]
            if est is not None and getattr(est, "points", None) is not None:
                pts = np.asarray(est.points, float).reshape(f.m, 3)
                dirs = np.asarray(est.directions, float).reshape(f.m, 3)
            else:
                pts, dirs, _ = f.contact_frames(q)
                pts, dirs = pts[0], dirs[0]
            _, rot, _ = f.kinematics(q)
            along = np.einsum("kij,kj->ki", rot[0], f.phalanx_directions)
            tf = None if true_forces is None else true_forces[i]
            sd = None if stds is None else stds[i]
            for k in range(f.m):
                out.append(
                    (
                        fname,
                        k,
                        pts[k],
                        dirs[k],
                        along[k],
                        forces[i][k],
                        None if tf is None else tf[k],
                        None if sd is None else sd[k],
                    )
                )
        return out

    # ------------------------------------------------------------------ public
    def show(self, q, forces=None, true_forces=None, *, std=None) -> None:
        """Draw one posture with its forces.

        Args:
            q: The finger's coordinates (n,) [rad]; for a hand ``{finger: q}`` or all
                fingers' coordinates concatenated in ``hand.fingers`` order.
            forces: Force of each phalanx on the object [N] (m,), or an
                :class:`~handmodel.Estimate` (its contact points and directions are
                used, and its ``std`` when it has a covariance, see
                ``ContactEstimator.estimate(..., noise=...)``); for a hand, a mapping or
                the concatenation. ``None``: no arrows.
            true_forces: True or measured forces [N], drawn beside in another colour.
            std: Standard deviation of each force [N] (m,), >= 0, shaped like
                ``forces``; overrides the Estimate's. Each arrow with a known, non-zero
                ``std`` gets an error bar over ``force +- std`` (``style.error_color``).

        If the server has gone away, the first call reports it (a :class:`ViewerWarning`)
        and every call goes on recording the scene; nothing raises or blocks.

        Raises:
            InputError: A value has the wrong shape or is not finite; ``std`` < 0.
        """
        sizes_n = [f.n for _, f in self.fingers]
        sizes_m = [f.m for _, f in self.fingers]
        forces, true_forces = self._per_finger(forces), self._per_finger(true_forces)
        qs = self._split(q, "q", sizes_n)
        if forces is None:
            fs = [np.zeros(m) for m in sizes_m]
            ests = [None] * len(self.fingers)
        else:
            ests = self._estimates(forces)
            fs = self._split(forces, "forces", sizes_m)
        ts = None if true_forces is None else self._split(true_forces, "true_forces", sizes_m)
        sds = self._stds(std, ests, sizes_m)
        if self._animated:
            self._stop_animation()
        self._place_links(self._full(qs))
        s = self.style
        for fname, k, p, d, u, F, Ft, sd in self._arrows(qs, fs, ts, ests, sds):
            base = f"{ROOT}/forces/{fname}/{k}"
            level = int(s.level(abs(F)))
            bar = bool(level >= 0 and sd is not None and sd > 0)
            if bar:
                self._transform(f"{base}/error", arrow_matrix(p, np.sign(F) * d, 1.0))
                for name, T in error_bar_offsets(s.length(F), s.scale * sd).items():
                    self._transform(f"{base}/error/{name}", T)
            if bar != self._error_shown.get((fname, k), False):
                self._property(f"{base}/error", "visible", bar)
                self._error_shown[(fname, k)] = bar
            previous = self._levels.get((fname, k), -1)
            if level >= 0:
                self._transform(f"{base}/estimated", arrow_matrix(p, np.sign(F) * d, s.length(F)))
            if level != previous:
                if previous >= 0:
                    self._property(f"{base}/estimated/level{previous}", "visible", False)
                if level >= 0:
                    self._property(f"{base}/estimated/level{level}", "visible", True)
                self._levels[(fname, k)] = level
            shown = bool(Ft is not None and abs(Ft) > s.min_force)
            if shown:
                q_point = p + s.true_offset * u
                self._transform(
                    f"{base}/true", arrow_matrix(q_point, np.sign(Ft) * d, s.length(Ft))
                )
            if shown != self._true_shown.get((fname, k), False):
                self._property(f"{base}/true", "visible", shown)
                self._true_shown[(fname, k)] = shown

    def _per_finger(self, value):
        """A hand's estimate (indexable by finger, with ``.forces``) as a mapping."""
        if len(self.fingers) > 1 and hasattr(value, "forces") and not isinstance(value, Mapping):
            return {n: value[n] for n, _ in self.fingers}
        return value

    def _stds(self, std, ests, sizes_m) -> list | None:
        """Per finger, the forces' standard deviations [N] (or ``None``): ``std`` if
        given, else each Estimate's ``std``."""
        if std is not None:
            out = self._split(std, "std", sizes_m)
        else:
            out = [None if e is None else getattr(e, "std", None) for e in ests]
            if all(sd is None for sd in out):
                return None
            out = [None if sd is None else np.asarray(sd, float).reshape(-1) for sd in out]
            for sd, m, (name, _) in zip(out, sizes_m, self.fingers):
                if sd is not None and sd.shape != (m,):
                    raise InputError(
                        f"the Estimate of finger {name!r} has {sd.size} std values for {m} "
                        "phalanges",
                        "forces",
                    )
        for sd in out:
            if sd is not None and np.any(sd < 0):
                raise InputError(f"std must be standard deviations >= 0 [N], got {sd}", "std")
        return out

    def _estimates(self, forces) -> list:
        if isinstance(forces, Mapping):
            return [
                forces.get(n) if hasattr(forces.get(n), "points") else None
                for n, _ in self.fingers
            ]
        if hasattr(forces, "points") and len(self.fingers) == 1:
            return [forces]
        return [None] * len(self.fingers)

    def animate(
        self,
        q,
        forces,
        dt: float,
        true_forces=None,
        *,
        std=None,
        play: bool = True,
        repetitions: int = 1,
    ) -> None:
        """Replay a trajectory as a meshcat animation, with its timeline controls.

        Args:
            q: (T, n) coordinates per frame [rad]; for a hand ``{finger: (T, n)}``.
            forces: (T, m) forces [N] per frame, or a batched Estimate (or a mapping).
            dt: Time between frames [s].
            true_forces: (T, m) true or measured forces [N], optional.
            std: (T, m) standard deviations of ``forces`` [N], drawn as error bars as in
                :meth:`show`; by default a batched Estimate's ``std``, if it has one.
            play: Start playing when the page opens.
            repetitions: How many times it plays.

        The scene first shows frame 0 (what a static page shows before playing). The
        animation then drives the finger and arrows, also after it ends (meshcat holds
        its last frame), until the next :meth:`show`, which removes it.
        """
        from meshcat.animation import Animation
        from meshcat.commands import SetAnimation
        from meshcat.path import Path as McPath

        if not (np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive time step [s], got {dt!r}", "dt")
        frames_q = self._frames(q, "q", [f.n for _, f in self.fingers])
        T = len(frames_q[0])
        sizes_m = [f.m for _, f in self.fingers]
        ests = self._estimates(forces)
        frames_f = self._frames(forces, "forces", sizes_m, T)
        frames_t = (
            None if true_forces is None else self._frames(true_forces, "true_forces", sizes_m, T)
        )
        if std is None and any(getattr(e, "std", None) is not None for e in ests):
            std = {
                n: np.zeros((T, m)) if getattr(e, "std", None) is None else e.std
                for (n, _), m, e in zip(self.fingers, sizes_m, ests)
            }
        frames_s = None if std is None else self._frames(std, "std", sizes_m, T)
        if frames_s is not None and any(np.any(fs < 0) for fs in frames_s):
            raise InputError("std must be standard deviations >= 0 [N]", "std")
        first = {}
        for i, (n, _) in enumerate(self.fingers):
            e = ests[i]
            first[n] = frames_f[i][0] if e is None else _EstimateFrame(e, 0, frames_f[i][0])
        self.show(
            {n: fq[0] for (n, _), fq in zip(self.fingers, frames_q)},
            first,
            None if frames_t is None else {n: ft[0] for (n, _), ft in zip(self.fingers, frames_t)},
            std=None
            if frames_s is None
            else {n: fs[0] for (n, _), fs in zip(self.fingers, frames_s)},
        )
        anim = Animation(default_framerate=1.0 / dt)

        class _At:
            def __init__(self, path):
                self.path = McPath(tuple(p for p in path.split("/") if p))

        s = self.style
        pin = self._pin
        last_level: dict = {}
        last_true: dict = {}
        last_error: dict = {}
        for t in range(T):
            qs = [fq[t] for fq in frames_q]
            pin.framesForwardKinematics(self.model, self.data, self._full(qs))
            for link, fid in zip(self._links, self._fids):
                anim.at_frame(_At(f"{ROOT}/links/{link}"), t).set_transform(
                    self.data.oMf[fid].homogeneous
                )
            fs = [ff[t] for ff in frames_f]
            ts = None if frames_t is None else [ft[t] for ft in frames_t]
            sds = None if frames_s is None else [fs[t] for fs in frames_s]
            step_ests = [
                None if e is None else _EstimateFrame(e, t, fs[i]) for i, e in enumerate(ests)
            ]
            for fname, k, p, d, u, F, Ft, sd in self._arrows(qs, fs, ts, step_ests, sds):
                base = f"{ROOT}/forces/{fname}/{k}"
                level = int(s.level(abs(F)))
                bar = bool(level >= 0 and sd is not None and sd > 0)
                if bar:
                    self._animate_arrow(
                        anim.at_frame(_At(f"{base}/error"), t), p, np.sign(F) * d, 1.0
                    )
                    for name, M in error_bar_offsets(s.length(F), s.scale * sd).items():
                        part = anim.at_frame(_At(f"{base}/error/{name}"), t)
                        part.set_property("position", "vector3", M[:3, 3].tolist())
                        part.set_property("scale", "vector3", [1.0, float(M[1, 1]), 1.0])
                if frames_s is not None and last_error.get((fname, k)) != bar:
                    anim.at_frame(_At(f"{base}/error"), t).set_property("visible", "boolean", bar)
                    last_error[(fname, k)] = bar
                if level >= 0:
                    self._animate_arrow(
                        anim.at_frame(_At(f"{base}/estimated"), t), p, np.sign(F) * d, s.length(F)
                    )
                prev = last_level.get((fname, k))
                if prev != level:
                    for lv in range(s.levels):
                        if prev is None or lv in (prev, level):
                            anim.at_frame(_At(f"{base}/estimated/level{lv}"), t).set_property(
                                "visible", "boolean", lv == level
                            )
                    last_level[(fname, k)] = level
                if ts is not None:
                    shown = bool(abs(Ft) > s.min_force)
                    if shown:
                        self._animate_arrow(
                            anim.at_frame(_At(f"{base}/true"), t),
                            p + s.true_offset * u,
                            np.sign(Ft) * d,
                            s.length(Ft),
                        )
                    if last_true.get((fname, k)) != shown:
                        anim.at_frame(_At(f"{base}/true"), t).set_property(
                            "visible", "boolean", shown
                        )
                        last_true[(fname, k)] = shown
        self._send(SetAnimation(anim, play=play, repetitions=int(repetitions)).lower())
        self._animated = True

    def _stop_animation(self) -> None:
        """Remove the animation and put every arrow's visibility back under show()."""
        from meshcat.animation import Animation
        from meshcat.commands import SetAnimation

        self._send(SetAnimation(Animation(), play=False).lower())
        for fname, f in self.fingers:
            for k in range(f.m):
                base = f"{ROOT}/forces/{fname}/{k}"
                for level in range(self.style.levels):
                    self._property(f"{base}/estimated/level{level}", "visible", False)
                self._property(f"{base}/true", "visible", False)
                self._property(f"{base}/error", "visible", False)
        self._levels.clear()
        self._true_shown.clear()
        self._error_shown.clear()
        self._animated = False

    @staticmethod
    def _animate_arrow(frame, point, direction, length) -> None:
        T = np.eye(4)
        T[:3, :3] = frame_with_y(direction)
        T[:3, 3] = point
        frame.set_transform(T)
        frame.set_property("scale", "vector3", [1.0, float(length), 1.0])

    def _frames(self, value, what, sizes, count=None) -> list[np.ndarray]:
        names = [n for n, _ in self.fingers]
        if isinstance(value, Mapping):
            parts = [value[n] for n in names]
        elif len(self.fingers) == 1:
            parts = [value]
        else:
            raise InputError(f"{what} for a hand must be a mapping {{finger: (T, values)}}", what)
        out = []
        for p, size, name in zip(parts, sizes, names):
            arr = np.asarray(getattr(p, "forces", p), float)
            if arr.ndim != 2 or arr.shape[1] != size or not np.all(np.isfinite(arr)):
                raise InputError(
                    f"{what} of finger {name!r} must be finite with shape (T, {size}), got "
                    f"{arr.shape}",
                    what,
                )
            if count is not None and len(arr) != count:
                raise InputError(f"{what} has {len(arr)} frames, q has {count}", what)
            out.append(arr)
        return out

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (meshcat's viewer script inlined).

        From the live server when it answers (meshcat's ``static_html``), else from the
        in-process record of the same commands."""
        if self._conn is not None:
            try:
                return self._conn.request([b"get_scene"]).decode("utf-8")
            except ViewerError as e:
                self._lost(str(e))
        return self._record.static_html()

    def save_html(self, path: str | os.PathLike) -> Path:
        """Write :meth:`static_html` to ``path`` (folders created); returns the path.

        Raises:
            ViewerError: The file cannot be written.
        """
        out = Path(path)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(self.static_html(), encoding="utf-8")
        except OSError as e:
            raise ViewerError(f"cannot write {out} ({e}); give a writable --out path") from e
        return out

    def close(self) -> None:
        """Stop the live server this viewer started (idempotent)."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._server is not None:
            self._server.close()
            self._server = None
        self._closed = True

    def __enter__(self) -> ForceViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self.url or "no server"
        return f"ForceViewer({[n for n, _ in self.fingers]}, {where})"


class _EstimateFrame:
    """One sample of a batched Estimate: its contact points and directions."""

    def __init__(self, est, t: int, forces: np.ndarray) -> None:
        self.forces = forces
        pts = np.asarray(est.points, float)
        dirs = np.asarray(est.directions, float)
        self.points = pts[t] if pts.ndim == 3 else pts
        self.directions = dirs[t] if dirs.ndim == 3 else dirs


def _facing(look: np.ndarray) -> np.ndarray:
    """Rotation of a label plane (its local z) facing along ``look``, local y up (z)."""
    z = look / np.linalg.norm(look)
    up = np.array([0.0, 0.0, 1.0])
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _visuals(robot, link: str):
    """A link's URDF visuals as ``(meshcat geometry, 4x4 in the link frame, rgba|None)``."""
    from meshcat.geometry import Box, Cylinder, Sphere

    lk = robot.link(link)
    materials = {m.name: m for m in (robot.urdf.robot.materials or []) if m.name}
    out = []
    for v in lk.visuals:
        T = np.eye(4) if v.origin is None else np.asarray(v.origin, float).copy()
        g = v.geometry
        if g.box is not None:
            geo = Box(np.asarray(g.box.size, float).tolist())
        elif g.cylinder is not None:
            geo = Cylinder(float(g.cylinder.length), radius=float(g.cylinder.radius))
            Rx = np.eye(4)  # three.js cylinders run along y, URDF ones along z
            Rx[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
            T = T @ Rx
        elif g.sphere is not None:
            geo = Sphere(float(g.sphere.radius))
        elif g.mesh is not None:
            geo, scale = _mesh(robot, link, g.mesh)
            T = T @ np.diag([*scale, 1.0])
        else:
            continue
        rgba = None
        mat = v.material
        if mat is not None and mat.color is None and mat.name in materials:
            mat = materials[mat.name]
        if mat is not None and mat.color is not None and mat.color.rgba is not None:
            rgba = np.asarray(mat.color.rgba, float)
        out.append((geo, T, rgba))
    return out


def _mesh(robot, link: str, mesh):
    """A mesh file as a meshcat triangle mesh and its URDF scale."""
    import trimesh
    from meshcat.geometry import TriangularMeshGeometry

    from ..description import urdf as _urdf

    handler = _urdf._filename_handler(
        robot.package_dirs, None if robot.path is None else robot.path.parent
    )
    fname = handler(mesh.filename)
    if not os.path.isfile(fname):
        dirs = ", ".join(robot.package_dirs) or "(none given)"
        raise ViewerError(
            f"link {link!r}: mesh {mesh.filename!r} not found (looked for {fname}; "
            f"package_dirs: {dirs}); pass package_dirs=[folder containing the package] "
            "when loading the finger"
        )
    try:
        tm = trimesh.load(fname, force="mesh")
    except Exception as e:  # trimesh raises assorted types on unreadable files
        raise ViewerError(f"link {link!r}: cannot read mesh {fname} ({e})") from e
    scale = np.ones(3) if mesh.scale is None else np.broadcast_to(np.asarray(mesh.scale, float), 3)
    return TriangularMeshGeometry(np.asarray(tm.vertices), np.asarray(tm.faces)), scale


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


def demo_page(result, out: str | os.PathLike = "out/softhand_demo.html", *, serve: bool = True):
    """The bundled demo's page: the finger at its equilibrium, the paper estimator's
    forces and the true ones beside them.

    Args:
        result: A :class:`~handmodel.paper.demo.DemoResult`.
        out: The page to write.
        serve: Also start the live server (closed before returning).

    Returns:
        ``(path, url)``: the page written and the live URL it was served at (``None``
        without a server).
    """
    with ForceViewer(result.finger, serve=serve) as viewer:
        viewer.show(result.q, result.estimates["paper"], true_forces=result.true_forces)
        return viewer.save_html(out), viewer.url
