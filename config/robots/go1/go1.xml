<!--
  Unitree Go1 for MuJoCo, from published numbers: a 13.1 kg quadruped with electric motors and
  gearboxes, 3 joints per leg (abduction about x, thigh and calf about y), legs FR, FL, RR, RL.

  Sources (see shared/design/GO1.md):
    [U]   unitreerobotics/unitree_ros robots/go1_description/{xacro/const.xacro, xacro/leg.xacro,
          urdf/go1.urdf}: masses, CoMs, inertias, offsets, joint ranges, torque limits, foot radius.
    [MG]  google-deepmind/mujoco_menagerie unitree_go1/go1.xml: structural template, how the rotor
          and foot masses are lumped into the links, standing pose.
    [MJL] mujocolab/mjlab asset_zoo/robots/unitree_go1/go1_constants.py: armature = rotor inertia x N^2.
    estimate: no public source; chosen here and kept in this file only.

  Conventions: base frame x forward, y left, z up; the base origin is [U]'s trunk frame (the plane of
  the four abduction axes, the centre of the trunk box); the trunk CoM is 2 cm ahead of it [U]. Zero
  joint angles = legs straight down. All four knees point backward (thigh > 0, calf < 0 when
  standing) [U][MG]. The foot sphere's centre is the site "<leg>_foot"; the controller works with that
  point. Names follow [U]/[MG] (FR_hip_joint, ...); the free joint's body is "base" (as starleth.xml).
  Mirroring as in [U] (leg.xacro): for the right legs the CoM y, Ixy and Iyz of hip and thigh change
  sign; for the rear legs the hip's CoM x, Ixy and Ixz change sign; the calf is the same on all legs.
  Rotors (0.089 kg each [U]) are lumped into the link that carries them, as [MG] does for the thigh
  and calf rotors (hip 0.68, thigh 1.009 kg [MG]) and, unlike [MG], also for the 4 hip rotors that
  sit on the trunk (trunk 5.204 + 4 x 0.089 = 5.56 kg). The feet (0.06 kg [U]) are lumped into the
  calf (0.195862 kg [MG]). Combined CoMs and inertias: parallel-axis sums of [U]'s link and rotor
  numbers (rotor inertia 1.11842e-4 about its spin axis, 5.9647e-5 about the others [U]).
  Total mass: 5.56 + 4 x (0.68 + 1.009 + 0.195862) = 13.10 kg [U] ([MG] has 12.74 kg: no hip rotors).

  This file is the robot alone (as menagerie's go1.xml): scene.xml adds the floor, light and sky and
  includes it; scene_ball.xml is that scene plus the thrown ball.
-->
<mujoco model="go1">
  <compiler angle="radian" autolimits="true"/>

  <!-- Same solver options as starleth.xml: 2.5 ms = one step per 400 Hz controller tick; pyramidal
       cone with impratio 1 (see starleth.xml for why not [MG]'s elliptic cone, impratio 100). -->
  <option timestep="0.0025" gravity="0 0 -9.81" integrator="Euler" cone="pyramidal" impratio="1"
          iterations="20" ls_iterations="10">
    <flag warmstart="enable"/>
  </option>

  <size memory="2M"/>

  <default>
    <default class="go1">
      <!-- Joint damping 0.01 N m s/rad and frictionloss 0.2 N m: estimate (go1.urdf [U] has 0 / 0,
           [U]'s const.xacro 0.01 / 0.2, [MG] damping 1-2 / frictionloss 0.2); the controller
           commands torques, so these stand only for a little gearbox loss. -->
      <joint type="hinge" damping="0.01" frictionloss="0.2"/>
      <!-- Ideal torque sources with [U]'s torque limit. [U]'s velocity limits (30.1 / 30.1 /
           20.06 rad/s) are not modelled. -->
      <motor gear="1"/>
      <!-- Collision: robot geoms collide with the world (floor, ball) but not with each other. -->
      <geom contype="1" conaffinity="0" condim="3" friction="0.8 0.02 0.01" rgba="0.25 0.25 0.28 1"/>
      <site group="4" rgba="1 0 0 0.3"/>
      <!-- Armature = rotor inertia 1.11842e-4 kg m^2 [U] x N^2: N = 6 for abduction and thigh
           (0.00403), N = 9 (x 1.5 more reduction) for the knee (0.00906) [MJL]. The official gear
           ratio is not published (6 is [MJL]'s, an estimate). This reflected inertia also keeps the
           2.5 ms step stable for the light calf. Class names abduction / hip / knee as in [MG]. -->
      <default class="abduction">
        <joint axis="1 0 0" range="-0.863 0.863" armature="0.00403"/>  <!-- range [U][MG] -->
        <motor ctrlrange="-23.7 23.7" forcerange="-23.7 23.7"/>         <!-- [U] -->
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-0.686 4.501" armature="0.00403"/>  <!-- range [U][MG] -->
        <motor ctrlrange="-23.7 23.7" forcerange="-23.7 23.7"/>         <!-- [U] -->
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-2.818 -0.888" armature="0.00906"/> <!-- range [U][MG] -->
        <motor ctrlrange="-35.55 35.55" forcerange="-35.55 35.55"/>     <!-- [U] -->
      </default>
      <default class="thigh">
        <!-- 0.213 m thigh joint -> knee [U]; radius 0.0125 = half [U]'s 0.0245 m collision box width -->
        <geom type="capsule" fromto="0 0 0 0 0 -0.213" size="0.0125" rgba="0.7 0.1 0.1 1"/>
      </default>
      <default class="calf">
        <!-- knee -> 0.193 m (the foot sphere's top, 0.213 - 0.02 [U]); radius 0.008 = half [U]'s
             0.016 m collision box -->
        <geom type="capsule" fromto="0 0 0 0 0 -0.193" size="0.008" rgba="0.3 0.3 0.3 1"/>
      </default>
      <default class="foot">
        <!-- rubber sphere, radius 0.02 m [U] ([MG]: 0.023), 0.213 m below the knee [U]; friction
             0.8 and soft contact as in starleth.xml (estimate). -->
        <geom type="sphere" size="0.02" pos="0 0 -0.213" condim="3" friction="0.8 0.02 0.01"
              solref="0.005 1" solimp="0.9 0.95 0.001" priority="1" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.28481" childclass="go1">
      <freejoint name="root"/>
      <!-- trunk 5.204 kg, CoM (0.0223, 0.002, -0.0005), I (0.0168129, 0.0630096, 0.0716547,
           -2.297e-4, -2.945e-4, -4.19e-5) [U] + the 4 hip rotors at (+-0.11215, +-0.04675, 0) [U],
           0.089 kg each with their spin axis along x: 5.56 kg. -->
      <inertial pos="0.0208722 0.00187194 -0.000467986" mass="5.56"
                fullinertia="0.0180397 0.0678916 0.077316 -0.000244538 -0.000290814 -4.15399e-05"/>
      <!-- Trunk: [U]'s 0.3762 x 0.0935 x 0.114 m collision box at the trunk origin; the body that must
           not hit the ground. The shell site is 1 cm larger on every side (estimate). -->
      <geom name="torso" type="box" size="0.1881 0.04675 0.057" rgba="0.8 0.8 0.82 1"/>
      <site name="torso_shell" type="box" size="0.1981 0.05675 0.067"/>
      <site name="imu" pos="0 0 0"/>

      <!-- ===== FR (front right): abduction joint at (0.1881, -0.04675, 0) [U] ===== -->
      <body name="FR_hip" pos="0.1881 -0.04675 0">
        <joint name="FR_hip_joint" class="abduction"/>
        <!-- hip link 0.591 kg [U] + thigh rotor 0.089 kg at (0, +-0.00015, 0) [U] = 0.68 kg [MG];
             CoM and inertia (fullinertia: Ixx Iyy Izz Ixy Ixz Iyz) combined by the
             parallel-axis theorem from [U]'s link and rotor numbers ([MG] keeps [U]'s link CoMs). -->
        <inertial pos="-0.0049166 0.00762615 -8.865e-05" mass="0.68"
                  fullinertia="0.00039938 0.000733419 0.000468422 1.45901e-05 1.2461e-06 -1.57533e-06"/>
        <!-- thigh motor housing: cylinder r 0.046, length 0.04 at the thigh joint [U]; visual only -->
        <geom type="cylinder" size="0.046 0.02" pos="0 -0.08 0" zaxis="0 1 0" contype="0" conaffinity="0"
              rgba="0.5 0.5 0.55 1"/>
        <!-- thigh joint 0.08 m outboard of the abduction joint [U] -->
        <body name="FR_thigh" pos="0 -0.08 0">
          <joint name="FR_thigh_joint" class="hip"/>
          <!-- thigh link 0.92 kg [U] + calf rotor 0.089 kg at (0, +-0.03235, 0) [U] = 1.009 kg [MG] -->
          <inertial pos="-0.00304722 0.019315 -0.0305004" mass="1.009"
                    fullinertia="0.0045988 0.00468922 0.000817448 -6.13739e-05 -0.000227529 -0.000610808"/>
          <geom class="thigh"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <joint name="FR_calf_joint" class="knee"/>
            <!-- calf link 0.135862 kg [U] + foot 0.06 kg at (0, 0, -0.213) [U] = 0.195862 kg [MG]; the
                 calf is not mirrored left/right in [U] -->
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862"
                      fullinertia="0.00148448 0.00149764 3.60683e-05 -6.18827e-07 -1.77209e-05 -3.56626e-06"/>
            <geom class="calf"/>
            <geom name="FR_foot" class="foot"/>
            <site name="FR_foot" pos="0 0 -0.213" size="0.025"/>
          </body>
        </body>
      </body>

      <!-- ===== FL (front left): abduction joint at (0.1881, 0.04675, 0) [U] ===== -->
      <body name="FL_hip" pos="0.1881 0.04675 0">
        <joint name="FL_hip_joint" class="abduction"/>
        <inertial pos="-0.0049166 -0.00762615 -8.865e-05" mass="0.68"
                  fullinertia="0.00039938 0.000733419 0.000468422 -1.45901e-05 1.2461e-06 1.57533e-06"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 0.08 0" zaxis="0 1 0" contype="0" conaffinity="0"
              rgba="0.5 0.5 0.55 1"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <joint name="FL_thigh_joint" class="hip"/>
          <inertial pos="-0.00304722 -0.019315 -0.0305004" mass="1.009"
                    fullinertia="0.0045988 0.00468922 0.000817448 6.13739e-05 -0.000227529 0.000610808"/>
          <geom class="thigh"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <joint name="FL_calf_joint" class="knee"/>
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862"
                      fullinertia="0.00148448 0.00149764 3.60683e-05 -6.18827e-07 -1.77209e-05 -3.56626e-06"/>
            <geom class="calf"/>
            <geom name="FL_foot" class="foot"/>
            <site name="FL_foot" pos="0 0 -0.213" size="0.025"/>
          </body>
        </body>
      </body>

      <!-- ===== RR (rear right): abduction joint at (-0.1881, -0.04675, 0) [U] ===== -->
      <body name="RR_hip" pos="-0.1881 -0.04675 0">
        <joint name="RR_hip_joint" class="abduction"/>
        <inertial pos="0.0049166 0.00762615 -8.865e-05" mass="0.68"
                  fullinertia="0.00039938 0.000733419 0.000468422 -1.45901e-05 -1.2461e-06 -1.57533e-06"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 -0.08 0" zaxis="0 1 0" contype="0" conaffinity="0"
              rgba="0.5 0.5 0.55 1"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <joint name="RR_thigh_joint" class="hip"/>
          <inertial pos="-0.00304722 0.019315 -0.0305004" mass="1.009"
                    fullinertia="0.0045988 0.00468922 0.000817448 -6.13739e-05 -0.000227529 -0.000610808"/>
          <geom class="thigh"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <joint name="RR_calf_joint" class="knee"/>
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862"
                      fullinertia="0.00148448 0.00149764 3.60683e-05 -6.18827e-07 -1.77209e-05 -3.56626e-06"/>
            <geom class="calf"/>
            <geom name="RR_foot" class="foot"/>
            <site name="RR_foot" pos="0 0 -0.213" size="0.025"/>
          </body>
        </body>
      </body>

      <!-- ===== RL (rear left): abduction joint at (-0.1881, 0.04675, 0) [U] ===== -->
      <body name="RL_hip" pos="-0.1881 0.04675 0">
        <joint name="RL_hip_joint" class="abduction"/>
        <inertial pos="0.0049166 -0.00762615 -8.865e-05" mass="0.68"
                  fullinertia="0.00039938 0.000733419 0.000468422 1.45901e-05 -1.2461e-06 1.57533e-06"/>
        <geom type="cylinder" size="0.046 0.02" pos="0 0.08 0" zaxis="0 1 0" contype="0" conaffinity="0"
              rgba="0.5 0.5 0.55 1"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <joint name="RL_thigh_joint" class="hip"/>
          <inertial pos="-0.00304722 -0.019315 -0.0305004" mass="1.009"
                    fullinertia="0.0045988 0.00468922 0.000817448 6.13739e-05 -0.000227529 0.000610808"/>
          <geom class="thigh"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <joint name="RL_calf_joint" class="knee"/>
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862"
                      fullinertia="0.00148448 0.00149764 3.60683e-05 -6.18827e-07 -1.77209e-05 -3.56626e-06"/>
            <geom class="calf"/>
            <geom name="RL_foot" class="foot"/>
            <site name="RL_foot" pos="0 0 -0.213" size="0.025"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FR_hip_joint" joint="FR_hip_joint" class="abduction"/>
    <motor name="FR_thigh_joint" joint="FR_thigh_joint" class="hip"/>
    <motor name="FR_calf_joint" joint="FR_calf_joint" class="knee"/>
    <motor name="FL_hip_joint" joint="FL_hip_joint" class="abduction"/>
    <motor name="FL_thigh_joint" joint="FL_thigh_joint" class="hip"/>
    <motor name="FL_calf_joint" joint="FL_calf_joint" class="knee"/>
    <motor name="RR_hip_joint" joint="RR_hip_joint" class="abduction"/>
    <motor name="RR_thigh_joint" joint="RR_thigh_joint" class="hip"/>
    <motor name="RR_calf_joint" joint="RR_calf_joint" class="knee"/>
    <motor name="RL_hip_joint" joint="RL_hip_joint" class="abduction"/>
    <motor name="RL_thigh_joint" joint="RL_thigh_joint" class="hip"/>
    <motor name="RL_calf_joint" joint="RL_calf_joint" class="knee"/>
  </actuator>

  <sensor>
    <!-- Normal contact force inside each foot's site (the controller's contact test). -->
    <touch name="FR_touch" site="FR_foot"/>
    <touch name="FL_touch" site="FL_foot"/>
    <touch name="RR_touch" site="RR_foot"/>
    <touch name="RL_touch" site="RL_foot"/>
    <!-- Anything touching the torso shell (ground = failure). -->
    <touch name="torso_touch" site="torso_shell"/>
  </sensor>

  <keyframe>
    <!-- Standing: (0, 0.9, -1.8) rad per leg as [MG]'s "home"; the feet then lie straight below the
         thigh joints, 2 x 0.213 x cos(0.9) = 0.26481 m below the base origin, and the torso height
         0.28481 m puts the foot spheres' centres at z = 0.02 (their radius [U]): the spheres just touch the
         floor (mj_forward; GO1.md: 0.285 m; [MG]'s "home" has 0.27 m).
         The robot's 19 qpos only (free joint, then 12 joints): in a scene with more joints (the
         ball of scene_ball.xml) MuJoCo completes a shorter key with the model's qpos0. -->
    <key name="stand"
         qpos="0 0 0.28481 1 0 0 0
               0 0.9 -1.8
               0 0.9 -1.8
               0 0.9 -1.8
               0 0.9 -1.8"/>
  </keyframe>
</mujoco>
