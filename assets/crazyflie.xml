<!--
  quadmj vehicle: Bitcraze Crazyflie 2.x nano quadrotor, "X" layout, x forward, y left, z up.

  Parameter sets: J. Foerster, "System Identification of the Crazyflie 2.0 Nano Quadrocopter",
  B.Sc. thesis, ETH Zurich, 2015 (inertia, torque-to-thrust ratio), and RotorPy
  (spencerfolk/rotorpy at 9b760b8, rotorpy/vehicles/crazyflie_params.py: thrust factor, speed range,
  arm, rotor drag, induced inflow, motor time constant), with the mass of gym-pybullet-drones'
  cf2x.urdf (27 g, Bitcraze's take-off weight). RotorPy's own inertia (1.43, 1.43, 2.89)e-5 kg m^2
  is not physical (Ixx + Iyy < Izz; MuJoCo refuses it) and its yaw moment coefficient k_m 7.8e-10
  is, in its own words, "mostly made up" (c/k 0.034 m, 5.7 times Foerster's 0.00596 m): both are
  replaced by Foerster's identification. Every disagreement between the sources (RotorPy,
  Foerster, cf2x.urdf, RotorS crazyflie2.xacro, the Crazyflie firmware) and what the other choice
  would change: docs/vehicles.md, "Crazyflie 2.x".

  Conventions as assets/quadrotor.xml (docs/plant.md, docs/vehicles.md): every physical number
  lives once in this file; mass and inertia in the explicit <inertial> (geoms are massless); rotor
  hubs are the sites r1..r4, each site's z axis its rotor axis; k, c, I_r, the rotor speed range,
  the motor time constant, the rotor radius and the aerodynamic coefficients are <custom>
  numerics. Derived (and written so that the file simulates on its own): each actuator's yaw gear
  s_i c/k and its ctrlrange [k w_min^2, k w_max^2]; the hover keyframe's ctrl m g/4.

  Rotors, numbered as RotorPy numbers them (r_i = d (+-1/sqrt2, +-1/sqrt2, 0), d = 0.043 m):
    r1 front left   (+a, +a)  clockwise seen from above        reaction +c w^2 (s = +1)
    r2 front right  (+a, -a)  counter-clockwise seen from above reaction -c w^2 (s = -1)
    r3 rear right   (-a, -a)  clockwise                         s = +1
    r4 rear left    (-a, +a)  counter-clockwise                 s = -1
  a = d/sqrt(2) = 0.043/sqrt(2) = 0.03040559159102154 m (derived). RotorPy's rotor_directions
  (1, -1, 1, -1) is s_i (its yaw moment is rotor_dir * k_m w^2 about +z). These are the real
  Crazyflie's spins: the firmware's power distribution (M1 front right, counter-clockwise) and
  RotorS crazyflie2.xacro (front-right ccw, back-right cw, back-left ccw, front-left cw) agree.
-->
<mujoco model="crazyflie">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0"/>

  <custom>
    <!-- k [N s^2]: f_i = k w_i^2. RotorPy k_eta 2.3e-08 N/(rad/s)^2 ("inferred from 14.5 g thrust
         at 2500 rad/s": 0.0145 kg * 9.81 / 2500^2 = 2.28e-8) -->
    <numeric name="thrust_factor" data="2.3e-08"/>
    <!-- c [N m s^2]: |tau_i| = c w_i^2 = (c/k) f_i. Foerster 2015's torque-to-thrust ratio
         0.005964552 m (as in the Crazyflie firmware's thrustToTorque and RotorS crazyflie2.xacro's
         moment_constant): c = 0.005964552 * 2.3e-08 = 1.37184696e-10 (derived; RotorPy's k_m is
         7.8e-10) -->
    <numeric name="drag_factor" data="1.37184696e-10"/>
    <!-- I_r [kg m^2] about the spin axis: not in RotorPy; RotorS crazyflie2.xacro models a rotor
         as a 0.5 g box of 0.0225 m x 0.007 m: I_r = m (x^2 + y^2)/12 = 0.0005 (0.0225^2 +
         0.007^2)/12 = 2.3135416666666663e-08 (derived) -->
    <numeric name="rotor_inertia" data="2.3135416666666663e-08"/>
    <!-- w_min, w_max [rad/s]: RotorPy rotor_speed_min 0, rotor_speed_max 2500 -->
    <numeric name="rotor_speed_range" data="0 2500"/>
    <!-- tau [s], first-order motor lag: RotorPy tau_m 0.072 (its commit 2499cab, "more realistic
         tau_m for the Crazyflie", citing Eschmann, Albani, Loianno 2024, arXiv 2404.07837; it was
         0.005 before). RotorPy lags the rotor speed, quadmj the thrust: docs/vehicles.md -->
    <numeric name="motor_time_constant" data="0.072"/>
    <!-- R_r [m]: not in RotorPy; RotorS crazyflie2.xacro radius_rotor 0.0225 (45 mm propellers) -->
    <numeric name="rotor_radius" data="0.0225"/>
    <!-- aerodynamic coefficients (AERO_SPEC section 2, scenario keys of issue 21) -->
    <!-- k_d [kg/rad], rotor drag (H force): RotorPy k_d 10.2506e-07 -->
    <numeric name="rotor_drag" data="1.02506e-06"/>
    <!-- k_z [kg/rad], induced inflow: RotorPy k_z 7.553e-07 -->
    <numeric name="induced_inflow" data="7.553e-07"/>
    <!-- k_h [kg/m], translational lift: RotorPy k_h 0.0 (the source has none) -->
    <numeric name="translational_lift" data="0"/>
    <!-- k_flap [kg m/rad], blade flapping: RotorPy k_flap 0.0 (the source has none) -->
    <numeric name="flapping" data="0"/>
    <!-- C_D body x, y, z [N/(m/s)^2], frame drag: RotorPy c_Dx, c_Dy, c_Dz 0.0 (the source has
         none) -->
    <numeric name="frame_drag" data="0 0 0"/>
  </custom>

  <default>
    <default class="crazyflie">
      <geom mass="0"/>
      <site group="5"/>
      <general ctrllimited="true" dyntype="none" gaintype="fixed" biastype="none"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
        <default class="rotor">
          <!-- size = rotor radius (numeric rotor_radius), 0.5 mm half-thickness -->
          <geom type="cylinder" size="0.0225 0.0005" rgba="0.15 0.15 0.15 0.55"/>
        </default>
        <default class="motor">
          <geom type="cylinder" size="0.0035 0.005" rgba="0.6 0.6 0.6 1"/>
        </default>
        <default class="arm">
          <geom type="capsule" size="0.002" rgba="0.25 0.25 0.25 1"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" rgba="0.5 0.5 0.5 0.3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="quadrotor" pos="0 0 3" childclass="crazyflie">
      <freejoint name="root"/>
      <!-- mass: cf2x.urdf 0.027 kg (RotorPy 0.03). Inertia: Foerster 2015's identified J, its
           diagonal (16.571710, 16.655602, 29.261652)e-6 kg m^2; its products of inertia (0.83,
           0.72, 1.80)e-6 are left out (quadmj's vehicles have principal body axes) -->
      <inertial pos="0 0 0" mass="0.027" diaginertia="1.657171e-05 1.6655602e-05 2.9261652e-05"/>
      <geom name="pcb" class="visual" type="box" size="0.016 0.016 0.0008" rgba="0.1 0.45 0.2 1"/>
      <geom name="battery" class="visual" type="box" size="0.0075 0.0145 0.0035" pos="0 0 0.0043"
            rgba="0.75 0.75 0.75 1"/>
      <geom name="arm_13" class="arm" fromto="0.03040559159102154 0.03040559159102154 0
                                              -0.03040559159102154 -0.03040559159102154 0"/>
      <geom name="arm_24" class="arm" fromto="0.03040559159102154 -0.03040559159102154 0
                                              -0.03040559159102154 0.03040559159102154 0"/>
      <geom name="nose" class="visual" type="box" size="0.003 0.003 0.002" pos="0.017 0 0.002"
            rgba="0.9 0.2 0.2 1"/>
      <geom name="motor1" class="motor" pos="0.03040559159102154 0.03040559159102154 0.002"/>
      <geom name="motor2" class="motor" pos="0.03040559159102154 -0.03040559159102154 0.002"/>
      <geom name="motor3" class="motor" pos="-0.03040559159102154 -0.03040559159102154 0.002"/>
      <geom name="motor4" class="motor" pos="-0.03040559159102154 0.03040559159102154 0.002"/>
      <geom name="rotor1" class="rotor" pos="0.03040559159102154 0.03040559159102154 0.008"/>
      <geom name="rotor2" class="rotor" pos="0.03040559159102154 -0.03040559159102154 0.008"/>
      <geom name="rotor3" class="rotor" pos="-0.03040559159102154 -0.03040559159102154 0.008"/>
      <geom name="rotor4" class="rotor" pos="-0.03040559159102154 0.03040559159102154 0.008"/>
      <geom name="frame_collision" class="collision" type="box" size="0.053 0.053 0.008"/>
      <site name="imu" pos="0 0 0"/>
      <!-- rotor hubs (in the CoM plane, as RotorPy places them); each site's z is the thrust axis -->
      <site name="r1" pos="0.03040559159102154 0.03040559159102154 0"/>
      <site name="r2" pos="0.03040559159102154 -0.03040559159102154 0"/>
      <site name="r3" pos="-0.03040559159102154 -0.03040559159102154 0"/>
      <site name="r4" pos="-0.03040559159102154 0.03040559159102154 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- derived: gear yaw = s_i c/k = +-1.37184696e-10/2.3e-08 = +-0.005964552 m,
         ctrlrange = [k w_min^2, k w_max^2] = [0, 2.3e-08 * 2500^2] = [0, 0.14375000000000002] N -->
    <general name="thrust1" class="crazyflie" site="r1" ctrlrange="0 0.14375000000000002"
             gear="0 0 1 0 0 0.005964552"/>
    <general name="thrust2" class="crazyflie" site="r2" ctrlrange="0 0.14375000000000002"
             gear="0 0 1 0 0 -0.005964552"/>
    <general name="thrust3" class="crazyflie" site="r3" ctrlrange="0 0.14375000000000002"
             gear="0 0 1 0 0 0.005964552"/>
    <general name="thrust4" class="crazyflie" site="r4" ctrlrange="0 0.14375000000000002"
             gear="0 0 1 0 0 -0.005964552"/>
  </actuator>

  <sensor>
    <!-- exactly the sensors a controller may read (CONTROL_SPEC 3), as in assets/quadrotor.xml -->
    <framepos name="position" objtype="site" objname="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <gyro name="gyro" site="imu"/>
  </sensor>

  <keyframe>
    <!-- hover: ctrl = m g / 4 = 0.027 * 9.81 / 4 = 0.0662175 N per rotor (derived; checked by
         the tests) -->
    <key name="hover" qpos="0 0 3 1 0 0 0" ctrl="0.0662175 0.0662175 0.0662175 0.0662175"/>
  </keyframe>
</mujoco>
