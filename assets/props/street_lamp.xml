<!--
  Street lamp, 5 m pole, housing with a retroreflective reflector, arm toward -x.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="street_lamp">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="street_lamp">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="street_lamp_steel" rgba="0.5 0.52 0.55 1" specular="0.5"/>
    <material name="street_lamp_reflector" rgba="0.92 0.92 0.85 1" specular="1.0"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="street_lamp">
      <geom name="plinth" type="cylinder" pos="0 0 0.15" size="0.13 0.15" material="street_lamp_steel" user="25"/>
      <geom name="pole" type="cylinder" pos="0 0 2.55" size="0.07 2.45" material="street_lamp_steel" user="25"/>
      <geom name="arm" type="capsule" fromto="0 0 4.95 -0.85 0 5.05" size="0.04" material="street_lamp_steel" user="25"/>
      <geom name="housing" type="box" pos="-0.95 0 5.02" size="0.32 0.16 0.08" material="street_lamp_steel" user="25"/>
      <geom name="reflector" type="box" pos="-0.95 0 4.935" size="0.28 0.13 0.008" material="street_lamp_reflector" user="150"/>
    </body>
  </worldbody>
</mujoco>
