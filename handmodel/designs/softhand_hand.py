"""A whole SoftHand-like hand: five fingers of the bundled SoftHand finger on one synergy.

:func:`hand_urdf` writes ``urdf/softhand_hand.urdf`` (primitive geometry, no meshes);
:func:`model_file_text` its model file ``urdf/softhand_hand.toml``; :func:`write_hand`
writes both. Frames and signs follow :mod:`handmodel.designs.softhand`: every finger
flexes about its ``0 -1 0`` axis toward its +z (palmar) side.

Sources (SI units):

* **Finger layout and dimensions**: the published Pisa/IIT SoftHand description
  (CentroEPiaggio ``soft_hand.urdf.xacro``, right hand, as expanded in
  ``soft_hand.urdf``): phalanx ``L = 9 mm`` between the joint axes of consecutive
  phalanges, rolling joints of two revolute halves ``D = 13 mm`` apart (each half in
  ``[0, pi/4]``), four fingers of three phalanges and a thumb of two. The finger bases
  are that file's abduction-joint frames (positions and orientations in the palm frame,
  :data:`MOUNTS`) moved to its first flexion joint (9 mm along the knuckle for the long
  fingers; the thumb's ``inner_joint`` origin); the abduction joints themselves are not
  modelled (the fingers are fixed at zero abduction).
* **Synergy**: as in that file, the first half of every rolling joint ``<mimic>``s one
  ``softhand_hand_synergy_joint`` (range 0..1): multiplier ``pi/4`` [rad per unit of
  synergy] on every joint, ``1.021`` on the thumb's inner joint (the file's values). The
  second half mimics the first (a rigid constraint). With the library's default
  :class:`~handmodel.model.roles.CouplingRoles` the synergy couplings stay free (the
  motor's reference posture, which contacts leave): every finger keeps its own
  coordinates and ``hand.synergy_ratios()`` gives the ratios.
* **Masses**: the published masses are hand-scaled by their authors, so the phalanges,
  as in the bundled finger, are boxes of ``(L + D) x 16 x 14 mm`` (the distal one ends at
  its tip) at the density of solid ABS, 1050 kg/m^3 (about 5 g per phalanx); the palm is
  a solid ABS box (illustrative size, :data:`PALM_BOX`). Estimates, not measurements.
* **Parameters of the model file**: :data:`handmodel.designs.softhand.DEFAULTS` (the
  paper's identified ligament stiffness, illustrative ``R``, ``beta``, ``r``, ``alpha``),
  the same on every finger.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .._data import data_dir
from .._io import atomic_write_text
from ..exceptions import ParameterError
from .gripper import _robot_body
from .softhand import DEFAULTS, finger_urdf

#: Robot name and link prefix of the bundled hand.
NAME = "softhand_hand"

#: The bundled hand's URDF and model file (the repository's ``urdf/`` folder).
BUNDLED_URDF = data_dir() / f"{NAME}.urdf"
BUNDLED_MODEL = data_dir() / f"{NAME}.toml"

#: Published abduction-joint frames in the palm frame: finger -> (xyz [m], rpy [rad],
#: offset [m] to the first flexion joint in that frame, offset rpy [rad]).
MOUNTS: dict[str, tuple[tuple[float, ...], ...]] = {
    "thumb": (
        (0.00566972, 0.029616, 0.055314),
        (0.0, -0.38397275793662144, 1.5707963267948966),
        (0.0225, -0.0033, 0.0),
        (0.42662757656587236, 0.0, 0.0),
    ),
    "index": (
        (-0.0033, 0.0195, 0.0936994),
        (1.5707963267948966, -1.4835299330931884, 1.5707963267948966),
        (0.009, 0.0, 0.0),
        (0.0, 0.0, 0.0),
    ),
    "middle": (
        (-0.0033, 0.0, 0.100699),
        (math.pi, -1.5707963267948966, 0.0),
        (0.009, 0.0, 0.0),
        (0.0, 0.0, 0.0),
    ),
    "ring": (
        (-0.0033, -0.0195, 0.0936994),
        (-1.5707963267948966, -1.5184364298870514, -1.5707963267948966),
        (0.009, 0.0, 0.0),
        (0.0, 0.0, 0.0),
    ),
    "little": (
        (-0.0033, -0.039, 0.0836994),
        (-1.5707963267948966, -1.4835299330931884, -1.5707963267948966),
        (0.009, 0.0, 0.0),
        (0.0, 0.0, 0.0),
    ),
}

#: Synergy ratios of each finger's joints [rad per unit of synergy] (published file).
SYNERGY_RATIOS: dict[str, tuple[float, ...]] = {
    "thumb": (1.0210176124166828, math.pi / 4),
    **{f: (math.pi / 4,) * 3 for f in ("index", "middle", "ring", "little")},
}

#: Palm box in the palm frame: centre [m], size [m] (illustrative: it spans the finger
#: bases; 25 mm thick along the palmar normal x).
PALM_BOX = ((-0.0033, -0.0098, 0.042), (0.025, 0.085, 0.084))

#: Density of the solid ABS all masses are computed from [kg/m^3].
DENSITY = 1050.0


def _part_names(m: int) -> tuple[str, ...]:
    return ("proximal", "distal") if m == 2 else ("proximal", "middle", "distal")


def _mount(finger: str) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and URDF rpy [rad] of a finger's base in the palm frame."""
    xyz, rpy, off, off_rpy = (np.asarray(v, float) for v in MOUNTS[finger])
    R = Rotation.from_euler("xyz", rpy)  # URDF rpy: extrinsic x, y, z
    pos = xyz + R.apply(off)
    if not np.any(off_rpy):
        return pos, rpy  # the file's own angles (a pitch of -pi/2 has no unique rpy)
    return pos, (R * Rotation.from_euler("xyz", off_rpy)).as_euler("xyz")


