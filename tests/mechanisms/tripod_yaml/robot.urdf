<?xml version="1.0"?>
<robot name="tripod">
  <link name="base"/>
  <link name="housing_1">
    <inertial><origin xyz="-5.8044768442792e-19 -0.009479430066400372 0.059246437915002316" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.03 0.03 0.03"/></geometry></visual>
  </link>
  <joint name="tilt_1" type="revolute">
    <origin xyz="6.123233995736766e-18 0.1 0.0" rpy="-0.0 0.0 0.0"/><parent link="base"/><child link="housing_1"/>
    <axis xyz="-1.0 6.123233995736766e-17 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="rod_1">
    <inertial><origin xyz="-1.714505518806295e-18 -0.028 0.175" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="-2.449293598294707e-18 -0.04000000000000001 0.25" rpy="0 0 0"/><geometry><box size="0.015 0.015 0.015"/></geometry></visual>
  </link>
  <joint name="slide_1" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="housing_1"/><child link="rod_1"/>
    <axis xyz="-9.674128073798667e-18 -0.15799050110667287 0.9874406319167053"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="housing_2">
    <inertial><origin xyz="0.00820942725090073 0.004739715033200188 0.059246437915002316" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.03 0.03 0.03"/></geometry></visual>
  </link>
  <joint name="tilt_2" type="revolute">
    <origin xyz="-0.08660254037844387 -0.05000000000000002 0.0" rpy="0.0 -0.0 0.0"/><parent link="base"/><child link="housing_2"/>
    <axis xyz="0.5000000000000001 -0.8660254037844386 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="rod_2">
    <inertial><origin xyz="0.024248711305964284 0.014000000000000005 0.175" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="0.03464101615137755 0.02000000000000001 0.25" rpy="0 0 0"/><geometry><box size="0.015 0.015 0.015"/></geometry></visual>
  </link>
  <joint name="slide_2" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="housing_2"/><child link="rod_2"/>
    <axis xyz="0.13682378751501217 0.07899525055333646 0.9874406319167053"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="housing_3">
    <inertial><origin xyz="-0.008209427250900727 0.004739715033200189 0.059246437915002316" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><geometry><box size="0.03 0.03 0.03"/></geometry></visual>
  </link>
  <joint name="tilt_3" type="revolute">
    <origin xyz="0.08660254037844384 -0.050000000000000044 0.0" rpy="0.0 0.0 0.0"/><parent link="base"/><child link="housing_3"/>
    <axis xyz="0.5000000000000004 0.8660254037844384 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="rod_3">
    <inertial><origin xyz="-0.024248711305964274 0.01400000000000001 0.175" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="-0.03464101615137754 0.020000000000000018 0.25" rpy="0 0 0"/><geometry><box size="0.015 0.015 0.015"/></geometry></visual>
  </link>
  <joint name="slide_3" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="housing_3"/><child link="rod_3"/>
    <axis xyz="-0.13682378751501212 0.07899525055333649 0.9874406319167053"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="ball_1a">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/></inertial>
  </link>
  <joint name="ball_1x" type="revolute">
    <origin xyz="-2.449293598294707e-18 -0.04000000000000001 0.25" rpy="0.0 0.0 0.0"/><parent link="rod_1"/><child link="ball_1a"/>
    <axis xyz="1.0 0.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="ball_1b">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/></inertial>
  </link>
  <joint name="ball_1y" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="ball_1a"/><child link="ball_1b"/>
    <axis xyz="0.0 1.0 0.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="platform">
    <inertial><origin xyz="-3.673940397442059e-18 -0.06 0.0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0022"/></inertial>
    <visual><origin xyz="-3.673940397442059e-18 -0.06 0.0" rpy="0 0 0"/><geometry><box size="0.14 0.14 0.01"/></geometry></visual>
  </link>
  <joint name="ball_1z" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><parent link="ball_1b"/><child link="platform"/>
    <axis xyz="0.0 0.0 1.0"/><limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0001"/>
      <inertia ixx="1e-09" ixy="0" ixz="0" iyy="1e-09" iyz="0" izz="1e-09"/></inertial>
  </link>
  <joint name="tool_fixed" type="fixed">
    <origin xyz="-3.673940397442059e-18 -0.06 0.0" rpy="0.0 0.0 0.0"/><parent link="platform"/><child link="tool"/>
  </joint>
  <link name="ball_2_a"/>
  <joint name="ball_2_a_frame" type="fixed"><origin xyz="0.03464101615137755 0.02000000000000001 0.25" rpy="0.0 0.0 0.0"/><parent link="rod_2"/><child link="ball_2_a"/></joint>
  <link name="ball_2_b"/>
  <joint name="ball_2_b_frame" type="fixed"><origin xyz="-0.05196152422706632 -0.09 0.0" rpy="0.0 0.0 0.0"/><parent link="platform"/><child link="ball_2_b"/></joint>
  <link name="ball_3_a"/>
  <joint name="ball_3_a_frame" type="fixed"><origin xyz="-0.03464101615137754 0.020000000000000018 0.25" rpy="0.0 0.0 0.0"/><parent link="rod_3"/><child link="ball_3_a"/></joint>
  <link name="ball_3_b"/>
  <joint name="ball_3_b_frame" type="fixed"><origin xyz="0.05196152422706629 -0.09000000000000002 0.0" rpy="0.0 0.0 0.0"/><parent link="platform"/><child link="ball_3_b"/></joint>
</robot>
