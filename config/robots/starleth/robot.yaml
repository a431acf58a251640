# StarlETH (ETH Zurich), the robot of Hwangbo et al.: the default robot. Its numbers are the defaults
# of config/sim.yaml and config/cost.yaml (sim_bridge's dataclasses), so it overrides nothing.
# The keys are documented in sim_bridge/robots.py; the MJCF cites the source of each number.
name: starleth
title: StarlETH
scene: scene.xml
scene_with_ball: scene_ball.xml
legs: [LF, RF, LH, RH]
knees: [backward, backward, forward, forward]  # "X" configuration (starleth.xml)
names:
  joints: ["{leg}_HAA", "{leg}_HFE", "{leg}_KFE"]
  hip_body: "{leg}_HIP"
  thigh_body: "{leg}_THIGH"
  shank_body: "{leg}_SHANK"
  foot: "{leg}_foot"
  foot_touch: "{leg}_touch"
  base_body: base
  root_joint: root
  torso_geom: torso
  torso_touch: torso_touch
  stand_keyframe: stand
sim: {}
cost: {}
actuators: {}
protocol: {}