def _f(x: float) -> str:
    v = float(x)
    return "0" if abs(v) < 1e-15 else f"{v:.12g}"


def _palm(name: str) -> list[str]:
    (cx, cy, cz), (sx, sy, sz) = PALM_BOX
    mass = DENSITY * sx * sy * sz
    ixx, iyy, izz = (mass * (b**2 + c**2) / 12 for b, c in ((sy, sz), (sx, sz), (sx, sy)))
    origin = f'<origin xyz="{_f(cx)} {_f(cy)} {_f(cz)}" rpy="0 0 0"/>'
    geo = f'<geometry><box size="{_f(sx)} {_f(sy)} {_f(sz)}"/></geometry>'
    return [
        f'  <link name="{name}_palm">',
        "    <inertial>",
        f"      {origin}",
        f'      <mass value="{_f(mass)}"/>',
        f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
        f'izz="{_f(izz)}"/>',
        "    </inertial>",
        f"    <visual>{origin}{geo}</visual>",
        f"    <collision>{origin}{geo}</collision>",
        "  </link>",
    ]


def hand_urdf(name: str = NAME, *, L: float = DEFAULTS.L, D: float = DEFAULTS.D) -> str:
    """URDF text of the SoftHand-like five-finger hand (see the module docstring for the
    sources of every number).

    The root link ``<name>_palm`` is the published palm frame (fingers along +z, their
    palmar sides toward +x). Each finger is :func:`~handmodel.designs.softhand.finger_urdf`
    (links and joints prefixed ``<name>_<finger>``) fixed to the palm; each joint's first
    half mimics ``<name>_synergy_joint`` (revolute about z, range 0..1, driving a
    massless ``<name>_synergy_link``) with the finger's :data:`SYNERGY_RATIOS`. With
    gravity ``(0, 0, -9.81)`` the hand points up.

    Args:
        name: Robot name and link-name prefix.
        L: Phalanx length between joint axes [m].
        D: Distance between the two halves of a rolling joint [m].

    Raises:
        ParameterError: A non-positive length.
    """
    for label, v in (("L", L), ("D", D)):
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{label} must be > 0 [m], got {v}")
    synergy = f"{name}_synergy_joint"
    out = [
        '<?xml version="1.0"?>',
        f'<robot name="{name}">',
        "  <!-- Generated by handmodel.designs.softhand_hand.hand_urdf. SI units (m, kg, rad).",
        "       Layout, L = 9 mm, D = 13 mm, joint limits and synergy ratios: the published",
        "       Pisa/IIT SoftHand URDF (CentroEPiaggio soft_hand.urdf.xacro, right hand);",
        "       abduction joints not modelled. Masses: primitive boxes of solid ABS",
        "       (1050 kg/m^3), estimates, not measurements. -->",
        *_palm(name),
        f'  <joint name="{synergy}" type="revolute">',
        f'    <parent link="{name}_palm"/>',
        f'    <child link="{name}_synergy_link"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        '    <axis xyz="0 0 1"/>',
        '    <limit lower="0" upper="1" effort="10" velocity="10"/>',
        "  </joint>",
        f'  <link name="{name}_synergy_link"/>',
    ]
    for finger, ratios in SYNERGY_RATIOS.items():
        prefix = f"{name}_{finger}"
        pos, rpy = _mount(finger)
        out += [
            f'  <joint name="{prefix}_mount" type="fixed">',
            f'    <parent link="{name}_palm"/>',
            f'    <child link="{prefix}_base"/>',
            f'    <origin xyz="{" ".join(_f(v) for v in pos)}" '
            f'rpy="{" ".join(_f(v) for v in rpy)}"/>',
            "  </joint>",
        ]
        text = finger_urdf(
            len(ratios),
            L,
            D,
            density=DENSITY,
            name=prefix,
            part_names=_part_names(len(ratios)),
            synergy=(synergy, ratios),
        )
        out += _robot_body(text)
    out += ["</robot>", ""]
    return "\n".join(out)


