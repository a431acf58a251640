"""Closed-loop rollouts: standing, trotting, impulses, the ball, divergence, foothold recording."""
import math

import numpy as np
import pytest

from sim_bridge import (BallThrow, Case, ControllerParameters, FootholdPolicy, Impulse, InvertedPendulumPolicy,
                        SimConfig, Simulation, rollout)


@pytest.fixture(scope="module")
def sim():
    return Simulation()


def test_standing_10_s_without_drift():
    config = SimConfig(controller=ControllerParameters(stand_before_trot_s=1e9))  # never start the gait
    res = Simulation(config).run(Case(warmup_s=0.0, duration_s=10.0), log_every_ticks=40)
    assert not res.failed
    pos = res.log["base_position"]
    assert np.abs(pos[:, :2] - pos[0, :2]).max() < 0.005
    assert np.abs(pos[:, 2] - 0.41).max() < 0.01
    assert np.abs(res.log["rpy"]).max() < 0.01


def test_trotting_in_place_10_s_without_drift(sim):
    res = sim.run(Case(warmup_s=0.0, duration_s=10.0), log_every_ticks=40)
    assert not res.failed
    pos = res.log["base_position"]
    assert np.hypot(*(pos[-1, :2] - pos[0, :2])) < 0.05
    assert abs(pos[len(pos) // 2:, 2].mean() - 0.41) < 0.015
    assert res.events["liftoff"] >= 40  # it really trots: 12 cycles x 4 legs


def test_trotting_5_s_forward_covers_the_commanded_distance(sim):
    vx = 0.4
    res = sim.run(Case(command=(vx, 0.0, 0.0), warmup_s=1.0, duration_s=5.0), log_every_ticks=4)
    assert not res.failed
    t, pos = res.log["time_s"], res.log["base_position"]
    i0 = int(np.searchsorted(t, 1.0))
    covered = np.hypot(*(pos[-1, :2] - pos[i0, :2]))
    assert covered >= 0.8 * vx * 5.0
    assert covered <= 1.2 * vx * 5.0


def test_impulse_delivers_its_momentum_and_a_huge_one_fails(sim):
    small = sim.run(Case(command=(0.3, 0.0, 0.0), impulse=Impulse(8.0, 4.0, time_s=1.5), warmup_s=1.5,
                         duration_s=2.0))
    assert not small.failed
    assert small.impulse_applied_kgmps == pytest.approx((8.0, 4.0), abs=0.3)  # heading ~ world at yaw ~ 0
    assert small.impulse_method == "force_window"
    assert small.cost_terms["failure"] == 0.0 and small.cost > 0.0
    big = sim.run(Case(command=(0.3, 0.0, 0.0), impulse=Impulse(0.0, 90.0, time_s=1.5), warmup_s=1.5,
                       duration_s=3.0))
    assert big.failed and big.failure_reason in ("tilt", "low_height", "torso_contact")
    assert big.cost > small.cost + 5000.0


class NanPolicy(FootholdPolicy):
    def foothold(self, state, leg):
        return np.array((math.nan, 0.0)) if state.time_s > 0.8 else InvertedPendulumPolicy().foothold(state, leg)


def test_a_diverging_simulation_is_a_failure_not_a_crash(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    res = rollout(Case(command=(0.2, 0.0, 0.0), warmup_s=1.0, duration_s=1.0), policy=NanPolicy())
    assert res.failed and res.failure_reason == "diverged"
    assert res.failure_time_s < 1.5
    assert math.isfinite(res.cost)


def test_foothold_events_are_recorded(sim):
    res = sim.run(Case(command=(0.4, 0.0, 0.1), warmup_s=1.0, duration_s=0.5), record_footholds=True)
    fh = res.footholds
    n = len(fh["time_s"])
    assert n > 50 and fh["features"].shape == (n, 12) and fh["foothold"].shape == (n, 2)
    assert set(np.unique(fh["leg"])) == {0, 1, 2, 3}
    assert np.all(np.diff(fh["time_s"]) >= 0)
    assert np.all(fh["swing_event"] >= 0)
    assert np.all((fh["features"][:, 11] >= 0) & (fh["features"][:, 11] <= 1))  # swing phase
    assert np.all(np.abs(fh["foothold"]) <= 0.25 + 1e-12)  # the IP rule's clamp


def test_the_ball_pushes_the_torso():
    sim = Simulation(with_ball=True)
    res = sim.run(Case(command=(0.0, 0.0, 0.0), ball=BallThrow(time_s=1.0, direction_rad=math.pi / 2),
                       warmup_s=1.0, duration_s=0.5), log_every_ticks=4)
    t, vy = res.log["time_s"], res.log["base_linear_velocity_body"][:, 1]
    assert vy[t > 1.0].min() < -0.3  # a ball from the left pushes the robot to the right
    ball = res.log["ball_position"]
    assert ball[np.searchsorted(t, 1.05), 2] < 5.0  # it left its parking spot


def test_ip_plus_correction_plugs_in(sim):
    from sim_bridge import CorrectedPolicy

    case = Case(command=(0.3, 0.0, 0.0), impulse=Impulse(6.0, 3.0, time_s=1.2), warmup_s=1.2, duration_s=1.0)
    ip = sim.run(case)
    zero = CorrectedPolicy(InvertedPendulumPolicy(), np.zeros((20, 2)), first_event=ip.first_window_swing_event)
    sim.policy = zero
    same = sim.run(case)
    assert same.cost == pytest.approx(ip.cost, rel=1e-12)  # deterministic, and zero corrections change nothing
    shifted = CorrectedPolicy(InvertedPendulumPolicy(), np.full((20, 2), 0.04),
                              first_event=ip.first_window_swing_event)
    sim.policy = shifted
    moved = sim.run(case, record_footholds=True)
    sim.policy = InvertedPendulumPolicy()
    assert moved.cost != pytest.approx(ip.cost, rel=1e-6)
    fh = moved.footholds
    late = fh["swing_event"] >= ip.first_window_swing_event
    assert late.any() and (~late).any()
    assert ip.swing_events > ip.first_window_swing_event > 0
