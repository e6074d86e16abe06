"""The two-finger SoftHand gripper in MuJoCo (``handmodel[sim]``).

* :mod:`~handmodel.sim.mujoco.mjcf`: URDF to MJCF bodies;
* :mod:`~handmodel.sim.mujoco.objects`: grasped objects and simulation settings;
* :mod:`~handmodel.sim.mujoco.record`: what a run records;
* :mod:`~handmodel.sim.mujoco.rig`: the rig itself.
"""
