<!--
  Flat-ground scene around the five-bar rover. Steps and other terrain are added
  to this scene with mujoco.MjSpec by suspension.sim.terrain.
-->
<mujoco model="fivebar_rover_scene">
  <include file="rover.xml"/>

  <statistic center="1.5 0 0.3" extent="3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-15" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <!-- A smooth gradient needs few texels; at 256 its generation was 90% of every compile (5 ms). -->
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.35 0.25" rgb2="0.1 0.05 0.03" width="64" height="64"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.62 0.45 0.33"
             rgb2="0.55 0.4 0.3" markrgb="0.4 0.3 0.2" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="4 4" reflectance="0"/>
    <material name="terrain" rgba="0.6 0.42 0.3 1"/>
  </asset>

  <default>
    <default class="terrain">
      <geom contype="0" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" material="terrain"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="ground" class="terrain" type="plane" size="0 0 0.05" material="groundplane"/>
    <camera name="side" mode="trackcom" pos="0 -2.9 0.75" xyaxes="1 0 0 0 0.12 1"/>
  </worldbody>
</mujoco>
