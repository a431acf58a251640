"""The batched rollout engine: many rollouts of a robot (StarlETH by default) stepped in lockstep, near MuJoCo's own speed.

:class:`RolloutEngine` runs a list of (case, foothold policy) jobs on ``batch_size`` simulations of one
model, held by MuJoCo's own batch (``mujoco.batch.Batch``, persistent: one ``MjData`` per member,
stepped in C with the position and velocity stages of the next tick computed in the same call, as
``mj_step2`` + ``mj_step1`` do). The trot controller, the foothold policies, the impulse, the cost of
eq. (9) and the failure test run for the whole batch in compiled loops (:mod:`sim_bridge.engine_kernels`,
numba), member by member with the serial controller's arithmetic. A member that falls or completes its
case leaves the batch and the next job takes its place, so no member waits for another.

Results are :class:`sim_bridge.simulation.RolloutResult` as :meth:`Simulation.run` returns them
(without logs). A member's numbers do not depend on the batch size or its position in the batch. Against
the serial path (:class:`sim_bridge.simulation.Simulation`) a rollout differs only by the rounding of
the force distribution's normal matrix (BLAS there, plain sums here) and, for a learned policy, of its
matrix products: the outcomes agree, costs to the amplification of last-bit differences by the
trajectory (see the tests).

Policies the engine runs are the ones made of these parts (:func:`program_of`): the IP rule (any gains
and clamp), a stance offset around it or around a learned policy, a learned policy (an object with
``engine_stages()``, e.g. ``elm_footstep.policy.SLFNFootholdPolicy``), per-swing corrections
(``CorrectedPolicy``), random corrections (``RandomCorrectionIPPolicy``), a gate from a quiet rule (an
IP rule with or without a stance offset) to any of these (``DisturbanceGatedPolicy``, its hold per member) and,
around any of these, the velocity trim (``VelocityTrimPolicy``, its integral per member). Others (the estimated-state
IP rule, external footholds) raise :class:`UnsupportedPolicy`: run them with ``Simulation``.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import mujoco
import numpy as np
import quadprog
from mujoco import batch as mjbatch

from . import engine_kernels as K
from .blas import numpy_cblas
from .controller import EVENT_NAMES, com_target_offset
from .cost import TERMS
from .disturbances import IMPULSE_METHOD
from .footholds import (CorrectedPolicy, DisturbanceGatedPolicy, FootholdPolicy, InvertedPendulumPolicy,
                        RandomCorrectionIPPolicy, StanceOffsetPolicy, VelocityTrimPolicy)
from .force_distribution import _VSMALL, ContactForceDistribution
from .robot import Robot, load_model
from .simulation import _BAD_WARNINGS, Case, RolloutResult, SimConfig

FAILURE_REASONS = (None, "diverged", "torso_contact", "low_height", "tilt")
#: What ``RolloutEngine.run(log=True)`` records every tick (Simulation's log keys of the same name, and
#: ``slips``: the running count of slipping events)
LOG_KEYS = ("time_s", "base_position", "base_linear_velocity_body", "base_angular_velocity_body", "rpy", "command",
            "slips")
_LOG_WIDTH = 17


class UnsupportedPolicy(ValueError):
    """A policy (or case) the engine cannot run; :class:`sim_bridge.simulation.Simulation` can."""


# ------------------------------------------------------------------ foothold programs
@dataclass
class Program:
    """A foothold policy as the engine runs it: the kernels' parameter row and its tables."""

    row: np.ndarray = field(default_factory=lambda: np.zeros(K.P_SIZE))
    corrections: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    first_event: int = 0
    #: ``draws(run_seed, n) -> (n, 2)``: the corrections drawn for swing events 0..n-1 of a run
    #: (RandomCorrectionIPPolicy, the null model); None without drawn corrections
    draws: Callable[[tuple, int], np.ndarray] | None = None
    #: ``learned(X) -> (n, 2)``: the learned map on features X (n, 12) (the right legs' mirrored with
    #: ``mirror_signs`` where those are given, and its y output then mirrored back); None without one
    learned: Callable[[np.ndarray], np.ndarray] | None = None
    mirror_signs: np.ndarray = field(default_factory=lambda: np.ones(12))


#: the order the kernels apply the parts of a program in
_ORDER = ("ip", "offset1", "learned", "offset2", "corrections", "random", "gate", "trim")