def model_file_text(urdf: str = f"{NAME}.urdf") -> str:
    """The model file of :func:`hand_urdf`: ``[hand]``, the synergy held at 0, and the
    SoftHand finger's :data:`~handmodel.designs.softhand.DEFAULTS` on every coordinate
    (the hand's coordinates in ``hand.coordinate_names`` order: thumb, index, middle,
    ring, little; a rolling joint's half angle each)."""
    n = sum(len(r) for r in SYNERGY_RATIOS.values())
    d = DEFAULTS

    def per_finger(values) -> str:
        vals = [v for r in SYNERGY_RATIOS.values() for v in values[: len(r)]]
        return "[" + ", ".join(repr(float(v)) for v in vals) + "]"

    return "\n".join(
        [
            f"# handmodel model file for the bundled SoftHand-like hand ({urdf}), written by",
            "# handmodel.designs.softhand_hand.model_file_text. SI units: m, N, rad, A.",
            "# Vectors run over the hand's coordinates, fingers in order (thumb 2, index,",
            f"# middle, ring, little 3 each: {n}); values are handmodel.designs.softhand.",
            "# DEFAULTS on every finger (the thumb takes the first two).",
            "",
            "[model]",
            f'urdf = "{urdf}"',
            f'name = "{NAME}"',
            "gravity = [0.0, 0.0, -9.81]   # [m/s^2], palm frame (hand pointing up)",
            "",
            "[hand]",
            "",
            "[locked]",
            f"{NAME}_synergy_joint = 0.0   # [rad]; the synergy is the motor's reference",
            "",
            "[transmission]",
            f"r = {per_finger(d.r)}   # [m]",
            "",
            "[motor]",
            f"alpha = {float(d.alpha)!r}   # [N/A]",
            "offset = 0.0   # [A]",
            "",
            "[elastic]",
            'type = "softhand_ligament"',
            f"k = {per_finger(d.k)}   # [N/m]",
            f"P = {per_finger(d.P)}   # [-]",
            f"R = {per_finger([d.R] * 3)}   # [m]",
            f"beta = {per_finger([d.beta] * 3)}   # [rad]",
            f"ks = {float(d.ks)!r}   # [1/rad]",
            "",
        ]
    )


def write_hand(folder: str | os.PathLike | None = None) -> list[Path]:
    """Write ``softhand_hand.urdf`` and ``softhand_hand.toml`` into ``folder`` (default:
    the bundled ``urdf/`` folder); returns the paths written."""
    folder = Path(folder) if folder is not None else data_dir()
    folder.mkdir(parents=True, exist_ok=True)
    urdf = atomic_write_text(folder / f"{NAME}.urdf", hand_urdf())
    toml = atomic_write_text(folder / f"{NAME}.toml", model_file_text())
    return [Path(urdf), Path(toml)]
