<!--
  Rotor-level quadrotor attitude model for quadattitude (Scenario.actuation = "rotors").

  The same attitude-only plant as quadrotor.xml (ball joint at the centre of mass, the
  paper's inertia, RK4 at 1 ms) driven by four thrust motors on sites at the rotor
  positions of an X airframe, Menagerie style (skydio_x2/x2.xml): each motor pushes along
  its site's z axis and yaws the body by s_i c per newton. The ball joint takes the net
  force; the controller's body torque is mixed to thrusts around hover by the allocation
  matrix of quadattitude.plant.rotors, and MuJoCo clips each thrust to ctrlrange.
  Sources for every number: README.md beside this file.
-->
<mujoco model="quadrotor_rotors">
  <compiler angle="radian" autolimits="true"/>

  <!--
    timestep 1 ms: equals the controller period, so one physics step is one control
    step and the FIFO delay line moves one slot per step.
    integrator RK4: 4th order on the rigid-body equations (MuJoCo 4 applies the
    Runge-Kutta-Munthe-Kaas update to the ball joint's orientation). With 1 ms steps
    torque-free motion at |Omega| = 7 rad/s keeps its energy to 1e-13 and its world angular
    momentum to 3e-12 relative over 10 s (tests/test_physics.py); explicit Euler loses 3 %
    of the energy in the same run.
    gravity 0: the joint is at the centre of mass, so gravity has no moment; zero makes
    that explicit. Contacts are disabled: the floor in scene.xml is scenery only.
  -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 0">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
    </default>
  </default>

  <asset>
    <material name="frame" rgba="0.25 0.25 0.28 1"/>
    <material name="rotor" rgba="0.6 0.6 0.65 0.6"/>
    <material name="axis_x" rgba="0.9 0.15 0.15 1"/>
    <material name="axis_y" rgba="0.15 0.8 0.15 1"/>
    <material name="axis_z" rgba="0.2 0.35 0.95 1"/>
  </asset>

  <worldbody>
    <!-- pos: 1 m above the scene floor, so a rendered frame shows the whole airframe. -->
    <body name="quadrotor" pos="0 0 1">
      <!--
        The paper's inertia (section 5): Ixx = 0.082, Iyy = 0.0845, Izz = 0.1377 kg m^2,
        principal axes along the body axes, about the centre of mass (pos 0 0 0).
        mass 1 kg: attitude dynamics do not depend on mass when the body turns about its
        centre of mass; any positive value gives the same motion.
      -->
      <!-- mass 2.0 kg: PX4's x500 airframe (its Gazebo model); it only sets the hover thrust
           m g / 4 = 4.905 N per rotor, since gravity is 0 and the joint takes the force. -->
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.082 0.0845 0.1377"/>
      <!-- qpos: quat_wxyz body-to-world (the paper's R); qvel: Omega in the body frame. -->
      <joint name="attitude" type="ball" damping="0" armature="0"/>
      <!-- The sensor and actuator site sits at the centre of mass, aligned with the body. -->
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- Rotor sites at (+-0.175, +-0.175) m: PX4's x500 (CA_ROTORi_PX/PY = +-0.175). -->
      <site name="rotor_1" pos="0.175 0.175 0" size="0.01"/>
      <site name="rotor_2" pos="-0.175 0.175 0" size="0.01"/>
      <site name="rotor_3" pos="-0.175 -0.175 0" size="0.01"/>
      <site name="rotor_4" pos="0.175 -0.175 0" size="0.01"/>

      <!-- Visual geometry only (density 0, no contacts): a 0.45 m X frame with rotors,
           and body axes drawn as coloured rods (x red, y green, z blue). -->
      <geom class="visual" name="hub" type="box" size="0.06 0.06 0.025" material="frame"/>
      <geom class="visual" name="arm_a" type="capsule" size="0.012" fromto="-0.175 -0.175 0 0.175 0.175 0" material="frame"/>
      <geom class="visual" name="arm_b" type="capsule" size="0.012" fromto="-0.175 0.175 0 0.175 -0.175 0" material="frame"/>
      <geom class="visual" name="rotor_1" type="cylinder" size="0.08 0.004" pos="0.175 0.175 0.02" material="rotor"/>
      <geom class="visual" name="rotor_2" type="cylinder" size="0.08 0.004" pos="-0.175 0.175 0.02" material="rotor"/>
      <geom class="visual" name="rotor_3" type="cylinder" size="0.08 0.004" pos="-0.175 -0.175 0.02" material="rotor"/>
      <geom class="visual" name="rotor_4" type="cylinder" size="0.08 0.004" pos="0.175 -0.175 0.02" material="rotor"/>
      <geom class="visual" name="axis_x" type="capsule" size="0.008" fromto="0 0 0 0.3 0 0" material="axis_x"/>
      <geom class="visual" name="axis_y" type="capsule" size="0.008" fromto="0 0 0 0 0.3 0" material="axis_y"/>
      <geom class="visual" name="axis_z" type="capsule" size="0.008" fromto="0 0 0 0 0 0.3" material="axis_z"/>
    </body>
  </worldbody>

  <!--
    Thrust motors, N: gear (0 0 1 0 0 s_i c), force along the site's z and the rotor's drag
    torque s_i c T about it; c = 0.016 m (PX4 x500 momentConstant); rotors 1 and 3 spin
    counter-clockwise (s = -1), 2 and 4 clockwise (s = +1). ctrlrange 0 .. 8.549 N: x500's
    motorConstant 8.54858e-6 N s^2 times maxRotVelocity 1000 rad/s squared.
  -->
  <actuator>
    <motor name="thrust_1" site="rotor_1" gear="0 0 1 0 0 -0.016" ctrlrange="0 8.54858"/>
    <motor name="thrust_2" site="rotor_2" gear="0 0 1 0 0 0.016" ctrlrange="0 8.54858"/>
    <motor name="thrust_3" site="rotor_3" gear="0 0 1 0 0 -0.016" ctrlrange="0 8.54858"/>
    <motor name="thrust_4" site="rotor_4" gear="0 0 1 0 0 0.016" ctrlrange="0 8.54858"/>
  </actuator>

  <sensor>
    <!-- omega_body in rad/s (body frame) and quat_wxyz body-to-world. -->
    <gyro name="gyro" site="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
