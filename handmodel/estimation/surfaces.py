"""The phalanges' palmar surfaces, where the relaxed estimators' contacts may lie.

A :class:`PhalanxSurface` is a phalanx's palmar segment ``[a, b]`` in its link frame,
its outward normal and the paper's contact point (H1*) on it;
:func:`phalanx_surfaces` finds them from the URDF collision geometry, or takes them
given per link. Used by :mod:`handmodel.estimation.relaxed` and the estimators built on
it (``friction_cone``, ``located``, ``auto``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..description.geometry import geometry_points
from ..exceptions import ContactError
from ..model.finger import Finger

__all__ = ["PhalanxSurface", "phalanx_surfaces"]


@dataclass(frozen=True)
class PhalanxSurface:
    """Where on a phalanx a contact can be: a straight palmar segment, link frame.

    Attributes:
        link: The phalanx link.
        start: (3,) segment end at ``u = 0`` (proximal) in the link frame [m].
        end: (3,) segment end at ``u = 1`` (distal) in the link frame [m].
        normal: (3,) unit outward palmar normal in the link frame: the direction the
            phalanx pushes on the object.
        anchor: Position ``u*`` in [0, 1] of the paper's contact point (H1*) on the
            segment: where its normal line crosses it.
    """

    link: str
    start: np.ndarray
    end: np.ndarray
    normal: np.ndarray
    anchor: float

    def __post_init__(self) -> None:
        a = np.array(self.start, dtype=float).reshape(-1)
        b = np.array(self.end, dtype=float).reshape(-1)
        nrm = np.array(self.normal, dtype=float).reshape(-1)
        for label, v in (("start", a), ("end", b), ("normal", nrm)):
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ContactError(
                    f"surface of {self.link!r}: {label} must be 3 finite numbers, got {v}",
                    link=self.link,
                )
        length = np.linalg.norm(b - a)
        if length < 1e-9:
            raise ContactError(
                f"surface of {self.link!r} has zero length: give distinct start and end [m]",
                link=self.link,
            )
        nrm = nrm / max(np.linalg.norm(nrm), 1e-300)
        t = (b - a) / length
        if abs(nrm @ t) > 1e-6:
            raise ContactError(
                f"surface of {self.link!r}: the normal {nrm.round(6).tolist()} is not "
                "perpendicular to the segment start -> end",
                link=self.link,
            )
        if not (np.isfinite(self.anchor) and 0.0 <= self.anchor <= 1.0):
            raise ContactError(
                f"surface of {self.link!r}: anchor must be in [0, 1], got {self.anchor}",
                link=self.link,
            )
        for v in (a, b, nrm):
            v.setflags(write=False)
        object.__setattr__(self, "start", a)
        object.__setattr__(self, "end", b)
        object.__setattr__(self, "normal", nrm)
        object.__setattr__(self, "anchor", float(self.anchor))

    @property
    def length(self) -> float:
        """Segment length [m]."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def tangent(self) -> np.ndarray:
        """(3,) unit vector from ``start`` to ``end`` in the link frame."""
        return (self.end - self.start) / self.length

    def point(self, u) -> np.ndarray:
        """Point(s) at position ``u`` in [0, 1] on the segment, link frame [m]."""
        u = np.asarray(u, dtype=float)[..., None]
        return self.start + u * (self.end - self.start)


def phalanx_surfaces(finger: Finger, surfaces=None) -> tuple[PhalanxSurface, ...]:
    """The palmar contact segment of every phalanx.

    From the URDF collision geometry (else visual geometry) of each phalanx link: the
    segment spans the geometry's extent along the phalanx, clipped to the phalanx
    proper (from its joint axis to the next joint axis or the tip: geometry behind the
    axis is the rolling surface between phalanges, where a normal force has almost no
    moment on the joint and so could hide arbitrarily large forces), and lies on its
    palmar side,
    at the geometry's largest extent along the palmar normal (a flat palmar face; for a
    rounded shape, the line tangent to it there). A phalanx without geometry gets its
    axis segment from :attr:`Phalanx.start` to :attr:`Phalanx.end`. The anchor ``u*``
    is where the normal line of the finger's contact (H1*) crosses the segment.

    Args:
        finger: The finger.
        surfaces: Optional ``{link: PhalanxSurface | (start, end)}`` overriding some
            phalanges (``(start, end)`` in the link frame [m]; normal: the phalanx's).

    Raises:
        ContactError: An override names a link that is not a phalanx, or is malformed.
    """
    given = dict(surfaces or {})
    for link in given:
        if link not in finger.phalanges:
            raise ContactError(
                f"surface given for {link!r}, which is not a phalanx; phalanges: "
                + ", ".join(finger.phalanges),
                link=link,
            )
    out = []
    for p, c in zip(finger.phalanx_info, finger.contacts):
        spec = given.get(p.link)
        if isinstance(spec, PhalanxSurface):
            out.append(spec)
            continue
        a, b = _given_ends(p.link, spec) if spec is not None else _geometry_ends(finger, p)
        out.append(PhalanxSurface(p.link, a, b, p.normal, _anchor(c, p.link, a, b, p.normal)))
    return tuple(out)


def _given_ends(link: str, spec) -> tuple[np.ndarray, np.ndarray]:
    """Segment ends from an override ``(start, end)`` in the link frame [m]."""
    try:
        a, b = (np.asarray(v, dtype=float).reshape(3) for v in spec)
    except (TypeError, ValueError):
        raise ContactError(
            f"surface of {link!r} must be a PhalanxSurface or (start_xyz, end_xyz)",
            link=link,
        ) from None
    return a, b


def _geometry_ends(finger: Finger, p) -> tuple[np.ndarray, np.ndarray]:
    """Segment ends from the phalanx's geometry (see :func:`phalanx_surfaces`) [m]."""
    pts = geometry_points(finger.robot, p.link)
    if len(pts):
        along = (pts - p.start) @ p.direction
        height = float(((pts - p.start) @ p.normal).max())
        # the phalanx proper: from its joint axis to the next (or the tip);
        # geometry behind the axis belongs to the rolling joint's surfaces
        lo = float(np.clip(along.min(), 0.0, p.length))
        hi = float(np.clip(along.max(), 0.0, p.length))
        if hi - lo < 1e-9:
            lo, hi = 0.0, p.length
    else:
        height, lo, hi = 0.0, 0.0, p.length
    a = p.start + lo * p.direction + height * p.normal
    b = p.start + hi * p.direction + height * p.normal
    return a, b


def _anchor(contact, link: str, a: np.ndarray, b: np.ndarray, nrm: np.ndarray) -> float:
    """Where the contact's normal line crosses the segment ``[a, b]``, as ``u`` in [0, 1]."""
    t = (b - a) / max(np.linalg.norm(b - a), 1e-300)
    d = contact.direction
    denom = d @ nrm
    if abs(denom) < 1e-9:
        raise ContactError(
            f"the contact direction of {link!r} is parallel to its palmar surface",
            link=link,
        )
    hit = contact.point + ((a - contact.point) @ nrm / denom) * d
    return float(np.clip((hit - a) @ t / max(np.linalg.norm(b - a), 1e-300), 0.0, 1.0))


# ---------------------------------------------------------------------- columns
