<mujoco model="erod scene">
  <include file="model.xml"/>

  <option timestep="0.002" integrator="implicitfast"/>
  <statistic center="1.0 0 0.6" extent="4"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="-140" elevation="-20"/>
    <quality shadowsize="8192"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0" width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.3 0.3 0.32" rgb2="0.25 0.25 0.27"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 10" dir="0.3 0.2 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" user="12"/>
  </worldbody>
</mujoco>
