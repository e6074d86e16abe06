"""Simulation: the quasi-static forward model and the paper's reproductions.

:mod:`handmodel.sim.quasistatic` solves the posture a finger settles in under a tendon
force and known loads, the truth the estimators are tested against;
:mod:`handmodel.sim.figures` reproduces the paper's Fig. 3 and Fig. 4 with it;
:mod:`handmodel.sim.mujoco_rig` rebuilds the grasp experiments of Fig. 10-11 in MuJoCo
(``handmodel[sim]``, imported only when a rig is built).
"""

from .mujoco_rig import GraspObject, GraspRecord, GripperRig, SimSettings, run_grasp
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
