<mujoco model="leg_rig">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.81" timestep="0.001"><flag contact="disable"/></option>
  <default><geom contype="0" conaffinity="0" mass="0"/></default>
  <worldbody>
    <body name="thigh" pos="0.0 0.0 0.0" euler="0.0 1.168203776304351 0.0">
      <joint name="hip" type="hinge" axis="0.0 1.0 0.0"/>
      <inertial pos="0.15 0.0 0.0" mass="0.8" diaginertia="8e-05 0.0060799999999999995 0.0060799999999999995"/>
      <geom type="box" size="0.15 0.006 0.006" pos="0.15 0.0 0.0"/>
      <body name="shank" pos="0.3 0.0 0.0" euler="-0.0 -0.7657042785787835 -0.0">
        <joint name="knee" type="hinge" axis="0.0 1.0 0.0"/>
        <inertial pos="0.15 0.0 0.0" mass="0.5" diaginertia="5e-05 0.0038 0.0038"/>
        <geom type="box" size="0.15 0.006 0.006" pos="0.15 0.0 0.0"/>
        <site name="knee_link_b" pos="0.06 0.0 0.0"/>
        <body name="foot" pos="0.3 0.0 0.0">
          <inertial pos="0.0 0.0 0.0" mass="0.0001" diaginertia="1e-09 1e-09 1e-09"/>
        </body>
      </body>
    </body>
    <body name="knee_crank" pos="0.0 0.0 0.0" euler="0.0 0.40249949772556626 0.0">
      <joint name="crank_joint" type="hinge" axis="0.0 1.0 0.0"/>
      <inertial pos="0.03 0.0 0.0" mass="0.2" diaginertia="2e-05 8e-05 8e-05"/>
      <geom type="box" size="0.03 0.006 0.006" pos="0.03 0.0 0.0"/>
      <body name="rod" pos="0.06 0.0 0.0" euler="0.0 0.7657042785787849 0.0">
        <joint name="rod_joint" type="hinge" axis="0.0 1.0 0.0"/>
        <inertial pos="0.15 0.0 0.0" mass="0.2" diaginertia="2e-05 0.0015199999999999999 0.0015199999999999999"/>
        <geom type="box" size="0.15 0.006 0.006" pos="0.15 0.0 0.0"/>
        <site name="knee_link_a" pos="0.3 0.0 0.0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="knee_link" site1="knee_link_a" site2="knee_link_b"/>
  </equality>
  <actuator>
    <motor name="hip_motor" joint="hip"/>
    <motor name="crank_joint_motor" joint="crank_joint"/>
  </actuator>
</mujoco>
