"""The batched rollout engine (sim_bridge.engine) against the serial path (Simulation.run).

The engine runs the serial controller's arithmetic member by member (the force distribution's normal
equations and the learned map's products with numpy's own BLAS calls), so its rollouts are the serial
ones bit for bit: the comparisons below are exact, for every kind of policy the trainer and the
evaluation run, at any batch size and any position in the batch.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from elm_footstep.policies import make_policy
from elm_footstep.protocol import ProtocolParameters, sample_cases
from repo_paths import REPO
from sim_bridge import (BallThrow, Case, CorrectedPolicy, DisturbanceGatedPolicy, EstimatedStateIPPolicy, ExternalPolicy, Impulse,
                        InvertedPendulumPolicy, PhysicsVariant, SimConfig, Simulation)
from sim_bridge.engine import RolloutEngine, UnsupportedPolicy, program_of, supports
from sim_bridge.force_distribution import ContactForceDistribution

SHIPPED = REPO / "config" / "models" / "starleth_footholds.slfn"


def _cases(n: int, seed: int = 0, duration_s: float = 1.5) -> list[Case]:
    return sample_cases(n, seed, ProtocolParameters(impulse_scale=3.0, warmup_s=1.0, duration_s=duration_s))


def _same(a, b) -> None:
    """Every figure of two RolloutResults equal (exactly)."""
    assert (a.failed, a.failure_reason) == (b.failed, b.failure_reason)
    assert a.cost == b.cost or (math.isinf(a.cost) and math.isinf(b.cost))
    assert a.cost_terms == b.cost_terms
    assert a.failure_time_s == b.failure_time_s and a.sim_time_s == b.sim_time_s
    assert a.events == b.events
    assert (a.first_window_swing_event, a.swing_events) == (b.first_window_swing_event, b.swing_events)
    assert a.impulse_applied_kgmps == b.impulse_applied_kgmps and a.impulse_cycle_phase == b.impulse_cycle_phase


@pytest.fixture(scope="module")
def engine() -> RolloutEngine:
    return RolloutEngine(batch_size=4)


@pytest.fixture(scope="module")
def serial() -> Simulation:
    return Simulation()


POLICIES = ["ip", "ip:1.4:0.3", "ip-stance:0.18:0.015:-0.025:0.9:0.85", "ip-random:0.03", str(SHIPPED),
            f"offset:0.05:0.01:-0.02:{SHIPPED}", "trim:0.1:ip-stance:0.18:0.015:-0.025:0.9:0.85",
            f"trim:0.5:0.3:0.3:0.02:{SHIPPED}", f"gated:0.3:0.6:{SHIPPED}",
            f"trim:0.1:gated-stance:0.05:0.2:0.18:0.015:-0.025:0.9:0.85:null:ip-base:medium_tuned:{SHIPPED}",
            f"trim:0.1:hold:0.4:gated-stance:0.1:0.3:0.14:0.01:-0.015:0.9:0.85:{SHIPPED}"]


@pytest.mark.parametrize("name", POLICIES)
def test_engine_rollouts_are_the_serial_ones(engine, serial, name):
    cases = _cases(5)
    results = engine.run([(c, make_policy(name)) for c in cases])
    serial.policy = make_policy(name)
    for case, got in zip(cases, results):
        _same(got, serial.run(case))


def test_a_gate_in_the_engine_blends_its_quiet_rule_and_its_policy(engine, serial):
    """A gate whose band undisturbed trotting crosses: its rollouts are neither its quiet rule's nor its
    policy's (the blend is exercised, not one side of it), and still the serial path's; a gate that never
    opens gives the quiet rule's rollouts exactly."""
    quiet, inner = "ip-stance:0.18:0.015:-0.025:0.9:0.85", f"null:ip-base:medium_tuned:{SHIPPED}"
    cases = _cases(3, seed=5)
    gated, alone_q, alone_p, closed = (engine.run([(c, make_policy(n)) for c in cases]) for n in (
        f"gated-stance:0.05:0.3:0.18:0.015:-0.025:0.9:0.85:{inner}", quiet, inner,
        f"gated-stance:50:60:0.18:0.015:-0.025:0.9:0.85:{inner}"))
    assert all(g.cost != q.cost and g.cost != p.cost for g, q, p in zip(gated, alone_q, alone_p))
    for a, b in zip(closed, alone_q):
        _same(a, b)
    serial.policy = make_policy(f"gated-stance:0.05:0.3:0.18:0.015:-0.025:0.9:0.85:{inner}")
    _same(gated[0], serial.run(cases[0]))


