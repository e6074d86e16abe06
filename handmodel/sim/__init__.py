"""Simulation: the forward models the estimators are tested against.

* :mod:`handmodel.sim.loads`: :class:`Loads`, the external loads on the phalanges;
* :mod:`handmodel.sim.quasistatic`: :class:`QuasiStaticSolver`, the posture a finger
  settles in under a tendon force and known loads (and the demo's one-call
  :func:`~handmodel.sim.quasistatic.equilibrium`);
* :mod:`handmodel.sim.problem`: :class:`EquilibriumProblem` and :class:`Equilibrium`,
  what the solver takes and returns;
* :mod:`handmodel.sim.mujoco`: the paper's two-finger gripper rebuilt in MuJoCo
  (``handmodel[sim]``, imported only when a rig is built).

The paper's reproductions built on them are in :mod:`handmodel.paper`.
"""

from .loads import Loads
from .mujoco.objects import GraspObject, SimSettings
from .mujoco.record import GraspRecord
from .mujoco.rig import GripperRig, run_grasp
from .problem import Equilibrium, EquilibriumProblem
from .quasistatic import QuasiStaticSolver

__all__ = [
    "Equilibrium",
    "EquilibriumProblem",
    "GraspObject",
    "GraspRecord",
    "GripperRig",
    "Loads",
    "QuasiStaticSolver",
    "SimSettings",
    "run_grasp",
]
