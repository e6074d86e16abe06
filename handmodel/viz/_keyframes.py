"""Animation key frames from the viewer's changes (meshcat's timeline).

meshcat animates a node's ``position``, ``quaternion``, ``scale`` and ``visible``
separately; an arrow's placement is its position and rotation plus a stretch along its
local ``y`` axis, so one :class:`~.arrows.Change` becomes up to three tracks.
"""

from __future__ import annotations

import numpy as np

from .arrows import Change


class KeyFrames:
    """A meshcat animation's key frames, written from :class:`~.arrows.Change` values.

    Args:
        framerate: Frames per second [1/s].

    Attributes:
        animation: The ``meshcat.animation.Animation`` being written.
    """

    def __init__(self, framerate: float) -> None:
        from meshcat.animation import Animation

        self.animation = Animation(default_framerate=framerate)
        self._paths: dict = {}

    def at(self, path: str, t: int):
        """meshcat's key-frame writer of ``path`` at frame ``t``."""
        from meshcat.animation import AnimationFrameVisualizer
        from meshcat.path import Path as McPath

        node = self._paths.get(path)
        if node is None:
            node = self._paths[path] = McPath(tuple(p for p in path.split("/") if p))
        return AnimationFrameVisualizer(self.animation, node, t)

    def apply(self, path: str, t: int, change: Change) -> None:
        """Key ``change`` of ``path`` at frame ``t``: a visibility, or a placement as a
        position (and rotation) plus a stretch along ``y``."""
        frame = self.at(path, t)
        if change.visible is not None:
            frame.set_property("visible", "boolean", change.visible)
            return
        if change.rotation is None:
            frame.set_property("position", "vector3", np.asarray(change.position).tolist())
        else:
            T = np.eye(4)
            T[:3, :3] = change.rotation
            T[:3, 3] = change.position
            frame.set_transform(T)
        frame.set_property("scale", "vector3", [1.0, float(change.stretch), 1.0])
