"""Render a disturbed rollout of the simulated robot (``--robot``, default StarlETH): a push on the torso and
a thrown ball (StarlETH's 4 kg; Go1's 2 kg)
(the paper's Fig. 4 test: v_x = 0.4 m/s, omega_z = 0.25 rad/s, ball at 6 m/s), offscreen to an MP4
and a PNG contact sheet, plus plots of velocity tracking and footholds.

Offscreen rendering needs an OpenGL backend (``MUJOCO_GL=egl`` with Debian's libegl1 +
libgl1-mesa-dri, or ``MUJOCO_GL=osmesa`` with libosmesa6); without one the command says so and still
writes the plots.
"""
from __future__ import annotations

import argparse
import math


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/render", help="output directory (default out/render)")
    from elm_footstep.policies import help_text

    parser.add_argument("--policy", default="ip", help=help_text() + " (default 'ip')")
    parser.add_argument("--vx", type=float, default=0.4, help="commanded v_x, m/s (default 0.4)")
    parser.add_argument("--wz", type=float, default=0.25, help="commanded omega_z, rad/s (default 0.25)")
    parser.add_argument("--push", type=float, nargs=2, default=(10.0, 10.0), metavar=("IX", "IY"),
                        help="impulse on the torso at --push-time, kg m/s, heading frame (default 10 10)")
    parser.add_argument("--push-time", type=float, default=2.5, help="s (default 2.5)")
    parser.add_argument("--ball-time", type=float, default=4.5, help="when the ball is thrown, s (default 4.5)")
    parser.add_argument("--ball-direction", type=float, default=90.0,
                        help="where the ball comes from, degrees in the heading frame (90 = left; default)")
    parser.add_argument("--duration", type=float, default=7.0, help="total simulated seconds (default 7)")
    parser.add_argument("--fps", type=int, default=40, help="video frame rate (default 40)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--json", help="write a few figures of the rollout to this JSON file")
    from elm_footstep.robot_option import add_robot_argument

    add_robot_argument(parser)


def _plots(log: dict, out, push_time: float, ball_time: float, failure_time: float | None,
           legs: tuple[str, ...]) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from sim_bridge.controller import SUPPORT, SWING

    t = log["time_s"]
    vb, wb, cmd = log["base_linear_velocity_body"], log["base_angular_velocity_body"], log["command"]
    paths = []
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), dpi=110, sharex=True)
    for ax, y, c, label in ((axes[0], vb[:, 0], cmd[:, 0], "$v_x$ body [m/s]"),
                            (axes[1], vb[:, 1], cmd[:, 1], "$v_y$ body [m/s]"),
                            (axes[2], wb[:, 2], cmd[:, 2], r"$\omega_z$ [rad/s]")):
        ax.plot(t, y, lw=0.9, label="measured")
        ax.plot(t, c, "k--", lw=1.0, label="command")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        for tt, name, col in ((push_time, "push", "tab:red"), (ball_time, "ball", "tab:orange")):
            ax.axvline(tt, color=col, lw=0.8, alpha=0.8)
        if failure_time is not None:
            ax.axvline(failure_time, color="k", lw=1.5)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("velocity tracking (red: push, orange: ball thrown)")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(out / "velocity_tracking.png")
    fig.savefig(paths[-1])
    plt.close(fig)

    # footholds: top view of the torso path and every touchdown (swing -> support)
    feet, mode, base = log["foot_positions"], log["leg_mode"], log["base_position"]
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    ax.plot(base[:, 0], base[:, 1], "k-", lw=1.0, label="torso")
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for leg in range(4):
        td = np.nonzero((mode[1:, leg] == SUPPORT) & (mode[:-1, leg] != SUPPORT))[0] + 1
        ax.plot(feet[td, leg, 0], feet[td, leg, 1], "o", ms=4, color=colors[leg], label=f"{legs[leg]} touchdowns")
        sw = mode[:, leg] == SWING
        ax.plot(np.where(sw, feet[:, leg, 0], np.nan), np.where(sw, feet[:, leg, 1], np.nan), "-", lw=0.5,
                color=colors[leg], alpha=0.5)
    for tt, name, col in ((push_time, "push", "tab:red"), (ball_time, "ball", "tab:orange")):
        i = int(np.searchsorted(t, tt))
        if i < len(t):
            ax.plot(base[i, 0], base[i, 1], "*", ms=14, color=col, label=name)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("footholds (touchdown positions) and torso path, world frame")
    fig.tight_layout()
    paths.append(out / "footholds.png")
    fig.savefig(paths[-1])
    plt.close(fig)
    return paths


def run(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    os.environ.setdefault("MUJOCO_GL", "egl")
    import numpy as np

    from elm_footstep.policies import make_policy
    from elm_footstep.report import write_json
    from sim_bridge import BallThrow, Case, Impulse, Simulation

    from elm_footstep.robot_option import robot_sim_config

    try:
        config = robot_sim_config(args.robot)
    except ValueError as exc:  # RobotSpecError
        raise SystemExit(f"render: --robot: {exc}") from None
    try:
        policy = make_policy(args.policy)  # before anything is written
    except ValueError as exc:  # ModelFileError included
        raise SystemExit(f"render: --policy: {exc}") from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ctrl_dt = 0.0025
    every = max(1, int(round(1.0 / (args.fps * ctrl_dt))))
    fps = 1.0 / (every * ctrl_dt)
    sim = Simulation(config, policy=policy, with_ball=True)
    title, ball_kg = sim.robot.spec.title, float(sim.model.body_mass[sim.robot.ball_body])
    ball = BallThrow(time_s=args.ball_time, direction_rad=math.radians(args.ball_direction))
    case = Case(command=(args.vx, 0.0, args.wz), impulse=Impulse(args.push[0], args.push[1], args.push_time),
                ball=ball, warmup_s=args.push_time, duration_s=args.duration - args.push_time)
    res = sim.run(case, log_every_ticks=every)
    log = res.log
    status = f"failed ({res.failure_reason} at {res.failure_time_s:.2f} s)" if res.failed else "survived"
    print(f"rollout: {status}, cost {res.cost:.1f}, {len(log['time_s'])} frames at {fps:.0f} fps")
    written = _plots(log, out, args.push_time, args.ball_time, res.failure_time_s, sim.robot.legs)

    from elm_footstep.video import render_frames, write_mp4

    video_ok = False
    frames, why = render_frames(sim.model, log["qpos"], width=args.width, height=args.height)
    if why is not None:
        print(f"{why}; the plots were written.")
    if frames:
        write_mp4(frames, out / "rollout.mp4", fps=fps)
        written.append(out / "rollout.mp4")
        # contact sheet: 12 frames, 3 x 4
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        idx = np.linspace(0, len(frames) - 1, 12).astype(int)
        fig, axes = plt.subplots(3, 4, figsize=(12, 7.2), dpi=100)
        for ax, i in zip(axes.ravel(), idx):
            ax.imshow(frames[i])
            ax.set_title(f"t = {log['time_s'][i]:.2f} s", fontsize=9)
            ax.axis("off")
        fig.suptitle(f"{title}, {args.policy} footholds: push {tuple(args.push)} kg m/s at {args.push_time} s, "
                     f"{ball_kg:g} kg ball at {args.ball_time} s -- {status}", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "contact_sheet.png")
        plt.close(fig)
        written.append(out / "contact_sheet.png")
        video_ok = True
    for p in written:
        print(f"wrote {p}")
    write_json(args.json, {"failed": res.failed, "failure_reason": res.failure_reason, "cost": res.cost,
                           "frames": len(log["time_s"]), "video": video_ok})
    return 0
