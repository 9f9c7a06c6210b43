<mujoco model="tripod">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.81" timestep="0.001"><flag contact="disable"/></option>
  <default><geom contype="0" conaffinity="0" mass="0"/></default>
  <worldbody>
    <body name="housing_1" pos="6.123233995736766e-18 0.1 0.0">
      <joint name="tilt_1" type="hinge" axis="-1.0 6.123233995736766e-17 0.0"/>
      <inertial pos="-5.8044768442792e-19 -0.009479430066400372 0.059246437915002316" mass="0.3" diaginertia="0.0003 0.0003 0.0002"/>
      <geom type="box" size="0.015 0.015 0.015" pos="0.0 0.0 0.0"/>
      <body name="rod_1" pos="0.0 0.0 0.0">
        <joint name="slide_1" type="slide" axis="-9.674128073798667e-18 -0.15799050110667287 0.9874406319167053"/>
        <inertial pos="-1.714505518806295e-18 -0.028 0.175" mass="0.2" diaginertia="0.0002 0.0002 0.0001"/>
        <geom type="box" size="0.0075 0.0075 0.0075" pos="-2.449293598294707e-18 -0.04000000000000001 0.25"/>
        <body name="ball_1a" pos="-2.449293598294707e-18 -0.04000000000000001 0.25">
          <joint name="ball_1x" type="hinge" axis="1.0 0.0 0.0"/>
          <inertial pos="0.0 0.0 0.0" mass="0.0001" diaginertia="1e-09 1e-09 1e-09"/>
          <body name="ball_1b" pos="0.0 0.0 0.0">
            <joint name="ball_1y" type="hinge" axis="0.0 1.0 0.0"/>
            <inertial pos="0.0 0.0 0.0" mass="0.0001" diaginertia="1e-09 1e-09 1e-09"/>
            <body name="platform" pos="0.0 0.0 0.0">
              <joint name="ball_1z" type="hinge" axis="0.0 0.0 1.0"/>
              <inertial pos="-3.673940397442059e-18 -0.06 0.0" mass="0.5" diaginertia="0.0012 0.0012 0.0022"/>
              <geom type="box" size="0.07 0.07 0.005" pos="-3.673940397442059e-18 -0.06 0.0"/>
              <site name="ball_2_b" pos="-0.05196152422706632 -0.09 0.0"/>
              <site name="ball_3_b" pos="0.05196152422706629 -0.09000000000000002 0.0"/>
              <body name="tool" pos="-3.673940397442059e-18 -0.06 0.0">
                <inertial pos="0.0 0.0 0.0" mass="0.0001" diaginertia="1e-09 1e-09 1e-09"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="housing_2" pos="-0.08660254037844387 -0.05000000000000002 0.0">
      <joint name="tilt_2" type="hinge" axis="0.5000000000000001 -0.8660254037844386 0.0"/>
      <inertial pos="0.00820942725090073 0.004739715033200188 0.059246437915002316" mass="0.3" diaginertia="0.0003 0.0003 0.0002"/>
      <geom type="box" size="0.015 0.015 0.015" pos="0.0 0.0 0.0"/>
      <body name="rod_2" pos="0.0 0.0 0.0">
        <joint name="slide_2" type="slide" axis="0.13682378751501217 0.07899525055333646 0.9874406319167053"/>
        <inertial pos="0.024248711305964284 0.014000000000000005 0.175" mass="0.2" diaginertia="0.0002 0.0002 0.0001"/>
        <geom type="box" size="0.0075 0.0075 0.0075" pos="0.03464101615137755 0.02000000000000001 0.25"/>
        <site name="ball_2_a" pos="0.03464101615137755 0.02000000000000001 0.25"/>
      </body>
    </body>
    <body name="housing_3" pos="0.08660254037844384 -0.050000000000000044 0.0">
      <joint name="tilt_3" type="hinge" axis="0.5000000000000004 0.8660254037844384 0.0"/>
      <inertial pos="-0.008209427250900727 0.004739715033200189 0.059246437915002316" mass="0.3" diaginertia="0.0003 0.0003 0.0002"/>
      <geom type="box" size="0.015 0.015 0.015" pos="0.0 0.0 0.0"/>
      <body name="rod_3" pos="0.0 0.0 0.0">
        <joint name="slide_3" type="slide" axis="-0.13682378751501212 0.07899525055333649 0.9874406319167053"/>
        <inertial pos="-0.024248711305964274 0.01400000000000001 0.175" mass="0.2" diaginertia="0.0002 0.0002 0.0001"/>
        <geom type="box" size="0.0075 0.0075 0.0075" pos="-0.03464101615137754 0.020000000000000018 0.25"/>
        <site name="ball_3_a" pos="-0.03464101615137754 0.020000000000000018 0.25"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="ball_2" site1="ball_2_a" site2="ball_2_b"/>
    <connect name="ball_3" site1="ball_3_a" site2="ball_3_b"/>
  </equality>
  <actuator>
    <motor name="slide_1_motor" joint="slide_1"/>
    <motor name="slide_2_motor" joint="slide_2"/>
    <motor name="slide_3_motor" joint="slide_3"/>
  </actuator>
</mujoco>
