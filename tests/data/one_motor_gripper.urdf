<?xml version="1.0"?>
<!-- A two-finger gripper driven by one motor joint (test data, dimensions illustrative).

motor_joint turns the left proximal link; every other joint follows it through <mimic>
tags: the right proximal joint directly, each distal joint against its proximal one
(multiplier -1, so the pads stay parallel: a parallel-linkage gripper), the right distal
one through a chain of two mimics. Flexion about the base x axis, the fingers face each
other across y = 0 and close toward it. Boxes for geometry, masses of solid plastic. -->
<robot name="one_motor_gripper">
  <link name="palm">
    <inertial><origin xyz="0 0 0.01"/><mass value="0.1"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.01"/><geometry><box size="0.02 0.08 0.02"/></geometry></collision>
  </link>

  <link name="left_proximal">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.02"/>
      <inertia ixx="4.2e-6" iyy="4.2e-6" izz="3e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.025"/><geometry><box size="0.01 0.01 0.05"/></geometry></collision>
  </link>
  <link name="left_distal">
    <inertial><origin xyz="0 0.002 0.02"/><mass value="0.015"/>
      <inertia ixx="2e-6" iyy="2e-6" izz="2e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.01 0.04"/></geometry></collision>
  </link>
  <link name="left_tip"/>

  <link name="right_proximal">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.02"/>
      <inertia ixx="4.2e-6" iyy="4.2e-6" izz="3e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.025"/><geometry><box size="0.01 0.01 0.05"/></geometry></collision>
  </link>
  <link name="right_distal">
    <inertial><origin xyz="0 -0.002 0.02"/><mass value="0.015"/>
      <inertia ixx="2e-6" iyy="2e-6" izz="2e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.01 0.04"/></geometry></collision>
  </link>
  <link name="right_tip"/>

  <joint name="motor_joint" type="revolute">
    <origin xyz="0 -0.03 0.02" rpy="0 0 0"/>
    <parent link="palm"/><child link="left_proximal"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.9" effort="10" velocity="2"/>
  </joint>
  <joint name="left_distal_joint" type="revolute">
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <parent link="left_proximal"/><child link="left_distal"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.9" upper="0" effort="10" velocity="2"/>
    <mimic joint="motor_joint" multiplier="-1" offset="0"/>
  </joint>
  <joint name="left_tip_joint" type="fixed">
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
    <parent link="left_distal"/><child link="left_tip"/>
  </joint>

  <joint name="right_proximal_joint" type="revolute">
    <origin xyz="0 0.03 0.02" rpy="0 0 0"/>
    <parent link="palm"/><child link="right_proximal"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.9" effort="10" velocity="2"/>
    <mimic joint="motor_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="right_distal_joint" type="revolute">
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <parent link="right_proximal"/><child link="right_distal"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.9" upper="0" effort="10" velocity="2"/>
    <mimic joint="right_proximal_joint" multiplier="-1" offset="0"/>
  </joint>
  <joint name="right_tip_joint" type="fixed">
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
    <parent link="right_distal"/><child link="right_tip"/>
  </joint>
</robot>
