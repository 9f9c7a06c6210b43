<?xml version="1.0"?>
<!-- onshape-to-robot style export (hand-written test file) -->
<robot name="delta">
  <link name="base"/>
  <link name="arm_l">
    <inertial><origin xyz="0.075 0.0 0.0" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="3e-05" ixy="0" ixz="0" iyy="0.0005924999999999999" iyz="0" izz="0.0005924999999999999"/></inertial>
    <visual><origin xyz="0.075 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.15 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="shoulder_l" type="revolute">
    <origin xyz="-0.08 0.0 0.0" rpy="0.0 1.882159632379832 0.0"/><parent link="base"/><child link="arm_l"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="forearm_l">
    <inertial><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="0.0015199999999999999" iyz="0" izz="0.0015199999999999999"/></inertial>
    <visual><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.3 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="elbow_l" type="revolute">
    <origin xyz="0.15 0.0 0.0" rpy="-0.0 -0.7650538604153421 -0.0"/><parent link="arm_l"/><child link="forearm_l"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="platform">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.4"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.04 0.03 0.01"/></geometry></visual>
  </link>
  <joint name="platform_fixed" type="fixed">
    <origin xyz="0.3 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="forearm_l"/><child link="platform"/>
  </joint>
  <link name="arm_r">
    <inertial><origin xyz="0.075 0.0 0.0" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="3e-05" ixy="0" ixz="0" iyy="0.0005924999999999999" iyz="0" izz="0.0005924999999999999"/></inertial>
    <visual><origin xyz="0.075 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.15 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="shoulder_r" type="revolute">
    <origin xyz="0.08 0.0 0.0" rpy="0.0 1.2142294044859978 0.0"/><parent link="base"/><child link="arm_r"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="forearm_r">
    <inertial><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="2e-05" ixy="0" ixz="0" iyy="0.0015199999999999999" iyz="0" izz="0.0015199999999999999"/></inertial>
    <visual><origin xyz="0.15 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.3 0.012 0.012"/></geometry></visual>
  </link>
  <joint name="elbow_r" type="revolute">
    <origin xyz="0.15 0.0 0.0" rpy="0.0 0.7930507051526178 0.0"/><parent link="arm_r"/><child link="forearm_r"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="closing_apex_1"/>
  <joint name="closing_apex_1_frame" type="fixed"><origin xyz="0.3 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/><parent link="forearm_r"/><child link="closing_apex_1"/></joint>
  <link name="closing_apex_2"/>
  <joint name="closing_apex_2_frame" type="fixed"><origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/><parent link="platform"/><child link="closing_apex_2"/></joint>
</robot>
