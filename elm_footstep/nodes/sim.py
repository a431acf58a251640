"""``sim_bridge``: the simulated StarlETH (MuJoCo + its onboard trot controller) as a ROS 2 node.

Steps the simulation in real time times ``rate_factor`` (0 = as fast as possible) in its own thread
and publishes, every ``publish_every_ticks`` control ticks (400 Hz at 1): ``/clock``,
``joint_states``, ``odom``, ``imu/data``, ``gait_state``; ``footholds/markers`` and
``footholds/swing`` (the planned swing trajectories) at ``marker_rate_hz``; ``/tf`` at ``tf_rate_hz``
where tf2_msgs is installed (elsewhere the recorder and the viewer derive it from the state); the
URDF once on ``/robot_description`` (transient local). Subscribes ``cmd_vel`` (Twist, or TwistStamped with ``cmd_vel_stamped``),
``footholds`` (PoseArray from the policy node), ``impulse`` and ``throw_ball`` (Vector3Stamped).
Watchdogs: a ``cmd_vel`` silent for ``cmd_vel_timeout_s`` decays the command to zero; footholds
older than ``foothold_timeout_s`` (by their stamp or by their arrival) fall back to the built-in IP
rule (throttled warning; the policy node may die or lag, the robot keeps trotting and takes its
footholds again when they return). Footholds are taken only as the answer to a state this node
published in the last second (their stamp names it) and with every component within the leg's reach
(0.48 m from the hip); any other message is refused whole and counted (``rejected_footholds``).
Pushes and balls draw on one momentum budget (``momentum_budget_kgmps``, refilled at
``momentum_refill_kgmps_per_s``); a vector with a non-zero z is refused (only x, y would apply).
Whatever ``cmd_vel`` brings (floods, publishers that come and go, NaN, out of range), the controller
follows a bounded, rate-limited command, published as ``cmd_vel/applied`` (TwistStamped, heading
frame) at ``command_rate_hz``. Reports the state → foothold round trip (p50/p99, lost), the
foothold source (external/fallback) and the fallback switches on ``/diagnostics``. Message conventions:
``elm_footstep.messages``. The node is a thin adapter over ``sim_bridge.live.LiveSimulation``.
"""
from __future__ import annotations

from typing import Sequence

from elm_footstep.frames import DEFAULT_TF_RATE_HZ
from elm_footstep.nodes.common import AT_LEAST_0, AT_LEAST_1, EXECUTOR_PARAM, NodeSpec, Param, run_node

PARAMS = (
    Param("rate_factor", 1.0, "simulated seconds per wall-clock second (0 = as fast as possible)", range=AT_LEAST_0),
    Param("publish_every_ticks", 1, "publish the state every N control ticks (1 = 400 Hz)", range=AT_LEAST_1),
    Param("marker_rate_hz", 20.0, "rate of footholds/markers and footholds/swing (the planned swing trajectories), "
                                  "Hz of simulated time (0 = off)", range=AT_LEAST_0),
    Param("tf_rate_hz", DEFAULT_TF_RATE_HZ, "rate of /tf (every link's pose; published where tf2_msgs is installed, "
                                            "a full ROS install), Hz of simulated time (0 = off; 400 = every state)", range=AT_LEAST_0),
    Param("command_rate_hz", 20.0, "rate of cmd_vel/applied (the bounded, rate-limited command the controller "
                                   "follows), Hz of simulated time (0 = off)", range=AT_LEAST_0),
    Param("cmd_vel_stamped", False, "subscribe cmd_vel as geometry_msgs/TwistStamped instead of Twist"),
    Param("cmd_vel_timeout_s", 0.5, "a cmd_vel silent this long (simulated s) decays the command to zero (0 = never)",
          range=AT_LEAST_0),
    Param("foothold_timeout_s", 0.1, "footholds older than this (simulated s) by their stamp or their arrival fall "
                                     "back to the IP rule", range=AT_LEAST_0),
    Param("momentum_budget_kgmps", 200.0, "impulse and throw_ball: the most momentum they may bring at once, N s (a "
                                         "push's impulse; a ball's 4 kg x its speed); also the largest single push",
          range=AT_LEAST_0),
    Param("momentum_refill_kgmps_per_s", 50.0, "impulse and throw_ball: the momentum budget refills at this rate, "
                                              "N s per simulated s; a push or throw beyond what it holds is refused "
                                              "(a flood of 100 pushes of 199 N s in 2 s applies 1)", range=AT_LEAST_0),
    Param("robot", "starleth", "the robot: a shipped one (starleth, go1) or a robot folder's path (an MJCF scene and "
                               "robot.yaml, sim_bridge/robots.py)"),
    Param("physics", "nominal", "physics set-up: nominal | perturbed | KEY=VALUE,... with keys timestep, friction, "
          "contact_timeconst, torso_mass (as evaluate --physics; overrides the one in sim_config)"),
    Param("sim_config", "", "controller/failure parameter file in sim_bridge's format (config/sim.yaml), on top of "
                            "the robot's; '' = the robot's"),
    Param("cost_config", "", "cost weights file (config/cost.yaml), on top of the robot's; '' = the robot's"),
    Param("reset_on_fall", True, "after a fall, restart from the standing pose (falls are counted either way)"),
    Param("duration_s", 0.0, "stop after this much simulated time, s (0 = run until stopped)", range=AT_LEAST_0),
    Param("odom_frame", "odom", "frame of the odometry pose (REP 105)"),
    Param("base_frame", "base", "the robot's base frame (child frame of odom)"),
    Param("round_trip_from_s", 0.0, "time state -> foothold round trips (and count lost states) from this simulated "
          "time on: a warm-up for discovery (0 = from the start)", range=AT_LEAST_0),
    Param("stats_file", "", "on exit, write the run's figures (falls, distance, round trip) here as JSON"),
    EXECUTOR_PARAM,
)


SPEC = NodeSpec(
    name="sim_bridge",
    executable="sim_bridge",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.sim_node:SimBridge",  # imported when the node is built: --help needs no rclpy
    notes=("Examples:\n  sim_bridge --ros-args -p rate_factor:=2.0\n"
           "  (push)  publish geometry_msgs/Vector3Stamped on /impulse: vector (10, 5, 0) N s, frame_id base\n"
           "  (ball)  publish geometry_msgs/Vector3Stamped on /throw_ball: vector (0, -6, 0) m/s"),
    # impulses are in kg m/s (= N s); the old suffix read as nanoseconds (renamed 2026-12-25)
    renamed_params=(("momentum_budget_nsec", "momentum_budget_kgmps"),
                    ("momentum_refill_nsec_per_s", "momentum_refill_kgmps_per_s")),
)


#: The simulation loop thread and the executor thread share the GIL. With CPython's default 5 ms switch
#: interval an arriving foothold can wait for a whole tick's Python work; 0.1 ms lets the executor take
#: it at once (the round trip the latency bench measures).
GIL_SWITCH_INTERVAL_S = 1e-4


def main(argv: Sequence[str] | None = None, early_signals: list[int] | None = None) -> int:
    import sys

    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    return run_node(SPEC, argv, early_signals)


if __name__ == "__main__":
    raise SystemExit(main())
