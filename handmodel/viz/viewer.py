"""The browser viewer: a finger or hand with its contact forces, live or as one HTML page.

Scene (meshcat paths under ``/meshcat/handmodel``, SI units, the base frame of the URDF
root link shifted so that the finger's centre is at meshcat's origin, and rotated so that
the first finger's flexion axis is horizontal: the camera, on that axis, faces the
flexion plane whatever the axis, see :class:`~handmodel.viz.scene.CameraView`):

* ``links/<link>``: each link frame placed by Pinocchio's forward kinematics of the
  finger's (or hand's) ``full_configuration(q)``; its URDF ``<visual>`` shapes below it
  (boxes, cylinders, spheres, meshes with ``package://`` paths resolved through the
  ``package_dirs`` the model was loaded with), see :mod:`.scene`.
* ``forces/<finger>/<k>/estimated``: the force phalanx ``k`` exerts on the object, an
  arrow with its tail at the contact point, along the force, of length
  ``style.scale * |F|`` [m/N] and coloured by magnitude (see :mod:`.arrows`); hidden
  when the force is zero. For an :class:`~handmodel.Estimate` the contact point and the
  force vector are the estimate's own (``points``, ``vectors``); for plain force values
  they come from the finger's contact model. ``.../true`` is the true or measured force
  in ``style.true_color``, along the contact direction, drawn ``style.true_offset``
  beside the estimate along the phalanx. ``.../error``: when the force's standard
  deviation ``s`` [N] is known, an error bar on the estimated arrow's axis from
  ``style.scale * (|F| - s)`` to ``style.scale * (|F| + s)`` beyond the contact point,
  with end discs, in ``style.error_color``; hidden when the force is zero or ``s`` is
  unknown or zero. ``.../range``: a force the torques do not determine (a hand whose
  fingers share a coordinate, underdetermined) has no arrow but a translucent bar along
  its contact normal from ``style.scale * lo`` to ``style.scale * hi``, its least and
  greatest force [N] (``style.range_color``, see :mod:`.arrows`).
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
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..exceptions import InputError, ViewerError
from ..model.finger import Finger
from ..model.hand import Hand
from ._drawn import _fingers, check_drawable, demo_page, hand_coordinates, phalanx_axes
from ._keyframes import KeyFrames
from .arrows import ArrowState, ArrowStyle, Change, arrow_objects, hidden_nodes
from .forces import ForceFrame, finger_inputs
from .scene import CAMERA_FOV, LINK_COLORS, ROOT, camera_view, label_objects, link_objects
from .server import Connection, MeshcatServer, SceneRecord, _check_timeout

__all__ = ["CAMERA_FOV", "LINK_COLORS", "ROOT", "ForceViewer", "ViewerWarning", "demo_page"]


class ViewerWarning(UserWarning):
    """The viewer lost its server; drawing goes on in the in-process scene record."""


class ForceViewer:
    """A finger or hand and its contact forces in the browser, through meshcat.

    Args:
        finger: A :class:`~handmodel.Finger`, or a :class:`~handmodel.Hand` (its
            fingers share one Pinocchio model).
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
        camera: (3,) camera position relative to that point, in the base frame [m], on
            the first finger's flexion axis; the camera looks at the point with
            :attr:`up` up.
        up: (3,) the base-frame direction drawn up on screen: ``z``, unless the flexion
            axis is not horizontal; the scene is then drawn rotated by ``rotation``
            (3, 3, base frame to meshcat's frame, see
            :func:`~handmodel.viz.scene.scene_rotation`) so that the flexion plane faces
            the camera whatever the axis.
        connected: Whether live updates still reach the server.

    Raises:
        ViewerError: ``finger`` is neither a Finger nor a Hand; ``timeout`` is not a
            positive finite number (checked before any server starts); the port is busy,
            or the server cannot start; a mesh file is missing.
    """

    def __init__(
        self,
        finger: Finger | Hand,
        host: str = "127.0.0.1",
        port: int | None = None,
        *,
        serve: bool = True,
        style: ArrowStyle | None = None,
        labels: bool = True,
        timeout: float = 2.0,
    ) -> None:
        import pinocchio as pin

        timeout = _check_timeout(timeout)  # before any server starts
        self.fingers = _fingers(finger)
        self._hand = finger if isinstance(finger, Hand) else None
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
        self._state = ArrowState(self.style)
        self._animated = False
        self._links = [lk for lk in self.robot.links if self.robot.link(lk).visuals]
        self._fids = [self.model.getFrameId(lk, pin.BODY) for lk in self._links]
        self._phalanx_fids = [
            [self.model.getFrameId(ph.link, pin.BODY) for ph in f.phalanx_info]
            for _, f in self.fingers
        ]
        self.url: str | None = None
        try:
            if serve:
                self._server = MeshcatServer(host, port)
                self._conn = Connection(self._server.zmq_url, timeout, self._server.token)
                self.url = self._server.web_url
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

    def _object(self, path: str, obj, T: np.ndarray | None = None) -> None:
        self._send({"type": "set_object", "object": obj.lower(), "path": path})
        if T is not None:
            self._transform(path, T)

    def _transform(self, path: str, T: np.ndarray) -> None:
        self._send({"type": "set_transform", "path": path, "matrix": T.T.reshape(-1).tolist()})

    def _property(self, path: str, key: str, value) -> None:
        self._send({"type": "set_property", "path": path, "property": key, "value": value})

    def _apply(self, path: str, change: Change) -> None:
        if change.visible is None:
            self._transform(path, change.matrix())
        else:
            self._property(path, "visible", change.visible)

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        self._property("/Background", "top_color", [1.0, 1.0, 1.0])
        self._property("/Background", "bottom_color", [1.0, 1.0, 1.0])
        self._property("/Grid", "visible", False)
        self._property("/Axes", "visible", False)
        for path, obj, T in link_objects(self.robot, self._links):
            self._object(path, obj, T)
        for base in self._arrow_roots():
            for node, obj, T in arrow_objects(self.style):
                self._object(f"{base}/{node}", obj, T)
            self._hide_arrows(base)
        q0 = [np.clip(0.5 * (f.lower + f.upper), -1.0, 1.0) for _, f in self.fingers]
        q0 = [np.where(np.isfinite(q), q, 0.0) for q in q0]
        self._place_camera(q0)
        self._kinematics([q[None] for q in q0])
        self._place_links()
        if self.labels:
            self._draw_labels()

    def _draw_labels(self) -> None:
        """Phalanx numbers and the legend, facing the camera, at the last kinematics."""
        rotations = {
            ph.link: self.data.oMf[fid].rotation.copy()
            for (_, f), fids in zip(self.fingers, self._phalanx_fids)
            for ph, fid in zip(f.phalanx_info, fids)
        }
        objects, legend = label_objects(self.fingers, rotations, self._view, self.style)
        for path, obj, T in objects:
            self._object(path, obj, T)
        self._transform(f"{ROOT}/legend", legend)

    def _hide_arrows(self, base: str) -> None:
        for node in hidden_nodes(self.style):
            self._property(f"{base}/{node}", "visible", False)

    def _arrow_roots(self) -> Iterator[str]:
        for fname, f in self.fingers:
            for k in range(f.m):
                yield f"{ROOT}/forces/{fname}/{k}"

    def _place_camera(self, q0: Sequence[np.ndarray]) -> None:
        """Centre the scene on the finger and look at it across its flexion plane."""
        pts = []
        for q in ([np.zeros(f.n) for _, f in self.fingers], q0):
            self._kinematics([qf[None] for qf in q])
            pts += [self.data.oMf[i].translation.copy() for i in self._fids]
            for (_, f), qf in zip(self.fingers, q):
                pts += list(f.contact_points(qf))
        view = camera_view(pts, self.fingers[0][1].flexion_axis, self.style, self.labels)
        self._view = view
        self.offset = view.offset
        self.rotation = view.rotation
        self.up = view.up
        root = np.eye(4)
        root[:3, :3] = view.rotation
        root[:3, 3] = -view.rotation @ self.offset
        self._transform(ROOT, root)
        self.set_camera(view.camera)

    def set_camera(self, position) -> None:
        """Put the camera at ``position`` [m] (base frame axes, relative to
        :attr:`offset`), looking at :attr:`offset` with :attr:`up` up."""
        p = np.asarray(position, float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"camera position must be 3 finite numbers [m], got {position!r}")
        self.camera = p
        d = self.rotation @ p  # in meshcat's frame, where the scene is rotated
        # meshcat's camera sits in a frame rotated +90 deg about x (three.js is y-up)
        self._property("/Cameras/default/rotated/<object>", "position", [d[0], d[2], -d[1]])

    # ------------------------------------------------------------------ kinematics
    def _kinematics(self, qs: Sequence[np.ndarray], t: int = 0) -> None:
        """Pinocchio's forward kinematics at frame ``t`` of each finger's (T, n) ``qs``."""
        import pinocchio as pin

        if self._hand is not None:  # each finger's coordinates to their hand entries
            hq = np.empty(self._hand.n)
            for (name, _), q in zip(self.fingers, qs):
                hq[self._hand.indices[name]] = q[t]
            full = self._hand.full_configuration(hq)
        else:
            full = self.fingers[0][1].full_configuration(qs[0][t])
        pin.framesForwardKinematics(self.model, self.data, np.asarray(full, float))

    def _link_placements(self) -> Iterator[tuple[str, np.ndarray]]:
        """``(path, 4x4)`` of every drawn link, from the last :meth:`_kinematics`."""
        for link, fid in zip(self._links, self._fids):
            yield f"{ROOT}/links/{link}", self.data.oMf[fid].homogeneous

    def _place_links(self) -> None:
        for path, T in self._link_placements():
            self._transform(path, T)

    def _arrow_changes(
        self, state: ArrowState, frames: Sequence[ForceFrame]
    ) -> Iterator[tuple[str, Change]]:
        """``(path, change)`` drawing each finger's ``frames`` at the last kinematics."""
        offset = self.style.true_offset
        bases = self._arrow_roots()
        for fr, along in zip(frames, phalanx_axes(self.data, self.fingers, self._phalanx_fids)):
            for k in range(fr.m):
                base = next(bases)
                changes = state.update(
                    base,
                    fr.points[k],
                    fr.directions[k],
                    fr.forces[k],
                    std=None if fr.std is None else fr.std[k],
                    true=None if fr.true is None else fr.true[k],
                    true_point=fr.points[k] + offset * along[k],
                    true_direction=fr.normals[k],
                    span=None if fr.span is None else fr.span[k],
                )
                for change in changes:
                    yield f"{base}/{change.node}", change

    # ------------------------------------------------------------------ public
    def show(self, q, forces=None, true_forces=None, *, std=None, force_range=None) -> None:
        """Draw one posture with its forces.

        Args:
            q: The finger's coordinates (n,) [rad]; for a hand ``{finger: q}`` or the
                hand vector (``hand.n``, in ``hand.coordinate_names`` order: a coordinate
                fingers share given once; without shared coordinates, every finger's
                concatenated in ``hand.fingers`` order).
            forces: Force of each phalanx on the object [N] (m,), or an
                :class:`~handmodel.Estimate` (its contact points and force vectors are
                used, and its ``std`` when it has a covariance, see
                ``ContactEstimator.estimate(..., noise=...)``); for a hand a
                :class:`~handmodel.HandEstimate`, a mapping ``{finger: forces or
                Estimate}`` or the concatenation. ``None``: no arrows.
            true_forces: True or measured forces [N], drawn beside in another colour.
            std: Standard deviation of each force [N] (m,), >= 0, shaped like
                ``forces``; overrides the Estimate's. Each arrow with a known, non-zero
                ``std`` gets an error bar over ``force +- std`` (``style.error_color``).
            force_range: (m, 2) least and greatest force [N] of each phalanx the
                torques do not determine (rows of ``nan`` where they do; ``hi`` may be
                ``inf``), concatenated or ``{finger: ranges}``: drawn as translucent
                range bars. A hand-level Estimate
                (:class:`~handmodel.estimation.shared.SharedHandEstimator`) brings its
                own: its determined forces are drawn as arrows, the others as ranges.

        If the server has gone away, the first call reports it (a :class:`ViewerWarning`)
        and every call goes on recording the scene; nothing raises or blocks.

        Raises:
            InputError: A value has the wrong shape or is not finite; ``std`` < 0.
            UnknownNameError: A mapping names a finger the viewer does not draw.
        """
        q = hand_coordinates(self._hand, q)
        qs, frames = finger_inputs(
            self.fingers, q, forces, true_forces, std, single=True, span=force_range
        )
        check_drawable(self.style, frames)
        if self._animated:
            self._stop_animation()
        self._draw(qs, [fr[0] for fr in frames])

    def _draw(self, qs: Sequence[np.ndarray], frames: Sequence[ForceFrame]) -> None:
        self._kinematics(qs)
        self._place_links()
        for path, change in self._arrow_changes(self._state, frames):
            self._apply(path, change)

    def animate(
        self,
        q,
        forces,
        dt: float,
        true_forces=None,
        *,
        std=None,
        force_range=None,
        play: bool = True,
        repetitions: int = 1,
    ) -> None:
        """Replay a trajectory as a meshcat animation, with its timeline controls.

        Args:
            q: (T, n) coordinates per frame [rad]; for a hand ``{finger: (T, n)}`` or
                the hand vectors (T, hand.n) (see :meth:`show`).
            forces: (T, m) forces [N] per frame, or a batched Estimate (for a hand a
                HandEstimate, a mapping or the concatenation).
            dt: Time between frames [s].
            true_forces: (T, m) true or measured forces [N], optional.
            std: (T, m) standard deviations of ``forces`` [N], drawn as error bars as in
                :meth:`show`; by default a batched Estimate's ``std``, if it has one.
            force_range: (T, m, 2) force ranges [N] per frame, as in :meth:`show`.
            play: Start playing when the page opens.
            repetitions: How many times it plays.

        The scene first shows frame 0 (what a static page shows before playing). The
        animation then drives the finger and arrows, also after it ends (meshcat holds
        its last frame), until the next :meth:`show`, which removes it.

        Raises:
            InputError: ``dt`` is not positive; a value has the wrong shape or number of
                frames, or is not finite; ``std`` < 0.
        """
        from meshcat.commands import SetAnimation

        if not (np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive time step [s], got {dt!r}", "dt")
        q = hand_coordinates(self._hand, q)
        qs, frames = finger_inputs(
            self.fingers, q, forces, true_forces, std, single=False, span=force_range
        )
        check_drawable(self.style, frames)
        if self._animated:
            self._stop_animation()
        self._draw(qs, [fr[0] for fr in frames])
        anim = self._animation(qs, frames, dt, true_forces is not None)
        self._send(SetAnimation(anim, play=play, repetitions=int(repetitions)).lower())
        self._animated = True

    def _animation(self, qs, frames, dt: float, true: bool):
        """The meshcat animation of every frame: link placements and arrow changes."""
        state = ArrowState(
            self.style,
            level=None,
            true=None if true else False,
            error=None if any(fr[0].std is not None for fr in frames) else False,
            span=None if any(fr[0].span is not None for fr in frames) else False,
        )
        keys = KeyFrames(1.0 / dt)
        for t in range(len(qs[0])):
            self._kinematics(qs, t)
            for path, T in self._link_placements():
                keys.at(path, t).set_transform(T)
            for path, change in self._arrow_changes(state, [fr[t] for fr in frames]):
                keys.apply(path, t, change)
        return keys.animation

    def _stop_animation(self) -> None:
        """Remove the animation and put every arrow's visibility back under show()."""
        from meshcat.animation import Animation
        from meshcat.commands import SetAnimation

        self._send(SetAnimation(Animation(), play=False).lower())
        for base in self._arrow_roots():
            self._hide_arrows(base)
        self._state.clear()
        self._animated = False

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
        """Write :meth:`static_html` to ``path`` atomically (folders created).

        Returns:
            The path written.

        Raises:
            OutputError: The file cannot be written; nothing partial is left behind.
        """
        return atomic_write_text(path, self.static_html(), what="HTML page")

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