def stages_of(policy: FootholdPolicy) -> list[tuple]:
    """The parts of ``policy`` in the order they are applied (innermost first); UnsupportedPolicy for a
    policy made of anything else."""
    if hasattr(policy, "engine_stages"):  # e.g. the learned policy of elm_footstep
        return list(policy.engine_stages())
    if type(policy) is InvertedPendulumPolicy:
        gy = policy.feedback_gain if policy.lateral_gain is None else policy.lateral_gain
        return [("ip", float(policy.feedback_gain), float(gy), float(policy.clamp_m))]
    if type(policy) is StanceOffsetPolicy:
        return stages_of(policy.base) + [("offset", policy.outward_m, policy.forward_front_m, policy.forward_hind_m,
                                          policy.clamp_m)]
    if type(policy) is CorrectedPolicy:
        return stages_of(policy.base) + [("corrections", np.array(policy.corrections, dtype=float),
                                          int(policy.first_event))]
    if type(policy) is RandomCorrectionIPPolicy:
        def draws(run_seed: tuple, n: int, sigma: float = policy.sigma_m, seed: int = policy.seed) -> np.ndarray:
            return np.array([sigma * np.random.default_rng((seed, e)).standard_normal(2) for e in range(n)])
        return stages_of(policy.ip) + [("random", draws, policy.clamp_m, False)]
    if type(policy) is DisturbanceGatedPolicy:
        quiet = stages_of(policy.quiet)
        if quiet[0][0] != "ip" or len(quiet) > 2 or (len(quiet) == 2 and quiet[1][0] != "offset"):
            raise UnsupportedPolicy("the rollout engine runs a gate only with an IP rule (with or without a stance "
                                    "offset) as its quiet rule")
        return stages_of(policy.base) + [("gate", policy.low_mps, policy.high_mps, quiet, policy.hold_s)]
    if type(policy) is VelocityTrimPolicy:
        return stages_of(policy.base) + [("trim", policy.gain, policy.lateral_gain, policy.error_limit_mps,
                                          policy.limit_m)]
    raise UnsupportedPolicy(f"the rollout engine cannot run a {type(policy).__name__}")


def program_of(policy: FootholdPolicy) -> Program:
    """The :class:`Program` of ``policy`` (UnsupportedPolicy when its parts do not fit the kernels' order:
    IP rule, stance offset, learned map, stance offset, corrections, random corrections, the gate to a quiet
    rule, the velocity trim)."""
    prog = Program()
    row = prog.row
    done = -1
    for stage in stages_of(policy):
        kind = stage[0]
        slot = "offset1" if kind == "offset" and done < _ORDER.index("learned") else (
            "offset2" if kind == "offset" else kind)
        pos = _ORDER.index(slot)
        if pos <= done:
            raise UnsupportedPolicy(f"the rollout engine cannot run this composition ({kind} after {_ORDER[done]})")
        if pos > 0 and done < 0:
            raise UnsupportedPolicy("the rollout engine needs the IP rule at the heart of a policy")
        done = pos
        if kind == "ip":
            row[K.P_GX], row[K.P_GY], row[K.P_CLAMP_IP] = stage[1:4]
        elif slot == "offset1":
            row[K.P_S1], row[K.P_S1_OUT], row[K.P_S1_FF], row[K.P_S1_FH], row[K.P_S1_CLAMP] = 1.0, *stage[1:5]
        elif slot == "offset2":
            row[K.P_S2], row[K.P_S2_OUT], row[K.P_S2_FF], row[K.P_S2_FH], row[K.P_S2_CLAMP] = 1.0, *stage[1:5]
        elif kind == "learned":  # ("learned", map(X) -> Y, direct, clamp, mirror signs of the features or None)
            _, fn, direct, clamp, signs = stage
            prog.learned = fn
            row[K.P_LEARNED], row[K.P_LEARNED_DIRECT], row[K.P_LEARNED_CLAMP] = 1.0, float(bool(direct)), clamp
            if signs is not None:
                prog.mirror_signs = np.asarray(signs, dtype=float).reshape(12)
                row[K.P_LEARNED_MIRROR] = 1.0
        elif kind == "corrections":
            prog.corrections = np.asarray(stage[1], dtype=float).reshape(-1, 2)
            prog.first_event = int(stage[2])
            row[K.P_CORR] = 1.0
        elif kind == "random":  # ("random", draws(run_seed, n) -> (n, 2), clamp, mirrored for the right legs)
            prog.draws = stage[1]
            row[K.P_RANDOM], row[K.P_RANDOM_CLAMP], row[K.P_RANDOM_MIRROR] = 1.0, float(stage[2]), float(bool(stage[3]))
        elif kind == "gate":  # ("gate", low, high, the quiet rule's stages: ip, then an offset or nothing, hold)
            _, low, high, quiet, hold = stage
            row[K.P_GATE], row[K.P_GATE_LOW], row[K.P_GATE_HIGH] = 1.0, float(low), float(high)
            row[K.P_GATE_HOLD] = float(hold)
            row[K.P_Q_GX], row[K.P_Q_GY], row[K.P_Q_CLAMP_IP] = quiet[0][1:4]
            if len(quiet) == 2:
                row[K.P_Q_S], row[K.P_Q_OUT], row[K.P_Q_FF], row[K.P_Q_FH], row[K.P_Q_S_CLAMP] = 1.0, *quiet[1][1:5]
        elif kind == "trim":  # ("trim", gain, lateral gain, error limit, limit)
            row[K.P_TRIM], row[K.P_TRIM_GAIN], row[K.P_TRIM_GAIN_Y], row[K.P_TRIM_ERROR], row[K.P_TRIM_LIMIT] = (
                1.0, *map(float, stage[1:5]))
        else:  # pragma: no cover - stages_of makes only these
            raise UnsupportedPolicy(f"unknown policy part {kind!r}")
    if done < 0:
        raise UnsupportedPolicy("a policy without the IP rule")
    return prog


