"""What a URDF says, before any kinematics: its tree, geometry and couplings.

* :mod:`handmodel.description.urdf`: :func:`load` a file into a
  :class:`RobotDescription` (the parsed URDF and its Pinocchio model, every joint
  independent, the ``<mimic>`` tags as :class:`Mimic`);
* :mod:`handmodel.description.tree`: finger chains, palms, phalanx extents;
* :mod:`handmodel.description.geometry`: a link's visual and collision shapes, mesh
  files and points on them (only inside the folders the model may read);
* :mod:`handmodel.description.limits`: the bounds a URDF must keep
  (:class:`URDFLimits`).
"""

from .geometry import Shape, geometry_points, load_mesh, resolve_uri, shape_points, shapes
from .limits import URDFLimits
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
    "Shape",
    "URDFLimits",
    "find_fingers",
    "finger_names",
    "flexion_suffix",
    "geometry_points",
    "load",
    "load_mesh",
    "measure_phalanges",
    "resolve_uri",
    "serial_chain",
    "shape_points",
    "shapes",
]
