"""The paper's Fig. 3 and Fig. 2 for a finished campaign (``elm-footstep figures``; ``train`` writes them too).

**Fig. 3** (``fig3_training_data.png``): the campaign's tuples (swing-leg states in the costed window
of up to ``max_bags`` bags, evenly chosen, sparsified with the preset's threshold as the trainer
does; right legs mirrored onto the left, :mod:`elm_footstep.trainer.dataset`) projected on the torso's
lateral velocity v_y (body frame) and the optimised foothold's y (heading frame, relative to the hip),
coloured by the torso's yaw rate; the IP rule's line and the learned map's curves for several yaw
rates. The lines sweep v_y with every other feature at its median over the tuples; a curve's yaw
rate sets both the torso's yaw rate and the commanded one (in steady walking they agree). A line is
the policy's foothold for the left fore leg on the state those features describe
(:func:`elm_footstep.features.state_from_messages`: hip positions and velocities follow from the torso's).

**Fig. 2** (``fig2_push_footholds.png`` and, with an OpenGL backend, ``fig2_push_frames.png``): one
case of the campaign (by default the one whose optimisation gained most: a rescued base failure
first, else the largest relative cost reduction) re-run under the base policy and under its
optimised corrections: a top view of the torso path and the touchdowns of both, the lateral
velocity over time, and a strip of rendered frames after the push (rows: base policy, optimised).
Without an OpenGL backend the strip is skipped with a message (``MUJOCO_GL=egl`` or ``osmesa``,
:mod:`elm_footstep.video`); the top view is always written.
"""
from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Sequence

import numpy as np

logger = logging.getLogger(__name__)

FIG3 = "fig3_training_data.png"
FIG2_TOP = "fig2_push_footholds.png"
FIG2_FRAMES = "fig2_push_frames.png"
#: Yaw rates (rad/s) of the learned map's curves in Fig. 3.
CURVE_YAW_RATES_RADPS: tuple[float, ...] = (-0.3, 0.0, 0.3)
#: Seconds after the push of the frames in Fig. 2's strip.
FRAME_TIMES_S: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.9, 1.3)


