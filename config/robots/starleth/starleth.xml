<!--
  StarlETH (ETH Zurich, 2012-2015) for MuJoCo: a quadruped with series-elastic actuators, 3 joints
  per leg (HAA about x, HFE and KFE about y), legs LF, RF, LH, RH.

  Sources (see shared/design/STARLETH.md):
    [R]  ANYbotics/rocoma src/Model.cpp, setRobotModelParameters(): masses, CoMs, inertias, offsets.
    [C]  TomaszAugustyn/CollisionDetectionStarlETH resources/StarlETH_Model.xml: segment lengths.
    [M]  mujoco_menagerie anybotics_anymal_b/anymal_b.xml: structural template (StarlETH's successor).
    estimate: no public source; chosen here and kept in this file only.

  Conventions: base frame x forward, y left, z up; the base origin is the torso CoM [R] and the
  plane of the four HAA axes. Zero joint angles = legs straight down. Knees in "X" configuration
  (estimate, as on ANYmal): front knees point backward (HFE > 0, KFE < 0 when standing), hind knees
  forward (HFE < 0, KFE > 0). The foot sphere's centre is the site "<leg>_foot"; the controller
  works with that point.
  Total mass: 17.1 + 4 x (1.8 + 0.31 + 0.32) = 26.82 kg [R].

  This file is the robot alone (as menagerie's go1.xml): scene.xml adds the floor, light and sky and
  includes it; scene_ball.xml is that scene plus the thrown ball.
-->
<mujoco model="starleth">
  <compiler angle="radian" autolimits="true"/>

  <!-- 2.5 ms = one step per 400 Hz controller tick (the real robot's loop rate, STARLETH.md §2).
       Friction cone: [M] uses an elliptic cone with impratio 100; at this 2.5 ms step that made the
       touchdown of a 0.5 kg leg produce ~3 kN spikes (friction solved almost rigidly, the foot
       bounced 6 cm). Pyramidal, impratio 1 (MuJoCo's default) gives ~220 N for the same touchdown
       and is cheaper. -->
  <option timestep="0.0025" gravity="0 0 -9.81" integrator="Euler" cone="pyramidal" impratio="1"
          iterations="20" ls_iterations="10">
    <flag warmstart="enable"/>
  </option>

  <size memory="2M"/>

  <default>
    <default class="starleth">
      <!-- Joint damping/armature: estimate. Armature stands for the link-side reflected inertia of
           the SEA drives and keeps the 2.5 ms step stable for the light shanks. -->
      <joint type="hinge" damping="0.05" armature="0.01" frictionloss="0"/>
      <!-- Series-elastic actuators approximated as ideal torque sources with a limit: |tau| <= 30 Nm
           (estimate, STARLETH.md §1). -->
      <motor ctrlrange="-30 30" forcerange="-30 30" gear="1"/>
      <!-- Collision: robot geoms collide with the world (floor, ball) but not with each other. -->
      <geom contype="1" conaffinity="0" condim="3" friction="0.8 0.02 0.01" rgba="0.25 0.25 0.28 1"/>
      <site group="4" rgba="1 0 0 0.3"/>
      <default class="HAA">
        <joint axis="1 0 0" range="-0.8 0.8"/>   <!-- estimate, STARLETH.md §1 -->
      </default>
      <default class="HFE">
        <joint axis="0 1 0" range="-2.0 2.0"/>   <!-- estimate, STARLETH.md §1 -->
      </default>
      <default class="KFE_front">
        <joint axis="0 1 0" range="-2.6 0"/>     <!-- one-sided, knee backward (estimate) -->
      </default>
      <default class="KFE_hind">
        <joint axis="0 1 0" range="0 2.6"/>      <!-- one-sided, knee forward (estimate) -->
      </default>
      <default class="thigh">
        <!-- 0.200 m HFE->KFE [R][C]; radius estimate -->
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025" rgba="0.7 0.1 0.1 1"/>
      </default>
      <default class="shank">
        <!-- KFE->foot centre 0.215 m = 0.235 m [R][C] to the contact point minus the foot radius -->
        <geom type="capsule" fromto="0 0 0 0 0 -0.19" size="0.015" rgba="0.3 0.3 0.3 1"/>
      </default>
      <default class="foot">
        <!-- rubber sphere, radius 0.02 m (estimate); friction 0.8 (STARLETH.md §1, the controller
             assumes 0.7); soft contact as in [M] (solref estimate). -->
        <geom type="sphere" size="0.02" pos="0 0 -0.215" condim="3" friction="0.8 0.02 0.01"
              solref="0.005 1" solimp="0.9 0.95 0.001" priority="1" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.41" childclass="starleth">
      <freejoint name="root"/>
      <!-- 17.1 kg, CoM at the base origin, inertia diag(0.226, 0.393, 0.553) kg m^2 [R] -->
      <inertial pos="0 0 0" mass="17.1" diaginertia="0.226 0.393 0.553"/>
      <!-- Torso shell: 0.60 x 0.28 x 0.14 m box (estimate); the body that must not hit the ground. -->
      <geom name="torso" type="box" size="0.30 0.14 0.07" pos="0 0 0.02" rgba="0.8 0.8 0.82 1"/>
      <site name="torso_shell" type="box" size="0.31 0.15 0.08" pos="0 0 0.02"/>
      <site name="imu" pos="0 0 0"/>

      <!-- ===== LF: HAA at (+0.2525, +0.185, 0) [R] ===== -->
      <body name="LF_HIP" pos="0.2525 0.185 0">
        <joint name="LF_HAA" class="HAA"/>
        <!-- hip link: 1.8 kg, CoM 0.055 m below HAA, I = (0.009275, 0.003035, 0.007210) [R] -->
        <inertial pos="0 0 -0.055" mass="1.8" diaginertia="0.009275 0.003035 0.00721"/>
        <geom type="cylinder" fromto="-0.04 0 0 0.04 0 0" size="0.04" contype="0" rgba="0.5 0.5 0.55 1"/>
        <!-- HFE 0.0685 m straight below HAA [R] -->
        <body name="LF_THIGH" pos="0 0 -0.0685">
          <joint name="LF_HFE" class="HFE"/>
          <!-- thigh: 0.31 kg, CoM 0.148 m down, I = (0.00148976, 0.00142976, 0.000215) [R] -->
          <inertial pos="0 0 -0.148" mass="0.31" diaginertia="0.00148976 0.00142976 0.000215"/>
          <geom class="thigh"/>
          <body name="LF_SHANK" pos="0 0 -0.2">
            <joint name="LF_KFE" class="KFE_front"/>
            <!-- shank: 0.32 kg, CoM 0.084 m down, I = (0.00112108, 0.00124208, 0.0002) [R] -->
            <inertial pos="0 0 -0.084" mass="0.32" diaginertia="0.00112108 0.00124208 0.0002"/>
            <geom class="shank"/>
            <geom name="LF_foot" class="foot"/>
            <site name="LF_foot" pos="0 0 -0.215" size="0.025"/>
          </body>
        </body>
      </body>

      <!-- ===== RF: HAA at (+0.2525, -0.185, 0) [R] ===== -->
      <body name="RF_HIP" pos="0.2525 -0.185 0">
        <joint name="RF_HAA" class="HAA"/>
        <inertial pos="0 0 -0.055" mass="1.8" diaginertia="0.009275 0.003035 0.00721"/>
        <geom type="cylinder" fromto="-0.04 0 0 0.04 0 0" size="0.04" contype="0" rgba="0.5 0.5 0.55 1"/>
        <body name="RF_THIGH" pos="0 0 -0.0685">
          <joint name="RF_HFE" class="HFE"/>
          <inertial pos="0 0 -0.148" mass="0.31" diaginertia="0.00148976 0.00142976 0.000215"/>
          <geom class="thigh"/>
          <body name="RF_SHANK" pos="0 0 -0.2">
            <joint name="RF_KFE" class="KFE_front"/>
            <inertial pos="0 0 -0.084" mass="0.32" diaginertia="0.00112108 0.00124208 0.0002"/>
            <geom class="shank"/>
            <geom name="RF_foot" class="foot"/>
            <site name="RF_foot" pos="0 0 -0.215" size="0.025"/>
          </body>
        </body>
      </body>

      <!-- ===== LH: HAA at (-0.2525, +0.185, 0) [R] ===== -->
      <body name="LH_HIP" pos="-0.2525 0.185 0">
        <joint name="LH_HAA" class="HAA"/>
        <inertial pos="0 0 -0.055" mass="1.8" diaginertia="0.009275 0.003035 0.00721"/>
        <geom type="cylinder" fromto="-0.04 0 0 0.04 0 0" size="0.04" contype="0" rgba="0.5 0.5 0.55 1"/>
        <body name="LH_THIGH" pos="0 0 -0.0685">
          <joint name="LH_HFE" class="HFE"/>
          <inertial pos="0 0 -0.148" mass="0.31" diaginertia="0.00148976 0.00142976 0.000215"/>
          <geom class="thigh"/>
          <body name="LH_SHANK" pos="0 0 -0.2">
            <joint name="LH_KFE" class="KFE_hind"/>
            <inertial pos="0 0 -0.084" mass="0.32" diaginertia="0.00112108 0.00124208 0.0002"/>
            <geom class="shank"/>
            <geom name="LH_foot" class="foot"/>
            <site name="LH_foot" pos="0 0 -0.215" size="0.025"/>
          </body>
        </body>
      </body>

      <!-- ===== RH: HAA at (-0.2525, -0.185, 0) [R] ===== -->
      <body name="RH_HIP" pos="-0.2525 -0.185 0">
        <joint name="RH_HAA" class="HAA"/>
        <inertial pos="0 0 -0.055" mass="1.8" diaginertia="0.009275 0.003035 0.00721"/>
        <geom type="cylinder" fromto="-0.04 0 0 0.04 0 0" size="0.04" contype="0" rgba="0.5 0.5 0.55 1"/>
        <body name="RH_THIGH" pos="0 0 -0.0685">
          <joint name="RH_HFE" class="HFE"/>
          <inertial pos="0 0 -0.148" mass="0.31" diaginertia="0.00148976 0.00142976 0.000215"/>
          <geom class="thigh"/>
          <body name="RH_SHANK" pos="0 0 -0.2">
            <joint name="RH_KFE" class="KFE_hind"/>
            <inertial pos="0 0 -0.084" mass="0.32" diaginertia="0.00112108 0.00124208 0.0002"/>
            <geom class="shank"/>
            <geom name="RH_foot" class="foot"/>
            <site name="RH_foot" pos="0 0 -0.215" size="0.025"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="LF_HAA" joint="LF_HAA" class="starleth"/>
    <motor name="LF_HFE" joint="LF_HFE" class="starleth"/>
    <motor name="LF_KFE" joint="LF_KFE" class="starleth"/>
    <motor name="RF_HAA" joint="RF_HAA" class="starleth"/>
    <motor name="RF_HFE" joint="RF_HFE" class="starleth"/>
    <motor name="RF_KFE" joint="RF_KFE" class="starleth"/>
    <motor name="LH_HAA" joint="LH_HAA" class="starleth"/>
    <motor name="LH_HFE" joint="LH_HFE" class="starleth"/>
    <motor name="LH_KFE" joint="LH_KFE" class="starleth"/>
    <motor name="RH_HAA" joint="RH_HAA" class="starleth"/>
    <motor name="RH_HFE" joint="RH_HFE" class="starleth"/>
    <motor name="RH_KFE" joint="RH_KFE" class="starleth"/>
  </actuator>

  <sensor>
    <!-- Normal contact force inside each foot's site (the controller's contact test: >= 10 N). -->
    <touch name="LF_touch" site="LF_foot"/>
    <touch name="RF_touch" site="RF_foot"/>
    <touch name="LH_touch" site="LH_foot"/>
    <touch name="RH_touch" site="RH_foot"/>
    <!-- Anything touching the torso shell (ground = failure). -->
    <touch name="torso_touch" site="torso_shell"/>
  </sensor>

  <keyframe>
    <!-- Standing: torso 0.41 m above the ground (STARLETH.md §1), feet under the hips, foot spheres
         on the floor: HFE +-0.71462, KFE -+1.37007 from the analytic IK (sim_bridge.robot).
         The robot's 19 qpos only (free joint, then 12 joints): in a scene with more joints (the
         ball of scene_ball.xml) MuJoCo completes a shorter key with the model's qpos0. -->
    <key name="stand"
         qpos="0 0 0.41 1 0 0 0
               0  0.71462 -1.37007
               0  0.71462 -1.37007
               0 -0.71462  1.37007
               0 -0.71462  1.37007"/>
  </keyframe>
</mujoco>
