"""The finger and the hand as mechanisms.

* :mod:`~handmodel.model.coupling`: ``q_full = S q + c`` over every model joint;
* :mod:`~handmodel.model.roles`: which couplings are rigid and which the synergy;
* :mod:`~handmodel.model.contact`: one contact point and direction per phalanx;
* :mod:`~handmodel.model.finger`: a planar finger, its reduced Jacobian and gravity;
* :mod:`~handmodel.model.backends`: how the kinematics are evaluated;
* :mod:`~handmodel.model.hand`: a whole hand of fingers sharing one model;
* :mod:`~handmodel.model.plugins`: vendor synergy plugins read from a URDF.
"""

from .contact import Contact
from .coupling import Coupling
from .finger import Finger
from .hand import Hand
from .roles import CouplingRoles, CouplingSplit

__all__ = ["Contact", "Coupling", "CouplingRoles", "CouplingSplit", "Finger", "Hand"]
