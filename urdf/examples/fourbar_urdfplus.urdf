<?xml version="1.0"?>
<robot name="fourbar">
  <link name="base"/>
  <link name="crank">
    <inertial><origin xyz="0.05 0.0 0.0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="0.00018666666666666671" iyz="0" izz="0.00018666666666666671"/></inertial>
    <visual><origin xyz="0.05 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.1 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="crank_joint" type="revolute" independent="true">
    <origin xyz="0.0 0.0 0.0" rpy="-0.0 -1.3172593894416864 -0.0"/><parent link="base"/><child link="crank"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="coupler">
    <inertial><origin xyz="0.125 0.0 0.0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="5e-05" ixy="0" ixz="0" iyy="0.0026541666666666667" iyz="0" izz="0.0026541666666666667"/></inertial>
    <visual><origin xyz="0.125 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.25 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="coupler_joint" type="revolute" independent="false">
    <origin xyz="0.1 0.0 0.0" rpy="0.0 0.904566250093997 0.0"/><parent link="crank"/><child link="coupler"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="rocker">
    <inertial><origin xyz="0.1 0.0 0.0" rpy="0 0 0"/><mass value="0.4"/>
      <inertia ixx="4e-05" ixy="0" ixz="0" iyy="0.0013733333333333338" iyz="0" izz="0.0013733333333333338"/></inertial>
    <visual><origin xyz="0.1 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.2 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="rocker_joint" type="revolute" independent="false">
    <origin xyz="0.22 0.0 0.0" rpy="-0.0 -1.3994900222494744 -0.0"/><parent link="base"/><child link="rocker"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <loop name="knee" type="revolute">
    <predecessor link="coupler"><origin xyz="0.25 0.0 0.0" rpy="0 0 0"/></predecessor>
    <successor link="rocker"><origin xyz="0.2 0.0 0.0" rpy="0 0 0"/></successor>
    <axis xyz="0.0 1.0 0.0"/>
  </loop>
</robot>
