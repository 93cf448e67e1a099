<mujoco model="cones scene">
  <!-- All five cone types in a row (0.6 m apart along y), attached with a
       per-instance prefix exactly as the world builder does it. -->
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <statistic center="0 0 0.25" extent="1.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="180" elevation="-15"/>
    <quality shadowsize="8192"/>
  </visual>

  <asset>
    <model name="thesis_cone" file="thesis_cone.xml"/>
    <model name="fs_small_blue" file="fs_small_blue.xml"/>
    <model name="fs_small_yellow" file="fs_small_yellow.xml"/>
    <model name="fs_small_orange" file="fs_small_orange.xml"/>
    <model name="fs_large_orange" file="fs_large_orange.xml"/>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0" width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.3 0.3 0.32" rgb2="0.25 0.25 0.27"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="-0.3 0.2 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" user="12"/>
    <frame name="slot_thesis" pos="0 1.2 0"><attach model="thesis_cone" body="cone" prefix="thesis_"/></frame>
    <frame name="slot_blue" pos="0 0.6 0"><attach model="fs_small_blue" body="cone" prefix="blue_"/></frame>
    <frame name="slot_yellow" pos="0 0 0"><attach model="fs_small_yellow" body="cone" prefix="yellow_"/></frame>
    <frame name="slot_orange" pos="0 -0.6 0"><attach model="fs_small_orange" body="cone" prefix="orange_"/></frame>
    <frame name="slot_large" pos="0 -1.2 0"><attach model="fs_large_orange" body="cone" prefix="large_"/></frame>
  </worldbody>
</mujoco>
