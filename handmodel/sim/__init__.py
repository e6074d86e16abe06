"""Simulation: the forward models the estimators are tested against.

:mod:`handmodel.sim.quasistatic` solves the posture a finger settles in under a tendon
force and known loads; :mod:`handmodel.sim.mujoco` rebuilds the paper's two-finger
gripper in MuJoCo (``handmodel[sim]``, imported only when a rig is built). The paper's
reproductions built on them are in :mod:`handmodel.paper`.
"""

from .mujoco.objects import GraspObject, SimSettings
from .mujoco.record import GraspRecord
from .mujoco.rig import GripperRig, run_grasp
from .quasistatic import Equilibrium, EquilibriumProblem, Loads, QuasiStaticSolver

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