@dataclass
class FiguresWritten:
    """What :func:`write_campaign_figures` wrote, and why anything was left out."""

    paths: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    case_index: int | None = None
    #: Fig. 2's rollouts: eq. (9) cost of each (the optimised one is the campaign's result cost)
    rollout_costs: dict[str, float] = field(default_factory=dict)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def load_campaign(campaign_dir: str | os.PathLike[str]) -> tuple[Any, int]:
    """(preset, seed) of a campaign directory, from its manifest."""
    from elm_footstep.trainer.campaign import MANIFEST
    from elm_footstep.trainer.presets import TrainerPreset

    path = Path(campaign_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
        values = dict(manifest["preset"])
        return TrainerPreset.from_mapping(values.pop("name", "custom"), values), int(manifest["seed"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a readable campaign manifest ({exc})") from None


# ------------------------------------------------------------------ Fig. 3
def state_of_features(x: Sequence[float], robot: str | None = None):
    """A :class:`~sim_bridge.footholds.FootholdState` of ``robot`` (default StarlETH) whose first leg's
    features are ``x`` (FEATURE_NAMES order; yaw 0, at the origin, every leg at swing phase ``x[11]``), built by the policy node's feature map from messages."""
    from elm_footstep.features import robot_frame, state_from_messages

    vx, vy, vz, wx, wy, wz, h, roll, pitch, cvx, cwz, swing = (float(v) for v in x)
    cr, sr, cp, sp = math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    quat = SimpleNamespace(w=cr * cp, x=sr * cp, y=cr * sp, z=-sr * sp)  # ZYX with yaw 0
    vec = SimpleNamespace
    odom = vec(header=vec(stamp=vec(sec=0, nanosec=0)),
               pose=vec(pose=vec(position=vec(x=0.0, y=0.0, z=h), orientation=quat)),
               twist=vec(twist=vec(linear=vec(x=vx, y=vy, z=vz), angular=vec(x=wx, y=wy, z=wz))))
    frame = robot_frame(robot)
    gait = vec(name=frame.legs, position=[swing] * 4, velocity=[0.0] * 4)  # (a leg's features: its own phase)
    return state_from_messages(odom, gait, (cvx, 0.0, cwz), frame=frame)


def campaign_tuples(campaign_dir: Path, threshold: float, max_bags: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """(X, a): the swing-leg tuples of up to ``max_bags`` of the campaign's bags (evenly chosen), sparsified."""
    from elm_footstep.trainer.campaign import BAGS_DIR
    from elm_footstep.trainer.dataset import bag_tuples, sparsify

    bags = sorted(p for p in (campaign_dir / BAGS_DIR).iterdir() if p.is_dir() and p.name.startswith("case_"))
    if len(bags) > max_bags:
        bags = [bags[i] for i in np.linspace(0, len(bags) - 1, max_bags).round().astype(int)]
    xs, acts = [], []
    for b in bags:
        try:
            t = bag_tuples(b, strict=False)
        except Exception as exc:  # noqa: BLE001 - a figure skips what it cannot read
            logger.warning("figures: bag %s skipped: %s", b, exc)
            continue
        xs.append(t.X)
        acts.append(t.a)
    if not xs or not sum(len(x) for x in xs):
        raise ValueError(f"{campaign_dir} holds no readable tuples")
    X, a = np.vstack(xs), np.vstack(acts)
    keep = sparsify(X, threshold)
    return X[keep], a[keep]


def map_curves(policy: Any, X: np.ndarray, vy_mps: np.ndarray, yaw_rate_radps: float,
               robot: str | None = None) -> np.ndarray:
    """The foothold y of ``policy`` (the left fore leg) along ``vy_mps`` with the other features at their
    medians over ``X`` and the torso's and commanded yaw rates at ``yaw_rate_radps``."""
    from sim_bridge.footholds import FEATURE_NAMES

    x = np.median(X, axis=0)
    x[FEATURE_NAMES.index("base_wz_body_radps")] = yaw_rate_radps
    x[FEATURE_NAMES.index("command_wz_radps")] = yaw_rate_radps
    i_vy = FEATURE_NAMES.index("base_vy_body_mps")
    out = np.empty(len(vy_mps))
    state = state_of_features(x, robot)
    leg = next(i for i in state.fore_legs if i not in state.right_legs)  # the left fore leg
    for k, vy in enumerate(vy_mps):
        x[i_vy] = vy
        out[k] = policy.foothold(state_of_features(x, robot), leg)[1]
    return out


def fig3(X: np.ndarray, a: np.ndarray, model_path: Path | None, out_path: Path, title: str,
         robot: str | None = None) -> Path:
    """Fig. 3: the tuples on (v_y, foothold y), the IP rule's line and the learned map's curves."""
    from sim_bridge import InvertedPendulumPolicy
    from sim_bridge.footholds import FEATURE_NAMES

    plt = _pyplot()
    vy, fy = X[:, FEATURE_NAMES.index("base_vy_body_mps")], a[:, 1]
    wz = X[:, FEATURE_NAMES.index("base_wz_body_radps")]
    lo, hi = np.percentile(vy, [1, 99]) if len(vy) > 1 else (vy.min() - 0.1, vy.max() + 0.1)
    sweep = np.linspace(lo, hi, 41)
    lim = max(abs(CURVE_YAW_RATES_RADPS[0]), abs(CURVE_YAW_RATES_RADPS[-1]))
    cmap, norm = plt.get_cmap("turbo"), plt.Normalize(-lim, lim)
    fig, ax = plt.subplots(figsize=(7.5, 5.5), dpi=110)
    rng = np.random.default_rng(0)
    show = rng.permutation(len(vy))[:20000]
    sc = ax.scatter(vy[show], fy[show], c=wz[show], cmap=cmap, norm=norm, s=6, alpha=0.7, lw=0,
                    label=f"training tuples ({len(vy)})")
    ax.plot(sweep, map_curves(InvertedPendulumPolicy(), X, sweep, 0.0, robot), "k--", lw=2.0,
            label=r"IP rule ($\omega_z$ = 0)")
    if model_path is not None:
        from elm_footstep.policies import load_policy

        learned = load_policy(model_path)
        for w in CURVE_YAW_RATES_RADPS:
            ax.plot(sweep, map_curves(learned, X, sweep, w, robot), "-", lw=2.2, color=cmap(norm(w)),
                    path_effects=_outline(), label=rf"learned map, $\omega_z$ = {w:+.1f} rad/s")
    fig.colorbar(sc, ax=ax, label=r"torso yaw rate $\omega_z$ [rad/s]")
    ax.set_xlabel(r"torso lateral velocity $v_y$ (body frame) [m/s]")
    ax.set_ylabel("foothold y (heading frame, from the hip, left legs) [m]")
    ax.set_xlim(lo, hi)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out_path)
    plt.close(fig)
    return out_path


def _outline():
    import matplotlib.patheffects as pe

    return [pe.Stroke(linewidth=3.4, foreground="k"), pe.Normal()]


# ------------------------------------------------------------------ Fig. 2
def pick_case(campaign_dir: Path) -> int:
    """The case whose optimisation gained most: a rescued base failure first (the largest cost reduction
    among those), else the largest relative cost reduction with a non-zero correction."""
    from elm_footstep.trainer.campaign import finished_cases

    done = finished_cases(campaign_dir)
    if not done:
        raise ValueError(f"{campaign_dir} has no finished case")

    def score(r: Any) -> tuple[int, int, float]:
        gain = (r.ip_cost - r.cost) / r.ip_cost if r.ip_cost > 0 else 0.0
        return int(r.ip_failed and not r.failed), int(bool(np.any(r.corrections))), gain
    return max(done.values(), key=score).index


def _touchdowns(log: dict, leg: int) -> np.ndarray:
    from sim_bridge.controller import SUPPORT

    mode = log["leg_mode"]
    return np.nonzero((mode[1:, leg] == SUPPORT) & (mode[:-1, leg] != SUPPORT))[0] + 1


def fig2_top(logs: dict[str, dict], results: dict[str, Any], t_push: float, out_path: Path, title: str,
             legs: Sequence[str]) -> Path:
    """Fig. 2, top view: torso paths and touchdowns of both rollouts from the push on; v_y over time
    (``legs``: the robot's leg names, the touchdowns' labels)."""
    plt = _pyplot()
    fig, (ax, axv) = plt.subplots(1, 2, figsize=(12, 5.2), dpi=110, gridspec_kw={"width_ratios": [1.4, 1]})
    styles = {"base policy": ("tab:blue", "o"), "optimised": ("tab:red", "s")}
    for name, log in logs.items():
        col, marker = styles[name]
        t, base = log["time_s"], log["base_position"]
        after = t >= t_push - 0.5
        res = results[name]
        status = f"fell ({res.failure_reason}) at {res.failure_time_s:.2f} s" if res.failed else "stayed up"
        ax.plot(base[after, 0], base[after, 1], "-", color=col, lw=1.4, label=f"{name}: torso ({status}, "
                f"cost {res.cost:.0f})")
        for leg in range(4):
            td = _touchdowns(log, leg)
            td = td[t[td] >= t_push]
            ax.plot(log["foot_positions"][td, leg, 0], log["foot_positions"][td, leg, 1], marker, ms=5,
                    mfc="none" if name == "base policy" else col, color=col, alpha=0.85,
                    label=f"{name}: touchdowns" if leg == 0 else None)
            for k in td[:3]:
                ax.annotate(legs[leg], log["foot_positions"][k, leg, :2], fontsize=6, color=col,
                            xytext=(3, 3), textcoords="offset points")
        axv.plot(t - t_push, log["base_linear_velocity_body"][:, 1], color=col, lw=1.2, label=name)
    first = next(iter(logs.values()))
    i = min(int(np.searchsorted(first["time_s"], t_push)), len(first["time_s"]) - 1)
    ax.plot(*first["base_position"][i, :2], "*", ms=16, color="tab:orange", label="push")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title("top view from the push on (world frame)", fontsize=9)
    axv.axvline(0.0, color="tab:orange", lw=1.0)
    axv.set_xlabel("time after the push [s]")
    axv.set_ylabel(r"torso $v_y$ (body frame) [m/s]")
    axv.set_xlim(-0.5, None)
    axv.grid(alpha=0.3)
    axv.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out_path)
    plt.close(fig)
    return out_path


def fig2_frames(model: Any, logs: dict[str, dict], results: dict[str, Any], t_push: float, out_path: Path, title: str,
                width: int = 360, height: int = 270) -> tuple[Path | None, str | None]:
    """Fig. 2, frames: rendered offscreen at FRAME_TIMES_S after the push, one row per rollout; (None, why)
    without an OpenGL backend."""
    from elm_footstep.video import render_frames

    rows: dict[str, tuple[list[np.ndarray], list[float]]] = {}
    ended: dict[str, str] = {}
    for name, log in logs.items():
        res = results[name]
        if res.failed:
            ended[name] = f"{name}:\nfell ({res.failure_reason})\nat {res.failure_time_s - t_push:+.2f} s"
        t = log["time_s"]
        picks = sorted({min(int(np.searchsorted(t, t_push + dt)), len(t) - 1) for dt in FRAME_TIMES_S})
        frames, why = render_frames(model, [log["qpos"][k] for k in picks], width=width, height=height)
        if why is not None:
            return None, why
        rows[name] = (frames, [float(t[k] - t_push) for k in picks])
    plt = _pyplot()
    n_cols = max(len(f) for f, _ in rows.values())
    fig, axes = plt.subplots(len(rows), n_cols, figsize=(2.3 * n_cols, 2.0 * len(rows) + 0.5), dpi=110,
                             squeeze=False)
    for r, (name, (frames, times)) in enumerate(rows.items()):
        for c in range(n_cols):
            ax = axes[r, c]
            ax.axis("off")
            if c < len(frames):
                ax.imshow(frames[c])
                ax.set_title(f"{name}, t = {times[c]:+.2f} s", fontsize=7)
            elif c == len(frames) and name in ended:
                ax.text(0.5, 0.5, ended[name], ha="center", va="center", fontsize=9, transform=ax.transAxes)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out_path)
    plt.close(fig)
    return out_path, None


# ------------------------------------------------------------------ both
def write_campaign_figures(campaign_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None,
                           model_path: str | os.PathLike[str] | None = None, case_index: int | None = None,
                           frames: bool = True, max_bags: int = 60) -> FiguresWritten:
    """Fig. 3 and Fig. 2 of a campaign into ``out_dir`` (default: the campaign directory, next to the model).

    ``model_path``: the learned map of Fig. 3 (default ``model.slfn`` of the campaign when it exists; without
    one Fig. 3 shows the data and the IP rule). ``case_index``: Fig. 2's case (default :func:`pick_case`).
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco's renderer is first built
    from sim_bridge import CorrectedPolicy
    from elm_footstep.trainer.campaign import base_policy, finished_cases, sample_campaign
    from elm_footstep.worker import current as current_worker

    root = Path(campaign_dir)
    out = Path(out_dir) if out_dir is not None else root
    out.mkdir(parents=True, exist_ok=True)
    preset, seed = load_campaign(root)
    written = FiguresWritten()
    model = Path(model_path) if model_path is not None else root / "model.slfn"
    if not model.is_file():
        if model_path is not None:
            raise FileNotFoundError(f"no model file {model}")
        written.notes.append(f"no model in {root}: Fig. 3 shows the data and the IP rule only")
        model = None
    X, a = campaign_tuples(root, preset.sparsify_threshold, max_bags)
    written.paths.append(fig3(X, a, model, out / FIG3, f"{root.name}: preset {preset.name}, seed {seed} -- "
                              f"{len(X)} tuples (sparsified), other features at their medians", preset.robot))

    done = finished_cases(root)
    index = pick_case(root) if case_index is None else int(case_index)
    if index not in done:
        raise ValueError(f"case {index} is not a finished case of {root} (finished: {sorted(done)[:10]}...)")
    result = done[index]
    case = sample_campaign(preset, seed)[index].case
    base = base_policy(preset)
    policies = {"base policy": base,
                "optimised": CorrectedPolicy(base, np.asarray(result.corrections, dtype=float), result.first_event)}
    from sim_bridge.config import sim_config_for

    sim = current_worker(sim_config_for(preset.robot)).simulation()
    every = 10  # 40 Hz at the 400 Hz control rate
    logs, results = {}, {}
    for name, policy in policies.items():
        sim.policy = policy
        res = sim.run(case, log_every_ticks=every)
        logs[name], results[name] = res.log, res
    imp = case.impulse
    title = (f"{root.name}, case {index}: push ({imp.ix_kgmps:.1f}, {imp.iy_kgmps:.1f}) kg m/s at {imp.time_s:.2f} s, "
             f"command v_x {case.command[0]:.2f} m/s, omega_z {case.command[2]:+.2f} rad/s; base policy vs optimised "
             f"footholds ({len(result.corrections)} corrected swings)")
    written.paths.append(fig2_top(logs, results, imp.time_s, out / FIG2_TOP, title, sim.robot.legs))
    written.case_index = index
    written.rollout_costs = {name: float(r.cost) for name, r in results.items()}
    if frames:
        path, why = fig2_frames(sim.model, logs, results, imp.time_s, out / FIG2_FRAMES, title)
        if path is not None:
            written.paths.append(path)
        else:
            written.notes.append(f"Fig. 2's frames skipped: {why}")
    for note in written.notes:
        logger.info("figures: %s", note)
    return written
