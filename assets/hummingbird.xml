<!--
  quadmj vehicle: Ascending Technologies (AscTec) Hummingbird, "+" layout, x forward, y left, z up.

  Parameter sets: RotorPy (spencerfolk/rotorpy at 9b760b8, rotorpy/vehicles/hummingbird_params.py:
  mass, inertia, k, c, rotor drag, induced inflow, translational lift, frame drag, motor time
  constant, rotor radius) and
  RotorS (ethz-asl/rotors_simulator, rotors_description/urdf/hummingbird.xacro: the "+" geometry,
  the spin directions, the rotor speed limit and the rotor inertia). RotorPy's file places its
  four rotors at d (+-1/sqrt2, +-1/sqrt2) ("X"), but the Hummingbird is a "+" airframe: RotorS
  (and AscTec's own frame) puts them on the body axes at arm_length 0.17 m, the same d. RotorPy's
  rotor_speed_max 1500 rad/s would give a thrust-to-weight ratio of 10.2; RotorS's
  max_rot_velocity 838 rad/s (AscTec's motor limit) gives 3.19 with RotorPy's k and mass, which is
  what the airframe flies with. Every other disagreement, and what the other choice would change:
  docs/vehicles.md, "AscTec Hummingbird".

  Conventions as assets/quadrotor.xml (docs/plant.md, docs/vehicles.md): every physical number
  lives once in this file; mass and inertia in the explicit <inertial> (geoms are massless); rotor
  hubs are the sites r1..r4, each site's z axis its rotor axis; k, c, I_r, the rotor speed range,
  the motor time constant, the rotor radius and the aerodynamic coefficients are <custom>
  numerics. Derived (and written so that the file simulates on its own): each actuator's yaw gear
  s_i c/k and its ctrlrange [k w_min^2, k w_max^2]; the hover keyframe's ctrl m g/4.

  Rotors, numbered as RotorS numbers them (motor_number 0..3 = r1..r4), l = 0.17 m:
    r1 front (+l, 0)   clockwise seen from above         reaction +c w^2 (s = +1)
    r2 left  (0, +l)   counter-clockwise seen from above reaction -c w^2 (s = -1)
    r3 back  (-l, 0)   clockwise                         s = +1
    r4 right (0, -l)   counter-clockwise                 s = -1
  (RotorS: front "cw", left "ccw", back "cw", right "ccw".) Note that this is the mirror of the
  paper's vehicle in assets/quadrotor.xml, whose left and right rotors spin clockwise.
-->
<mujoco model="hummingbird">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0"/>

  <custom>
    <!-- k [N s^2]: f_i = k w_i^2. RotorPy k_eta 5.57e-06 N/(rad/s)^2 -->
    <numeric name="thrust_factor" data="5.57e-06"/>
    <!-- c [N m s^2]: |tau_i| = c w_i^2. RotorPy k_m 1.36e-07 Nm/(rad/s)^2 -->
    <numeric name="drag_factor" data="1.36e-07"/>
    <!-- I_r [kg m^2] about the spin axis: not in RotorPy; RotorS hummingbird.xacro models a rotor
         as a 9 g box of radius_rotor 0.1 m x 0.015 m: I_r = m (x^2 + y^2)/12 = 0.009 (0.1^2 +
         0.015^2)/12 = 7.66875e-06 (derived) -->
    <numeric name="rotor_inertia" data="7.66875e-06"/>
    <!-- w_min, w_max [rad/s]: 0 (RotorPy and RotorS) and RotorS max_rot_velocity 838 (RotorPy's
         rotor_speed_max is 1500: docs/vehicles.md) -->
    <numeric name="rotor_speed_range" data="0 838"/>
    <!-- tau [s], first-order motor lag: RotorPy tau_m 0.005 (RotorS: 0.0125 up, 0.025 down;
         RotorPy lags the rotor speed, quadmj the thrust: docs/vehicles.md) -->
    <numeric name="motor_time_constant" data="0.005"/>
    <!-- R_r [m]: RotorPy rotor_radius 0.10 (RotorS radius_rotor 0.1; 8-inch propellers) -->
    <numeric name="rotor_radius" data="0.1"/>
    <!-- aerodynamic coefficients (AERO_SPEC section 2, scenario keys of issue 21) -->
    <!-- k_d [kg/rad], rotor drag (H force): RotorPy k_d 1.19e-04 (RotorS's rotor_drag_coefficient,
         the same term, is 8.06428e-05) -->
    <numeric name="rotor_drag" data="1.19e-04"/>
    <!-- k_z [kg/rad], induced inflow: RotorPy k_z 2.32e-04 -->
    <numeric name="induced_inflow" data="2.32e-04"/>
    <!-- k_h [kg/m], translational lift: RotorPy k_h 3.39e-3 (added in RotorPy commit 7e74ea7,
         "Added translational lift effect") -->
    <numeric name="translational_lift" data="3.39e-03"/>
    <!-- k_flap [kg m/rad], blade flapping: RotorPy k_flap 0.0 (RotorS's rolling_moment_coefficient
         1e-6 is a moment along the in-plane airspeed, not this term: docs/vehicles.md) -->
    <numeric name="flapping" data="0"/>
    <!-- C_D body x, y, z [N/(m/s)^2], frame drag: RotorPy c_Dx 0.5e-2, c_Dy 0.5e-2, c_Dz 1e-2 -->
    <numeric name="frame_drag" data="0.005 0.005 0.01"/>
  </custom>

  <default>
    <default class="hummingbird">
      <geom mass="0"/>
      <site group="5"/>
      <general ctrllimited="true" dyntype="none" gaintype="fixed" biastype="none"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
        <default class="rotor">
          <!-- size = rotor radius (numeric rotor_radius), 2 mm half-thickness -->
          <geom type="cylinder" size="0.1 0.002" rgba="0.15 0.15 0.15 0.55"/>
        </default>
        <default class="motor">
          <geom type="cylinder" size="0.012 0.008" rgba="0.7 0.7 0.7 1"/>
        </default>
        <default class="arm">
          <geom type="box" rgba="0.1 0.1 0.1 1"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" rgba="0.5 0.5 0.5 0.3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="quadrotor" pos="0 0 3" childclass="hummingbird">
      <freejoint name="root"/>
      <!-- RotorPy mass 0.500 kg, Ixx 3.65e-3, Iyy 3.68e-3, Izz 7.03e-3 kg m^2 (products 0) -->
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.00365 0.00368 0.00703"/>
      <!-- RotorS body_width 0.1 m -->
      <geom name="hub" class="visual" type="box" size="0.05 0.05 0.012" rgba="0.85 0.85 0.85 1"/>
      <geom name="battery" class="visual" type="box" size="0.035 0.017 0.011" pos="0 0 -0.023"
            rgba="0.2 0.3 0.8 1"/>
      <geom name="arm_x" class="arm" size="0.17 0.006 0.006"/>
      <geom name="arm_y" class="arm" size="0.006 0.17 0.006"/>
      <geom name="nose" class="visual" type="box" size="0.015 0.015 0.01" pos="0.12 0 0.012"
            rgba="0.9 0.2 0.2 1"/>
      <geom name="motor1" class="motor" pos="0.17 0 0"/>
      <geom name="motor2" class="motor" pos="0 0.17 0"/>
      <geom name="motor3" class="motor" pos="-0.17 0 0"/>
      <geom name="motor4" class="motor" pos="0 -0.17 0"/>
      <!-- propellers drawn RotorS's rotor_offset_top 0.01 m above the arm -->
      <geom name="rotor1" class="rotor" pos="0.17 0 0.01" rgba="0.8 0.15 0.15 0.55"/>
      <geom name="rotor2" class="rotor" pos="0 0.17 0.01"/>
      <geom name="rotor3" class="rotor" pos="-0.17 0 0.01"/>
      <geom name="rotor4" class="rotor" pos="0 -0.17 0.01"/>
      <geom name="frame_collision" class="collision" type="box" size="0.27 0.27 0.035"/>
      <site name="imu" pos="0 0 0"/>
      <!-- rotor hubs (in the CoM plane, as RotorPy places them); each site's z is the thrust axis -->
      <site name="r1" pos="0.17 0 0"/>
      <site name="r2" pos="0 0.17 0"/>
      <site name="r3" pos="-0.17 0 0"/>
      <site name="r4" pos="0 -0.17 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- derived: gear yaw = s_i c/k = +-1.36e-07/5.57e-06 = +-0.024416517055655295 m,
         ctrlrange = [k w_min^2, k w_max^2] = [0, 5.57e-06 * 838^2] = [0, 3.91149908] N -->
    <general name="thrust1" class="hummingbird" site="r1" ctrlrange="0 3.91149908"
             gear="0 0 1 0 0 0.024416517055655295"/>
    <general name="thrust2" class="hummingbird" site="r2" ctrlrange="0 3.91149908"
             gear="0 0 1 0 0 -0.024416517055655295"/>
    <general name="thrust3" class="hummingbird" site="r3" ctrlrange="0 3.91149908"
             gear="0 0 1 0 0 0.024416517055655295"/>
    <general name="thrust4" class="hummingbird" site="r4" ctrlrange="0 3.91149908"
             gear="0 0 1 0 0 -0.024416517055655295"/>
  </actuator>

  <sensor>
    <!-- exactly the sensors a controller may read (CONTROL_SPEC 3), as in assets/quadrotor.xml -->
    <framepos name="position" objtype="site" objname="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <gyro name="gyro" site="imu"/>
  </sensor>

  <keyframe>
    <!-- hover: ctrl = m g / 4 = 0.5 * 9.81 / 4 = 1.22625 N per rotor (derived; checked by the
         tests) -->
    <key name="hover" qpos="0 0 3 1 0 0 0" ctrl="1.22625 1.22625 1.22625 1.22625"/>
  </keyframe>
</mujoco>
