"""``policy``: the foothold policy node: state messages in, footholds for the four legs out.

Runs the foothold policy named by parameter ``model``: an SLFN model file, or any policy name that
``elm-footstep evaluate --policy`` accepts (``ip`` = the inverted-pendulum rule, ``ip-base:PRESET``,
``ip-stance:...``, ``ip-random:SIGMA_M``, ...) through the same interface; empty = the robot's shipped model
as its card runs it when the package has one (``elm_footstep.policies.shipped_policy_name``: the velocity trim,
``trim:0.1:MODEL``, and where the card names a quiet rule, as Go1's does, behind that gate: ``gated-stance``). It answers every state of the sim bridge (``odom`` + ``gait_state`` with
the same stamp, and the latest ``cmd_vel``) with a ``footholds`` PoseArray stamped like that state
(leg order LF, RF, LH, RH; positions relative to each hip in the heading frame, see
``elm_footstep.messages``) and ``footholds/markers``. The state
goes through the same message → feature map as the trainer's dataset builder
(``elm_footstep.features``), its fields read straight from the serialised halves
(``elm_footstep.messages.StateFieldReader``). The footholds carry the state's stamp exactly as it
came (any stamp the message can carry). A state with NaN/inf or wrong sizes, or any other state the
node cannot answer, gives no foothold: it is counted (``states_rejected``) and warned about
(throttled), and the node goes on. The command is the one the sim bridge's controller follows: ``cmd_vel``
targets bounded and rate-limited by the controller's own ``VelocityCommand`` (advanced with the
states' stamps), so floods, flapping publishers or garbage give a bounded, smooth command feature.
When the state stops (``state_timeout_s`` of wall time: the sim bridge died or hangs) the node
reports it stale (log and ``/diagnostics``, on the wall clock, so also with ``use_sim_time`` when
``/clock`` stops) and publishes nothing; it resumes by itself when states return, also from a
restarted sim bridge whose time starts again at zero. The evaluation latency is logged and published
on ``/diagnostics``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from elm_footstep.nodes.common import AT_LEAST_0, AT_LEAST_1, EXECUTOR_PARAM, NodeSpec, PERIOD_S, Param, StartupError, run_node

PARAMS = (
    Param("model", "", "foothold policy: an SLFN model file (.xml or .slfn) or a policy name of 'elm-footstep "
                       "evaluate --policy' ('ip' = the inverted-pendulum rule, ip-base:PRESET, ip-stance:..., "
                       "ip-random:SIGMA_M, ...); empty = the shipped model as its card runs it (the velocity trim, trim:0.1:MODEL; Go1's behind its quiet rule, "
                       "gated-stance) if any, else the IP rule"),
    Param("robot", "", "the robot whose states arrive: a shipped one (starleth, go1) or a robot folder's path ('' = "
                       "the model card's robot; StarlETH for a rule)"),
    Param("cmd_vel_stamped", False, "subscribe cmd_vel as geometry_msgs/TwistStamped instead of Twist"),
    Param("cmd_vel_timeout_s", 0.5, "a cmd_vel silent this long (wall s) counts as a zero command (as the sim bridge does)", range=AT_LEAST_0),
    Param("state_timeout_s", 0.5, "no state for this long (wall s): report it stale", range=AT_LEAST_0),
    Param("marker_rate_hz", 20.0, "rate of footholds/markers, Hz (0 = off)", range=AT_LEAST_0),
    Param("state_queue_depth", 40, "states queued per topic (reliable, keep last; 40 = 100 ms at 400 Hz): a stall "
                                   "of the process shorter than that loses no state (its backlog is answered in a "
                                   "few ms); a longer one answers the newest states instead of the whole backlog", range=AT_LEAST_1),
    Param("diagnostics_period_s", 1.0, "period of the latency report on /diagnostics and the log, s", range=PERIOD_S),
    EXECUTOR_PARAM,
)

SHIPPED_MODEL = "config/models/{robot}_footholds.slfn"  # per robot (its robot.yaml's name)


class StateHalves:
    """Pairs the two messages of one state, ``odom`` and ``gait_state``, by their stamp.

    Each topic arrives in order but the two are not synchronised: either half may come first, and
    the other half of a state may come after halves of later states. Every state whose two halves
    both arrive is returned exactly once; since each topic is in order, states complete in stamp
    order, so a half older than a completed state can no longer complete and is dropped. At most
    ``keep`` unpaired halves per topic are kept (a half whose partner never comes).
    """

    def __init__(self, keep: int = 8) -> None:
        self.keep = keep
        self._odom: dict[tuple[int, int], Any] = {}
        self._gait: dict[tuple[int, int], Any] = {}
        self.dropped = 0  # halves that never found their partner

    def add_odom(self, msg: Any) -> tuple[Any, Any] | None:
        """(odom, gait) when ``msg`` completes a state, else None."""
        return self.add_odom_half(_stamp_of(msg), msg)

    def add_gait(self, msg: Any) -> tuple[Any, Any] | None:
        """(odom, gait) when ``msg`` completes a state, else None."""
        return self.add_gait_half(_stamp_of(msg), msg)

    def add_odom_half(self, stamp: tuple[int, int], half: Any) -> tuple[Any, Any] | None:
        """:meth:`add_odom` for any object standing for an odom half (the policy node keeps the fields
        it read, :class:`~elm_footstep.messages.StateFieldReader`) with its stamp (sec, nanosec)."""
        other = self._add(stamp, half, self._gait, self._odom)
        return None if other is None else (half, other)

    def add_gait_half(self, stamp: tuple[int, int], half: Any) -> tuple[Any, Any] | None:
        """:meth:`add_gait` for any object standing for a gait half, with its stamp (sec, nanosec)."""
        other = self._add(stamp, half, self._odom, self._gait)
        return None if other is None else (other, half)

    def clear(self) -> None:
        self.dropped += len(self._odom) + len(self._gait)
        self._odom.clear()
        self._gait.clear()

    def _add(self, stamp: tuple[int, int], msg: Any, others: dict, mine: dict) -> Any:
        other = others.pop(stamp, None)
        if other is None:
            mine[stamp] = msg
            while len(mine) > self.keep:
                del mine[next(iter(mine))]
                self.dropped += 1
            return None
        for d in (others, mine):
            if d:
                old = [k for k in d if k < stamp]
                for k in old:
                    del d[k]
                self.dropped += len(old)
        return other


def _stamp_of(msg: Any) -> tuple[int, int]:
    return msg.header.stamp.sec, msg.header.stamp.nanosec


class StateAnswerer:
    """What the policy node does with every state, without ROS: :meth:`answer` gives the serialised
    footholds of ``policy`` for the fields of a state's two halves (``odom``, ``gait``, as
    :class:`~elm_footstep.messages.StateFieldReader` reads them), stamped exactly as the state
    (:class:`~elm_footstep.messages.FootholdsPayload`). One FootholdState, one (4, 2) array
    (:attr:`xy`, the last footholds) and one payload, refilled for each state."""

    def __init__(self, policy: Any, frame: Any = None) -> None:
        """``frame``: the robot the states come from (:func:`elm_footstep.features.robot_frame`; default
        StarlETH)."""
        import numpy as np

        from elm_footstep import messages as M
        from elm_footstep.features import StateError, robot_frame, state_from_fields
        from sim_bridge.footholds import FootholdState

        self.policy = policy
        self.frame = frame if frame is not None else robot_frame()
        self.state = FootholdState()
        self.xy = np.zeros((4, 2))
        self._payload = M.FootholdsPayload()
        self._state_from_fields, self._error, self._all_finite = state_from_fields, StateError, np.isfinite

    def answer(self, time_s: float, odom: tuple, gait: tuple, command: Sequence[float]) -> tuple[bytes, Any]:
        """(footholds payload, the FootholdState) for the state stamped ``time_s`` (its stamp in seconds)
        with ``command`` (v_x, v_y, omega_z). StateError for a state that gives no foothold (NaN/inf,
        wrong sizes, a non-finite answer); ValueError for a stamp no message carries."""
        sec, nsec, pose, twist = odom
        st = self._state_from_fields(time_s, pose[:3], (pose[6], pose[3], pose[4], pose[5]), twist[:3], twist[3:],
                                     gait[2], gait[3], gait[4], command, self.state, tick_floats=True,
                                     frame=self.frame)
        try:
            xy = self.policy.footholds(st, out=self.xy)
        finally:
            st.clear_tick_floats()
        if not math.isfinite(xy.sum()) and not self._all_finite(xy).all():  # the sum: 1 us, not 7
            raise self._error("the policy produced a non-finite foothold")
        return self._payload.payload_stamped(xy, sec, nsec), st


def shipped_model(robot: str = "starleth") -> Path | None:
    """The model shipped with the package for ``robot`` (a shipped robot's name; installed share/ or the
    source tree), if any."""
    from sim_bridge.share import share_file

    return share_file(SHIPPED_MODEL.format(robot=robot))


def _robot_name(param: str) -> str:
    """The robot.yaml name of the ``robot`` parameter ('' = StarlETH); StartupError if it names none."""
    from sim_bridge.robots import RobotSpecError, load_robot_spec

    try:
        return load_robot_spec(param.strip() or None).name
    except (RobotSpecError, OSError) as exc:
        raise StartupError(f"parameter 'robot': {exc}") from None


def resolve_robot(param: str, policy: Any) -> Any:
    """The :class:`~elm_footstep.features.RobotFrame` of the ``robot`` parameter (empty: the model's robot,
    else StarlETH); StartupError for a robot folder that cannot be read or one that is not the model's."""
    from elm_footstep.features import robot_frame
    from sim_bridge.robots import RobotSpecError, load_robot_spec

    from elm_footstep.policies import trained_robot

    trained_on = trained_robot(policy)
    try:
        spec = load_robot_spec(param.strip() or trained_on or None)
        frame = robot_frame(spec)
        model_spec = load_robot_spec(trained_on) if trained_on else None
    except (RobotSpecError, OSError) as exc:
        raise StartupError(f"parameter 'robot': {exc}") from None
    if model_spec is not None and model_spec.folder != spec.folder:
        raise StartupError(f"parameter 'robot': {param!r}, but the model was trained on {trained_on!r} (its card)")
    return frame


