<?xml version="1.0"?>
<robot name="fivebar">
  <link name="base"/>
  <link name="crank_a">
    <inertial><origin xyz="0.05 0 0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
  <link name="rod_a">
    <inertial><origin xyz="0.075 0 0" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/></inertial>
  </link>
  <link name="crank_b">
    <inertial><origin xyz="0.05 0 0" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
  <link name="rod_b">
    <inertial><origin xyz="0.075 0 0" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/></inertial>
  </link>
  <joint name="hip_a" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/><parent link="base"/><child link="crank_a"/>
    <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/>
  </joint>
  <joint name="knee_a" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/><parent link="crank_a"/><child link="rod_a"/>
    <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/>
  </joint>
  <joint name="hip_b" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/><parent link="base"/><child link="crank_b"/>
    <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/>
  </joint>
  <joint name="knee_b" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/><parent link="crank_b"/><child link="rod_b"/>
    <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="10" velocity="10"/>
  </joint>
  <link name="tip_a">
  </link>
  <joint name="tip_a_frame" type="fixed"><origin xyz="0.15 0 0" rpy="0 0 0"/><parent link="rod_a"/><child link="tip_a"/></joint>
  <link name="tip_b">
  </link>
  <joint name="tip_b_frame" type="fixed"><origin xyz="0.15 0 0" rpy="0 0 0"/><parent link="rod_b"/><child link="tip_b"/></joint>
</robot>
