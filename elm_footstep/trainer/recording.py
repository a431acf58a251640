"""Record one rollout tick by tick as a rosbag2 bag with the online topics (and the trainer's extras).

:func:`record_rollout` runs a :class:`~sim_bridge.simulation.Case` with ``Simulation.run`` itself
(its ``on_tick`` hook), takes a :class:`~sim_bridge.live.TickState` snapshot of
every tick (what the controller acted on, as ``LiveSimulation.snapshot`` does for the live node), and
turns it into the online messages of :mod:`elm_footstep.messages`, serialised by refilling one template
per topic (``TickPayload``, ``FootholdsPayload``: the same bytes as encoding each built message, about
a third of the recording's time less). The footholds published are the
policy's answers for that tick's state (the optimised ``CorrectedPolicy``): for the legs in swing they
are exactly what the simulated controller used (checked in the tests against its FootholdRecorder).

Topics of a trainer bag (standard message types only):

| topic | type | content |
|---|---|---|
| ``/clock`` | rosgraph_msgs/Clock | sim time, every tick (400 Hz) |
| ``/odom`` | nav_msgs/Odometry | every tick (``elm_footstep.messages.odometry``) |
| ``/joint_states`` | sensor_msgs/JointState | every tick |
| ``/imu/data`` | sensor_msgs/Imu | every tick |
| ``/gait_state`` | sensor_msgs/JointState | every tick: swing/stance phase, foot force |
| ``/cmd_vel`` | geometry_msgs/Twist | the case's command target, ``cmd_vel_rate_hz`` (what teleop sends) |
| ``/footholds`` | geometry_msgs/PoseArray | every tick: the optimised footholds of the 4 legs (hip-relative, heading frame), stamped like the state they answer |
| ``/trainer/ip_footholds`` | geometry_msgs/PoseArray | every tick: the IP rule's answer for the same state (the correction is the difference) |
| ``/trainer/corrections`` | std_msgs/Float64MultiArray | once: the optimised correction vectors, dims ``swing_event`` (n) × ``xy`` (2), m, heading frame |
| ``/trainer/case`` | diagnostic_msgs/DiagnosticStatus | once: case index, impulse, command, first corrected swing event, costs (optimised and IP), failure, evaluations |

Bag timestamps are the messages' stamps (sim time, ns); the once-only topics are stamped at the end.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from elm_footstep.bags.metadata import ROBOT_KEY  # noqa: F401 - the trainer's bags carry it
from sim_bridge.footholds import FootholdPolicy, InvertedPendulumPolicy
from sim_bridge.live import TickState, tick_state
from sim_bridge.simulation import Case, Simulation

logger = logging.getLogger(__name__)

TOPIC_CLOCK = "/clock"
TOPIC_ODOM = "/odom"
TOPIC_JOINTS = "/joint_states"
TOPIC_IMU = "/imu/data"
TOPIC_GAIT = "/gait_state"
TOPIC_CMD = "/cmd_vel"
TOPIC_FOOTHOLDS = "/footholds"
TOPIC_IP_FOOTHOLDS = "/trainer/ip_footholds"
TOPIC_CORRECTIONS = "/trainer/corrections"
TOPIC_CASE = "/trainer/case"
ONLINE_TOPICS = (TOPIC_CLOCK, TOPIC_ODOM, TOPIC_JOINTS, TOPIC_IMU, TOPIC_GAIT, TOPIC_CMD, TOPIC_FOOTHOLDS)
TRAINER_TOPICS = (TOPIC_IP_FOOTHOLDS, TOPIC_CORRECTIONS, TOPIC_CASE)
#: the per-tick state topics and their messages (``elm_footstep.messages.TICK_MESSAGES``), in the order written
_STATE_TOPICS = ((TOPIC_CLOCK, "clock"), (TOPIC_ODOM, "odometry"), (TOPIC_JOINTS, "joint_state"),
                 (TOPIC_IMU, "imu"), (TOPIC_GAIT, "gait_state"))


def snapshot(sim: Simulation) -> TickState:
    """The state of the last tick, exactly as the sim bridge node publishes it."""
    return tick_state(sim, ("trainer",) * 4)


@dataclass
class RecordedRollout:
    """What :func:`record_rollout` saw: ticks recorded, failure, and the controller's own foothold samples."""

    ticks: int
    failure_reason: str | None
    end_time_s: float
    controller_footholds: dict[str, np.ndarray]  # FootholdRecorder.arrays() with every_ticks=1


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def record_rollout(sim: Simulation, case: Case, policy: FootholdPolicy, bag: Any,
                   cmd_vel_rate_hz: float = 20.0, run_policy: FootholdPolicy | None = None) -> RecordedRollout:
    """Run ``case`` with ``policy`` on ``sim`` and write every tick's online messages into ``bag``.

    ``bag`` is an open :class:`elm_footstep.bags.BagWriter`. The rollout is ``Simulation.run`` itself
    (its ``on_tick`` hook writes the messages), so the trajectory is the one the optimiser costed. The
    command is written at ``cmd_vel_rate_hz``, each message before the tick it applies to.
    ``run_policy``: the policy that steps the robot, where it is not ``policy`` (a campaign behind a gate:
    the gated policy walks, ``policy``'s footholds on the states it visits are recorded, as what the model
    behind that gate is to learn); ``controller_footholds`` are then ``run_policy``'s.
    """
    from geometry_msgs.msg import Twist

    from elm_footstep import messages as M

    if cmd_vel_rate_hz <= 0 or not math.isfinite(cmd_vel_rate_hz):
        raise ValueError(f"cmd_vel_rate_hz must be positive, got {cmd_vel_rate_hz}")
    ip_rule = InvertedPendulumPolicy()
    ctrl = sim.controller
    dt = ctrl.dt
    cmd_every = max(1, int(round(1.0 / (cmd_vel_rate_hz * dt))))
    xy = np.zeros((4, 2))
    xy_ip = np.zeros((4, 2))
    twist = Twist()
    twist.linear.x, twist.linear.y, twist.angular.z = (float(v) for v in case.command)
    ticks = 0
    # each tick's messages as the bag's own encoding of messages.odometry(snap) etc., refilled in place
    # (M.TickPayload, M.FootholdsPayload): the templates are made at the first tick, from its snapshot, and
    # their topics declared in the order they are written
    state: list[tuple[str, Any]] = []
    feet: list[tuple[str, Any, np.ndarray]] = []

    def make_templates(snap: TickState) -> None:
        state.extend((topic, M.TickPayload(kind, snap)) for topic, kind in _STATE_TOPICS)
        feet.extend((topic, M.FootholdsPayload(), xy_of) for topic, xy_of in
                    ((TOPIC_FOOTHOLDS, xy), (TOPIC_IP_FOOTHOLDS, xy_ip)))
        for topic, payload, *_ in state + feet:
            bag.add_topic(topic, payload.type_name)

    def write_tick(tick: int, failure: str | None) -> None:
        nonlocal ticks
        snap = snapshot(sim)
        st = ctrl.state
        for leg in range(4):
            xy[leg] = policy.foothold(st, leg)
            xy_ip[leg] = ip_rule.foothold(st, leg)
        if not state:
            make_templates(snap)
        sec, nsec = M.stamp_parts(snap.time_s)  # the messages' stamp, once a tick
        stamp = _ns(snap.time_s)  # the bag's receive time
        for topic, payload in state:
            bag.write_serialized(topic, payload.payload_stamped(snap, sec, nsec), stamp)
        for topic, payload, xy_of in feet:
            bag.write_serialized(topic, payload.payload_stamped(xy_of, sec, nsec), stamp)
        ticks += 1
        nxt = tick + 1
        if failure is None and nxt % cmd_every == 0 and nxt < n_ticks:  # the command of the next tick
            bag.write(TOPIC_CMD, twist, _ns(nxt * dt))

    n_ticks = int(round(case.end_s / dt))
    bag.write(TOPIC_CMD, twist, 0)
    sim.policy = policy if run_policy is None else run_policy
    try:
        result = sim.run(case, record_footholds=True, record_every_ticks=1, on_tick=write_tick)
    finally:
        ctrl.recorder = None
    return RecordedRollout(ticks=ticks, failure_reason=result.failure_reason, end_time_s=result.sim_time_s,
                           controller_footholds=result.footholds)


def write_solution(bag: Any, corrections: np.ndarray, first_event: int, summary: Mapping[str, Any],
                   stamp_ns: int) -> None:
    """The once-only topics: correction vectors and the case's summary (key/values as strings)."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    c = np.asarray(corrections, dtype=float).reshape(-1, 2)
    arr = Float64MultiArray()
    arr.layout.dim = [MultiArrayDimension(label=f"swing_event_from_{int(first_event)}", size=c.shape[0],
                                          stride=c.size),
                      MultiArrayDimension(label="xy_heading_m", size=2, stride=2)]
    arr.data = [float(v) for v in c.ravel()]
    bag.write(TOPIC_CORRECTIONS, arr, stamp_ns)
    status = DiagnosticStatus(name="trainer_case", hardware_id="elm_footstep_trainer")
    status.level = DiagnosticStatus.OK
    status.message = "optimised rollout"
    status.values = [KeyValue(key=str(k), value=repr(v) if isinstance(v, float) else str(v))
                     for k, v in summary.items()]
    bag.write(TOPIC_CASE, status, stamp_ns)


def case_summary_from_status(status: Any) -> dict[str, str]:
    """The key/values of a ``/trainer/case`` message."""
    return {kv.key: kv.value for kv in status.values}
