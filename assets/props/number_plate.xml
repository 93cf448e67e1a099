<!--
  Stand-alone 520 x 110 mm number plate on a 0.6 m post.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="number_plate">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="number_plate">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="number_plate_post" rgba="0.45 0.45 0.47 1" specular="0.5"/>
    <material name="number_plate_plate" rgba="0.97 0.97 0.97 1" specular="0.5"/>
    <material name="number_plate_text" rgba="0.02 0.02 0.02 1" specular="0.1"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="number_plate">
      <geom name="post" type="cylinder" pos="0 0 0.30" size="0.025 0.30" material="number_plate_post" user="25"/>
      <geom name="plate" type="box" pos="-0.03 0 0.60" size="0.004 0.26 0.055" material="number_plate_plate" user="230"/>
      <geom name="plate_text" type="box" pos="-0.0345 0 0.60" size="0.0005 0.20 0.03" material="number_plate_text" user="5"/>
    </body>
  </worldbody>
</mujoco>
