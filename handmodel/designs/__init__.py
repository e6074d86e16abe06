"""Finger designs as generated URDFs: the SoftHand finger and other planar fingers.

* :mod:`handmodel.designs.softhand`: the paper's finger (rolling joints, ligaments), its
  parameters, the paper's closed forms and the two-finger gripper;
* :mod:`handmodel.designs.softhand_hand`: a whole five-finger SoftHand-like hand on one
  synergy, and its model file;
* :mod:`handmodel.designs.planar`: a generator for planar fingers with revolute joints,
  and the shipped OpenHand-like, four-phalanx and linkage designs.
"""

from . import softhand, softhand_hand
from .planar import (
    ABILITY_LINKAGE,
    DESIGNS,
    URDF_DIR,
    four_phalanx_finger_urdf,
    linkage_finger_urdf,
    openhand_finger_urdf,
    planar_finger_urdf,
    write_urdfs,
)

__all__ = [
    "ABILITY_LINKAGE",
    "DESIGNS",
    "URDF_DIR",
    "four_phalanx_finger_urdf",
    "linkage_finger_urdf",
    "openhand_finger_urdf",
    "planar_finger_urdf",
    "softhand",
    "softhand_hand",
    "write_urdfs",
]
