"""What the viewer draws: the fingers of a Finger or a Hand, and the coordinates it is
given, read once; and the bundled demo's page.

A hand whose fingers share a coordinate (one motor across fingers,
:attr:`Hand.shared <handmodel.model.hand.Hand.shared>`) is given as its hand vector
(``hand.n`` values, a shared coordinate once) or as ``{finger: q}`` (shared coordinates
alike in every finger that has them); :func:`hand_coordinates` turns either into
``{finger: q}`` for the drawing, which puts each finger's coordinates back at their hand
entries.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

import numpy as np

from ..exceptions import ViewerError
from ..model.finger import Finger
from ..model.hand import Hand


def _fingers(obj: Finger | Hand) -> list[tuple[str, Finger]]:
    """The fingers to draw, ``[(name, Finger)]``, of a Finger or a Hand."""
    if isinstance(obj, Finger):
        return [(obj.name, obj)]
    if not isinstance(obj, Hand):
        raise ViewerError(
            "ForceViewer needs a Finger or a hand: a handmodel.Finger or a handmodel.Hand, "
            f"got {type(obj).__name__}; build one with Finger.from_urdf or Hand.from_urdf"
        )
    if not obj.fingers:
        raise ViewerError("the hand has no fingers; build it with Hand.from_urdf")
    for name, f in obj.fingers.items():
        if f.model is not obj.model:
            raise ViewerError(
                f"finger {name!r} does not share the hand's Pinocchio model; build the "
                "fingers from one URDF (Finger.from_description with the same robot)"
            )
    return [(str(k), f) for k, f in obj.fingers.items()]


def phalanx_axes(data, fingers, phalanx_fids) -> list[np.ndarray]:
    """Per finger, (m, 3) unit vectors along each phalanx in the base frame, from the
    frame placements of Pinocchio's ``data`` (the last forward kinematics)."""
    return [
        np.array([data.oMf[i].rotation @ ph.direction for i, ph in zip(fids, f.phalanx_info)])
        for (_, f), fids in zip(fingers, phalanx_fids)
    ]


def check_drawable(style, frames: Sequence[Sequence]) -> None:
    """Every arrow, error bar and force range of every frame (per finger, per instant
    :class:`~handmodel.viz.forces.ForceFrame` values) fits the scene (no overflow).

    Raises:
        InputError: Naming the value too large to draw.
    """
    for per_time in frames:
        for fr in per_time:
            spread = 0.0 if fr.std is None else fr.std
            style.check_drawable(np.abs(fr.forces) + spread, "forces")
            if fr.true is not None:
                style.check_drawable(fr.true, "true_forces")
            if fr.span is not None:
                style.check_drawable(fr.span[np.isfinite(fr.span)], "force_range")


def hand_coordinates(hand: Hand | None, q):
    """``q`` as the viewer splits it: unchanged for a finger or a hand whose fingers
    share nothing; for a hand with shared coordinates ``{finger: q_f}`` from the hand
    vector (n,) or (T, n), or from ``{finger: q_f}`` checked to agree.

    Raises:
        InputError: A vector of the wrong size, or fingers that disagree on a shared
            coordinate (named).
        UnknownNameError: A mapping names an unknown finger or misses one.
    """
    if hand is None or not hand.shared:
        return q
    joined = hand.join_q(q) if isinstance(q, Mapping) else q
    return hand.finger_coordinates(joined)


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
    from .viewer import ForceViewer

    with ForceViewer(result.finger, serve=serve) as viewer:
        viewer.show(result.q, result.estimates["paper"], true_forces=result.true_forces)
        return viewer.save_html(out), viewer.url
