"""What a URDF says, before any kinematics: its tree, geometry and couplings.

* :mod:`handmodel.description.urdf`: :func:`load` a file into a
  :class:`RobotDescription` (the parsed URDF and its Pinocchio model, every joint
  independent, the ``<mimic>`` tags as :class:`Mimic`);
* :mod:`handmodel.description.tree`: finger chains, palms, phalanx extents;
* :mod:`handmodel.description.geometry`: points on a link's collision or visual
  geometry.
"""

from .geometry import geometry_points, mesh_vertices
from .tree import (
    PARALLEL_TOL,
    Phalanx,
    find_fingers,
    finger_names,
    flexion_suffix,
    measure_phalanges,
    serial_chain,
)
from .urdf import MOVABLE_TYPES, JointInfo, Mimic, RobotDescription, load

__all__ = [
    "MOVABLE_TYPES",
    "PARALLEL_TOL",
    "JointInfo",
    "Mimic",
    "Phalanx",
    "RobotDescription",
    "find_fingers",
    "finger_names",
    "flexion_suffix",
    "geometry_points",
    "load",
    "measure_phalanges",
    "mesh_vertices",
    "serial_chain",
]
