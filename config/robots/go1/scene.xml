<!--
  The Go1 scene (menagerie-style, as mujoco_menagerie's scene.xml around go1.xml): a flat floor
  at z = 0, a light, a sky, and the robot from go1.xml. The controller's terrain height is 0.
-->
<mujoco model="go1 scene">
  <include file="go1.xml"/>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.35 0.4 0.45" rgb2="0.25 0.3 0.35"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.7 0.85" rgb2="0.1 0.1 0.15"
             width="256" height="256"/>
  </asset>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1"
          condim="3" friction="0.8 0.02 0.01"/>
  </worldbody>
</mujoco>