def supports(policy: FootholdPolicy) -> bool:
    """Whether the engine can run ``policy``."""
    try:
        program_of(policy)
    except UnsupportedPolicy:
        return False
    return True


# ------------------------------------------------------------------ parameters as vectors
def _controller_vector(config: SimConfig, robot: Robot, nominal_mass_kg: float) -> np.ndarray:
    from .gait import exp_law

    p = config.controller
    c = np.zeros(K.C_SIZE)
    c[K.C_DT] = p.control_period_s
    c[K.C_NOMINAL_H] = p.nominal_height_m
    c[K.C_CONTACT_THR] = p.contact_threshold_n
    c[K.C_LATE_LIFTOFF] = p.late_liftoff_phase
    c[K.C_EARLY_TD] = p.early_touchdown_phase
    c[K.C_STAND_S] = p.stand_before_trot_s
    c[K.C_SLIP] = p.slip_speed_mps
    c[K.C_W_T0], c[K.C_W_T1], c[K.C_W_MIN] = p.stance_weight_drop
    c[K.C_STRIDE_G] = float(p.stride_gravity_compensation)
    g = p.gait
    c[K.C_CYC_A], c[K.C_CYC_B] = exp_law(g.cycle_at_rest_s, g.cycle_at_max_s, g.adaptation_speed_mps)
    c[K.C_DUTY_A], c[K.C_DUTY_B] = exp_law(g.duty_at_rest, g.duty_at_max, g.adaptation_speed_mps)
    c[K.C_CYC_REST], c[K.C_DUTY_REST] = g.cycle_at_rest_s, g.duty_at_rest
    c[K.C_ADAPT_V] = g.adaptation_speed_mps
    c[K.C_OFFSETS:K.C_OFFSETS + 4] = g.touchdown_offsets
    v = p.vmc
    for base, gains in ((K.C_KP, v.kp_n_per_m), (K.C_KD, v.kd_ns_per_m), (K.C_KFF, v.kff_ns_per_m),
                        (K.C_KPR, v.kp_nm_per_rad), (K.C_KDR, v.kd_nms_per_rad), (K.C_KFFR, v.kff_nms_per_rad)):
        c[base:base + 3] = gains
    s = p.swing
    c[K.C_APEX_H], c[K.C_APEX_PH] = s.apex_height_m, s.apex_phase
    c[K.C_HEAD_END], c[K.C_LAT_START], c[K.C_LAT_SPAN] = (s.heading_blend_end_phase, s.lateral_blend_start_phase,
                                                          s.lateral_blend_span)
    c[K.C_SW_KP:K.C_SW_KP + 3] = s.kp_nm_per_rad
    c[K.C_SW_KD:K.C_SW_KD + 3] = s.kd_nms_per_rad
    c[K.C_LOST_DEPTH], c[K.C_QD_MAX] = s.lost_contact_depth_m, s.max_joint_velocity_radps
    f = p.force
    c[K.C_MU], c[K.C_FMIN] = f.friction_coefficient, f.min_normal_force_n
    c[K.C_S:K.C_S + 6] = f.wrench_weights
    c[K.C_REG] = f.regularisation
    cmd = p.command
    c[K.C_CMD_MAX:K.C_CMD_MAX + 3] = (cmd.max_heading_mps, cmd.max_lateral_mps, cmd.max_turning_radps)
    c[K.C_CMD_RATE:K.C_CMD_RATE + 3] = (cmd.heading_accel_mps2, cmd.lateral_accel_mps2, cmd.turning_accel_radps2)
    geo = robot.geometry
    c[K.C_L0], c[K.C_L1], c[K.C_L2], c[K.C_FOOT_R] = (geo.hip_length_m, geo.thigh_length_m, geo.shank_length_m,
                                                      geo.foot_radius_m)
    c[K.C_KNEE:K.C_KNEE + 4] = robot.knee_sign
    c[K.C_LATERAL:K.C_LATERAL + 4] = robot.hip_lateral_m
    c[K.C_COM_OFF:K.C_COM_OFF + 2] = com_target_offset(robot, p)
    c[K.C_RIGHT:K.C_RIGHT + 4] = [float(leg in robot.right_legs) for leg in range(4)]
    c[K.C_FORE:K.C_FORE + 4] = [float(leg in robot.fore_legs) for leg in range(4)]
    c[K.C_MASS] = nominal_mass_kg  # the controller's model of the robot stays nominal
    c[K.C_G] = float(-robot.model.opt.gravity[2])
    c[K.C_TERRAIN] = 0.0
    a = config.actuators
    lag_on = a.torque_lag_s > 0.0
    c[K.C_ACT_TMAX] = a.torque_limit_nm
    c[K.C_ACT_INV_V0] = 1.0 / a.no_load_speed_radps if a.no_load_speed_radps > 0.0 else 0.0
    c[K.C_ACT_ALPHA] = p.control_period_s / (a.torque_lag_s + p.control_period_s) if lag_on else 1.0
    c[K.C_ACT_ON] = float(lag_on or a.no_load_speed_radps > 0.0)
    c[K.C_VSMALL] = _VSMALL
    return c


