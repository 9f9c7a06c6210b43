<?xml version="1.0"?>
<robot name="leg_rig">
  <link name="base"/>
  <link name="thigh">
    <inertial><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="8e-05" ixy="0" ixz="0" iyy="0.0060799999999999995" iyz="0" izz="0.0060799999999999995"/></inertial>
    <visual><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.3 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="hip" type="revolute" independent="true">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 1.168203776304351 0.0"/><parent link="base"/><child link="thigh"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="shank">
    <inertial><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="5e-05" ixy="0" ixz="0" iyy="0.0038" iyz="0" izz="0.0038"/></inertial>
    <visual><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.3 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="knee" type="revolute" independent="false">
    <origin xyz="0.3 0.0 0.0" rpy="-0.0 -0.7657042785787835 -0.0"/><parent link="thigh"/><child link="shank"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="knee_crank">
    <inertial><origin xyz="0.03 0.0 0.0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="8e-05" iyz="0" izz="8e-05"/></inertial>
    <visual><origin xyz="0.03 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.06 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="crank_joint" type="revolute" independent="true">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.40249949772556626 0.0"/><parent link="base"/><child link="knee_crank"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="rod">
    <inertial><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="0.0015199999999999999" iyz="0" izz="0.0015199999999999999"/></inertial>
    <visual><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.3 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="rod_joint" type="revolute" independent="false">
    <origin xyz="0.06 0.0 0.0" rpy="0.0 0.7657042785787849 0.0"/><parent link="knee_crank"/><child link="rod"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="foot">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/></inertial>
  </link>
  <joint name="foot_fixed" type="fixed">
    <origin xyz="0.3 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="shank"/><child link="foot"/>
  </joint>
  <loop name="knee_link" type="revolute">
    <predecessor link="rod"><origin xyz="0.3 0.0 0.0" rpy="0 0 0"/></predecessor>
    <successor link="shank"><origin xyz="0.06 0.0 0.0" rpy="0 0 0"/></successor>
    <axis xyz="0.0 1.0 0.0"/>
  </loop>
</robot>
