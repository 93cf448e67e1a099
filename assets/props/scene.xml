<mujoco model="props scene">
  <!-- All static props, attached with a per-instance prefix as the world builder
       does; the viewer looks along +x, i.e. at the faces an approaching car sees. -->
  <compiler angle="radian" autolimits="true"/>
  <size nuser_geom="1"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <statistic center="6 0 2" extent="12"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="0" elevation="-12"/>
    <quality shadowsize="8192"/>
  </visual>

  <asset>
    <model name="parked_car" file="parked_car.xml"/>
    <model name="number_plate" file="number_plate.xml"/>
    <model name="street_lamp" file="street_lamp.xml"/>
    <model name="pole" file="pole.xml"/>
    <model name="orange_bin" file="orange_bin.xml"/>
    <model name="traffic_sign" file="traffic_sign.xml"/>
    <model name="facade" file="facade.xml"/>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0" width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.3 0.3 0.32" rgb2="0.25 0.25 0.27"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 10" dir="0.5 0.3 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" user="12"/>
    <frame name="slot_parked_car" pos="6 -4 0"><attach model="parked_car" body="prop" prefix="parked_car_"/></frame>
    <frame name="slot_number_plate" pos="4 0 0"><attach model="number_plate" body="prop" prefix="number_plate_"/></frame>
    <frame name="slot_street_lamp" pos="8 3 0"><attach model="street_lamp" body="prop" prefix="street_lamp_"/></frame>
    <frame name="slot_pole" pos="4 2 0"><attach model="pole" body="prop" prefix="pole_"/></frame>
    <frame name="slot_orange_bin" pos="4 -1.2 0"><attach model="orange_bin" body="prop" prefix="orange_bin_"/></frame>
    <frame name="slot_traffic_sign" pos="5 4 0"><attach model="traffic_sign" body="prop" prefix="traffic_sign_"/></frame>
    <frame name="slot_facade" pos="14 0 0"><attach model="facade" body="prop" prefix="facade_"/></frame>
  </worldbody>
</mujoco>