def _cost_vector(config: SimConfig, joint_range: np.ndarray) -> np.ndarray:
    w, f = config.cost, config.failure
    k = np.zeros(K.K_SIZE)
    k[K.K_W:K.K_W + 8] = [getattr(w, t) for t in TERMS]
    k[K.K_FAIL_PER_S], k[K.K_NOMINAL_H], k[K.K_HIP_R] = w.failure_per_s, w.nominal_height_m, w.hip_radius_m
    k[K.K_QD_MAX], k[K.K_P_MAX] = w.max_joint_velocity_radps, w.max_power_w
    k[K.K_CENTRE:K.K_CENTRE + 12] = joint_range.mean(axis=1)
    k[K.K_HALF:K.K_HALF + 12] = 0.5 * (joint_range[:, 1] - joint_range[:, 0]) - w.joint_position_margin_rad
    k[K.K_TORSO_N], k[K.K_MIN_H], k[K.K_TILT], k[K.K_MAX_V] = (f.torso_contact_n, f.min_height_m, f.max_tilt_rad,
                                                               f.max_speed_mps)
    tilt = f.max_tilt_rad
    k[K.K_UPRIGHT_R22] = math.cos(tilt) + 1e-6 if 0.0 < tilt < math.pi / 2 else math.inf
    return k


