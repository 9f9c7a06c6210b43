<?xml version="1.0"?>
<!-- A planar five-bar (5R) in URDF+: base joints at x = -+0.1 m about y (both actuated), proximal
     bars 0.2 m, distal bars 0.25 m, their tips point-closed (<loop type="spherical">); a "tip" frame
     at the closed tips (the end effector). The zero configuration is the upper working mode. ppm_pin
     example file: ppm_pin.example_file("five_bar"). -->
<robot name="five_bar">
  <link name="base"/>
  <link name="prox_l"><inertial><origin xyz="0.1 0 0"/><mass value="0.4"/><inertia ixx="4e-05" ixy="0" ixz="0" iyy="0.0013733333333333338" iyz="0" izz="0.0013733333333333338"/></inertial><visual><origin xyz="0.1 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.015 0.015"/></geometry><material name="bar"><color rgba="0.2 0.4 0.8 1"/></material></visual></link>
  <link name="dist_l"><inertial><origin xyz="0.125 0 0"/><mass value="0.3"/><inertia ixx="3e-05" ixy="0" ixz="0" iyy="0.0015925" iyz="0" izz="0.0015925"/></inertial><visual><origin xyz="0.125 0 0" rpy="0 0 0"/><geometry><box size="0.25 0.015 0.015"/></geometry><material name="bar"><color rgba="0.2 0.4 0.8 1"/></material></visual></link>
  <link name="prox_r"><inertial><origin xyz="0.1 0 0"/><mass value="0.4"/><inertia ixx="4e-05" ixy="0" ixz="0" iyy="0.0013733333333333338" iyz="0" izz="0.0013733333333333338"/></inertial><visual><origin xyz="0.1 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.015 0.015"/></geometry><material name="bar"><color rgba="0.2 0.4 0.8 1"/></material></visual></link>
  <link name="dist_r"><inertial><origin xyz="0.125 0 0"/><mass value="0.3"/><inertia ixx="3e-05" ixy="0" ixz="0" iyy="0.0015925" iyz="0" izz="0.0015925"/></inertial><visual><origin xyz="0.125 0 0" rpy="0 0 0"/><geometry><box size="0.25 0.015 0.015"/></geometry><material name="bar"><color rgba="0.2 0.4 0.8 1"/></material></visual></link>
  <joint name="base_l" type="revolute" independent="true">
    <parent link="base"/><child link="prox_l"/>
    <origin xyz="-0.1 0 0" rpy="0 -2.0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3.2" upper="3.2" effort="20" velocity="20"/>
  </joint>
  <joint name="elbow_l" type="revolute" independent="false">
    <parent link="prox_l"/><child link="dist_l"/>
    <origin xyz="0.2 0 0" rpy="0 1.2 0"/>
    <axis xyz="0 1 0"/><limit lower="-3.2" upper="3.2" effort="20" velocity="20"/>
  </joint>
  <joint name="base_r" type="revolute" independent="true">
    <parent link="base"/><child link="prox_r"/>
    <origin xyz="0.1 0 0" rpy="0 -1.1 0"/>
    <axis xyz="0 1 0"/><limit lower="-3.2" upper="3.2" effort="20" velocity="20"/>
  </joint>
  <joint name="elbow_r" type="revolute" independent="false">
    <parent link="prox_r"/><child link="dist_r"/>
    <origin xyz="0.2 0 0" rpy="0 -1.2 0"/>
    <axis xyz="0 1 0"/><limit lower="-3.2" upper="3.2" effort="20" velocity="20"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_frame" type="fixed"><parent link="dist_l"/><child link="tip"/><origin xyz="0.25 0 0" rpy="0 0 0"/></joint>
  <loop name="tips" type="spherical">
    <predecessor link="dist_l"><origin xyz="0.25 0 0" rpy="0 0 0"/></predecessor>
    <successor link="dist_r"><origin xyz="0.25 0 0" rpy="0 0 0"/></successor>
  </loop>
</robot>
