<!--
  quadmj quadrotor: the airframe of "A Hierarchical Tracking Controller for Quadrotor Without Linear
  Velocity Measurements" (section 6), "+" layout, x forward, y left, z up (docs/plant.md).

  One source of truth: every physical number of the vehicle lives in this file.
    * mass and inertia: the explicit <inertial> of body "quadrotor" (geoms carry no mass);
    * arm length l: the positions of the rotor sites r1..r4;
    * thrust factor k, drag factor c, rotor inertia Ir, rotor speed limits: <custom> numerics;
    * gravity, time step and integrator: <option>.
  Two attributes are *derived* from those and written here so that the file simulates correctly on
  its own (e.g. in `python -m mujoco.viewer`): the yaw gear +-c/k of each thrust actuator and its
  ctrlrange [k w_min^2, k w_max^2]. quadmj.plant checks that they agree with the primary numbers
  (to 1e-12) and rewrites them whenever a scenario overrides k, c or the rotor limits.

  Actuators: one thrust actuator per rotor on its site. Control input = rotor thrust f_i [N] along
  the site's z axis; gear (0 0 1 0 0 +-c/k) adds the drag reaction +-(c/k) f_i about that axis, so
  the model itself implements the mixing matrix of CONTROL_SPEC 2.2:
    rotors 1, 3 spin clockwise seen from above (spin vector -zB): reaction +c w^2 on the body;
    rotors 2, 4 spin counter-clockwise (spin vector +zB):          reaction -c w^2 on the body.
  They are <general> actuators with dyntype="none" (ideal motors, as in the paper); a scenario's
  motor time constant switches them to a first-order lag (dyntype "filter" under RK4, "filterexact"
  under the first-order integrators; quadmj.plant explains why), following 1 - e^(-t/tau).

  Rotor gyroscopics: the rotors are not separate spinning bodies. quadmj.plant applies the
  gyroscopic torque -Omega x (h_r e3), h_r = Ir(-w1 + w2 - w3 + w4), every physics step through
  qfrc_applied, with w_i = sqrt(f_i/k) from the actuators' actual forces. Why not spinning rotor
  bodies: they would need four hinge joints driven at 400-500 rad/s by speed servos whose own
  dynamics and spin-up reaction torques (Ir w_dot, neglected by the paper and CONTROL_SPEC 2.3)
  would enter the physics, and the rotor speed would no longer follow the thrust command exactly.
  The applied torque is exactly the modelled term and is logged as ground truth.

  Integrator: RK4 at 1 ms. The independent reference implementation of CONTROL_SPEC integrated
  with RK4 at 1 ms; the free flight has no stiff contact, the gyroscopic coupling Omega x I Omega is
  smooth, and since MuJoCo 4.0 RK4 is fourth-order for free-joint orientations as well, so the
  plant matches the reference's continuous-time solution to integration error ~1e-12 per step.
  Euler/implicitfast are first order and would add an O(dt) attitude error of its own.
-->
<mujoco model="quadrotor">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0"/>

  <custom>
    <numeric name="thrust_factor" data="1.41e-5"/>      <!-- k  [N s^2]: f_i = k w_i^2 -->
    <numeric name="drag_factor" data="1.84e-6"/>        <!-- c  [N m s^2]: |tau_i| = c w_i^2 -->
    <numeric name="rotor_inertia" data="7.81e-5"/>      <!-- Ir [kg m^2] about the spin axis -->
    <numeric name="rotor_speed_range" data="0 1000"/>   <!-- w_min, w_max [rad/s] -->
  </custom>

  <default>
    <default class="quadrotor">
      <geom mass="0"/>
      <site group="5"/>
      <general ctrllimited="true" dyntype="none" gaintype="fixed" biastype="none"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
        <default class="rotor">
          <geom type="cylinder" size="0.1 0.004" rgba="0.15 0.15 0.15 0.55"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" rgba="0.5 0.5 0.5 0.3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="quadrotor" pos="0 0 3" childclass="quadrotor">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="1.169" diaginertia="0.024 0.024 0.032"/>
      <geom name="hub" class="visual" type="box" size="0.06 0.06 0.025" rgba="0.2 0.4 0.8 1"/>
      <geom name="arm_x" class="visual" type="box" size="0.2125 0.012 0.008" rgba="0.3 0.3 0.3 1"/>
      <geom name="arm_y" class="visual" type="box" size="0.012 0.2125 0.008" rgba="0.3 0.3 0.3 1"/>
      <geom name="nose" class="visual" type="box" size="0.02 0.02 0.012" pos="0.2125 0 0.02"
            rgba="0.9 0.2 0.2 1"/>
      <geom name="rotor1" class="rotor" pos="0 -0.2125 0.02"/>
      <geom name="rotor2" class="rotor" pos="-0.2125 0 0.02"/>
      <geom name="rotor3" class="rotor" pos="0 0.2125 0.02"/>
      <geom name="rotor4" class="rotor" pos="0.2125 0 0.02"/>
      <geom name="frame_collision" class="collision" type="box" size="0.25 0.25 0.04"/>
      <site name="imu" pos="0 0 0"/>
      <!-- rotor axes: r1 right, r2 rear, r3 left, r4 front; each site's z is the thrust axis -->
      <site name="r1" pos="0 -0.2125 0"/>
      <site name="r2" pos="-0.2125 0 0"/>
      <site name="r3" pos="0 0.2125 0"/>
      <site name="r4" pos="0.2125 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <!-- derived: gear yaw = +-c/k = 0.13049645390070922 m, ctrlrange = [k w_min^2, k w_max^2] -->
    <general name="thrust1" class="quadrotor" site="r1" ctrlrange="0 14.1"
             gear="0 0 1 0 0 0.13049645390070922"/>
    <general name="thrust2" class="quadrotor" site="r2" ctrlrange="0 14.1"
             gear="0 0 1 0 0 -0.13049645390070922"/>
    <general name="thrust3" class="quadrotor" site="r3" ctrlrange="0 14.1"
             gear="0 0 1 0 0 0.13049645390070922"/>
    <general name="thrust4" class="quadrotor" site="r4" ctrlrange="0 14.1"
             gear="0 0 1 0 0 -0.13049645390070922"/>
  </actuator>

  <sensor>
    <!-- exactly the sensors a controller may read (CONTROL_SPEC 3): no velocity and no attitude
         sensor, on purpose; the attitude is estimated on board (quadmj.estimation), and the
         ground truth for the recording comes from the state (qpos/qvel) -->
    <framepos name="position" objtype="site" objname="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <gyro name="gyro" site="imu"/>
  </sensor>

  <keyframe>
    <!-- hover: ctrl = m g / 4 = 1.169 * 9.81 / 4 per rotor (derived; checked by the tests) -->
    <key name="hover" qpos="0 0 3 1 0 0 0" ctrl="2.8669725 2.8669725 2.8669725 2.8669725"/>
  </keyframe>
</mujoco>