def test_a_held_gate_steps_with_its_policy_after_the_error_falls(engine, serial):
    """A gate held open after it opened fully: other rollouts than the same gate's without the hold (the hold
    acts), the serial path's (the engine's hold is the class's), and a hold that never starts (a gate that
    never opens) changes nothing."""
    inner = f"gated-stance:0.1:0.2:0.14:0.01:-0.015:0.9:0.85:null:ip-base:medium_tuned:{SHIPPED}"
    cases = _cases(3, seed=5)
    held, plain = (engine.run([(c, make_policy(n)) for c in cases]) for n in (f"hold:0.5:{inner}", inner))
    assert any(h.cost != p.cost for h, p in zip(held, plain))
    serial.policy = make_policy(f"hold:0.5:{inner}")
    for case, got in zip(cases, held):
        _same(got, serial.run(case))
    never = inner.replace("0.1:0.2:", "50:60:", 1)
    for a, b in zip(*(engine.run([(c, make_policy(n)) for c in cases]) for n in (f"hold:0.5:{never}", never))):
        _same(a, b)


def test_corrections_perturbed_physics_a_fall_and_a_start_phase(serial):
    """CorrectedPolicy (the optimiser's candidates), physics with two substeps per tick, a fall, and a
    case starting mid-cycle: still the serial numbers."""
    corrections = np.array([[0.03, -0.02], [-0.04, 0.05], [0.02, 0.02], [-0.01, -0.03]])
    jobs = [(Case(command=(0.4, 0.0, 0.0), impulse=Impulse(-12.0, 8.0, time_s=1.31), warmup_s=1.0, duration_s=1.5),
             CorrectedPolicy(InvertedPendulumPolicy(), corrections, first_event=9)),
            (Case(command=(0.6, 0.0, -0.3), impulse=Impulse(-30.0, 25.0, time_s=1.2), warmup_s=1.0, duration_s=2.0),
             InvertedPendulumPolicy()),
            (Case(command=(0.3, 0.1, 0.4), warmup_s=0.8, duration_s=1.0, initial_cycle_phase=0.3),
             make_policy("ip-stance:0.1:0.02:-0.03:1.0:0.9"))]
    results = RolloutEngine(batch_size=2).run(jobs)
    assert results[1].failed  # the fall
    for (case, policy), got in zip(jobs, results):
        serial.policy = policy
        _same(got, serial.run(case))
    config = SimConfig(physics=PhysicsVariant.named("perturbed"))
    perturbed = RolloutEngine(config, batch_size=2)
    assert perturbed.substeps == 2
    sim = Simulation(config)
    for case, got in zip(_cases(2, seed=4), perturbed.run([(c, InvertedPendulumPolicy()) for c in _cases(2, seed=4)])):
        _same(got, sim.run(case))


def test_any_batch_size_and_position_gives_the_same_rollout():
    cases = _cases(7, seed=2)
    alone = RolloutEngine(batch_size=1).run([(cases[3], make_policy("ip"))])[0]
    # seven jobs on three members: case 3 runs beside others, in whichever slot frees first
    many = RolloutEngine(batch_size=3).run([(c, make_policy("ip")) for c in cases])
    _same(many[3], alone)
    reordered = RolloutEngine(batch_size=5).run([(c, make_policy("ip")) for c in reversed(cases)])
    for a, b in zip(many, reversed(reordered)):
        _same(a, b)


def test_members_leave_and_jobs_of_other_lengths_take_their_places(engine):
    cases = [Case(command=(0.3, 0.0, 0.0), warmup_s=0.5, duration_s=d) for d in (0.2, 1.0, 0.4, 0.1, 0.7, 0.3)]
    seen = []
    results = engine.run([(c, make_policy("ip")) for c in cases], progress=lambda j, r: seen.append(j))
    assert sorted(seen) == list(range(len(cases))) and seen != list(range(len(cases)))  # short ones first
    for c, r in zip(cases, results):
        assert r.sim_time_s == pytest.approx(c.end_s, abs=1e-9) and not r.failed


def test_what_the_engine_cannot_run_is_refused_and_the_worker_runs_it_serially():
    from elm_footstep.worker import RolloutWorker

    for policy in (EstimatedStateIPPolicy(), ExternalPolicy(),
                   DisturbanceGatedPolicy(InvertedPendulumPolicy(), 0.3, 0.6, quiet=EstimatedStateIPPolicy()),
                   DisturbanceGatedPolicy(make_policy("trim:0.1:ip"), 0.3, 0.6)):
        assert not supports(policy)
        with pytest.raises(UnsupportedPolicy, match="cannot run"):
            program_of(policy)
    ball = Case(command=(0.3, 0.0, 0.0), ball=BallThrow(time_s=1.2), warmup_s=1.0, duration_s=0.5)
    with pytest.raises(UnsupportedPolicy, match="ball"):
        RolloutEngine(batch_size=1).run([(ball, InvertedPendulumPolicy())])
    worker = RolloutWorker()
    case = _cases(1)[0]
    got = worker.run_many([(case, "ip-estimated:20:0.1"), (ball, "ip"), (case, "ip")])
    _same(got[0], Simulation(policy=make_policy("ip-estimated:20:0.1")).run(case))
    _same(got[1], Simulation(with_ball=True).run(ball))
    _same(got[2], Simulation().run(case))


