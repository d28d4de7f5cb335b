<!--
  Rocker-bogie rover for comparison with the five-bar: the same chassis, wheels,
  masses, wheelbase and track (wheel centres at the five-bar's rest pose), a
  rocker per side pivoting on the chassis, a bogie on each rocker's rear end
  carrying the middle and rear wheels, and a differential that makes the left
  and right rocker angles opposite (an equality constraint between the joints).
  Passive, as flown. Each rocker carries the mass of the five-bar's front bogie
  and two control links (2.8 kg), each bogie that of its rear bogie (2.0 kg).

  The bogie hinges have no stops, so a bogie can overturn (rotate past 90 deg
  relative to its rocker): the harness reports that as its own failure.
-->
<mujoco model="rocker_bogie_rover">
  <compiler angle="degree" autolimits="true"/>

  <option timestep="0.0025" integrator="implicitfast" cone="elliptic" impratio="1"/>

  <default>
    <default class="rover">
      <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001"
            solref="0.005 1" solimp="0.9 0.95 0.001 0.5 2" rgba="0.75 0.75 0.78 1"/>
      <joint axis="0 1 0" damping="0.05" armature="0.005"/>
      <default class="chassis">
        <geom type="box" rgba="0.3 0.6 0.55 1"/>
      </default>
      <default class="rocker">
        <joint range="-45 45" damping="0.5"/>
      </default>
      <default class="bogie">
        <joint damping="0.5"/>
      </default>
      <default class="arm">
        <geom type="capsule" size="0.015" rgba="0.3 0.45 0.7 1"/>
      </default>
      <default class="wheel">
        <joint armature="0.02" damping="0.01"/>
        <!-- Collision capsule, visual cylinder: as in rover.xml. -->
        <geom type="capsule" size="0.15 0.065" mass="2.7" euler="90 0 0" rgba="0.12 0.12 0.12 1"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.15 0.065" euler="90 0 0" contype="0" conaffinity="0" group="1" mass="0"
                rgba="0.12 0.12 0.12 1"/>
        </default>
      </default>
      <default class="drive">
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

      <body name="rocker_left" pos="0.12 0.29 0">
        <joint name="rocker_left" class="rocker"/>
        <geom name="rocker_left_fore" class="arm" fromto="0 0 0 0.5312 0 -0.263" mass="1.514"/>
        <geom name="rocker_left_aft" class="arm" fromto="0 0 0 -0.4888 0 -0.12" mass="1.286"/>
        <body name="wheel_front_left" pos="0.5312 0.05 -0.263">
          <joint name="wheel_front_left" class="wheel"/>
          <geom name="wheel_front_left" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
          <geom name="wheel_front_left_visual" class="wheel_visual"/>
        </body>
        <body name="bogie_left" pos="-0.4888 0 -0.12">
          <joint name="bogie_left" class="bogie"/>
          <geom name="bogie_left_fore" class="arm" fromto="0 0 0 0.34 0 -0.1509" mass="1.0"/>
          <geom name="bogie_left_aft" class="arm" fromto="0 0 0 -0.34 0 -0.1412" mass="1.0"/>
          <body name="wheel_middle_left" pos="0.34 0.05 -0.1509">
            <joint name="wheel_middle_left" class="wheel"/>
            <geom name="wheel_middle_left" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_middle_left_visual" class="wheel_visual"/>
          </body>
          <body name="wheel_rear_left" pos="-0.34 0.05 -0.1412">
            <joint name="wheel_rear_left" class="wheel"/>
            <geom name="wheel_rear_left" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_rear_left_visual" class="wheel_visual"/>
          </body>
        </body>
      </body>

      <body name="rocker_right" pos="0.12 -0.29 0">
        <joint name="rocker_right" class="rocker"/>
        <geom name="rocker_right_fore" class="arm" fromto="0 0 0 0.5312 0 -0.263" mass="1.514"/>
        <geom name="rocker_right_aft" class="arm" fromto="0 0 0 -0.4888 0 -0.12" mass="1.286"/>
        <body name="wheel_front_right" pos="0.5312 -0.05 -0.263">
          <joint name="wheel_front_right" class="wheel"/>
          <geom name="wheel_front_right" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
          <geom name="wheel_front_right_visual" class="wheel_visual"/>
        </body>
        <body name="bogie_right" pos="-0.4888 0 -0.12">
          <joint name="bogie_right" class="bogie"/>
          <geom name="bogie_right_fore" class="arm" fromto="0 0 0 0.34 0 -0.1509" mass="1.0"/>
          <geom name="bogie_right_aft" class="arm" fromto="0 0 0 -0.34 0 -0.1412" mass="1.0"/>
          <body name="wheel_middle_right" pos="0.34 -0.05 -0.1509">
            <joint name="wheel_middle_right" class="wheel"/>
            <geom name="wheel_middle_right" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_middle_right_visual" class="wheel_visual"/>
          </body>
          <body name="wheel_rear_right" pos="-0.34 -0.05 -0.1412">
            <joint name="wheel_rear_right" class="wheel"/>
            <geom name="wheel_rear_right" class="wheel" group="3" rgba="0.12 0.12 0.12 0"/>
            <geom name="wheel_rear_right_visual" class="wheel_visual"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- The differential: rocker_left = -rocker_right. -->
    <joint name="differential" joint1="rocker_left" joint2="rocker_right" polycoef="0 -1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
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
    <jointpos name="rocker_left_pos" joint="rocker_left"/>
    <jointpos name="rocker_right_pos" joint="rocker_right"/>
    <jointpos name="bogie_left_pos" joint="bogie_left"/>
    <jointpos name="bogie_right_pos" joint="bogie_right"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.425 1 0 0 0  0 0 0 0 0  0 0 0 0 0"/>
  </keyframe>
</mujoco>
