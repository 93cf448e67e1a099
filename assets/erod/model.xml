<!--
  Kyburz eRod (as used in Project ARC / the cone-detection thesis).
  Frame REP-103 (x forward, y left, z up). Body origin = centre of the rear axle
  projected onto the ground. All dimensions and their sources: README.md.
  geom user[0] = LiDAR calibrated reflectivity (Velodyne scale, 0-255); the ego
  vehicle is group 2 (visual) / group 3 (collision) so the LiDAR (group 0) never
  sees it.
-->
<mujoco model="erod">
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <custom>
    <numeric name="erod_wheelbase_m" data="2.10"/>
    <numeric name="erod_track_m" data="1.40"/>
    <numeric name="erod_wheel_radius_m" data="0.288"/>
    <numeric name="erod_footprint_m" data="-0.48 2.58 -0.81 0.81"/>
    <numeric name="erod_steer_lock_rad" data="0.50"/>
    <numeric name="erod_steer_rate_radps" data="0.80"/>
    <numeric name="erod_steer_delay_s" data="0.05"/>
    <numeric name="erod_max_speed_mps" data="33.3"/>
    <numeric name="erod_max_accel_mps2" data="2.5"/>
    <numeric name="erod_max_decel_mps2" data="6.0"/>
    <numeric name="erod_mass_kg" data="600"/>
  </custom>

  <default>
    <default class="erod">
      <joint damping="0.05"/>
      <site group="4" size="0.02"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0" user="30" material="erod_paint"/>
        <default class="erod_tyre">
          <geom type="cylinder" size="0.288 0.0975" zaxis="0 1 0" material="erod_rubber" user="5"/>
        </default>
        <default class="erod_rim">
          <geom type="cylinder" size="0.19 0.1" zaxis="0 1 0" material="erod_alu" user="60"/>
        </default>
        <default class="erod_bar">
          <geom type="capsule" size="0.022" material="erod_black" user="8"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" contype="1" conaffinity="1" density="0" user="30"/>
        <default class="erod_wheel">
          <!-- A tyre with a round profile: an ellipsoid r = 0.288 m in the wheel plane,
               half-width 0.0975 m along the axle. It touches flat ground at one point
               (a cylinder's flat tread makes a line contact, two contact points per
               wheel: 36 instead of 20 constraint rows, about 1.4x the step time) and
               keeps the tyre's true width against cones. condim 3: sliding friction
               only; rolling resistance is the wheel-joint frictionloss below. -->
          <geom type="ellipsoid" size="0.288 0.288 0.0975" zaxis="0 1 0" friction="1.0 0.005 0.0001"
                condim="3" user="5"/>
        </default>
      </default>
      <default class="erod_wheel_joint">
        <!-- rolling resistance: Crr 0.01 * 600 kg * 9.81 * r / 4 wheels ~ 4 N m -->
        <joint type="hinge" axis="0 1 0" damping="0.05" frictionloss="4" armature="0.01"/>
      </default>
      <default class="erod_steer_joint">
        <joint type="hinge" axis="0 0 1" range="-0.62 0.62" damping="2" armature="0.05"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="erod_paint" rgba="0.05 0.25 0.65 1" specular="0.6" shininess="0.6" reflectance="0.1"/>
    <material name="erod_black" rgba="0.05 0.05 0.05 1"/>
    <material name="erod_rubber" rgba="0.07 0.07 0.07 1" specular="0.1"/>
    <material name="erod_alu" rgba="0.75 0.75 0.78 1" specular="0.8" shininess="0.8"/>
    <material name="erod_seat" rgba="0.12 0.12 0.12 1"/>
    <material name="erod_glass" rgba="0.55 0.75 0.9 0.3" specular="0.9"/>
    <material name="erod_light" rgba="1 0.95 0.8 1" emission="0.5"/>
    <material name="erod_taillight" rgba="0.8 0.05 0.05 1" emission="0.3"/>
    <material name="erod_sensor" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <body name="erod" pos="0 0 0" childclass="erod">
      <freejoint name="erod_root"/>
      <!-- chassis: 530 kg (+ 2 x 5 kg knuckles + 4 x 15 kg wheels = 600 kg);
           CoM low (0.36 m) and 0.10 m behind mid-wheelbase -->
      <inertial pos="0.95 0 0.36" mass="530" diaginertia="144 442 529"/>
      <site name="base" pos="0 0 0"/>
      <site name="lidar" pos="1.10 0 1.40"/>
      <site name="camera" pos="1.10 0 1.28"/>
      <!-- Logitech C920: 70.4 deg horizontal x 43.3 deg vertical. MuJoCo takes
           fovy in degrees regardless of compiler angle. Looks along +x. -->
      <camera name="front_camera" pos="1.10 0 1.28" xyaxes="0 -1 0 0 0 1" fovy="43.3"/>
      <camera name="chase" mode="trackcom" pos="-6 0 3" xyaxes="0 -1 0 2.5 0 7" fovy="45"/>

      <!-- collision: real outline 3.06 x 1.62 m, 0.15 m ground clearance -->
      <geom name="chassis_col" class="collision" type="box" pos="1.05 0 0.425" size="1.53 0.81 0.275"/>
      <geom name="cabin_col" class="collision" type="box" pos="0.80 0 0.9725" size="0.55 0.55 0.2725"/>

      <!-- visual body: small open two-seater with cycle fenders -->
      <geom name="tub" class="visual" type="box" pos="1.0 0 0.42" size="0.95 0.55 0.22"/>
      <geom name="tail" class="visual" type="box" pos="-0.21 0 0.45" size="0.27 0.46 0.19"/>
      <geom name="tail_round" class="visual" type="capsule" fromto="-0.36 -0.40 0.45 -0.36 0.40 0.45" size="0.12"/>
      <geom name="nose" class="visual" type="box" pos="2.25 0 0.40" size="0.31 0.38 0.15"/>
      <geom name="nose_round" class="visual" type="capsule" fromto="2.47 -0.32 0.40 2.47 0.32 0.40" size="0.11"/>
      <geom name="hood" class="visual" type="box" pos="1.72 0 0.63" size="0.36 0.45 0.05" euler="0 0.18 0"/>
      <geom name="cowl" class="visual" type="box" pos="1.42 0 0.66" size="0.08 0.54 0.04"/>
      <geom name="fender_rl" class="visual" type="ellipsoid" pos="0 0.66 0.46" size="0.40 0.16 0.22"/>
      <geom name="fender_rr" class="visual" type="ellipsoid" pos="0 -0.66 0.46" size="0.40 0.16 0.22"/>
      <geom name="headlight_l" class="visual" type="sphere" pos="2.52 0.28 0.50" size="0.06" material="erod_light" user="100"/>
      <geom name="headlight_r" class="visual" type="sphere" pos="2.52 -0.28 0.50" size="0.06" material="erod_light" user="100"/>
      <geom name="taillight_l" class="visual" type="box" pos="-0.47 0.32 0.52" size="0.01 0.06 0.03" material="erod_taillight" user="160"/>
      <geom name="taillight_r" class="visual" type="box" pos="-0.47 -0.32 0.52" size="0.01 0.06 0.03" material="erod_taillight" user="160"/>
      <geom name="seat_l" class="visual" type="box" pos="0.62 0.26 0.66" size="0.22 0.20 0.05" material="erod_seat" user="8"/>
      <geom name="seat_r" class="visual" type="box" pos="0.62 -0.26 0.66" size="0.22 0.20 0.05" material="erod_seat" user="8"/>
      <geom name="backrest_l" class="visual" type="box" pos="0.40 0.26 0.90" size="0.05 0.19 0.24" euler="0 -0.2 0" material="erod_seat" user="8"/>
      <geom name="backrest_r" class="visual" type="box" pos="0.40 -0.26 0.90" size="0.05 0.19 0.24" euler="0 -0.2 0" material="erod_seat" user="8"/>
      <geom name="steering_wheel" class="visual" type="cylinder" pos="1.12 0.26 0.88" size="0.17 0.015" zaxis="-1 0 0.6" material="erod_black" user="8"/>
      <geom name="windscreen" class="visual" type="box" pos="1.38 0 0.86" size="0.012 0.52 0.20" euler="0 -0.45 0" material="erod_glass" user="10"/>
      <geom name="windscreen_frame" class="erod_bar" fromto="1.293 -0.53 1.04 1.293 0.53 1.04" size="0.015"/>
      <!-- roll hoop + roof bar carrying the LiDAR / camera bracket; top at 1.245 m -->
      <geom name="hoop_l" class="erod_bar" fromto="0.28 0.47 0.62 0.28 0.47 1.22"/>
      <geom name="hoop_r" class="erod_bar" fromto="0.28 -0.47 0.62 0.28 -0.47 1.22"/>
      <geom name="hoop_top" class="erod_bar" fromto="0.28 -0.47 1.22 0.28 0.47 1.22"/>
      <geom name="roofbar_l" class="erod_bar" fromto="0.28 0.47 1.22 1.25 0.47 1.22"/>
      <geom name="roofbar_r" class="erod_bar" fromto="0.28 -0.47 1.22 1.25 -0.47 1.22"/>
      <geom name="roofbar_drop_l" class="erod_bar" fromto="1.25 0.47 1.22 1.293 0.47 1.04"/>
      <geom name="roofbar_drop_r" class="erod_bar" fromto="1.25 -0.47 1.22 1.293 -0.47 1.04"/>
      <geom name="roofbar_cross" class="erod_bar" fromto="1.10 -0.47 1.22 1.10 0.47 1.22"/>
      <geom name="bracket_l" class="erod_bar" fromto="1.10 0.07 1.22 1.10 0.07 1.36" size="0.012" material="erod_sensor"/>
      <geom name="bracket_r" class="erod_bar" fromto="1.10 -0.07 1.22 1.10 -0.07 1.36" size="0.012" material="erod_sensor"/>
      <geom name="bracket_plate" class="visual" type="box" pos="1.10 0 1.358" size="0.06 0.08 0.004" material="erod_sensor" user="10"/>
      <!-- Velodyne VLP-16 puck: 103 mm dia x 71.7 mm, optical centre ~38 mm above base -->
      <geom name="lidar_puck" class="visual" type="cylinder" pos="1.10 0 1.398" size="0.0515 0.036" material="erod_sensor" user="10"/>
      <!-- webcam body, lens face at the camera site -->
      <geom name="camera_body" class="visual" type="box" pos="1.085 0 1.28" size="0.015 0.047 0.015" material="erod_black" user="5"/>

      <body name="knuckle_fl" pos="2.10 0.70 0.288">
        <inertial pos="0 0 0" mass="5" diaginertia="0.02 0.02 0.02"/>
        <joint name="steer_fl" class="erod_steer_joint"/>
        <geom name="fender_fl" class="visual" type="ellipsoid" pos="0 0 0.27" size="0.33 0.12 0.06"/>
        <body name="wheel_fl">
          <inertial pos="0 0 0" mass="15" diaginertia="0.5 0.9 0.5"/>
          <joint name="wheel_fl" class="erod_wheel_joint"/>
          <geom name="wheel_fl_col" class="erod_wheel"/>
          <geom name="tyre_fl" class="erod_tyre"/>
          <geom name="rim_fl" class="erod_rim"/>
          <geom name="spoke_fl" class="visual" type="box" size="0.17 0.102 0.025" material="erod_black" user="8"/>
        </body>
      </body>
      <body name="knuckle_fr" pos="2.10 -0.70 0.288">
        <inertial pos="0 0 0" mass="5" diaginertia="0.02 0.02 0.02"/>
        <joint name="steer_fr" class="erod_steer_joint"/>
        <geom name="fender_fr" class="visual" type="ellipsoid" pos="0 0 0.27" size="0.33 0.12 0.06"/>
        <body name="wheel_fr">
          <inertial pos="0 0 0" mass="15" diaginertia="0.5 0.9 0.5"/>
          <joint name="wheel_fr" class="erod_wheel_joint"/>
          <geom name="wheel_fr_col" class="erod_wheel"/>
          <geom name="tyre_fr" class="erod_tyre"/>
          <geom name="rim_fr" class="erod_rim"/>
          <geom name="spoke_fr" class="visual" type="box" size="0.17 0.102 0.025" material="erod_black" user="8"/>
        </body>
      </body>
      <body name="wheel_rl" pos="0 0.70 0.288">
        <inertial pos="0 0 0" mass="15" diaginertia="0.5 0.9 0.5"/>
        <joint name="wheel_rl" class="erod_wheel_joint"/>
        <geom name="wheel_rl_col" class="erod_wheel"/>
        <geom name="tyre_rl" class="erod_tyre"/>
        <geom name="rim_rl" class="erod_rim"/>
        <geom name="spoke_rl" class="visual" type="box" size="0.17 0.102 0.025" material="erod_black" user="8"/>
      </body>
      <body name="wheel_rr" pos="0 -0.70 0.288">
        <inertial pos="0 0 0" mass="15" diaginertia="0.5 0.9 0.5"/>
        <joint name="wheel_rr" class="erod_wheel_joint"/>
        <geom name="wheel_rr_col" class="erod_wheel"/>
        <geom name="tyre_rr" class="erod_tyre"/>
        <geom name="rim_rr" class="erod_rim"/>
        <geom name="spoke_rr" class="visual" type="box" size="0.17 0.102 0.025" material="erod_black" user="8"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- the outline box encloses the wheels; wheels must not touch the chassis -->
    <exclude name="erod_excl_fl" body1="erod" body2="wheel_fl"/>
    <exclude name="erod_excl_fr" body1="erod" body2="wheel_fr"/>
    <exclude name="erod_excl_rl" body1="erod" body2="wheel_rl"/>
    <exclude name="erod_excl_rr" body1="erod" body2="wheel_rr"/>
  </contact>

  <actuator>
    <!-- steering servo: stiff position loop (omega_n = sqrt(kp / I) ~ 180 rad/s,
         critically damped); rate limit and delay are applied on the Python side -->
    <position name="steer_fl" joint="steer_fl" class="erod" kp="20000" dampratio="1" ctrlrange="-0.62 0.62" forcerange="-3000 3000"/>
    <position name="steer_fr" joint="steer_fr" class="erod" kp="20000" dampratio="1" ctrlrange="-0.62 0.62" forcerange="-3000 3000"/>
    <!-- rear-wheel drive, ctrl = wheel angular velocity (rad/s); torque limit per
         wheel = m * a * r / 2 = 600 * 3.0 * 0.288 / 2 = 259.2 N m -->
    <velocity name="drive_rl" joint="wheel_rl" class="erod" kv="300" ctrlrange="-120 120" forcerange="-259.2 259.2"/>
    <velocity name="drive_rr" joint="wheel_rr" class="erod" kv="300" ctrlrange="-120 120" forcerange="-259.2 259.2"/>
  </actuator>
</mujoco>
