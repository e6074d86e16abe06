"""What a URDF says, before any kinematics: its tree, geometry and couplings.

* :mod:`handmodel.description.urdf`: :func:`load` a file into a
  :class:`RobotDescription` (the parsed URDF and its Pinocchio model, every joint
  independent, the ``<mimic>`` tags as :class:`Mimic`);
* :mod:`handmodel.description.tree`: finger chains and palms;
* :mod:`handmodel.description.axes`: joint axes, which are parallel, the flexion joints;
* :mod:`handmodel.description.phalanges`: each phalanx's extent (:class:`Phalanx`);
* :mod:`handmodel.description.geometry`: a link's visual and collision shapes, mesh
  files and points on them (only inside the folders the model may read);
* :mod:`handmodel.description.limits`: the bounds a URDF must keep
  (:class:`URDFLimits`).
"""

from .axes import PARALLEL_TOL, flexion_suffix
from .geometry import Shape, geometry_points, load_mesh, resolve_uri, shape_points, shapes
from .limits import URDFLimits
from .names import finger_names
from .phalanges import Phalanx, measure_phalanges
from .tree import find_fingers, serial_chain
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
