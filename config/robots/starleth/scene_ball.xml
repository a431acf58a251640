<!--
  scene.xml plus the ball thrown at the torso (sim_bridge.disturbances.Ball parks, holds and throws
  it). The ball comes after the robot, so the robot's bodies, joints and qpos/qvel slots are the
  same as in scene.xml and the ball's free joint takes qpos 19..25, qvel 18..23.
  Keyframe "stand" (starleth.xml) gives the robot's 19 qpos; MuJoCo completes the ball's 7 with its
  qpos0, the parked pose below (0 0 30, unit quaternion), so a reset to "stand" parks the ball.
-->
<mujoco model="starleth scene with ball">
  <include file="scene.xml"/>

  <worldbody>
    <!-- The thrown ball (STARLETH.md §3: 4 kg at 6 m/s): a real body, parked 30 m above the origin, held there by xfrc_applied until thrown.
         Radius 0.08 m (estimate); solid sphere inertia 2/5 m r^2. -->
    <body name="ball" pos="0 0 30">
      <freejoint name="ball"/>
      <inertial pos="0 0 0" mass="4.0" diaginertia="0.01024 0.01024 0.01024"/>
      <geom name="ball" type="sphere" size="0.08" contype="1" conaffinity="1" condim="3"
            friction="0.5 0.005 0.0001" rgba="0.9 0.5 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
