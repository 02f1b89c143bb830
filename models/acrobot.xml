<!--
  Acrobot: two links in a vertical plane, a passive hinge at the shoulder and a torque
  motor at the elbow, for the balancing task of Yoshimoto, Ishii & Sato (2000).

  Units: SI (m, kg, s, rad, N m).
  Constants (each stated once, source in brackets):
    m1 = 1,  m2 = 1        link masses                                   [Spong 1995]
    l1 = 1,  l2 = 2        link lengths                                  [Spong 1995]
    lc1 = 0.5, lc2 = 1     hinge-to-centre-of-mass distances             [Spong 1995]
    I1 = 0.083, I2 = 0.33  link inertias about their centres of mass     [Spong 1995]
    g = 9.8                gravity                                       [Spong 1995]
    mu = 0.01              viscous friction at both joints, N m s/rad    [Yoshimoto et al. 1999]
    umax = 20              elbow torque limit                            [chosen here: LQR saturated
                           at 20 balances the whole initial-state distribution of acrobot.balance]
  Spong, "The swing up control problem for the Acrobot", IEEE Control Systems 15(1), 1995.
  Angles: q1 of link 1 from the upright, q2 of link 2 relative to link 1; q1 = q2 = 0 is
  straight up. Equations of motion: M(q) qddot + C(q, qdot) qdot + G(q) + mu qdot = (0, u).
  Integration: RK4 with timestep 0.005 s, two physics steps per 0.01 s control step.
-->
<mujoco model="acrobot">
  <compiler angle="radian"/>
  <option timestep="0.005" integrator="RK4" gravity="0 0 -9.8">
    <!-- No geom collides and nothing is constrained: both stages are skipped. -->
    <flag contact="disable" constraint="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" rgb2="0.85 0.85 0.85"
             width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="6 6"/>
  </asset>
  <worldbody>
    <light name="light" pos="0 -3 6" dir="0 0.5 -1" castshadow="false"/>
    <geom name="backdrop" type="plane" pos="0 0.2 0" zaxis="0 -1 0" size="8 8 0.1" material="grid"
          contype="0" conaffinity="0"/>
    <camera name="front" pos="0 -9 0.5" xyaxes="1 0 0 0 0 1"/>
    <!-- Closer, on the balanced links: the time strips' camera. -->
    <camera name="strip" pos="0 -6.5 1.5" xyaxes="1 0 0 0 0 1"/>
    <geom name="base" type="cylinder" fromto="0 -0.08 0 0 0.08 0" size="0.08" rgba="0.3 0.3 0.3 1"
          contype="0" conaffinity="0"/>
    <body name="upper_arm">
      <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.01"/>
      <inertial pos="0 0 0.5" mass="1" diaginertia="0.083 0.083 0.083"/>
      <geom name="upper_arm" type="capsule" fromto="0 0 0 0 0 1" size="0.14" rgba="0.2 0.4 0.8 1"
            contype="0" conaffinity="0"/>
      <body name="lower_arm" pos="0 0 1">
        <joint name="elbow" type="hinge" axis="0 1 0" damping="0.01"/>
        <inertial pos="0 0 1" mass="1" diaginertia="0.33 0.33 0.33"/>
        <geom name="lower_arm" type="capsule" fromto="0 0 0 0 0 2" size="0.12" rgba="0.85 0.3 0.2 1"
              contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
