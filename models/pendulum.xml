<!--
  Torque-limited single pendulum of Doya (2000), "Reinforcement learning in continuous
  time and space", Neural Computation 12(1), the plant used for the swing-up task of
  Yoshimoto, Ishii & Sato (2000).

  Units: SI (m, kg, s, rad, N m).
  Constants (each stated once, source in brackets):
    m  = 1     point mass at the tip of the rod            [Doya 2000]
    l  = 1     rod length, massless rod                    [Doya 2000]
    g  = 9.8   gravity                                     [Doya 2000]
    mu = 0.01  viscous friction at the hinge, N m s/rad    [Doya 2000]
    umax = 5   torque limit, below m g l = 9.8             [Doya 2000]
  Equation of motion, q measured from the upright (q = 0 up):
    m l^2 qddot = -mu qdot + m g l sin q + u
  Integration: RK4 with timestep 0.01 s, one physics step per control step.
-->
<mujoco model="pendulum">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.8">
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
    <material name="grid" texture="grid" texrepeat="4 4"/>
  </asset>
  <worldbody>
    <light name="light" pos="0 -2 4" dir="0 0.5 -1" castshadow="false"/>
    <geom name="backdrop" type="plane" pos="0 0.2 0" zaxis="0 -1 0" size="4 4 0.1" material="grid"
          contype="0" conaffinity="0"/>
    <camera name="front" pos="0 -3.6 0" xyaxes="1 0 0 0 0 1"/>
    <geom name="base" type="cylinder" fromto="0 -0.06 0 0 0.06 0" size="0.06" rgba="0.3 0.3 0.3 1"
          contype="0" conaffinity="0"/>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
      <inertial pos="0 0 1" mass="1" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 1" size="0.025" rgba="0.2 0.4 0.8 1"
            contype="0" conaffinity="0"/>
      <geom name="bob" type="sphere" pos="0 0 1" size="0.09" rgba="0.85 0.3 0.2 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="1" ctrllimited="true" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
