<!--
  Parked hatchback, rear (red/white striped backlights, number plate) toward -x.
  Static prop: root body "prop" without a joint, origin at the base centre on the
  ground; the face an approaching car sees looks toward -x. Sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale 0-255).
-->
<mujoco model="parked_car">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>

  <default>
    <default class="parked_car">
      <geom group="0" contype="1" conaffinity="1" condim="3"/>
    </default>
  </default>

  <asset>
    <material name="parked_car_paint" rgba="0.55 0.58 0.62 1" specular="0.7"/>
    <material name="parked_car_glass" rgba="0.08 0.1 0.13 1" specular="0.9"/>
    <material name="parked_car_tyre" rgba="0.05 0.05 0.05 1" specular="0.1"/>
    <material name="parked_car_rim" rgba="0.7 0.7 0.72 1" specular="0.8"/>
    <material name="parked_car_plastic" rgba="0.1 0.1 0.1 1" specular="0.2"/>
    <material name="parked_car_lamp_red" rgba="0.85 0.04 0.04 1" specular="0.8"/>
    <material name="parked_car_lamp_white" rgba="0.95 0.95 0.92 1" specular="0.8"/>
    <material name="parked_car_plate" rgba="0.97 0.97 0.97 1" specular="0.5"/>
    <material name="parked_car_plate_text" rgba="0.02 0.02 0.02 1" specular="0.1"/>
  </asset>

  <worldbody>
    <body name="prop" childclass="parked_car">
      <geom name="body_lower" type="box" pos="0 0 0.565" size="2.0 0.875 0.385" material="parked_car_paint" user="30"/>
      <geom name="cabin" type="box" pos="-0.50 0 1.20" size="1.30 0.78 0.25" material="parked_car_paint" user="30"/>
      <geom name="bonnet" type="box" pos="1.45 0 0.93" size="0.55 0.85 0.05" euler="0 0.12 0" material="parked_car_paint" user="30"/>
      <geom name="windscreen" type="box" pos="1.02 0 1.18" size="0.02 0.74 0.30" euler="0 -0.95 0" material="parked_car_glass" user="10"/>
      <geom name="rear_window" type="box" pos="-1.805 0 1.23" size="0.01 0.66 0.18" material="parked_car_glass" user="10"/>
      <geom name="side_window_l" type="box" pos="-0.45 0.785 1.23" size="1.05 0.01 0.17" material="parked_car_glass" user="10"/>
      <geom name="side_window_r" type="box" pos="-0.45 -0.785 1.23" size="1.05 0.01 0.17" material="parked_car_glass" user="10"/>
      <geom name="bumper_rear" type="box" pos="-1.99 0 0.36" size="0.04 0.88 0.12" material="parked_car_plastic" user="10"/>
      <geom name="bumper_front" type="box" pos="1.99 0 0.36" size="0.04 0.88 0.12" material="parked_car_plastic" user="10"/>
      <geom name="number_plate" type="box" pos="-2.006 0 0.60" size="0.004 0.26 0.055" material="parked_car_plate" user="230"/>
      <geom name="plate_text" type="box" pos="-2.0105 0 0.60" size="0.0005 0.20 0.03" material="parked_car_plate_text" user="5"/>
      <geom name="backlight_l0" type="box" pos="-2.012 0.7 0.800" size="0.012 0.10 0.024" material="parked_car_lamp_red" user="160"/>
      <geom name="backlight_l1" type="box" pos="-2.012 0.7 0.850" size="0.012 0.10 0.024" material="parked_car_lamp_white" user="160"/>
      <geom name="backlight_l2" type="box" pos="-2.012 0.7 0.900" size="0.012 0.10 0.024" material="parked_car_lamp_red" user="160"/>
      <geom name="backlight_l3" type="box" pos="-2.012 0.7 0.950" size="0.012 0.10 0.024" material="parked_car_lamp_white" user="160"/>
      <geom name="backlight_l4" type="box" pos="-2.012 0.7 1.000" size="0.012 0.10 0.024" material="parked_car_lamp_red" user="160"/>
      <geom name="backlight_l5" type="box" pos="-2.012 0.7 1.050" size="0.012 0.10 0.024" material="parked_car_lamp_white" user="160"/>
      <geom name="backlight_r0" type="box" pos="-2.012 -0.7 0.800" size="0.012 0.10 0.024" material="parked_car_lamp_red" user="160"/>
      <geom name="backlight_r1" type="box" pos="-2.012 -0.7 0.850" size="0.012 0.10 0.024" material="parked_car_lamp_white" user="160"/>
      <geom name="backlight_r2" type="box" pos="-2.012 -0.7 0.900" size="0.012 0.10 0.024" material="parked_car_lamp_red" user="160"/>
      <geom name="backlight_r3" type="box" pos="-2.012 -0.7 0.950" size="0.012 0.10 0.024" material="parked_car_lamp_white" user="160"/>
      <geom name="backlight_r4" type="box" pos="-2.012 -0.7 1.000" size="0.012 0.10 0.024" material="parked_car_lamp_red" user="160"/>
      <geom name="backlight_r5" type="box" pos="-2.012 -0.7 1.050" size="0.012 0.10 0.024" material="parked_car_lamp_white" user="160"/>
      <geom name="tyre_fl" type="cylinder" pos="1.3 0.78 0.31" size="0.31 0.10" zaxis="0 1 0" material="parked_car_tyre" user="5"/>
      <geom name="rim_fl" type="cylinder" pos="1.3 0.80 0.31" size="0.2 0.085" zaxis="0 1 0" material="parked_car_rim" user="60"/>
      <geom name="tyre_fr" type="cylinder" pos="1.3 -0.78 0.31" size="0.31 0.10" zaxis="0 1 0" material="parked_car_tyre" user="5"/>
      <geom name="rim_fr" type="cylinder" pos="1.3 -0.80 0.31" size="0.2 0.085" zaxis="0 1 0" material="parked_car_rim" user="60"/>
      <geom name="tyre_rl" type="cylinder" pos="-1.3 0.78 0.31" size="0.31 0.10" zaxis="0 1 0" material="parked_car_tyre" user="5"/>
      <geom name="rim_rl" type="cylinder" pos="-1.3 0.80 0.31" size="0.2 0.085" zaxis="0 1 0" material="parked_car_rim" user="60"/>
      <geom name="tyre_rr" type="cylinder" pos="-1.3 -0.78 0.31" size="0.31 0.10" zaxis="0 1 0" material="parked_car_tyre" user="5"/>
      <geom name="rim_rr" type="cylinder" pos="-1.3 -0.80 0.31" size="0.2 0.085" zaxis="0 1 0" material="parked_car_rim" user="60"/>
    </body>
  </worldbody>
</mujoco>
