<!--
  Orange 240 l wheelie bin (0.6 x 0.6 x 1.0 m), an orange distractor.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="orange_bin">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="orange_bin">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="orange_bin_orange" rgba="1.0 0.42 0.0 1" specular="0.3"/>
    <material name="orange_bin_lid" rgba="0.9 0.36 0.0 1" specular="0.3"/>
    <material name="orange_bin_black" rgba="0.05 0.05 0.05 1" specular="0.1"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="orange_bin">
      <geom name="bin_body" type="box" pos="0 0 0.49" size="0.28 0.28 0.43" material="orange_bin_orange" user="45"/>
      <geom name="bin_lid" type="box" pos="-0.01 0 0.955" size="0.30 0.30 0.045" material="orange_bin_lid" user="45"/>
      <geom name="handle" type="capsule" fromto="0.31 -0.2 0.93 0.31 0.2 0.93" size="0.015" material="orange_bin_black" user="5"/>
      <geom name="wheel_l" type="cylinder" pos="0.22 0.24 0.08" size="0.08 0.03" zaxis="0 1 0" material="orange_bin_black" user="5"/>
      <geom name="wheel_r" type="cylinder" pos="0.22 -0.24 0.08" size="0.08 0.03" zaxis="0 1 0" material="orange_bin_black" user="5"/>
      <geom name="foot" type="box" pos="-0.22 0 0.04" size="0.04 0.24 0.04" material="orange_bin_black" user="5"/>
    </body>
  </worldbody>
</mujoco>
