<!--
  quadmj vehicle: PX4's SIH quadrotor X ("Simulation In Hardware", airframe 10040_sihsim_quadx),
  a generic 1 kg "X" airframe, x forward, y left, z up.

  Parameter set: PX4-Autopilot's SIH defaults (src/modules/simulation/simulator_sih/
  sih_params.yaml: SIH_MASS, SIH_IXX/IYY/IZZ, SIH_T_MAX, SIH_Q_MAX, SIH_L_ROLL, SIH_L_PITCH,
  SIH_T_TAU) and the physics that uses them (sih.cpp, generate_force_and_torques: thrust
  T_MAX u_i, roll moment L_ROLL T_MAX (-u0 + u1 + u2 - u3), pitch L_PITCH T_MAX (u0 - u1 + u2 - u3),
  yaw Q_MAX (u0 + u1 - u2 - u3), in PX4's front-right-down body frame), with RotorPy's port
  (spencerfolk/rotorpy at 9b760b8, rotorpy/vehicles/px4_sihsim_quadx_params.py) for what SIH lacks: a
  rotor speed (SIH's throttle u in [0, 1] is linear in thrust; RotorPy maps full throttle to
  1000 rad/s, so k = SIH_T_MAX / 1000^2 and c = SIH_Q_MAX / 1000^2) and a quadratic frame drag.
  RotorPy places the rotors at (+-0.17, +-0.17) m; SIH's own moment arms are 0.2 m (SIH_L_ROLL,
  SIH_L_PITCH), which are used here because they are the simulator's physics. Disagreements and
  what the other choice would change: docs/vehicles.md, "PX4 SIH quad-x".

  Conventions as assets/quadrotor.xml (docs/plant.md, docs/vehicles.md): every physical number
  lives once in this file; mass and inertia in the explicit <inertial> (geoms are massless); rotor
  hubs are the sites r1..r4, each site's z axis its rotor axis; k, c, I_r, the rotor speed range,
  the motor time constant, the rotor radius and the aerodynamic coefficients are <custom>
  numerics. Derived (and written so that the file simulates on its own): each actuator's yaw gear
  s_i c/k and its ctrlrange [k w_min^2, k w_max^2]; the hover keyframe's ctrl m g/4.

  Rotors, numbered as PX4 numbers the quad-x motors (motor i = r_i; SIH's u[i-1]), a = 0.2 m:
    r1 front right (+a, -a)  counter-clockwise seen from above reaction -c w^2 (s = -1)
    r2 rear left   (-a, +a)  counter-clockwise                 s = -1
    r3 front left  (+a, +a)  clockwise seen from above         reaction +c w^2 (s = +1)
    r4 rear right  (-a, -a)  clockwise                         s = +1
  (SIH's yaw +Q_MAX (u0 + u1) about its down axis is -Q_MAX about up; RotorPy's
  rotor_directions (-1, -1, 1, 1) is s_i; PX4's airframe sets CA_ROTOR2_KM, CA_ROTOR3_KM -0.05.)
  Diagonally opposite rotors (r1, r2) and (r3, r4) spin the same way.
-->
<mujoco model="px4_quadx">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0"/>

  <custom>
    <!-- k [N s^2]: f_i = k w_i^2. SIH_T_MAX 5.0 N per rotor at full throttle, mapped (RotorPy
         k_eta) to w_max = 1000 rad/s: 5.0 / 1000^2 = 5e-06 -->
    <numeric name="thrust_factor" data="5e-06"/>
    <!-- c [N m s^2]: |tau_i| = c w_i^2. SIH_Q_MAX 0.1 Nm at full throttle: 0.1 / 1000^2 = 1e-07
         (RotorPy k_m) -->
    <numeric name="drag_factor" data="1e-07"/>
    <!-- I_r [kg m^2]: 0, SIH has no rotor gyroscopic torque (and RotorPy none either) -->
    <numeric name="rotor_inertia" data="0"/>
    <!-- w_min, w_max [rad/s]: RotorPy rotor_speed_min 0 (zero throttle), rotor_speed_max 1000 (full
         throttle) -->
    <numeric name="rotor_speed_range" data="0 1000"/>
    <!-- tau [s], first-order motor lag: SIH_T_TAU 0.05 (SIH lags the throttle, i.e. the thrust,
         as quadmj does; RotorPy tau_m 0.05 lags the rotor speed) -->
    <numeric name="motor_time_constant" data="0.05"/>
    <!-- R_r [m]: neither SIH nor RotorPy has a rotor. 0.127 m, a 10-inch propeller: the size a
         1 kg airframe lifting 5 N per rotor typically flies, clear of its neighbours 0.4 m apart.
         An assumption, used only by ground effect and the 3D view (docs/vehicles.md) -->
    <numeric name="rotor_radius" data="0.127"/>
    <!-- aerodynamic coefficients (AERO_SPEC section 2, scenario keys of issue 21) -->
    <!-- k_d [kg/rad], rotor drag (H force): 0, neither SIH nor RotorPy (k_d 0.0) has it -->
    <numeric name="rotor_drag" data="0"/>
    <!-- k_z [kg/rad], induced inflow: 0 (RotorPy k_z 0.0; not in SIH) -->
    <numeric name="induced_inflow" data="0"/>
    <!-- k_h [kg/m], translational lift: 0 (RotorPy k_h 0.0; not in SIH) -->
    <numeric name="translational_lift" data="0"/>
    <!-- k_flap [kg m/rad], blade flapping: 0 (RotorPy k_flap 0.0; not in SIH) -->
    <numeric name="flapping" data="0"/>
    <!-- C_D body x, y, z [N/(m/s)^2], frame drag: RotorPy c_Dx = c_Dy = c_Dz = 1e-2. SIH's own drag
         is linear, SIH_KDV 1.0 N/(m/s) in the world frame, with an angular damper SIH_KDW 0.025
         Nm/(rad/s); quadmj's frame drag is quadratic (docs/vehicles.md) -->
    <numeric name="frame_drag" data="0.01 0.01 0.01"/>
  </custom>

  <default>
    <default class="px4_quadx">
      <geom mass="0"/>
      <site group="5"/>
      <general ctrllimited="true" dyntype="none" gaintype="fixed" biastype="none"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
        <default class="rotor">
          <!-- size = rotor radius (numeric rotor_radius), 2 mm half-thickness -->
          <geom type="cylinder" size="0.127 0.002" rgba="0.15 0.15 0.15 0.55"/>
        </default>
        <default class="motor">
          <geom type="cylinder" size="0.014 0.012" rgba="0.6 0.6 0.6 1"/>
        </default>
        <default class="arm">
          <geom type="capsule" size="0.01" rgba="0.25 0.25 0.25 1"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" rgba="0.5 0.5 0.5 0.3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="quadrotor" pos="0 0 3" childclass="px4_quadx">
      <freejoint name="root"/>
      <!-- SIH_MASS 1.0 kg, SIH_IXX 0.025, SIH_IYY 0.025, SIH_IZZ 0.03 kg m^2 (SIH_IXY/IXZ/IYZ 0) -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.025 0.025 0.03"/>
      <geom name="hub" class="visual" type="box" size="0.07 0.05 0.025" rgba="0.2 0.2 0.22 1"/>
      <geom name="top_plate" class="visual" type="box" size="0.06 0.045 0.004" pos="0 0 0.03"
            rgba="0.9 0.45 0.1 1"/>
      <geom name="arm_12" class="arm" fromto="0.2 -0.2 0 -0.2 0.2 0"/>
      <geom name="arm_34" class="arm" fromto="0.2 0.2 0 -0.2 -0.2 0"/>
      <geom name="nose" class="visual" type="box" size="0.02 0.02 0.012" pos="0.08 0 0.02"
            rgba="0.9 0.2 0.2 1"/>
      <geom name="motor1" class="motor" pos="0.2 -0.2 0.012"/>
      <geom name="motor2" class="motor" pos="-0.2 0.2 0.012"/>
      <geom name="motor3" class="motor" pos="0.2 0.2 0.012"/>
      <geom name="motor4" class="motor" pos="-0.2 -0.2 0.012"/>
      <geom name="rotor1" class="rotor" pos="0.2 -0.2 0.03"/>
      <geom name="rotor2" class="rotor" pos="-0.2 0.2 0.03"/>
      <geom name="rotor3" class="rotor" pos="0.2 0.2 0.03"/>
      <geom name="rotor4" class="rotor" pos="-0.2 -0.2 0.03"/>
      <geom name="frame_collision" class="collision" type="box" size="0.327 0.327 0.035"/>
      <site name="imu" pos="0 0 0"/>
      <!-- rotor hubs (in the CoM plane: SIH's moments are planar); each site's z is the thrust
           axis -->
      <site name="r1" pos="0.2 -0.2 0"/>
      <site name="r2" pos="-0.2 0.2 0"/>
      <site name="r3" pos="0.2 0.2 0"/>
      <site name="r4" pos="-0.2 -0.2 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- derived: gear yaw = s_i c/k = +-1e-07/5e-06 = +-0.019999999999999997 m (0.02 in binary),
         ctrlrange = [k w_min^2, k w_max^2] = [0, 5e-06 * 1000^2] = [0, 5] N (= SIH_T_MAX) -->
    <general name="thrust1" class="px4_quadx" site="r1" ctrlrange="0 5"
             gear="0 0 1 0 0 -0.019999999999999997"/>
    <general name="thrust2" class="px4_quadx" site="r2" ctrlrange="0 5"
             gear="0 0 1 0 0 -0.019999999999999997"/>
    <general name="thrust3" class="px4_quadx" site="r3" ctrlrange="0 5"
             gear="0 0 1 0 0 0.019999999999999997"/>
    <general name="thrust4" class="px4_quadx" site="r4" ctrlrange="0 5"
             gear="0 0 1 0 0 0.019999999999999997"/>
  </actuator>

  <sensor>
    <!-- exactly the sensors a controller may read (CONTROL_SPEC 3), as in assets/quadrotor.xml -->
    <framepos name="position" objtype="site" objname="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <gyro name="gyro" site="imu"/>
  </sensor>

  <keyframe>
    <!-- hover: ctrl = m g / 4 = 1.0 * 9.81 / 4 = 2.4525 N per rotor (derived; checked by the
         tests) -->
    <key name="hover" qpos="0 0 3 1 0 0 0" ctrl="2.4525 2.4525 2.4525 2.4525"/>
  </keyframe>
</mujoco>
