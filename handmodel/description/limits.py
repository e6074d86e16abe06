"""How much a URDF may ask for, and which mesh folders it may read.

A URDF is data from elsewhere: before any of it reaches Pinocchio, :func:`~handmodel.
description.urdf.load` refuses a file larger, wider, deeper or further-reaching than the
bounds below, with a :class:`~handmodel.exceptions.URDFError` naming the bound and how to
raise it. The defaults hold every hand description this library has met several times
over (the largest, Barrett's BH-280, has 110 links; the deepest, the SoftHand, 12 joints
from root to tip); pass
``limits=URDFLimits(...)`` to :func:`~handmodel.description.urdf.load`,
:meth:`~handmodel.Finger.from_urdf` or :meth:`~handmodel.Hand.from_urdf` to allow more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..exceptions import ParameterError

#: Largest URDF file (or string) read [bytes].
MAX_BYTES = 20_000_000
#: Most ``<link>`` elements in one file.
MAX_LINKS = 512
#: Most ``<joint>`` elements in one file.
MAX_JOINTS = 512
#: Most joints on one path from the root link to a leaf (fixed joints included). The
#: finger model's cost grows steeply with the length of one serial chain.
MAX_DEPTH = 64
#: Largest magnitude of a length in the file: origins, box sizes, radii [m].
MAX_LENGTH = 1.0e3
#: Largest magnitude of an angle in an ``<origin rpy>`` [rad] (beyond it the rotation is
#: not known to float precision).
MAX_ANGLE = 1.0e3


@dataclass(frozen=True)
class URDFLimits:
    """Bounds a URDF must keep (see the module constants for each default).

    Attributes:
        max_bytes: Largest file or string [bytes].
        max_links: Most links.
        max_joints: Most joints.
        max_depth: Most joints from the root to any link.
        max_length: Largest length [m] in origins and geometry sizes.
        max_angle: Largest ``rpy`` angle [rad].

    Raises:
        ParameterError: A bound is not a positive integer (lengths and angles: a
            positive finite number).
    """

    max_bytes: int = MAX_BYTES
    max_links: int = MAX_LINKS
    max_joints: int = MAX_JOINTS
    max_depth: int = MAX_DEPTH
    max_length: float = MAX_LENGTH
    max_angle: float = MAX_ANGLE

    def __post_init__(self) -> None:
        for name in ("max_bytes", "max_links", "max_joints", "max_depth"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(f"URDFLimits.{name} must be a positive integer, got {v!r}")
        for name in ("max_length", "max_angle"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
            if not ok or not math.isfinite(v) or v <= 0:
                raise ParameterError(
                    f"URDFLimits.{name} must be a positive finite number, got {v!r}"
                )
