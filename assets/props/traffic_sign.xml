<!--
  Round prohibition sign (600 mm, retroreflective sheeting) on a 2.6 m pole, face toward -x.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="traffic_sign">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="traffic_sign">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="traffic_sign_steel" rgba="0.55 0.57 0.6 1" specular="0.5"/>
    <material name="traffic_sign_red" rgba="0.8 0.05 0.05 1" specular="0.6"/>
    <material name="traffic_sign_white" rgba="0.97 0.97 0.97 1" specular="0.6"/>
    <material name="traffic_sign_back" rgba="0.6 0.62 0.64 1" specular="0.6"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="traffic_sign">
      <geom name="pole" type="cylinder" pos="0 0 1.3" size="0.03 1.3" material="traffic_sign_steel" user="25"/>
      <geom name="sign_back" type="cylinder" pos="-0.04 0 2.2" size="0.30 0.004" zaxis="1 0 0" material="traffic_sign_back" user="40"/>
      <geom name="sign_ring" type="cylinder" pos="-0.0455 0 2.2" size="0.30 0.0015" zaxis="1 0 0" material="traffic_sign_red" user="220"/>
      <geom name="sign_face" type="cylinder" pos="-0.0475 0 2.2" size="0.23 0.0015" zaxis="1 0 0" material="traffic_sign_white" user="220"/>
    </body>
  </worldbody>
</mujoco>