# ------------------------------------------------------------------ the engine
class RolloutEngine:
    """``batch_size`` simulations of one configuration, stepped together; see the module docstring.

    ``run(jobs)`` takes (case, policy) pairs and returns their results in order. One engine is meant to
    be kept (a worker process builds it once): its model, batch and compiled kernels are reused.
    """

    def __init__(self, config: SimConfig | None = None, batch_size: int = 32) -> None:
        if not (isinstance(batch_size, int) and batch_size >= 1):
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        self.config = config if config is not None else SimConfig()
        model = load_model(with_ball=False, robot=self.config.robot)
        robot = Robot(model, spec=self.config.robot)
        nominal_mass = robot.mass_kg
        self.config.physics.apply(model, robot)
        if not np.array_equal(robot.actuator, np.arange(12)):
            raise ValueError("expected actuators 0..11 in JOINT_NAMES order")
        dt = self.config.controller.control_period_s
        self.substeps = max(1, round(dt / model.opt.timestep))
        if abs(self.substeps * model.opt.timestep - dt) > 1e-9:
            raise ValueError("the control period must be a multiple of the physics step")
        self.model, self.robot, self.batch_size, self.dt = model, robot, batch_size, dt
        self._key = robot.stand_key
        self.batch = mjbatch.Batch(model, nsim=batch_size, nthread=1, persistent=True)
        b = self.batch
        self._f = {name: b.bind(name) for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "time", "xmat", "xpos",
                                                   "site_xpos", "sensordata", "qfrc_bias", "subtree_com",
                                                   "actuator_force")}
        self._warning = b.warning
        self._bad = np.array(sorted(int(w) for w in _BAD_WARNINGS), dtype=np.int64)
        self._c = _controller_vector(self.config, robot, nominal_mass)
        self._k = _cost_vector(self.config, robot.joint_range)
        self._dist = ContactForceDistribution(self.config.controller.force)  # quadprog's constraint matrices
        blas = numpy_cblas()
        self._blas = (blas.dgemm, blas.dgemv)
        self._idx = dict(base_body=int(robot.base_body), hip_body=robot.hip_body.astype(np.int64),
                         foot_site=robot.foot_site.astype(np.int64), touch_adr=robot.foot_touch_adr.astype(np.int64),
                         joint_qpos=robot.joint_qpos.astype(np.int64), joint_dof=robot.joint_dof.astype(np.int64),
                         torso_touch=int(robot.torso_touch_adr), actuator=robot.actuator.astype(np.int64))
        self._alloc(batch_size, n_corrections=1, n_random=1)
        self._log: np.ndarray | None = None
        self._bind()

    # ---------------------------------------------------------- state arrays
    def _alloc(self, n: int, n_corrections: int, n_random: int) -> None:
        z = np.zeros
        f8, i8, b1 = np.float64, np.int64, np.bool_
        self.s = s = {}
        for name, shape, dtype in (
                ("ticks", (n,), i8), ("gphase", (n,), f8), ("gcycle", (n,), f8), ("gduty", (n,), f8),
                ("gadapt", (n,), f8), ("in_stance", (n, 4), b1), ("stance_ph", (n, 4), f8), ("swing_ph", (n, 4), f8),
                ("cmd_target", (n, 3), f8), ("cmd_current", (n, 3), f8), ("prev_stance", (n, 4), b1),
                ("liftoff_off", (n, 4, 2), f8), ("target", (n, 4, 3), f8), ("early", (n, 4), b1),
                ("late", (n, 4), b1), ("grounded_prev", (n, 4), b1), ("mode", (n, 4), i8), ("events", (n, 7), i8),
                ("next_event", (n,), i8), ("swing_event", (n, 4), i8), ("have_prev", (n, 4), b1),
                ("q_des_prev", (n, 12), f8), ("slipping", (n, 4), b1), ("foot_prev", (n, 4, 3), f8),
                ("act_torque", (n, 12), f8),
                ("meas_r", (n, 9), f8), ("meas_base", (n, 12), f8), ("meas_att", (n, 5), f8),
                ("meas_hip", (n, 4, 3), f8), ("meas_hipv", (n, 4, 3), f8), ("meas_foot", (n, 4, 3), f8),
                ("meas_q", (n, 12), f8), ("meas_qd", (n, 12), f8), ("meas_bias", (n, 12), f8),
                ("grounded", (n, 4), b1), ("command", (n, 3), f8), ("twist", (n, 6), f8), ("query", (n, 4), b1),
                ("mirror_signs", (n, 12), f8), ("q_x", (4 * n, 12), f8), ("q_y", (4 * n, 2), f8),
                ("q_pos", (n, 4), i8), ("foothold", (n, 4, 2), f8),
                ("support", (n, 4), b1), ("tau", (n, 12), f8), ("ffd", (n, 12), f8), ("qp_h", (n, 12, 12), f8),
                ("qp_g", (n, 12), f8), ("qp_n", (n,), i8), ("qp_legs", (n, 4), i8), ("qp_todo", (n,), b1),
                ("prog", (n, K.P_SIZE), f8), ("corr", (n, n_corrections, 2), f8), ("corr_first", (n,), i8),
                ("corr_n", (n,), i8), ("rnd", (n, n_random, 2), f8), ("n_rnd", (n,), i8),
                ("imp", (n, 5), f8), ("imp_state", (n, 3), i8), ("imp_force", (n, 3), f8),
                ("imp_applied", (n, 2), f8), ("imp_phase", (n,), f8), ("imp_r", (n, 9), f8),
                ("tick", (n,), i8), ("window_tick", (n,), i8), ("n_ticks", (n,), i8), ("cost_raw", (n, 8), f8),
                ("failure", (n,), i8), ("failure_tick", (n,), i8), ("first_window_event", (n,), i8),
                ("wall", (n,), f8), ("policy_state", (n, 4), f8), ("gate", (n, 4, 3), f8)):
            s[name] = z(shape, dtype=dtype)

    def _grow_tables(self, n_corrections: int, n_random: int) -> None:
        s = self.s
        for name, need in (("corr", n_corrections), ("rnd", n_random)):
            if s[name].shape[1] < need:
                s[name] = np.zeros((self.batch_size, need, 2))
        self._bind()

    # ---------------------------------------------------------- jobs in and out
    def _start(self, slots: list[int], jobs: list[tuple[Case, FootholdPolicy, Program]]) -> None:
        """Reset ``slots`` to the standing keyframe and load their jobs (Simulation.reset + Controller.reset)."""
        b, s, f = self.batch, self.s, self._f
        ids = np.array(slots, dtype=np.int64)
        b.reset(ids, keyframe=np.full(len(ids), self._key), stage=mujoco.mjtStage.mjSTAGE_ACC.value)
        b.forward(ids)  # the serial reset's second mj_forward (after zeroing the applied forces)
        c = self._c
        lim = c[K.C_CMD_MAX:K.C_CMD_MAX + 3]
        for i, (case, policy, prog) in zip(slots, jobs):
            policy.reset()
            policy.start_run(case.run_seed)
            K.gait_reset(i, case.initial_cycle_phase, c, s["gphase"], s["gcycle"], s["gduty"], s["gadapt"],
                         s["in_stance"], s["stance_ph"], s["swing_ph"])
            target = [float(v) for v in case.command]
            for k in range(3):
                if not math.isfinite(target[k]):
                    raise ValueError(f"velocity command {target} is not finite")
                if abs(target[k]) > lim[k]:
                    target[k] = math.copysign(lim[k], target[k])
            s["cmd_target"][i] = target
            s["cmd_current"][i] = 0.0
            for name in ("ticks", "next_event", "tick", "failure", "failure_tick", "first_window_event"):
                s[name][i] = 0
            for name in ("liftoff_off", "act_torque", "cost_raw", "imp_state", "imp_force", "imp_applied", "wall",
                         "events"):
                s[name][i] = 0
            s["prev_stance"][i] = True
            s["grounded_prev"][i] = True
            for name in ("early", "late", "slipping", "have_prev"):
                s[name][i] = False
            s["mode"][i] = K.SUPPORT
            s["swing_event"][i] = -1
            s["policy_state"][i] = (math.nan, 0.0, 0.0, math.nan)  # VelocityTrimPolicy.reset_trim, the gate's hold
            s["meas_r"][i] = s["imp_r"][i] = f["xmat"][i, self._idx["base_body"]]  # what a first impulse sees
            feet = f["site_xpos"][i][self._idx["foot_site"]]
            s["target"][i] = feet
            s["foot_prev"][i] = feet
            s["prog"][i] = prog.row
            s["mirror_signs"][i] = prog.mirror_signs
            s["corr_n"][i] = len(prog.corrections)
            s["corr_first"][i] = prog.first_event
            if len(prog.corrections):
                s["corr"][i, :len(prog.corrections)] = prog.corrections
            if prog.draws is not None:
                n = self._n_events(case)
                s["rnd"][i, :n] = prog.draws(case.run_seed, n)
                s["n_rnd"][i] = n
            imp = case.impulse
            s["imp"][i] = (imp.ix_kgmps, imp.iy_kgmps, imp.time_s, imp.duration_s, 1.0) if imp is not None else 0.0
            s["imp_phase"][i] = math.nan
            s["n_ticks"][i] = int(round(case.end_s / self.dt))
            s["window_tick"][i] = int(round(case.window_start_s / self.dt))

    def _log_of(self, i: int, ticks: int) -> dict[str, np.ndarray]:
        rows = self._log[i, :ticks].copy()
        return {"time_s": rows[:, 0], "base_position": rows[:, 1:4], "base_linear_velocity_body": rows[:, 4:7],
                "base_angular_velocity_body": rows[:, 7:10], "rpy": rows[:, 10:13], "command": rows[:, 13:16],
                "slips": rows[:, 16].astype(np.int64)}

    def _n_events(self, case: Case) -> int:
        """More swing events than ``case`` can have: four lift-offs per gait cycle at its shortest."""
        g = self.config.controller.gait
        return int(4 * case.end_s / min(g.cycle_at_max_s, g.cycle_at_rest_s)) + 16

    def _result(self, i: int, case: Case, diverged_in_step: bool) -> RolloutResult:
        s, k = self.s, self._k
        code = int(s["failure"][i])
        failed = code != K.F_NONE
        reason = FAILURE_REASONS[code]
        failure_time = None
        raw = [float(v) for v in s["cost_raw"][i]]
        if failed:
            t = int(s["failure_tick"][i]) * self.dt
            failure_time = t if diverged_in_step else t + self.dt
            remaining = case.end_s - max(failure_time or 0.0, case.window_start_s)
            w = self.config.cost
            raw[7] = 1.0 + w.failure_per_s / w.failure * max(remaining, 0.0)
        terms = {name: float(k[K.K_W + j] * raw[j]) for j, name in enumerate(TERMS)}
        total = float(sum(terms.values()))
        if not math.isfinite(total):
            total = float("inf")
        phase = float(s["imp_phase"][i])
        return RolloutResult(
            cost=total, cost_terms=terms, failed=failed, failure_reason=reason, failure_time_s=failure_time,
            sim_time_s=float(self._f["time"][i]), wall_time_s=float(s["wall"][i]),
            impulse_applied_kgmps=(float(s["imp_applied"][i, 0]), float(s["imp_applied"][i, 1])),
            impulse_cycle_phase=None if math.isnan(phase) else phase, impulse_method=IMPULSE_METHOD,
            events={name: int(s["events"][i, j]) for j, name in enumerate(EVENT_NAMES)},
            first_window_swing_event=int(s["first_window_event"][i]), swing_events=int(s["next_event"][i]))

    def distribute_forces(self, foot_rel: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """The engine's contact force distribution for one stance (``foot_rel`` (n, 3), world, m; ``wrench``
        [F; T]): the compiled unconstrained solve, or quadprog where a constraint is active, as the tick
        does. Forces (n, 3), N: for the tests against the serial path and the reference solver."""
        rel = np.zeros((4, 3))
        n = len(foot_rel)
        rel[:n] = foot_rel
        h, g, f = np.zeros((12, 12)), np.zeros(12), np.zeros(12)
        if not K.force_distribution(n, rel, np.asarray(wrench, dtype=float), self._c, *self._blas, h, g, f):
            nv = 3 * n
            f[:nv] = quadprog.solve_qp(np.ascontiguousarray(h[:nv, :nv]), g[:nv].copy(), self._dist._c[n],
                                       self._dist._b[n], 0)[0]
        return f[:3 * n].reshape(n, 3)

    # ---------------------------------------------------------- the loop
    def run(self, jobs: Sequence[tuple[Case, FootholdPolicy]],
            progress: Callable[[int, RolloutResult], Any] | None = None, log: bool = False) -> list[RolloutResult]:
        """Run every (case, policy) job; results in job order. ``progress(job_index, result)`` is called as
        each job ends. UnsupportedPolicy for a job the engine cannot run (checked before anything runs).

        ``log``: each result's ``log`` holds every tick of :data:`LOG_KEYS` (the same numbers as the serial
        path's ``log_every_ticks=1`` for those keys, plus the running ``slips`` count)."""
        compiled = []
        n_corr, n_rnd = 1, 1
        for case, policy in jobs:
            if case.ball is not None:
                raise UnsupportedPolicy("the rollout engine runs no ball cases: use Simulation(with_ball=True)")
            prog = program_of(policy)
            compiled.append(prog)
            n_corr = max(n_corr, len(prog.corrections))
            if prog.draws is not None:  # a table of the drawn corrections, one per swing event
                n_rnd = max(n_rnd, self._n_events(case))
        self._grow_tables(n_corr, n_rnd)
        self._log = np.zeros((self.batch_size, max(int(round(c.end_s / self.dt)) for c, _ in jobs), _LOG_WIDTH)) \
            if log and jobs else None
        results: list[RolloutResult | None] = [None] * len(jobs)
        queue = deque(range(len(jobs)))
        slot_job = [-1] * self.batch_size
        free = list(range(self.batch_size))
        wall = self.s["wall"]
        ids = np.zeros(0, dtype=np.int64)
        maps: list[tuple[Callable, list[int] | None]] = []
        changed = True
        while True:
            if queue and free:
                starting = []
                while queue and free:
                    starting.append((free.pop(0), queue.popleft()))
                self._start([sl for sl, _ in starting], [(jobs[j][0], jobs[j][1], compiled[j]) for _, j in starting])
                for sl, j in starting:
                    slot_job[sl] = j
                changed = True
            if changed:  # the members (and their learned maps) change only when jobs end or start
                ids = np.array([sl for sl in range(self.batch_size) if slot_job[sl] >= 0], dtype=np.int64)
                if not len(ids):
                    break
                maps = self._maps(ids, [compiled[slot_job[i]] for i in ids])
                changed = False
            t0 = time.perf_counter()
            ended_now = self._tick(ids, maps)
            wall[ids] += (time.perf_counter() - t0) / len(ids)
            if ended_now:
                for sl, diverged_in_step in ended_now:
                    j = slot_job[sl]
                    results[j] = self._result(sl, jobs[j][0], diverged_in_step)
                    if self._log is not None:
                        results[j].log = self._log_of(sl, int(self.s["tick"][sl]))
                    slot_job[sl] = -1
                    free.append(sl)
                    if progress is not None:
                        progress(j, results[j])
                free.sort()
                changed = True
        return results  # type: ignore[return-value]

    @staticmethod
    def _maps(ids: np.ndarray, progs: list[Program]) -> list[tuple[Callable, list[int] | None]]:
        """The learned maps of the members ``ids``: (map, its members, or None when it is the only one)."""
        groups: dict[int, tuple[Callable, list[int]]] = {}
        for i, prog in zip(ids, progs):
            if prog.learned is not None:  # a bound method (e.g. a model's predict_each): its object's identity
                key = id(getattr(prog.learned, "__self__", prog.learned))
                groups.setdefault(key, (prog.learned, []))[1].append(int(i))
        if len(groups) == 1:
            return [(next(iter(groups.values()))[0], None)]
        return list(groups.values())

    def _bind(self) -> None:
        """The kernels' argument tuples (the arrays never move; ``_grow_tables`` rebinds)."""
        s, f, c, k, idx = self.s, self._f, self._c, self._k, self._idx
        # the torso rotation an impulse's heading comes from: the serial loop applies it before the tick's
        # kinematics, on the xmat of the last physics step's start (the previous tick's, with one substep)
        self._impulse_args = (f["time"], self.dt, s["meas_r"] if self.substeps == 1 else s["imp_r"], s["imp"], s["imp_state"], s["imp_force"],
                              s["imp_applied"], f["xfrc_applied"], idx["base_body"], s["gphase"], s["imp_phase"])
        self._pre_args = (
            c, s["prog"], s["corr"], s["corr_first"], s["corr_n"], s["rnd"], s["n_rnd"],
            f["xmat"], f["xpos"], f["site_xpos"], f["sensordata"], f["qpos"], f["qvel"], f["qfrc_bias"], f["time"],
            idx["base_body"], idx["hip_body"], idx["foot_site"], idx["touch_adr"], idx["joint_qpos"],
            idx["joint_dof"], s["ticks"], s["gphase"], s["gcycle"], s["gduty"], s["gadapt"], s["in_stance"],
            s["stance_ph"], s["swing_ph"], s["cmd_target"], s["cmd_current"], s["prev_stance"], s["liftoff_off"],
            s["target"], s["early"], s["late"], s["grounded_prev"], s["mode"], s["events"], s["next_event"],
            s["swing_event"], s["meas_r"], s["meas_base"], s["meas_att"], s["meas_hip"], s["meas_hipv"],
            s["meas_foot"], s["meas_q"], s["meas_qd"], s["meas_bias"], s["grounded"], s["command"], s["twist"],
            s["query"], s["foothold"], s["support"], s["mirror_signs"], s["q_x"], s["q_pos"], s["policy_state"],
            s["gate"])
        self._post_args = (
            c, s["prog"], s["corr"], s["corr_first"], s["corr_n"], s["rnd"], s["n_rnd"], f["subtree_com"],
            idx["base_body"], s["gduty"], s["in_stance"], s["stance_ph"], s["swing_ph"], s["prev_stance"],
            s["liftoff_off"], s["target"], s["early"], s["late"], s["grounded_prev"], s["mode"], s["events"],
            s["swing_event"], s["have_prev"], s["q_des_prev"], s["meas_r"], s["meas_base"], s["meas_att"],
            s["meas_hip"], s["meas_foot"], s["meas_q"], s["meas_qd"], s["meas_bias"], s["grounded"], s["command"],
            s["query"], s["q_y"], s["q_pos"], s["foothold"], s["support"], s["tau"], s["ffd"], s["qp_h"], s["qp_g"],
            s["qp_n"], s["qp_legs"], s["qp_todo"], *self._blas, s["policy_state"], s["gate"])
        self._finish_args = (c, s["meas_r"], s["meas_foot"], s["meas_q"], s["meas_qd"], s["meas_bias"], s["support"],
                             s["qp_n"], s["qp_legs"], s["ffd"], s["tau"], s["slipping"], s["foot_prev"], s["events"],
                             s["act_torque"], f["ctrl"], s["ticks"], s["mode"])
        self._after_args = (k, f["qpos"], f["qvel"], f["sensordata"], idx["torso_touch"], self._warning, self._bad,
                            f["actuator_force"], idx["actuator"], s["meas_r"], s["meas_q"], s["meas_qd"], s["twist"],
                            s["meas_base"], s["meas_att"], s["cmd_target"], s["tick"], s["window_tick"], s["n_ticks"],
                            s["cost_raw"], s["failure"], s["failure_tick"], self.dt, s["next_event"],
                            s["first_window_event"])

    def _tick(self, ids: np.ndarray, maps: list[tuple[Callable, list[int] | None]]) -> list[tuple[int, bool]]:
        """One control tick of the members ``ids``; returns the members that ended (slot, diverged in step)."""
        s = self.s
        K.impulses(ids, *self._impulse_args)
        nq = K.pre(ids, *self._pre_args)
        if nq:
            self._learned(ids, maps, nq)
        K.post(ids, *self._post_args)
        ended: list[tuple[int, bool]] = []
        todo = np.flatnonzero(s["qp_todo"][ids])
        if len(todo):  # the constrained force distributions: quadprog, as the serial path solves them
            keep = np.ones(len(ids), dtype=bool)
            qp_h, qp_g, qp_n, qp_legs, ffd = s["qp_h"], s["qp_g"], s["qp_n"], s["qp_legs"], s["ffd"]
            cons, bounds = self._dist._c, self._dist._b
            for k in todo:
                i = ids[k]
                n = int(qp_n[i])
                nv = 3 * n
                try:
                    forces = quadprog.solve_qp(qp_h[i, :nv, :nv].copy(), qp_g[i, :nv].copy(), cons[n], bounds[n], 0)[0]
                except ValueError:  # NaN / inf in the problem: the member diverged inside the controller
                    s["failure"][i] = K.F_DIVERGED
                    s["failure_tick"][i] = s["tick"][i]
                    ended.append((int(i), True))
                    keep[k] = False
                    continue
                ffd[i].reshape(4, 3)[qp_legs[i, :n]] = forces.reshape(n, 3)
            ids = ids[keep]
        K.finish(ids, *self._finish_args)
        if not len(ids):
            return ended
        try:  # (None: every member, which spares MuJoCo's check of the ids)
            which = None if len(ids) == self.batch_size else ids
            vel = mujoco.mjtStage.mjSTAGE_VEL.value
            if self.substeps > 1:  # the last substep's start: its kinematics for the next impulse (see _bind)
                self.batch.step(which, nstep=self.substeps - 1, stage=vel)
                s["imp_r"][ids] = self._f["xmat"][ids, self._idx["base_body"]]
                self.batch.step(which, nstep=1, stage=vel)
            else:
                self.batch.step(which, nstep=1, stage=vel)
        except mjbatch.SimulationError as exc:  # MuJoCo raised for some members: they diverged
            bad = set(int(v) for v in exc.ids)
            for i in bad:
                s["failure"][i] = K.F_DIVERGED
                s["failure_tick"][i] = s["tick"][i]
                ended.append((i, True))
            ids = np.array([i for i in ids if int(i) not in bad], dtype=np.int64)
        if self._log is not None:  # the tick as the serial _Log records it (after the step)
            s_, f_ = self.s, self._f
            t = s_["tick"][ids]
            row = self._log[ids, t]
            row[:, 0] = t * self.dt
            row[:, 1:4] = f_["qpos"][ids, 0:3]
            row[:, 4:10] = s_["twist"][ids]
            row[:, 10:13] = s_["meas_att"][ids, 0:3]
            row[:, 13:16] = s_["cmd_target"][ids]
            row[:, 16] = s_["events"][ids, K.E_SLIP]
            self._log[ids, t] = row
        if K.after(ids, *self._after_args):
            failure, tick, n_ticks = s["failure"], s["tick"], s["n_ticks"]
            for i in ids:
                if failure[i] != K.F_NONE or tick[i] >= n_ticks[i]:
                    ended.append((int(i), False))
        return ended

    def _learned(self, ids: np.ndarray, maps: list[tuple[Callable, list[int] | None]], nq: int) -> None:
        """The learned part of the members' footholds: each learned map once, on all its packed queries."""
        s = self.s
        if len(maps) == 1 and maps[0][1] is None:  # one map for the whole batch (the usual case)
            s["q_y"][:nq] = maps[0][0](s["q_x"][:nq])
            return
        query, q_pos = s["query"], s["q_pos"]
        for fn, members in maps:
            rows = [int(q_pos[i, leg]) for i in members for leg in range(4) if query[i, leg]]
            if rows:
                s["q_y"][rows] = fn(s["q_x"][rows])
