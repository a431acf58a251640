"""What the demo makes of its bag: arrays, plots, the video (all from the recorded messages only).

Reading the run back from the bag, not from the simulator, shows what any user of the bag gets:
the footholds the policy node sent, and the IP rule's footholds recomputed from the very same
recorded states through the one feature map (``elm_footstep.features``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

PUSH_COLOUR, BALL_COLOUR = "tab:red", "tab:blue"


def _t(stamp: Any) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def analyse_bag(bag_dir: Path, sent: dict) -> dict[str, Any]:
    from sim_bridge.footholds import InvertedPendulumPolicy
    from sim_bridge.robots import load_robot_spec

    from .bags import BagReader, UnknownMessageTypeError, message_class
    from .bags.metadata import bag_robot
    from .features import StateError, robot_frame, state_from_messages

    def installed(type_name: str) -> bool:
        try:
            message_class(type_name)
        except UnknownMessageTypeError:  # /tf on pip-only installs (no tf2_msgs): not analysed here
            return False
        return True

    odom, gait, foot, joints, ball, cmd_recv, odom_recv = {}, {}, [], [], [], [], []
    latency = float("nan")
    reader = BagReader(bag_dir)
    robot = bag_robot(reader)  # the record node's robot parameter
    joint_names = load_robot_spec(robot).joint_names
    frame = robot_frame(robot)
    count = sum(info.message_count for info in reader.topics.values())
    for topic, _type, recv_ns, msg in reader.messages([t for t, i in reader.topics.items() if installed(i.type)]):
        if topic == "/odom":
            t = _t(msg.header.stamp)
            odom[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg
            odom_recv.append((recv_ns * 1e-9, t))
        elif topic == "/gait_state":
            gait[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg
        elif topic == "/footholds":
            foot.append(msg)
        elif topic == "/joint_states":
            joints.append((_t(msg.header.stamp), [msg.position[msg.name.index(n)] for n in joint_names]))
        elif topic == "/ball/pose":
            p = msg.pose.position
            ball.append((_t(msg.header.stamp), (p.x, p.y, p.z)))
        elif topic == "/cmd_vel":
            cmd_recv.append((recv_ns * 1e-9, msg.linear.x, msg.linear.y, msg.angular.z))
        elif topic == "/diagnostics":
            for st in msg.status:
                if st.name == "policy":
                    vals = {kv.key: kv.value for kv in st.values}
                    try:
                        latency = float(vals.get("latency_us_p50", "nan"))
                    except ValueError:
                        pass
    if not odom:
        raise RuntimeError(f"the bag {bag_dir} has no /odom messages")
    keys = sorted(odom)
    t = np.array([k[0] + 1e-9 * k[1] for k in keys])
    pos = np.array([[odom[k].pose.pose.position.x, odom[k].pose.pose.position.y, odom[k].pose.pose.position.z]
                    for k in keys])
    quat = np.array([[odom[k].pose.pose.orientation.w, odom[k].pose.pose.orientation.x,
                      odom[k].pose.pose.orientation.y, odom[k].pose.pose.orientation.z] for k in keys])
    vb = np.array([[odom[k].twist.twist.linear.x, odom[k].twist.twist.linear.y, odom[k].twist.twist.angular.z]
                   for k in keys])
    roll = np.array([math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] ** 2 + q[2] ** 2)) for q in quat])
    # the recorder's receive clock -> simulated time, to place the (unstamped) cmd_vel messages
    rec = np.array(sorted(odom_recv))
    cmd = np.array(cmd_recv) if cmd_recv else np.zeros((0, 4))
    cmd_t = np.interp(cmd[:, 0], rec[:, 0], rec[:, 1]) if len(cmd) else np.zeros(0)

    def command_at(ts: float) -> tuple[float, float, float]:
        i = np.searchsorted(cmd_t, ts, side="right") - 1
        return (0.0, 0.0, 0.0) if i < 0 else (float(cmd[i, 1]), float(cmd[i, 2]), float(cmd[i, 3]))

    ip = InvertedPendulumPolicy()
    ft, fpol, fip, fswing = [], [], [], []
    for m in foot:
        key = (m.header.stamp.sec, m.header.stamp.nanosec)
        if key not in odom or key not in gait:
            continue
        ts = _t(m.header.stamp)
        try:
            st = state_from_messages(odom[key], gait[key], command_at(ts), frame=frame)
        except StateError:
            continue
        ft.append(ts)
        fpol.append([[p.position.x, p.position.y] for p in m.poses])
        fip.append([ip.foothold(st, leg) for leg in range(4)])
        fswing.append(list(gait[key].position))
    d = np.diff(pos[:, :2], axis=0)
    step = np.hypot(d[:, 0], d[:, 1])
    # a fall resets the robot to the standing pose at the origin: that jump is not walked distance
    # (0.05 m between two 400 Hz states would be 20 m/s)
    walked = step[step < 0.05]
    t0 = sent.get("t0") or float(t[0])
    return {
        "t": t - t0, "pos": pos, "quat": quat, "vb": vb, "roll": roll,
        "cmd_t": cmd_t - t0, "cmd": cmd[:, 1:] if len(cmd) else np.zeros((0, 3)),
        "foot_t": np.array(ft) - t0, "foot_policy": np.array(fpol), "foot_ip": np.array(fip),
        "foot_swing": np.array(fswing),
        "joints_t": np.array([j[0] for j in joints]) - t0, "joints": np.array([j[1] for j in joints]),
        "ball_t": np.array([b[0] for b in ball]) - t0, "ball": np.array([b[1] for b in ball]),
        "events": [(e[0] - t0, e[1], e[2]) for e in sent.get("events", [])],
        "distance_m": float(walked.sum()),
        "duration_s": float(t[-1] - t[0]),
        "policy_latency_us_p50": latency,
        "messages": count,
        "robot": robot,
    }


def _mark_events(ax, events) -> None:
    for t, kind, _ in events:
        ax.axvline(t, color=PUSH_COLOUR if kind == "push" else BALL_COLOUR, lw=0.8, ls="--", alpha=0.8)


def write_plots(data: dict, out: Path, script: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim_bridge.robots import load_robot_spec

    legs = load_robot_spec(data.get("robot")).legs
    paths = []
    t = data["t"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), dpi=110, sharex=True)
    for ax, y, ci, label in ((axes[0], data["vb"][:, 0], 0, "$v_x$ (base) [m/s]"),
                             (axes[1], data["vb"][:, 1], 1, "$v_y$ (base) [m/s]"),
                             (axes[2], data["vb"][:, 2], 2, r"$\omega_z$ [rad/s]")):
        ax.plot(t, y, lw=0.8, label="measured (odom)")
        if len(data["cmd"]):
            ax.step(data["cmd_t"], data["cmd"][:, ci], where="post", color="k", lw=1.2, label="cmd_vel")
        _mark_events(ax, data["events"])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[0].set_title("Velocity tracking (dashed: pushes red, ball blue)")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(out / "velocity_tracking.png")
    fig.savefig(paths[-1])
    plt.close(fig)

    if len(data["foot_t"]):
        fig, axes = plt.subplots(4, 2, figsize=(10, 8), dpi=110, sharex=True)
        ft, pol, ipf, sw = data["foot_t"], data["foot_policy"], data["foot_ip"], data["foot_swing"]
        for leg in range(4):
            for c, comp in enumerate(("x", "y")):
                ax = axes[leg, c]
                mask = sw[:, leg] > 0
                ax.plot(ft, np.where(mask, pol[:, leg, c], np.nan), lw=1.0, label="policy node")
                ax.plot(ft, np.where(mask, ipf[:, leg, c], np.nan), lw=1.0, ls="--", label="IP rule, same states")
                _mark_events(ax, data["events"])
                ax.set_ylabel(f"{legs[leg]} {comp} [m]")
                ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, loc="upper left")
        fig.suptitle("Footholds relative to the hip (heading frame) during swing")
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        fig.tight_layout()
        paths.append(out / "footholds.png")
        fig.savefig(paths[-1])
        plt.close(fig)

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110)
    pos = data["pos"]
    ax0.plot(pos[:, 0], pos[:, 1], lw=1.2, label="base")
    for te, kind, value in data["events"]:
        i = min(np.searchsorted(t, te), len(t) - 1)
        if kind == "push":
            yaw = 2 * math.atan2(data["quat"][i, 3], data["quat"][i, 0])
            ix, iy = value
            wx, wy = math.cos(yaw) * ix - math.sin(yaw) * iy, math.sin(yaw) * ix + math.cos(yaw) * iy
            ax0.annotate("", xy=(pos[i, 0] + 0.02 * wx, pos[i, 1] + 0.02 * wy), xytext=(pos[i, 0], pos[i, 1]),
                         arrowprops=dict(arrowstyle="->", color=PUSH_COLOUR, lw=1.5))
    if len(data["ball"]):
        ax0.plot(data["ball"][:, 0], data["ball"][:, 1], ".", ms=2, color=BALL_COLOUR, label="ball")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel("x [m]")
    ax0.set_ylabel("y [m]")
    ax0.legend(fontsize=8)
    ax0.set_title("Top view: pushes (arrows, 2 cm per N s) and the ball")
    ax1.plot(t, data["vb"][:, 1], lw=0.8, label="$v_y$ [m/s]")
    ax1.plot(t, data["roll"], lw=0.8, label="roll [rad]")
    _mark_events(ax1, data["events"])
    ax1.set_xlabel("time [s]")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax1.set_title("Response to the disturbances")
    fig.tight_layout()
    paths.append(out / "disturbances.png")
    fig.savefig(paths[-1])
    plt.close(fig)
    return paths


def qpos_frames(data: dict, fps: int):
    """(model, list of qpos) at ``fps`` from the recorded odom, joint states and ball pose."""
    from sim_bridge.robot import Robot, load_model

    model = load_model(with_ball=True, robot=data.get("robot"))
    robot = Robot(model, spec=data.get("robot"))
    t = data["t"]
    frames_t = np.arange(max(t[0], 0.0), t[-1], 1.0 / fps)
    qpos = []
    base = np.array(model.key_qpos[0]) if model.nkey else np.zeros(model.nq)
    for ft in frames_t:
        q = base.copy()
        i = min(np.searchsorted(t, ft), len(t) - 1)
        q[robot.root_qpos:robot.root_qpos + 3] = data["pos"][i]
        q[robot.root_qpos + 3:robot.root_qpos + 7] = data["quat"][i]
        if len(data["joints_t"]):
            j = min(np.searchsorted(data["joints_t"], ft), len(data["joints_t"]) - 1)
            q[robot.joint_qpos] = data["joints"][j]
        if robot.has_ball:
            q[robot.ball_qpos:robot.ball_qpos + 3] = (0.0, 0.0, 30.0)
            q[robot.ball_qpos + 3:robot.ball_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
            if len(data["ball_t"]) and data["ball_t"][0] <= ft <= data["ball_t"][-1]:
                b = min(np.searchsorted(data["ball_t"], ft), len(data["ball_t"]) - 1)
                q[robot.ball_qpos:robot.ball_qpos + 3] = data["ball"][b]
        qpos.append(q)
    return model, qpos


def render_video(data: dict, out: Path, fps: int) -> tuple[Path | None, str | None]:
    from .video import contact_sheet, render_frames, write_mp4

    model, qpos = qpos_frames(data, fps)
    frames, why = render_frames(model, qpos)
    if not frames:
        return None, why
    contact_sheet(frames, out / "contact_sheet.png")
    return write_mp4(frames, out / "demo.mp4", fps), None


def view(data: dict, fps: int = 50) -> None:
    """Replay the recorded run in the MuJoCo viewer (needs a display)."""
    import time

    import mujoco
    import mujoco.viewer

    model, qpos = qpos_frames(data, fps)
    d = mujoco.MjData(model)
    with mujoco.viewer.launch_passive(model, d) as v:
        for q in qpos:
            if not v.is_running():
                break
            d.qpos[:] = q
            mujoco.mj_forward(model, d)
            v.sync()
            time.sleep(1.0 / fps)
