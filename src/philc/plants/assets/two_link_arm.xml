<!-- The paper's two-link arm on a horizontal plane (Section IV), for philc.MujocoPlant.
     Links: l1 = 1 m; centres of mass at 0.5 m; m1 = 2 kg, m2 = 1.5 kg; inertias about the
     centres I1 = 0.292, I2 = 0.225 kg m^2. Then
       b1 = I1 + m1 lg1^2 + m2 l1^2 = 0.292 + 0.5 + 1.5 = 2.292,
       b2 = I2 + m2 lg2^2           = 0.225 + 0.375   = 0.600,
       b3 = l1 m2 lg2               = 0.75,
     the paper's values. Joint damping = the friction D = diag(0.5, 0.5). The rotation axes are
     vertical and gravity is off: the arm moves in a horizontal plane (V = 0). -->
<mujoco model="philc two-link arm">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.0005" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="theta1" type="hinge" axis="0 0 1" damping="0.5"/>
      <inertial pos="0.5 0 0" mass="2.0" diaginertia="0.292 0.292 0.292"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04" contype="0" conaffinity="0"/>
      <body name="link2" pos="1 0 0">
        <joint name="theta2" type="hinge" axis="0 0 1" damping="0.5"/>
        <inertial pos="0.5 0 0" mass="1.5" diaginertia="0.225 0.225 0.225"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.03" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="theta1" gear="1" ctrllimited="true" ctrlrange="-200 200"/>
    <motor name="tau2" joint="theta2" gear="1" ctrllimited="true" ctrlrange="-200 200"/>
  </actuator>
</mujoco>