def test_the_force_distribution_is_the_serial_paths_and_quadprogs():
    """The engine's QP (the compiled unconstrained solve, quadprog where a constraint is active) against
    the serial controller's (ContactForceDistribution.solve_list: bit for bit) and the reference solver
    (quadprog on its own matrices, ContactForceDistribution.solve), on stances of 1-4 feet, with and
    without active constraints."""
    engine = RolloutEngine(batch_size=1)
    dist = ContactForceDistribution()
    rng = np.random.default_rng(7)
    feet = np.array([[0.25, 0.19, -0.41], [0.25, -0.19, -0.41], [-0.25, 0.19, -0.41], [-0.25, -0.19, -0.41]])
    fast = constrained = 0
    for trial in range(400):
        legs = rng.choice(4, size=int(rng.integers(1, 5)), replace=False)
        rel = feet[np.sort(legs)] + rng.normal(0, 0.03, (len(legs), 3))
        wrench = np.r_[rng.normal(0, 40 if trial % 3 else 200, 2), 263 + rng.normal(0, 60), rng.normal(0, 8, 3)]
        got = engine.distribute_forces(rel, wrench)
        serial = np.array(dist.solve_list([tuple(r) for r in rel.tolist()], wrench)).reshape(-1, 3)
        np.testing.assert_array_equal(got, serial)
        ref = dist.solve(rel, wrench)
        # the reference forms its matrices in another order (a.T * S, then x 2): a different last bit, which
        # the QP's near-null space (decided only by the 1e-5 regulariser) turns into up to ~1e-8 N
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-6)
        active = (np.abs(ref[:, :2]).max(axis=1) >= 0.7 * ref[:, 2] - 1e-6) | (ref[:, 2] <= 2.0 + 1e-6)
        constrained += bool(active.any())
        fast += not active.any()
    assert fast > 50 and constrained > 20  # both kinds of stance were tried


def test_the_engine_logs_what_the_serial_path_logs(serial):
    """``run(log=True)``: every tick of the keys bench trot reads, equal to Simulation's log."""
    from sim_bridge.engine import LOG_KEYS

    case = Case(command=(0.4, 0.0, 0.2), impulse=Impulse(20.0, 10.0, time_s=1.2), warmup_s=1.0, duration_s=1.0)
    got = RolloutEngine(batch_size=2).run([(case, InvertedPendulumPolicy())], log=True)[0]
    serial.policy = InvertedPendulumPolicy()
    want = serial.run(case, log_every_ticks=1)
    for key in LOG_KEYS[:-1]:
        np.testing.assert_array_equal(got.log[key], want.log[key], err_msg=key)
    assert got.log["slips"][-1] == want.events["slipping"] and len(got.log["slips"]) == len(want.log["time_s"])


@pytest.mark.parametrize("name", ["ip", "ip-stance:0.18:0.015:-0.025:0.9:0.85", "ip-random:0.03", str(SHIPPED),
                                  "trim:0.2:0.2:ip", "trim:0.1:gated-stance:0.1:0.4:0.1:0:0:0.8:0.79:"
                                                     "config/models/go1_footholds.slfn"])
def test_another_robot_runs_the_same_in_the_engine(name):
    """Go1 (its own leg order FR, FL, RR, RL: right legs 0 and 2; the hip flexion joint beside the
    abduction axis; its CoM balanced, ``balance_com``) in the engine is Go1 on the serial path, bit for
    bit: the kernels take the legs' sides, ends, offsets and the CoM offset from the robot."""
    from sim_bridge.config import sim_config_for

    config = sim_config_for("go1")
    assert config.controller.balance_com
    cases = sample_cases(3, 1, ProtocolParameters(impulse_scale=1.0, warmup_s=1.0, duration_s=1.5,
                                                  ix_range_kgmps=(-9.8, 9.8), iy_range_kgmps=(0.0, 7.3)))
    results = RolloutEngine(config, batch_size=3).run([(c, make_policy(name)) for c in cases])
    serial = Simulation(config, policy=make_policy(name))
    for case, got in zip(cases, results):
        _same(got, serial.run(case))
    assert serial.robot.legs == ("FR", "FL", "RR", "RL")
    assert name != "ip" or not any(r.failed for r in results)  # (3 cm random steps may topple the small robot)


def test_a_gained_correction_model_runs_the_same_in_the_engine(engine, serial, tmp_path):
    """A card's correction_gain (elm_footstep.policy.card_correction_gain) reaches the engine's learned
    stage: its rollouts are the serial path's, and not the ungained model's."""
    from dataclasses import replace

    from elm_footstep.opelm import load_model, save_model

    model = load_model(SHIPPED)
    gained = save_model(replace(model, card={**model.card, "correction_gain": "3.0"}), tmp_path / "gained.slfn")
    plain = save_model(replace(model, card={**model.card, "correction_gain": "1.0"}), tmp_path / "plain.slfn")
    cases = _cases(3, seed=2)
    got = engine.run([(c, make_policy(str(gained))) for c in cases])
    ungained = engine.run([(c, make_policy(str(plain))) for c in cases])
    assert all(g.cost != u.cost for g, u in zip(got, ungained))
    serial.policy = make_policy(str(gained))
    for case, g in zip(cases, got):
        _same(g, serial.run(case))
