<!--
  Building facade, 20 m (y) x 8 m x 0.5 m, three rows of windows (a texture), face toward -x.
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
    <!-- One window cell (2.5 m x 2.7 m) tiled over the wall (a plane repeats texrepeat
         times per half-size metre: 2 / 2.5 = 0.8, 2 / 2.7 = 0.741): three rows of windows drawn by
         a texture instead of ~40 window and sill geoms each, which made busy_street's
         LiDAR scans and camera frames several times slower. -->
    <texture name="facade_window" type="2d" file="facade_window.png"/>
    <material name="facade_wall" rgba="0.82 0.74 0.6 1" specular="0.1"/>
    <material name="facade_windows" texture="facade_window" texuniform="true" texrepeat="0.8 0.74074" specular="0.1"/>
    <material name="facade_glass" rgba="0.12 0.16 0.22 1" specular="0.9"/>
    <material name="facade_sill" rgba="0.9 0.9 0.88 1" specular="0.2"/>
    <material name="facade_door" rgba="0.35 0.2 0.1 1" specular="0.2"/>
    <material name="facade_plinth" rgba="0.45 0.43 0.4 1" specular="0.1"/>
    <material name="facade_roof" rgba="0.55 0.25 0.18 1" specular="0.2"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="facade">
      <geom name="wall" type="box" pos="0 0 4.0" size="0.25 10.0 4.0" material="facade_wall" user="40"/>
      <!-- The window texture on a visual-only plane 1 cm in front of the wall (group 1:
           seen by the camera, not cast by the LiDAR, no contact). -->
      <geom name="windows" type="plane" pos="-0.26 0 4.35" xyaxes="0 -1 0 0 0 1" size="9.9 3.65 1"
            material="facade_windows" group="1" contype="0" conaffinity="0" user="10"/>
      <geom name="plinth" type="box" pos="-0.02 0 0.3" size="0.25 10.0 0.3" material="facade_plinth" user="25"/>
      <geom name="cornice" type="box" pos="-0.05 0 7.85" size="0.30 10.05 0.15" material="facade_sill" user="60"/>
      <geom name="door" type="box" pos="-0.255 0 1.15" size="0.01 0.6 1.15" material="facade_door" user="20"/>
    </body>
  </worldbody>
</mujoco>