def resolve_policy(spec: str, robot: str = "") -> tuple[Any, str]:
    """(policy, description) for the ``model`` parameter: the policy ``make_policy`` names by ``spec``
    (every name of ``elm-footstep evaluate --policy``, or a model file), the shipped model of ``robot``
    (the ``robot`` parameter; '' = StarlETH) for an empty one. StartupError naming the parameter for a
    name or a file that gives no policy."""
    from sim_bridge.footholds import InvertedPendulumPolicy

    from elm_footstep.opelm import ModelFileError
    from elm_footstep.policies import learned_policy, make_policy, shipped_policy_name
    from elm_footstep.policy import SLFNFootholdPolicy

    name = spec.strip()
    shipped = None
    if not name:
        shipped = shipped_model(_robot_name(robot))
        if shipped is None:
            return InvertedPendulumPolicy(), "the inverted-pendulum rule (no model ships for this robot)"
    try:
        if shipped is not None:
            name = shipped_policy_name(shipped)
        policy = make_policy(name)
    except ModelFileError as exc:
        raise StartupError(f"parameter 'model': cannot load the foothold model: {exc}") from None
    except ValueError as exc:
        raise StartupError(f"parameter 'model': {exc}") from None
    except OSError as exc:  # a name the file system refuses to look up (too long, ...)
        raise StartupError(f"parameter 'model': {name!r}: {exc.strerror or exc}") from None
    learned = learned_policy(policy)
    gain = learned.correction_gain if learned is not None else 1.0
    gained = f", its corrections x{gain:g} (its card's correction_gain)" if gain != 1.0 else ""
    if shipped is not None:
        gate = " and its card's quiet rule while undisturbed" if ":gated-stance:" in name else ""
        return policy, f"SLFN model {shipped} with the velocity trim{gate}{gained} ({name})"
    if isinstance(policy, SLFNFootholdPolicy):
        return policy, f"SLFN model {name}{gained}"
    if name.lower() == "ip":
        return policy, "the inverted-pendulum rule"
    return policy, f"{name} ({type(policy).__name__}){gained}"


SPEC = NodeSpec(
    name="policy",
    executable="policy",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.policy_node:PolicyNode",  # imported when the node is built: --help needs no rclpy
    notes="Example: policy --ros-args -p model:=config/models/starleth_footholds.slfn",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(SPEC, argv)


if __name__ == "__main__":
    raise SystemExit(main())
