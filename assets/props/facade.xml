<!--
  Building facade, 20 m (y) x 8 m x 0.5 m, three rows of windows, face toward -x.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="facade">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="facade">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="facade_wall" rgba="0.82 0.74 0.6 1" specular="0.1"/>
    <material name="facade_glass" rgba="0.12 0.16 0.22 1" specular="0.9"/>
    <material name="facade_sill" rgba="0.9 0.9 0.88 1" specular="0.2"/>
    <material name="facade_door" rgba="0.35 0.2 0.1 1" specular="0.2"/>
    <material name="facade_plinth" rgba="0.45 0.43 0.4 1" specular="0.1"/>
    <material name="facade_roof" rgba="0.55 0.25 0.18 1" specular="0.2"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="facade">
      <geom name="wall" type="box" pos="0 0 4.0" size="0.25 10.0 4.0" material="facade_wall" user="40"/>
      <geom name="plinth" type="box" pos="-0.02 0 0.3" size="0.25 10.0 0.3" material="facade_plinth" user="25"/>
      <geom name="cornice" type="box" pos="-0.05 0 7.85" size="0.30 10.05 0.15" material="facade_sill" user="60"/>
      <geom name="door" type="box" pos="-0.255 0 1.15" size="0.01 0.6 1.15" material="facade_door" user="20"/>
      <geom name="window_0_0" type="box" pos="-0.265 -8.75 1.6" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_0_0" type="box" pos="-0.29 -8.75 0.86" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_0_1" type="box" pos="-0.265 -6.25 1.6" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_0_1" type="box" pos="-0.29 -6.25 0.86" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_0_2" type="box" pos="-0.265 -3.75 1.6" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_0_2" type="box" pos="-0.29 -3.75 0.86" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_0_5" type="box" pos="-0.265 3.75 1.6" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_0_5" type="box" pos="-0.29 3.75 0.86" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_0_6" type="box" pos="-0.265 6.25 1.6" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_0_6" type="box" pos="-0.29 6.25 0.86" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_0_7" type="box" pos="-0.265 8.75 1.6" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_0_7" type="box" pos="-0.29 8.75 0.86" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_0" type="box" pos="-0.265 -8.75 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_0" type="box" pos="-0.29 -8.75 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_1" type="box" pos="-0.265 -6.25 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_1" type="box" pos="-0.29 -6.25 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_2" type="box" pos="-0.265 -3.75 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_2" type="box" pos="-0.29 -3.75 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_3" type="box" pos="-0.265 -1.25 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_3" type="box" pos="-0.29 -1.25 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_4" type="box" pos="-0.265 1.25 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_4" type="box" pos="-0.29 1.25 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_5" type="box" pos="-0.265 3.75 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_5" type="box" pos="-0.29 3.75 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_6" type="box" pos="-0.265 6.25 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_6" type="box" pos="-0.29 6.25 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_1_7" type="box" pos="-0.265 8.75 4.3" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_1_7" type="box" pos="-0.29 8.75 3.56" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_0" type="box" pos="-0.265 -8.75 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_0" type="box" pos="-0.29 -8.75 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_1" type="box" pos="-0.265 -6.25 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_1" type="box" pos="-0.29 -6.25 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_2" type="box" pos="-0.265 -3.75 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_2" type="box" pos="-0.29 -3.75 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_3" type="box" pos="-0.265 -1.25 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_3" type="box" pos="-0.29 -1.25 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_4" type="box" pos="-0.265 1.25 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_4" type="box" pos="-0.29 1.25 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_5" type="box" pos="-0.265 3.75 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_5" type="box" pos="-0.29 3.75 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_6" type="box" pos="-0.265 6.25 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_6" type="box" pos="-0.29 6.25 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
      <geom name="window_2_7" type="box" pos="-0.265 8.75 6.9" size="0.015 0.6 0.7" material="facade_glass" user="10"/>
      <geom name="sill_2_7" type="box" pos="-0.29 8.75 6.16" size="0.04 0.68 0.04" material="facade_sill" user="60"/>
    </body>
  </worldbody>
</mujoco>
