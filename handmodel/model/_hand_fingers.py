"""Private: how a :class:`~handmodel.model.hand.Hand` builds its fingers from a
description: one :class:`~handmodel.model.finger.Finger` per flexion chain on its
closing side, finger errors phrased as :meth:`Hand.from_urdf` takes its keywords, and
the joints no coordinate moves, held with their reasons."""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

from ..exceptions import FingerError, UnknownNameError
from . import closing as _closing
from .coupling import Coupling
from .finger import Finger
from .hand_spec import HandSpec


def build_fingers(
    robot, full: Coupling, flexion, spec: HandSpec, split, reasons: Mapping[str, str]
) -> dict[str, Finger]:
    """One :class:`Finger` per flexion chain, sharing the hand coupling ``full``, each
    on its closing side (:mod:`handmodel.model.closing`: given, synergy, limits, facing
    the other fingers, default), its held joints reported with ``reasons``."""
    tips = spec.tips if isinstance(spec.tips, Mapping) else {label: spec.tips for label in flexion}
    given = {k: _closing.Closing.coerce(v, f"closing[{k!r}]") for k, v in spec.closing.items()}
    for key, named in (
        ("contacts", spec.contacts),
        ("tips", tips),
        ("phalanges", spec.phalanges),
        ("closing", given),
    ):
        unknown = set(named) - set(flexion)
        if unknown:
            raise UnknownNameError("finger", sorted(unknown)[0], flexion, f"in {key}=")

    def build(label, side):
        try:
            return Finger.from_description(
                robot,
                spec.contacts.get(label),
                coupling=full,
                chain=list(flexion[label]),
                name=label,
                tip=tips.get(label),
                phalanges=spec.phalanges.get(label),
                closing=side,
                held_reasons=reasons,
            )
        except FingerError as e:
            message = hand_fix(str(e), label)
            raise type(e)(f"finger {label!r}: {message}", joint=e.joint, link=e.link) from e

    fingers = {label: build(label, given.get(label)) for label in flexion}
    for label, f in list(fingers.items()):
        side = decided_side(f, fingers, split, given.get(label))
        if side.sign != f.closing.sign:
            fingers[label] = build(label, side)
        else:
            f.closing = side
    return fingers


def decided_side(f: Finger, fingers: Mapping[str, Finger], split, given) -> _closing.Closing:
    """A finger's closing side with the hand's evidence (synergy, other fingers)."""
    synergy = _closing.vote(np.sign(split.ratios(f.coupling)))
    q0 = np.zeros(f.n)
    points = f.contact_points(q0)
    normals = f.contact_directions(q0) * f.closing.sign  # the s = +1 normals
    others = [g.contact_points(np.zeros(g.n)) for k, g in fingers.items() if g is not f]
    facing = _closing.facing_vote(
        points, normals, np.concatenate(others) if others else np.zeros((0, 3))
    )
    return _closing.decide(given, f.lower, f.upper, synergy=synergy, facing=facing)


def hand_fix(message: str, label: str) -> str:
    """A finger's error message with its suggested keywords as :meth:`Hand.from_urdf`
    takes them: ``tip=X`` -> ``tips={label: X}``, ``phalanges=[...]`` ->
    ``phalanges={label: [...]}``, ``contacts={...}`` -> ``contacts={label: {...}}``."""
    key = repr(label)
    message = re.sub(r"\btip=(\([^)]*\)|'[^']*'|\.\.\.)", rf"tips={{{key}: \1}}", message)
    message = re.sub(r"\bphalanges=(\[[^\]]*\])", rf"phalanges={{{key}: \1}}", message)
    return re.sub(r"\bcontacts=(\{[^}]*\})", rf"contacts={{{key}: \1}}", message)


def held_joints(coupling: Coupling, inputs, reasons, split, rest):
    """``{joint: value}`` [rad] of every joint no coordinate moves (inputs aside), at
    its true value in ``coupling``, and ``{joint: reason}``."""
    values, why = {}, {}
    for i, j in enumerate(coupling.joint_names):
        if j in inputs or np.any(coupling.S[i] != 0):
            continue
        values[j] = float(coupling.c[i])
        m = split.rigid.get(j)
        if j in reasons:
            why[j] = reasons[j]
        elif j in rest:
            why[j] = "moves no finger's phalanges"
        elif m is not None:
            why[j] = f"follows {m.master!r} (<mimic>), which is held"
        else:
            why[j] = "moves no finger's phalanges"
    return values, why
