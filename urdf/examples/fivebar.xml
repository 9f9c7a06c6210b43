<mujoco model="fivebar">
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="crank_a" pos="0 0 0">
      <joint name="hip_a" type="hinge" axis="0 0 1"/>
      <inertial pos="0.05 0 0" mass="0.2" diaginertia="1e-05 0.0002 0.0002"/>
      <body name="rod_a" pos="0.1 0 0">
      <joint name="knee_a" type="hinge" axis="0 0 1"/>
      <inertial pos="0.075 0 0" mass="0.3" diaginertia="1e-05 0.0006 0.0006"/>
      <site name="tip_a" pos="0.15 0 0"/>
    </body>
    </body>
    <body name="crank_b" pos="0.1 0 0">
      <joint name="hip_b" type="hinge" axis="0 0 1"/>
      <inertial pos="0.05 0 0" mass="0.2" diaginertia="1e-05 0.0002 0.0002"/>
      <body name="rod_b" pos="0.1 0 0">
      <joint name="knee_b" type="hinge" axis="0 0 1"/>
      <inertial pos="0.075 0 0" mass="0.3" diaginertia="1e-05 0.0006 0.0006"/>
      <site name="tip_b" pos="0.15 0 0"/>
    </body>
    </body>
  </worldbody>
  <equality>
    <connect name="tip" site1="tip_a" site2="tip_b"/>
  </equality>
  <actuator>
    <motor name="motor_a" joint="hip_a"/>
    <motor name="motor_b" joint="hip_b"/>
  </actuator>
</mujoco>
