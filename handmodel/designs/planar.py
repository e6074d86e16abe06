"""URDF generators for planar under-actuated fingers other than the SoftHand's.

Every finger lies along +x of its base link, flexes about ``0 -1 0`` (toward +z, its
palmar side) and ends in a ``<name>_tip`` link fixed at the distal end, so
:class:`~handmodel.Finger` finds its phalanges, lengths and contacts without options.
Phalanges are boxes of solid material (masses from the density; estimates, not
measurements). SI units throughout: [m], [kg], [rad].

Shipped designs (their URDFs are in the repository's ``urdf/`` folder; regenerate them
with :func:`write_urdfs`):

* :func:`openhand_finger_urdf`: a 2-phalanx pin-joint tendon finger with the layout of a
  Yale OpenHand finger (independent proximal and distal joints, one tendon);
* :func:`four_phalanx_finger_urdf`: a 4-phalanx finger with rolling (CORE) joints, each
  two revolute halves tied by a ``<mimic>``;
* :func:`linkage_finger_urdf`: a 2-phalanx finger whose distal joint is driven by a
  linkage fitted linearly, ``q2 = 1.0585 q1 + 0.7235`` [rad] (the fit the Psyonic
  Ability Hand's URDF writes as a ``<mimic>``): one independent coordinate.

Dimensions are illustrative, of the right order for each design, not measured.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._data import data_dir
from ..exceptions import ParameterError

#: The repository's ``urdf/`` folder, where the shipped designs live.
URDF_DIR = data_dir()

#: The Psyonic Ability Hand's linear fit of its finger linkage: q2 = a q1 + b [rad].
ABILITY_LINKAGE = (1.0585, 0.7235)


def planar_finger_urdf(
    lengths: Sequence[float],
    *,
    rolling: bool = False,
    D: float = 0.0,
    couplings: Sequence[tuple[int, float, float] | None] | None = None,
    limits: Sequence[tuple[float, float]] | None = None,
    width: float = 0.016,
    thickness: float = 0.014,
    density: float = 1050.0,
    name: str = "finger",
    part_names: Sequence[str] | None = None,
) -> str:
    """URDF text of a planar serial finger.

    Args:
        lengths: Phalanx lengths [m], base to tip: from the (second) axis of a phalanx's
            joint to the (first) axis of the next joint, or to the tip.
        rolling: Rolling joints: two revolute halves about parallel axes a distance
            ``D`` apart, the second ``<mimic>``-ing the first with multiplier 1.
        D: Distance between the two axes of a rolling joint [m].
        couplings: One entry per joint: ``None`` for an independent joint, or
            ``(master_index, multiplier, offset)`` to write ``<mimic>``: ``q_i =
            multiplier * q_master + offset`` [rad].
        limits: ``(lower, upper)`` per joint [rad] (each half of a rolling joint gets
            the same); default ``(0, pi/2)`` (``(0, pi/4)`` per half).
        width: Phalanx size across the flexion plane [m].
        thickness: Phalanx size along the palmar normal [m].
        density: Material density for the masses [kg/m^3].
        name: Robot name and link-name prefix.
        part_names: Names of the phalanges (default proximal/middle/distal or
            ``phalanx1..``).

    Raises:
        ParameterError: A non-positive size, a coupling that names a later joint or
            itself, or lists of the wrong length.
    """
    lengths = [float(v) for v in lengths]
    m = len(lengths)
    if m < 1:
        raise ParameterError("lengths must hold at least one phalanx length [m]")
    for label, v in [*(("lengths", x) for x in lengths), ("width", width)]:
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{label} must be > 0 [m], got {v}")
    for label, v in (("thickness", thickness), ("density", density)):
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{label} must be > 0, got {v}")
    if rolling and not (np.isfinite(D) and D > 0):
        raise ParameterError(f"a rolling joint needs D > 0 [m], got {D}")
    couplings = list(couplings) if couplings is not None else [None] * m
    if len(couplings) != m:
        raise ParameterError(f"couplings needs {m} entries (one per joint), got {len(couplings)}")
    for i, cpl in enumerate(couplings):
        if cpl is None:
            continue
        if i == 0 or not (0 <= int(cpl[0]) < i):
            raise ParameterError(
                f"joint {i} can only follow an earlier joint (0..{i - 1}), got {cpl!r}"
            )
    default = (0.0, math.pi / 4) if rolling else (0.0, math.pi / 2)
    limits = list(limits) if limits is not None else [default] * m
    if len(limits) != m:
        raise ParameterError(f"limits needs {m} (lower, upper) pairs, got {len(limits)}")
    if part_names is None:
        part_names = (
            ("proximal", "middle", "distal")
            if m == 3
            else ("proximal", "distal")
            if m == 2
            else tuple(f"phalanx{i + 1}" for i in range(m))
        )
    if len(part_names) != m:
        raise ParameterError(f"part_names needs {m} names, got {len(part_names)}")
    gap = D if rolling else 0.0
    joint_names = [f"{name}_{p}_joint" for p in part_names]
    out = [
        '<?xml version="1.0"?>',
        f'<robot name="{name}">',
        "  <!-- Generated by handmodel.designs. SI units (m, kg, rad). -->",
        f'  <link name="{name}_base">',
        _box(0.01, width, thickness, -0.005),
        "  </link>",
    ]
    parent = f"{name}_base"
    for i, L in enumerate(lengths):
        link = f"{name}_{part_names[i]}_link"
        joint = joint_names[i]
        lo, hi = (float(v) for v in limits[i])
        x0 = 0.0 if i == 0 else lengths[i - 1]
        cpl = couplings[i]
        mimic = None if cpl is None else (joint_names[int(cpl[0])], float(cpl[1]), float(cpl[2]))
        if rolling:
            virt = f"{name}_{part_names[i]}_virtual_link"
            out += [
                _joint(joint, parent, virt, x0, lo, hi, mimic),
                f'  <link name="{virt}"/>',
                _joint(f"{joint}_mimic", virt, link, gap, lo, hi, (joint, 1.0, 0.0)),
            ]
        else:
            out.append(_joint(joint, parent, link, x0, lo, hi, mimic))
        start = -gap / 2
        stop = L + (gap / 2 if i < m - 1 else 0.0)
        size = stop - start
        mass = density * size * width * thickness
        cx = (start + stop) / 2
        ixx = mass * (width**2 + thickness**2) / 12
        iyy = mass * (size**2 + thickness**2) / 12
        izz = mass * (size**2 + width**2) / 12
        out += [
            f'  <link name="{link}">',
            "    <inertial>",
            f'      <origin xyz="{_f(cx)} 0 0" rpy="0 0 0"/>',
            f'      <mass value="{_f(mass)}"/>',
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
            f'izz="{_f(izz)}"/>',
            "    </inertial>",
            _box(size, width, thickness, cx),
            "  </link>",
        ]
        parent = link
    out += [
        f'  <joint name="{name}_tip_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{name}_tip"/>',
        f'    <origin xyz="{_f(lengths[-1])} 0 0" rpy="0 0 0"/>',
        "  </joint>",
        f'  <link name="{name}_tip"/>',
        "</robot>",
        "",
    ]
    return "\n".join(out)


def openhand_finger_urdf(name: str = "openhand_finger") -> str:
    """A 2-phalanx pin-joint tendon finger, Yale OpenHand layout.

    Proximal 50 mm, distal 40 mm, 20 x 15 mm section, both joints in ``[0, pi/2]``,
    independent (one tendon drives both through the springs). Dimensions illustrative.
    """
    return planar_finger_urdf(
        (0.050, 0.040), width=0.020, thickness=0.015, density=1200.0, name=name
    )


def four_phalanx_finger_urdf(name: str = "four_phalanx_finger") -> str:
    """A 4-phalanx finger with rolling joints (two halves each, 10 mm apart).

    Phalanges 20, 15, 12 and 10 mm between axes; each half in ``[0, pi/4]``.
    Dimensions illustrative.
    """
    return planar_finger_urdf((0.020, 0.015, 0.012, 0.010), rolling=True, D=0.010, name=name)


def linkage_finger_urdf(name: str = "linkage_finger") -> str:
    """A 2-phalanx finger whose distal joint follows a linkage fitted linearly.

    ``q2 = 1.0585 q1 + 0.7235`` [rad] (:data:`ABILITY_LINKAGE`), written as a
    ``<mimic>`` with a non-unit multiplier and an offset; ``q1`` in ``[0, 2.0943]``.
    Proximal 40 mm, distal 35 mm (illustrative). One independent coordinate for two
    phalanges: the contact forces are identifiable on one phalanx only (choose it with
    ``phalanges=[...]``).
    """
    a, b = ABILITY_LINKAGE
    q1_max = 2.0943
    return planar_finger_urdf(
        (0.040, 0.035),
        couplings=[None, (0, a, b)],
        limits=[(0.0, q1_max), (b, a * q1_max + b)],
        width=0.018,
        thickness=0.014,
        name=name,
    )


#: The shipped designs: file name in ``urdf/`` -> generator.
DESIGNS = {
    "openhand_finger.urdf": openhand_finger_urdf,
    "four_phalanx_finger.urdf": four_phalanx_finger_urdf,
    "linkage_finger.urdf": linkage_finger_urdf,
}


def write_urdfs(folder: str | os.PathLike = URDF_DIR) -> list[Path]:
    """Write every shipped design's URDF into ``folder``; returns the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fname, gen in DESIGNS.items():
        p = folder / fname
        p.write_text(gen())
        paths.append(p)
    return paths


def _f(x: float) -> str:
    return f"{x:.9g}"


def _box(size_x: float, width: float, thickness: float, cx: float) -> str:
    geo = f'<box size="{_f(size_x)} {_f(width)} {_f(thickness)}"/>'
    origin = f'<origin xyz="{_f(cx)} 0 0" rpy="0 0 0"/>'
    return (
        f"    <visual>{origin}<geometry>{geo}</geometry></visual>\n"
        f"    <collision>{origin}<geometry>{geo}</geometry></collision>"
    )


def _joint(name, parent, child, x, lower, upper, mimic=None) -> str:
    lines = [
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{_f(x)} 0 0" rpy="0 0 0"/>',
        '    <axis xyz="0 -1 0"/>',
        f'    <limit lower="{_f(lower)}" upper="{_f(upper)}" effort="10" velocity="10"/>',
    ]
    if mimic is not None:
        master, mult, off = mimic
        lines.append(f'    <mimic joint="{master}" multiplier="{_f(mult)}" offset="{_f(off)}"/>')
    lines.append("  </joint>")
    return "\n".join(lines)
