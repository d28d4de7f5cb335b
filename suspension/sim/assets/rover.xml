<!--
  Six-wheeled rover with a closed-chain five-bar active suspension.

  Built from primitive geoms after the reference rover (see docs/model.md and
  shared reference rover.md). Frame: x forward, y left, z up; the chassis body's
  origin is the chassis centre. Each side is a planar five-bar
  chassis-A-B-C-D-E: two control links hinged on the chassis (A front, E rear),
  the front bogie hinged at B, the rear bogie hinged at D, both meeting at the
  middle-wheel axle C, where a `connect` equality closes the loop.

  Every joint's zero is the reference rest pose. All hinge axes are +y, so on
  both sides a positive control-link angle swings the link's lower end
  backwards (towards -x), and a positive wheel speed drives forwards.

  This file compiles alone (a rover floating in empty space); scene.xml adds
  the ground, and suspension.sim.terrain adds steps with MjSpec.
-->
<mujoco model="fivebar_rover">
  <compiler angle="degree" autolimits="true"/>

  <option timestep="0.0025" integrator="implicitfast" cone="elliptic" impratio="1"/>

  <default>
    <default class="rover">
      <!-- Rover geoms touch terrain only (contype 1 against terrain conaffinity 1),
           never each other: the chain is closed by the equality, not by contact. -->
      <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001"
            solref="0.005 1" solimp="0.9 0.95 0.001 0.5 2" rgba="0.75 0.75 0.78 1"/>
      <joint axis="0 1 0" damping="0.05" armature="0.005"/>
      <default class="chassis">
        <geom type="box" rgba="0.85 0.55 0.2 1"/>
      </default>
      <default class="control_link">
        <joint range="-37 37" armature="0.05"/>
        <geom type="box" size="0.015 0.015 0.075" mass="0.4" rgba="0.2 0.2 0.22 1"/>
      </default>
      <default class="bogie">
        <geom type="capsule" size="0.015" rgba="0.3 0.45 0.7 1"/>
      </default>
      <default class="wheel">
        <joint armature="0.02" damping="0.01"/>
        <!-- Collision: a capsule along the axle. Its rolling surface is the tyre's
             (radius 0.15 m); unlike a cylinder it collides analytically with boxes
             and planes with two contacts, so the line contact of a tyre on a step
             top does not hop between rims. The caps only matter on steep side slopes. -->
        <geom type="capsule" size="0.15 0.065" mass="2.7" euler="90 0 0" rgba="0.12 0.12 0.12 1"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.15 0.065" euler="90 0 0" contype="0" conaffinity="0" group="1" mass="0"
                rgba="0.12 0.12 0.12 1"/>
        </default>
      </default>
      <default class="servo">
        <!-- The paper's joint servo: P 1100 N m/rad, D 100 N m s/rad, 100 N m limit.
             The integral gain (200 N m/(rad s)) is applied by the sim layer at
             the control rate as a target offset: see suspension/sim/rover.py. -->
        <position kp="1100" kv="100" ctrlrange="-0.6458 0.6458" forcerange="-100 100"/>
      </default>
      <default class="drive">
        <!-- ctrl is wheel angular speed in rad/s; 30 N m torque limit per wheel. -->
        <velocity kv="20" ctrlrange="-10 10" forcerange="-30 30"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.425" childclass="rover">
      <freejoint name="root"/>
      <geom name="chassis" class="chassis" size="0.368 0.26 0.085" mass="19.97"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- Forward terrain sensor (lidar or stereo head) on a short bracket above the chassis's
           front edge, on the centre line (between the wheels): suspension.task.perception
           casts its scan from here. A site changes no physics. -->
      <site name="terrain_sensor" pos="0.36 0 0.11" size="0.015"/>

      <!-- Left side (y > 0) -->
      <body name="front_link_left" pos="0.3083 0.26 0.0539">
        <joint name="link_front_left" class="control_link"/>
        <geom name="front_link_left" class="control_link" pos="-0.0246 0.015 -0.07085" euler="0 19.15 0"/>
        <body name="front_bogie_left" pos="-0.0492 0.03 -0.1417">
          <joint name="bogie_front_left"/>
          <geom name="front_bogie_left_fore" class="bogie" fromto="0 0 0 0.3921 0 -0.1752" mass="1.115"/>
          <geom name="front_bogie_left_aft" class="bogie" fromto="0 0 0 -0.2879 0 -0.1831" mass="0.885"/>
          <site name="closure_front_left" pos="-0.2879 0 -0.1831" size="0.012"/>
          <body name="wheel_front_left" pos="0.3921 0.05 -0.1752">
            <joint name="wheel_front_left" class="wheel"/>
            <geom name="wheel_front_left" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_front_left_visual" class="wheel_visual"/>
          </body>
        </body>
      </body>
      <body name="rear_link_left" pos="-0.3063 0.26 0.0512">
        <joint name="link_rear_left" class="control_link"/>
        <geom name="rear_link_left" class="control_link" pos="-0.02995 0.015 -0.06875" euler="0 23.54 0"/>
        <body name="rear_bogie_left" pos="-0.0599 0.03 -0.1375">
          <joint name="bogie_rear_left"/>
          <geom name="rear_bogie_left_aft" class="bogie" fromto="0 0 0 -0.3426 0 -0.1749" mass="1.0"/>
          <geom name="rear_bogie_left_fore" class="bogie" fromto="0 0 0 0.3374 0 -0.1846" mass="1.0"/>
          <site name="closure_rear_left" pos="0.3374 0 -0.1846" size="0.012"/>
          <body name="wheel_rear_left" pos="-0.3426 0.05 -0.1749">
            <joint name="wheel_rear_left" class="wheel"/>
            <geom name="wheel_rear_left" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_rear_left_visual" class="wheel_visual"/>
          </body>
          <body name="wheel_middle_left" pos="0.3374 0.05 -0.1846">
            <joint name="wheel_middle_left" class="wheel"/>
            <geom name="wheel_middle_left" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_middle_left_visual" class="wheel_visual"/>
          </body>
        </body>
      </body>

      <!-- Right side (y < 0): the mirror of the left in y -->
      <body name="front_link_right" pos="0.3083 -0.26 0.0539">
        <joint name="link_front_right" class="control_link"/>
        <geom name="front_link_right" class="control_link" pos="-0.0246 -0.015 -0.07085" euler="0 19.15 0"/>
        <body name="front_bogie_right" pos="-0.0492 -0.03 -0.1417">
          <joint name="bogie_front_right"/>
          <geom name="front_bogie_right_fore" class="bogie" fromto="0 0 0 0.3921 0 -0.1752" mass="1.115"/>
          <geom name="front_bogie_right_aft" class="bogie" fromto="0 0 0 -0.2879 0 -0.1831" mass="0.885"/>
          <site name="closure_front_right" pos="-0.2879 0 -0.1831" size="0.012"/>
          <body name="wheel_front_right" pos="0.3921 -0.05 -0.1752">
            <joint name="wheel_front_right" class="wheel"/>
            <geom name="wheel_front_right" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_front_right_visual" class="wheel_visual"/>
          </body>
        </body>
      </body>
      <body name="rear_link_right" pos="-0.3063 -0.26 0.0512">
        <joint name="link_rear_right" class="control_link"/>
        <geom name="rear_link_right" class="control_link" pos="-0.02995 -0.015 -0.06875" euler="0 23.54 0"/>
        <body name="rear_bogie_right" pos="-0.0599 -0.03 -0.1375">
          <joint name="bogie_rear_right"/>
          <geom name="rear_bogie_right_aft" class="bogie" fromto="0 0 0 -0.3426 0 -0.1749" mass="1.0"/>
          <geom name="rear_bogie_right_fore" class="bogie" fromto="0 0 0 0.3374 0 -0.1846" mass="1.0"/>
          <site name="closure_rear_right" pos="0.3374 0 -0.1846" size="0.012"/>
          <body name="wheel_rear_right" pos="-0.3426 -0.05 -0.1749">
            <joint name="wheel_rear_right" class="wheel"/>
            <geom name="wheel_rear_right" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_rear_right_visual" class="wheel_visual"/>
          </body>
          <body name="wheel_middle_right" pos="0.3374 -0.05 -0.1846">
            <joint name="wheel_middle_right" class="wheel"/>
            <geom name="wheel_middle_right" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_middle_right_visual" class="wheel_visual"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- Close each five-bar at the middle-wheel axle C. The two sites coincide in
         the rest pose; 5 ms is twice the timestep, the stiffest MuJoCo allows. -->
    <connect name="closure_left" site1="closure_front_left" site2="closure_rear_left" solref="0.005 1"/>
    <connect name="closure_right" site1="closure_front_right" site2="closure_rear_right" solref="0.005 1"/>
  </equality>

  <actuator>
    <!-- Control-link servos first, in the paper's action order: a0, a1 rear
         links left/right, a2, a3 front links left/right. -->
    <position name="servo_rear_left" class="servo" joint="link_rear_left"/>
    <position name="servo_rear_right" class="servo" joint="link_rear_right"/>
    <position name="servo_front_left" class="servo" joint="link_front_left"/>
    <position name="servo_front_right" class="servo" joint="link_front_right"/>
    <velocity name="drive_front_left" class="drive" joint="wheel_front_left"/>
    <velocity name="drive_middle_left" class="drive" joint="wheel_middle_left"/>
    <velocity name="drive_rear_left" class="drive" joint="wheel_rear_left"/>
    <velocity name="drive_front_right" class="drive" joint="wheel_front_right"/>
    <velocity name="drive_middle_right" class="drive" joint="wheel_middle_right"/>
    <velocity name="drive_rear_right" class="drive" joint="wheel_rear_right"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <framequat name="chassis_quat" objtype="body" objname="chassis"/>
    <framepos name="chassis_pos" objtype="body" objname="chassis"/>
    <framelinvel name="chassis_linvel" objtype="body" objname="chassis"/>
    <frameangvel name="chassis_angvel" objtype="body" objname="chassis"/>
    <jointpos name="link_rear_left_pos" joint="link_rear_left"/>
    <jointpos name="link_rear_right_pos" joint="link_rear_right"/>
    <jointpos name="link_front_left_pos" joint="link_front_left"/>
    <jointpos name="link_front_right_pos" joint="link_front_right"/>
    <actuatorfrc name="servo_rear_left_frc" actuator="servo_rear_left"/>
    <actuatorfrc name="servo_rear_right_frc" actuator="servo_rear_right"/>
    <actuatorfrc name="servo_front_left_frc" actuator="servo_front_left"/>
    <actuatorfrc name="servo_front_right_frc" actuator="servo_front_right"/>
  </sensor>

  <keyframe>
    <!-- Rest pose: every joint at zero, chassis centre at the middle wheels'
         ride height (0.2709 + 0.15 m) plus 4 mm to settle onto the ground. -->
    <key name="home" qpos="0 0 0.425 1 0 0 0  0 0 0 0 0 0 0  0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
