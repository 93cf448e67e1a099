<!--
  Plain 2.5 m pole with a 0.10 m retroreflective ring at 1.0 m.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="pole">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="pole">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="pole_grey" rgba="0.4 0.42 0.45 1" specular="0.4"/>
    <material name="pole_retro" rgba="0.95 0.95 0.95 1" specular="0.8"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="pole">
      <geom name="pole" type="cylinder" pos="0 0 1.25" size="0.05 1.25" material="pole_grey" user="25"/>
      <geom name="cap" type="sphere" pos="0 0 2.5" size="0.05" material="pole_grey" user="25"/>
      <geom name="retro_ring" type="cylinder" pos="0 0 1.0" size="0.052 0.05" material="pole_retro" user="200"/>
    </body>
  </worldbody>
</mujoco>
