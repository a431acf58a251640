"""The trainer's bags and dataset: the recorded rollout is the controller's, the mirror symmetry,
damaged bags skipped by name, sparsification, warm starts and presets."""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from elm_footstep.protocol import ProtocolParameters

from sim_bridge import Case, CorrectedPolicy, Impulse, InvertedPendulumPolicy, Simulation

from elm_footstep.bags import BagWriter
from elm_footstep.trainer import (TrainerPreset, bag_tuples, build_dataset, load_preset, make_waves, record_rollout,
                                  sample_campaign, sparsify, split_bags, warm_start)
from elm_footstep.trainer.recording import write_solution
from elm_footstep.trainer.presets import FIT_FIELDS

SWAP = {0: 1, 1: 0, 2: 3, 3: 2}


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


def _short_case(iy: float = 6.0, wz: float = 0.2, phase: float = 0.0, ix: float = 5.0) -> Case:
    return Case(command=(0.3, 0.0, wz), impulse=Impulse(ix, iy, 1.0), warmup_s=1.0, duration_s=0.6,
                initial_cycle_phase=phase)


def _record(sim, path: Path, case: Case, policy, compression: str = "zstd"):
    with BagWriter(path, compression=compression) as bag:
        rec = record_rollout(sim, case, policy, bag)
        write_solution(bag, getattr(policy, "corrections", np.zeros((0, 2))), getattr(policy, "first_event", 0),
                       {"window_start_s": case.window_start_s}, int(rec.end_time_s * 1e9))
    return rec


def test_recorded_bag_is_the_controllers_rollout(sim, tmp_path):
    case = _short_case()
    first = sim.run(case).first_window_swing_event
    policy = CorrectedPolicy(InvertedPendulumPolicy(), [[0.03, -0.02], [0.0, 0.04], [-0.02, 0.0], [0.01, 0.01]],
                             first - 1)
    rec = _record(sim, tmp_path / "bag", case, policy)
    sim.policy = InvertedPendulumPolicy()
    again = sim.run(case)
    sim.policy = policy  # same ticks as Simulation.run: same end and failure
    costed = sim.run(case, record_footholds=True)
    assert rec.failure_reason == costed.failure_reason and abs(rec.end_time_s - costed.sim_time_s) < 1e-9
    assert again.cost != costed.cost  # the corrections change the rollout (so the comparison means something)
    ctrl = rec.controller_footholds
    t = bag_tuples(tmp_path / "bag", window_only=False)
    # every controller foothold request (a swing leg at a tick) is a bag tuple with the same features and foothold
    from elm_footstep.features import mirror_action, mirror_features
    index = {(int(round(s * 1e9)), int(leg)): i for i, (s, leg) in enumerate(zip(ctrl["time_s"], ctrl["leg"]))}
    matched = 0
    window_ns = int(round(case.window_start_s * 1e9))
    for j, (stamp, leg) in enumerate(zip(t.stamp_ns, t.leg)):
        i = index.get((int(stamp), int(leg)))
        if i is None or stamp < case.window_start_s * 1e9:
            continue  # a swing leg in early touchdown is not asked; before the window the command still ramps
        matched += 1
        np.testing.assert_allclose(t.X[j], mirror_features(ctrl["features"][i], int(leg)), atol=1e-9)
        np.testing.assert_allclose(t.a[j], mirror_action(ctrl["foothold"][i], int(leg)), atol=1e-12)
    in_window = sum(int(round(s * 1e9)) >= window_ns for s in ctrl["time_s"])
    assert matched == in_window and matched > 100
    # the window filter keeps only states from the impulse on
    tw = bag_tuples(tmp_path / "bag")
    assert tw.stamp_ns.min() >= int(case.window_start_s * 1e9) and 0 < len(tw.X) < len(t.X)


def test_recorded_messages_are_the_message_builders(sim, tmp_path):
    """The bag's per-tick messages (written from refilled templates) are byte for byte the bag codec's
    encoding of elm_footstep.messages' builders of each tick's snapshot, in the same order and stamps as
    a bag written message by message."""
    from elm_footstep import messages as M
    from elm_footstep.bags import BagReader
    from elm_footstep.trainer import recording as R

    case = _short_case()
    policy = CorrectedPolicy(InvertedPendulumPolicy(), [[0.02, 0.01], [-0.01, 0.03]], 2)
    _record(sim, tmp_path / "bag", case, policy)
    ip_rule = InvertedPendulumPolicy()
    with BagWriter(tmp_path / "reference") as ref:  # the same ticks, each message built and encoded
        def write(tick, failure):
            snap, st = R.snapshot(sim), sim.controller.state
            stamp = int(round(snap.time_s * 1e9))
            for topic, msg in ((R.TOPIC_CLOCK, M.clock(snap.time_s)), (R.TOPIC_ODOM, M.odometry(snap)),
                               (R.TOPIC_JOINTS, M.joint_state(snap)), (R.TOPIC_IMU, M.imu(snap)),
                               (R.TOPIC_GAIT, M.gait_state(snap))):
                ref.write(topic, msg, stamp)
            for topic, rule in ((R.TOPIC_FOOTHOLDS, policy), (R.TOPIC_IP_FOOTHOLDS, ip_rule)):
                ref.write(topic, M.footholds(np.array([rule.foothold(st, leg) for leg in range(4)]), snap.time_s),
                          stamp)

        sim.policy = policy
        sim.run(case, on_tick=write)
    per_tick = [R.TOPIC_CLOCK, R.TOPIC_ODOM, R.TOPIC_JOINTS, R.TOPIC_IMU, R.TOPIC_GAIT, R.TOPIC_FOOTHOLDS,
                R.TOPIC_IP_FOOTHOLDS]
    got = list(BagReader(tmp_path / "bag").messages(per_tick, decode="raw"))
    want = list(BagReader(tmp_path / "reference").messages(decode="raw"))
    assert len(got) == len(want) > 7 * 200 and got == want


def test_left_right_mirrored_case_gives_mirrored_pairs(sim, tmp_path):
    # mirror: I_y -> -I_y, omega_z -> -omega_z, and the gait half a cycle on (LF+RH <-> RF+LH)
    _record(sim, tmp_path / "a", _short_case(iy=6.0, wz=0.2, phase=0.0), InvertedPendulumPolicy())
    _record(sim, tmp_path / "b", _short_case(iy=-6.0, wz=-0.2, phase=0.5), InvertedPendulumPolicy())
    ta, tb = bag_tuples(tmp_path / "a"), bag_tuples(tmp_path / "b")
    assert len(ta.X) == len(tb.X) > 100
    where = {(int(s), int(leg)): i for i, (s, leg) in enumerate(zip(ta.stamp_ns, ta.leg))}
    pairs = [(where[(int(s), SWAP[int(leg)])], j) for j, (s, leg) in enumerate(zip(tb.stamp_ns, tb.leg))]
    assert len(pairs) == len(tb.X)
    ia, ib = np.array(pairs).T
    # the mirrored leg of the mirrored run sees the same (mirrored) state and gets the same (mirrored) foothold
    np.testing.assert_allclose(ta.X[ia], tb.X[ib], atol=1e-8)
    np.testing.assert_allclose(ta.a[ia], tb.a[ib], atol=1e-8)
    assert np.abs(ta.X[:, 1]).max() > 0.05 and np.abs(ta.a[:, 1]).max() > 0.01  # lateral motion: not trivially zero


def test_damaged_parts_of_bags_are_skipped_by_name(sim, tmp_path, caplog):
    from elm_footstep.trainer import bag_tuples

    paths = []
    for k in range(4):
        p = tmp_path / f"case_{k:05d}"
        _record(sim, p, _short_case(ix=2.0 * k), InvertedPendulumPolicy())
        paths.append(p)
    whole = {p.name: bag_tuples(p, window_only=False) for p in paths}
    truncated = next(paths[1].glob("*.mcap"))
    truncated.write_bytes(truncated.read_bytes()[: truncated.stat().st_size // 2])
    corrupt = next(paths[2].glob("*.mcap"))
    data = bytearray(corrupt.read_bytes())
    mid = len(data) // 3
    data[mid:mid + 64] = bytes(64)
    corrupt.write_bytes(bytes(data))
    (tmp_path / "case_00004").mkdir()  # no bag at all
    with caplog.at_level(logging.WARNING, logger="elm_footstep.trainer.dataset"):
        ds = build_dataset(paths + [tmp_path / "case_00004"], threshold=0.5, test_fraction=0.5, seed=0)
    assert sorted(p.name for p, _ in ds.damaged) == ["case_00001", "case_00002"]
    assert [p.name for p, _ in ds.skipped] == ["case_00004"]
    for (p, why), mcap in zip(sorted(ds.damaged), (truncated, corrupt)):
        assert str(mcap) in why and "at byte" in why  # names the file and where the damage starts
        assert any(p.name in r.getMessage() and "damaged" in r.getMessage() for r in caplog.records), p
    # the damaged bags give their tuples before the damage: a prefix of the intact bag's (window unknown)
    for p in paths[1:3]:
        part = bag_tuples(p, window_only=False, strict=False)
        assert 0 < len(part.X) < len(whole[p.name].X) and part.damage is not None
        np.testing.assert_array_equal(part.X, whole[p.name].X[:len(part.X)])
        np.testing.assert_array_equal(part.a, whole[p.name].a[:len(part.a)])
    assert sorted(p.name for p in ds.train_bags + ds.test_bags) == [p.name for p in paths]
    assert len(ds.X_train) > 0 and len(ds.X_test) > 0 and ds.raw_train_tuples >= len(ds.X_train)
    # read by two worker processes: the same dataset, the same bags named damaged and skipped
    par = build_dataset(paths + [tmp_path / "case_00004"], threshold=0.5, test_fraction=0.5, seed=0, workers=2)
    assert (par.damaged, par.skipped, par.train_bags, par.test_bags) == (ds.damaged, ds.skipped, ds.train_bags, ds.test_bags)
    for a, b in ((par.X_train, ds.X_train), (par.a_train, ds.a_train), (par.X_test, ds.X_test), (par.a_test, ds.a_test)):
        np.testing.assert_array_equal(a, b)


def test_sparsify_keeps_distinct_states_only():
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(20, 12)) * 10
    X = np.repeat(centres, 50, axis=0) + 1e-4 * rng.normal(size=(1000, 12))
    keep = sparsify(X, threshold=0.05)
    assert keep.size == 20 and sorted(X[keep, 0].round(2).tolist()) == sorted(centres[:, 0].round(2).tolist())
    Z = rng.normal(size=(3000, 12))
    k1, k2 = sparsify(Z, 2.0), sparsify(Z, 3.0)
    assert 0 < k2.size < k1.size < 3000
    with pytest.raises(ValueError):
        sparsify(Z, 0.0)


def test_sparsify_is_the_greedy_rule_whatever_the_chunk():
    # the plain rule: a state is kept when it lies >= threshold from every state kept before it (whitened)
    rng = np.random.default_rng(1)
    X = np.cumsum(rng.normal(size=(4000, 3)), axis=0) * 0.05 + rng.normal(size=(4000, 3))  # trajectories' drift
    mu, L = X.mean(0), np.linalg.cholesky(np.cov(X, rowvar=False) + 1e-9 * np.eye(3))
    Z = np.linalg.solve(L, (X - mu).T).T
    expected: list[int] = []
    for i, z in enumerate(Z):
        if not expected or np.linalg.norm(Z[expected] - z, axis=1).min() >= 0.3:
            expected.append(i)
    assert len(expected) > 200  # enough kept states that the k-d trees are rebuilt several times
    for chunk in (7, 64, 2048):
        assert sparsify(X, 0.3, chunk=chunk).tolist() == expected


def test_averaged_targets_are_each_kept_states_neighbourhood_mean():
    """With sparsify_average each kept tuple's target is the mean of the targets of the tuples whose
    nearest kept state it is (brute force in whitened space here); noise around each centre averages out."""
    from elm_footstep.trainer.dataset import averaged_targets

    rng = np.random.default_rng(2)
    centres = rng.normal(size=(15, 12)) * 10
    truth = rng.normal(size=(15, 2))
    X = np.repeat(centres, 40, axis=0) + 1e-3 * rng.normal(size=(600, 12))
    a = np.repeat(truth, 40, axis=0) + 0.1 * rng.normal(size=(600, 2))  # one noisy "optimum" per tuple
    keep = sparsify(X, threshold=0.05)
    avg = averaged_targets(X, a, keep)
    assert keep.size == 15 and avg.shape == (15, 2)
    mu, L = X.mean(0), np.linalg.cholesky(np.cov(X, rowvar=False) + 1e-9 * np.eye(12))
    Z = np.linalg.solve(L, (X - mu).T).T
    nearest = np.argmin(((Z[:, None, :] - Z[keep][None, :, :]) ** 2).sum(-1), axis=1)
    np.testing.assert_allclose(avg, [a[nearest == k].mean(0) for k in range(keep.size)], atol=1e-12)
    err_avg = np.abs(avg - truth[keep // 40]).mean()
    err_one = np.abs(a[keep] - truth[keep // 40]).mean()
    assert err_avg < 0.5 * err_one  # 40 draws averaged: about 1/6 of one draw's error
    assert averaged_targets(X, a, keep[:0]).shape == (0, 2)


def test_split_holds_out_whole_bags():
    bags = [Path(f"b{i}") for i in range(10)]
    train, test = split_bags(bags, 0.2, seed=3)
    assert len(test) == 2 and not set(train) & set(test) and set(train) | set(test) == set(bags)
    assert split_bags(bags, 0.2, seed=3) == (train, test)
    with pytest.raises(ValueError):
        split_bags(bags[:1], 0.2, 0)


def test_waves_grow_with_the_impulse_and_warm_starts_use_neighbours():
    preset = load_preset("small")
    cases = sample_campaign(preset, seed=1)
    assert len(cases) == preset.n_cases and cases == sample_campaign(preset, seed=1)
    waves = make_waves(cases, preset.wave_size)
    mags = [c.magnitude_kgmps for w in waves for c in w]
    assert mags == sorted(mags) and sum(len(w) for w in waves) == len(cases)
    key = np.zeros(6)
    solved = [(np.full(6, 5.0), np.full(4, 9.0)), (np.full(6, 0.1), np.ones(4)), (np.full(6, 0.2), 3 * np.ones(4))]
    x0 = warm_start(key, solved, k=2)
    assert 1.0 < x0[0] < 3.0  # a blend of the two nearest, not the far one
    assert warm_start(key, [], 2) is None


def test_presets_load_and_bad_ones_are_refused(tmp_path):
    for name in ("tiny", "small", "paper"):
        p = load_preset(name)
        assert p.name == name and p.opt_duration_s <= p.protocol.duration_s
    assert load_preset("paper").n_cases == 880 and load_preset("paper").n_sigmoid == 30000
    assert load_preset("paper").n_kernels == 1000
    with pytest.raises(ValueError, match="unknown preset"):
        load_preset("huge")
    bad = tmp_path / "t.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    presets:\n      x:\n        n_casez: 3\n")
    with pytest.raises(ValueError, match="n_casez"):
        load_preset("x", bad)
    with pytest.raises(ValueError, match="opt_duration_s"):
        TrainerPreset(protocol=ProtocolParameters(duration_s=1.0), opt_duration_s=2.0)
    # the preset holds its protocol: the file's block, the flat form of the trainer node's parameters
    small = load_preset("small")
    assert small.protocol == ProtocolParameters(impulse_scale=3.0)
    assert small.flat()["protocol.impulse_scale"] == 3.0
    assert TrainerPreset.from_mapping("small", small.flat()) == small
    with pytest.raises(ValueError, match="protocol: unknown key 'impulse_scael'"):
        TrainerPreset.from_mapping("x", {"protocol": {"impulse_scael": 3.0}})


def test_the_comparison_presets_run_the_shipped_campaigns_cases():
    """medium_tuned_budget, medium_tuned_restarts, medium_tuned_robust and medium_tuned_repeat differ from medium_tuned (the preset of the
    model shipped until 2026-12-25) in how a case is optimised only: at the same seed they draw the same cases around the same
    base rule, so their optima and models compare case for case (docs/results.md)."""
    from elm_footstep.policies import preset_base_name
    from elm_footstep.trainer.campaign import sample_campaign

    shipped = load_preset("medium_tuned")
    cases = [c.case for c in sample_campaign(shipped, 5)]
    for name in ("medium_tuned_budget", "medium_tuned_restarts", "medium_tuned_robust", "medium_tuned_repeat"):
        other = load_preset(name)
        assert preset_base_name(other) == preset_base_name(shipped) and other.target == shipped.target
        assert other.correction_penalty == shipped.correction_penalty
        assert [c.case for c in sample_campaign(other, 5)] == cases
    robust = load_preset("medium_tuned_robust")
    assert (robust.robust_variants, robust.robust_impulse_frac, robust.robust_time_s) == (4, 0.1, 0.01)
    assert (robust.n_events, robust.events_before_impact, robust.max_evals) == (2, 2, 100)
    # medium_tuned_restarts: medium_tuned_budget with restarts where a search stalls, nothing else
    budget = load_preset("medium_tuned_budget")
    assert dataclasses.replace(shipped, name=budget.name, max_evals=300) == budget
    assert dataclasses.replace(budget, name="medium_tuned_restarts", restarts=3) == load_preset("medium_tuned_restarts")
    # medium_tuned_repeat: bench optimise's setting of repeatability 0.47, the shipped campaign otherwise
    repeat = load_preset("medium_tuned_repeat")
    assert dataclasses.replace(shipped, name=repeat.name, robust_variants=4, n_events=2, max_evals=200,
                               patience_generations=12) == repeat
    # medium_tuned_all: the same cases with every impulse turned to a direction of its own
    every = load_preset("medium_tuned_all")
    assert every.protocol.directions == "all" and shipped.protocol.directions == "half"
    assert dataclasses.replace(every.protocol, directions="half") == shipped.protocol
    assert dataclasses.replace(every, name=shipped.name, protocol=shipped.protocol) == shipped
    turned = [c.case for c in sample_campaign(every, 5)]
    assert len(turned) == len(cases)
    for a, b in zip(turned, cases):
        assert (a.command, a.initial_cycle_phase, a.run_seed) == (b.command, b.initial_cycle_phase, b.run_seed)
        assert a.impulse.time_s == b.impulse.time_s
        assert np.hypot(a.impulse.ix_kgmps, a.impulse.iy_kgmps) == pytest.approx(np.hypot(b.impulse.ix_kgmps,
                                                                                        b.impulse.iy_kgmps))
    assert all(b.impulse.iy_kgmps >= 0.0 for b in cases)  # the paper's half-plane, the other half by the mirror
    assert sum(a.impulse.iy_kgmps < 0.0 for a in turned) > len(turned) // 4
    # medium_narrow: the same cases and optimiser around the 10 cm stance that walks inside the nominal bounds
    narrow = load_preset("medium_narrow")
    assert preset_base_name(narrow) == "ip-stance:0.1:0.015:-0.025:0.9:0.85"
    assert dataclasses.replace(narrow, name=shipped.name, base_outward_m=shipped.base_outward_m) == shipped
    assert [c.case for c in sample_campaign(narrow, 5)] == cases
    # medium_tuned_quiet: the same campaign with every rollout behind the shipped policy's quiet stance and gate
    quiet = load_preset("medium_tuned_quiet")
    assert quiet.optimise_behind_gate and quiet.quiet_card() == {"quiet_rule": "ip-stance:0.14:0.01:-0.015:0.9:0.85",
                                                                 "quiet_gate_mps": "0.25 0.35"}
    assert dataclasses.replace(quiet, name=shipped.name, quiet_rule=shipped.quiet_rule,
                               quiet_gate_mps=shipped.quiet_gate_mps, optimise_behind_gate=False) == shipped
    assert [c.case for c in sample_campaign(quiet, 5)] == cases
    # medium_tuned_ensemble: the same campaign, fitted as an ensemble: fit fields only, so it refits those bags
    ensemble = load_preset("medium_tuned_ensemble")
    assert (ensemble.ensemble, ensemble.n_kernels) == (8, 800)
    assert dataclasses.replace(ensemble, name=shipped.name, ensemble=1, n_kernels=shipped.n_kernels) == shipped
    assert {"ensemble", "n_kernels"} <= FIT_FIELDS


def test_optimisations_that_fell_are_not_imitated(sim, tmp_path):
    paths = []
    for k in range(4):
        p = tmp_path / f"case_{k:05d}"
        case = _short_case(ix=2.0 * k)
        with BagWriter(p) as bag:
            rec = record_rollout(sim, case, InvertedPendulumPolicy(), bag)
            write_solution(bag, np.zeros((0, 2)), 0, {"window_start_s": case.window_start_s, "failed": k == 2},
                           int(rec.end_time_s * 1e9))
        paths.append(p)
    assert bag_tuples(paths[2]).case_failed and not bag_tuples(paths[1]).case_failed
    # an IP-rule bag: the IP rule recomputed from the messages is the recorded foothold, correction 0
    t = bag_tuples(paths[1])
    np.testing.assert_allclose(t.targets("ip_correction"), 0.0, atol=1e-9)
    np.testing.assert_array_equal(t.targets("foothold"), t.a)
    with pytest.raises(ValueError, match="unknown target"):
        t.targets("torques")
    ds = build_dataset(paths, threshold=0.5, test_fraction=0.34, seed=0)
    assert [p.name for p in ds.failed_cases] == ["case_00002"]
    avg = build_dataset(paths, threshold=0.5, test_fraction=0.34, seed=0, average_targets=True)
    np.testing.assert_array_equal(avg.X_train, ds.X_train)  # the same kept states, their targets averaged
    assert avg.a_train.shape == ds.a_train.shape and not np.array_equal(avg.a_train, ds.a_train)
    assert paths[2] not in ds.train_bags + ds.test_bags and len(ds.train_bags) + len(ds.test_bags) == 3
    assert ds.figures()["failed_case_bags"] == 1.0
    kept = build_dataset(paths, threshold=0.5, test_fraction=0.34, seed=0, use_failed_cases=True,
                         target="ip_correction")
    assert kept.failed_cases == [] and len(kept.train_bags) + len(kept.test_bags) == 4
    assert kept.target == "ip_correction" and np.abs(kept.a_train).max() < 1e-9


def test_base_correction_targets_are_the_footholds_minus_the_base_rules(sim, tmp_path):
    """A bag recorded under a base rule (fore and hind legs offset apart): its base_correction targets are
    zero (the rule recomputed from the messages is the recorded foothold), its ip_correction targets are
    not; the dataset needs the rule's name and writes it for the card."""
    from sim_bridge import stance_rule

    from elm_footstep.policies import make_policy

    spec = "ip-stance:0.1:0.03:-0.04:0.9:0.8"
    paths = []
    for k in range(3):
        p = tmp_path / f"case_{k:05d}"
        case = _short_case(ix=3.0 * k)
        with BagWriter(p) as bag:
            rec = record_rollout(sim, case, stance_rule(0.1, 0.03, -0.04, 0.9, 0.8), bag)
            write_solution(bag, np.zeros((0, 2)), 0, {"window_start_s": case.window_start_s, "failed": False},
                           int(rec.end_time_s * 1e9))
        paths.append(p)
    t = bag_tuples(paths[0], base_rule=make_policy(spec))
    np.testing.assert_allclose(t.targets("base_correction"), 0.0, atol=1e-9)
    ip_corr = t.targets("ip_correction")
    fore, hind = np.isin(t.leg, (0, 1)), np.isin(t.leg, (2, 3))
    assert ip_corr[fore, 0].mean() - ip_corr[hind, 0].mean() > 0.05  # 3 cm + 4 cm apart, and other gains
    with pytest.raises(ValueError, match="needs the base rule"):
        bag_tuples(paths[0]).targets("base_correction")
    ds = build_dataset(paths, threshold=0.5, test_fraction=0.34, seed=0, target="base_correction",
                       base_rule_spec=spec)
    assert ds.base_rule == spec and np.abs(ds.a_train).max() < 1e-9 and np.abs(ds.a_test).max() < 1e-9
    with pytest.raises(ValueError, match="needs base_rule_spec"):
        build_dataset(paths, threshold=0.5, test_fraction=0.34, seed=0, target="base_correction")
    with pytest.raises(ValueError, match="would move the footholds off that rule"):
        TrainerPreset(target="base_correction", base_model="m.slfn", base_outward_m=0.05)
    assert load_preset("medium_tuned").target == "base_correction"


def _constant_correction_model(path: Path, card: dict) -> Path:
    """A model file whose network outputs the same correction (0.01, -0.005) m on every state."""
    from elm_footstep.opelm import SLFN, KernelSet, save_model

    d = 12
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 np.zeros((d, 2)), np.zeros(2), np.zeros(d), np.ones(d), np.array([0.01, -0.005]), np.ones(2))
    model.card = card
    return save_model(model, path)


def test_a_campaign_around_a_model_of_corrections_learns_the_whole_correction_to_its_rule(sim, tmp_path):
    """base_correction around a base_model (one DAgger-style round, medium_tuned_dagger): the target is measured
    from the rule the base model's card names, so a bag recorded under that model -- its corrections x its
    card's gain on its rule, no correction of the case's own -- has the model's scaled corrections as its
    targets; a base model that is no model of corrections to a rule, or a missing one, is refused naming it."""
    import json
    from dataclasses import replace

    from elm_footstep.trainer.campaign import MANIFEST, _check_manifest, base_model_digest, base_policy
    from elm_footstep.trainer.pipeline import base_correction_rule

    spec = "ip-stance:0.1:0.03:-0.04:0.9:0.8"
    path = _constant_correction_model(tmp_path / "base.slfn", {"target": "base_correction", "base_rule": spec,
                                                               "correction_gain": "2.0"})
    preset = replace(load_preset("tiny"), base_model=str(path), target="base_correction")
    assert base_correction_rule(preset) == spec
    assert base_correction_rule(load_preset("tiny")) == "ip-stance:0.0:0.0:0.0:1.1:1.1"  # no base model: its own rule
    bags = []
    for k in range(3):
        bag = tmp_path / f"case_{k:05d}"
        _record(sim, bag, _short_case(ix=3.0 * k), base_policy(preset))
        bags.append(bag)
    ds = build_dataset(bags, threshold=0.5, test_fraction=0.34, seed=0, target="base_correction",
                       base_rule_spec=base_correction_rule(preset))
    assert ds.base_rule == spec and len(ds.a_train) > 10
    np.testing.assert_allclose(ds.a_train, np.tile([0.02, -0.01], (len(ds.a_train), 1)), atol=1e-9)
    ip = build_dataset(bags, threshold=0.5, test_fraction=0.34, seed=0, target="ip_correction")
    assert np.abs(ip.a_train - 0.02).max() > 0.01  # measured from the IP rule the targets are others
    other = _constant_correction_model(tmp_path / "ip.slfn", {"target": "ip_correction"})
    with pytest.raises(ValueError, match=r"needs a model of corrections to a base rule \(its card: target 'ip_correction'"):
        base_correction_rule(replace(preset, base_model=str(other)))
    with pytest.raises(ValueError, match="nowhere.slfn'?, which cannot be read"):
        base_correction_rule(replace(preset, base_model=str(tmp_path / "nowhere.slfn")))
    # the manifest records the base model's digest: a campaign does not resume around another file of that name
    (tmp_path / "camp").mkdir()
    digest = base_model_digest(preset)
    (tmp_path / "camp" / MANIFEST).write_text(json.dumps({"preset": preset.as_dict(), "seed": 1,
                                                          "base_model_sha256": digest}))
    _check_manifest(tmp_path / "camp", preset, 1)
    _constant_correction_model(path, {"target": "base_correction", "base_rule": spec, "correction_gain": "3.0"})
    assert base_model_digest(preset) != digest
    with pytest.raises(ValueError, match="was optimised around another"):
        _check_manifest(tmp_path / "camp", preset, 1)
    with pytest.raises(FileNotFoundError, match="base_model .* is no file"):
        base_model_digest(replace(preset, base_model=str(tmp_path / "nowhere.slfn")))
    dagger = load_preset("medium_tuned_dagger")
    assert dagger.base_model == "config/models/starleth_footholds_medium_tuned.slfn" and dagger.optimise_behind_gate
    assert base_correction_rule(dagger) == "ip-stance:0.18:0.015:-0.025:0.9:0.85"  # the file is there
    # the second round differs from the first in its base model alone (and is run on other cases: its seed)
    assert replace(load_preset("medium_tuned_dagger2"), name="medium_tuned_dagger",
                   base_model=dagger.base_model) == dagger
    # two such rounds (around two models of corrections to one rule) are fitted together by design
    from elm_footstep.trainer.pipeline import _rounds_of_one_rule

    second = _constant_correction_model(tmp_path / "second.slfn", {"target": "base_correction", "base_rule": spec})
    assert _rounds_of_one_rule(preset, spec, replace(preset, base_model=str(second))) == spec
    elsewhere = _constant_correction_model(tmp_path / "elsewhere.slfn", {"target": "base_correction",
                                                                        "base_rule": "ip-stance:0.1:0.0:0.0:1.0:1.0"})
    assert _rounds_of_one_rule(preset, spec, replace(preset, base_model=str(elsewhere))) == ""
    assert _rounds_of_one_rule(preset, spec, load_preset("medium_tuned")) == ""  # a base rule, not a learned policy
    assert _rounds_of_one_rule(preset, spec, replace(preset, base_model=str(tmp_path / "gone.slfn"))) == ""


def test_prune_keeps_only_the_corrections_that_pay():
    from elm_footstep.trainer.campaign import prune

    want = np.array([0.05, -0.02, 0.0, 0.0, 0.0, 0.0])

    def cost(x):  # only the first vector matters; the others are the optimiser's noise
        return 1000.0 + 1e5 * float(np.sum((x[:2] - want[:2]) ** 2))
    noisy = want + np.array([0.001, -0.001, 0.03, -0.02, 0.01, 0.04])
    history = [cost(noisy)]
    x, f = prune(cost, noisy, cost(noisy), tolerance=0.01, history=history)
    np.testing.assert_array_equal(x[2:], 0.0)  # the noise is gone
    np.testing.assert_allclose(x[:2], noisy[:2])  # the vector that pays stays (halving it costs too much)
    assert f == pytest.approx(cost(x)) and len(history) == 1 + 3 + 1
    assert all(a >= b for a, b in zip(history, history[1:]))
    zero, f0 = prune(cost, np.zeros(6), 5.0, 0.01)
    assert not zero.any() and f0 == 5.0


def test_a_campaign_can_refine_a_learned_policy(tmp_path):
    from dataclasses import replace

    from elm_footstep.opelm import SLFN, KernelSet, save_model
    from elm_footstep.policy import SLFNFootholdPolicy
    from elm_footstep.trainer import train
    from elm_footstep.trainer.campaign import base_policy

    d = 12
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 np.zeros((d, 2)), np.zeros(2), np.zeros(d), np.ones(d), np.zeros(2), np.ones(2))
    model.card = {"target": "ip_correction"}
    path = save_model(model, tmp_path / "base.slfn")
    tiny = load_preset("tiny")
    assert isinstance(base_policy(tiny), InvertedPendulumPolicy)
    pol = base_policy(replace(tiny, base_model=str(path)))
    assert isinstance(pol, SLFNFootholdPolicy) and pol.target == "ip_correction"
    assert "base_model" in tiny.campaign_dict()  # another base policy is another campaign
    assert load_preset("small_refine").base_model.endswith("model.slfn")
    from sim_bridge import StanceOffsetPolicy

    wide = base_policy(replace(tiny, base_outward_m=0.12))  # a wider stance under the corrections
    assert isinstance(wide, StanceOffsetPolicy) and wide.outward_m == 0.12
    assert isinstance(wide.base, InvertedPendulumPolicy)
    wide_learned = base_policy(replace(tiny, base_model=str(path), base_outward_m=0.05))
    assert isinstance(wide_learned.base, SLFNFootholdPolicy)
    assert load_preset("medium_wide").base_outward_m == 0.12
    tuned = base_policy(replace(tiny, base_outward_m=0.1, base_forward_m=(0.02, -0.03), base_gain=(0.9, 0.8)))
    assert isinstance(tuned, StanceOffsetPolicy) and (tuned.forward_front_m, tuned.forward_hind_m) == (0.02, -0.03)
    assert (tuned.base.feedback_gain, tuned.base.lateral_gain) == (0.9, 0.8)
    longer = base_policy(replace(tiny, base_forward_m=(0.02, 0.0)))  # an offset alone also wraps the rule
    assert isinstance(longer, StanceOffsetPolicy) and longer.outward_m == 0.0
    assert tiny.base_gain == (InvertedPendulumPolicy.feedback_gain,) * 2  # the rule's own gain by default
    with pytest.raises(ValueError, match="base_forward_m"):
        replace(tiny, base_forward_m=(0.3, 0.0))
    with pytest.raises(ValueError, match="base_gain"):
        replace(tiny, base_gain=(-1.0, 1.0))
    with pytest.raises(ValueError, match="base_gain applies to the IP rule"):
        replace(tiny, base_model=str(path), base_gain=(0.9, 0.9))
    from elm_footstep.trainer.presets import TrainerPreset

    read = TrainerPreset.from_mapping("t", {"base_forward_m": [0.015, -0.025], "base_gain": [0.9, 0.85]})
    assert read.base_forward_m == (0.015, -0.025) and read.base_gain == (0.9, 0.85)
    for bad in (0.3, float("nan")):
        with pytest.raises(ValueError, match="base_outward_m"):
            replace(tiny, base_outward_m=bad)
    with pytest.raises(FileNotFoundError, match="no campaign bags"):
        train(tiny, tmp_path / "camp", extra_campaigns=[tmp_path / "nowhere"], workers=1)


def test_the_base_policy_is_named_and_read_back_from_a_campaign_manifest(tmp_path):
    import json
    from dataclasses import replace

    from elm_footstep.trainer.pipeline import _campaign_preset, base_description

    tiny = load_preset("tiny")
    assert base_description(tiny) == "the IP rule"
    wide = replace(tiny, base_outward_m=0.12)
    assert base_description(wide) == "the IP rule with every foothold 0.12 m outward"
    assert base_description(replace(tiny, base_model="m.slfn")) == "the learned policy m.slfn"
    tuned = replace(tiny, base_outward_m=0.18, base_forward_m=(0.015, -0.025), base_gain=(0.9, 0.85))
    assert base_description(tuned) == ("the IP rule with k_fb 0.9 forward and 0.85 lateral with every foothold "
                                       "0.18 m outward and 0.015 m (fore legs) and -0.025 m (hind legs) forward")
    (tmp_path / "campaign.json").write_text(json.dumps({"preset": wide.as_dict(), "seed": 1}))
    assert base_description(_campaign_preset(tmp_path)) == base_description(wide)
    assert _campaign_preset(tmp_path / "nowhere") is None  # no manifest: nothing to compare
    (tmp_path / "campaign.json").write_text("{not json")
    assert _campaign_preset(tmp_path) is None


def test_a_bag_of_another_robot_is_read_with_that_robots_legs_hips_and_mirror(tmp_path):
    """A Go1 bag (the trainer writes its robot into custom_data) gives Go1's tuples: the controller's
    features and footholds, mirrored for Go1's right legs (FR, RR: indices 0 and 2); bags of two robots
    do not make one dataset."""
    from elm_footstep.bags.metadata import ROBOT_KEY
    from elm_footstep.features import mirror_action, mirror_features
    from sim_bridge.config import sim_config_for

    go1 = Simulation(sim_config_for("go1"))
    case = Case(command=(0.3, 0.0, 0.2), impulse=Impulse(3.0, 2.0, 1.0), warmup_s=1.0, duration_s=0.6)
    with BagWriter(tmp_path / "go1", custom_data={ROBOT_KEY: "go1"}) as bag:
        rec = record_rollout(go1, case, InvertedPendulumPolicy(), bag)
        write_solution(bag, np.zeros((0, 2)), 0, {"window_start_s": case.window_start_s}, int(rec.end_time_s * 1e9))
    t = bag_tuples(tmp_path / "go1", window_only=False)
    assert t.robot == "go1" and go1.robot.right_legs == (0, 2)
    ctrl = rec.controller_footholds
    index = {(int(round(s * 1e9)), int(leg)): i for i, (s, leg) in enumerate(zip(ctrl["time_s"], ctrl["leg"]))}
    matched = 0
    for j, (stamp, leg) in enumerate(zip(t.stamp_ns, t.leg)):
        i = index.get((int(stamp), int(leg)))
        if i is None or stamp < case.window_start_s * 1e9:
            continue
        matched += 1
        np.testing.assert_allclose(t.X[j], mirror_features(ctrl["features"][i], int(leg), (0, 2)), atol=1e-9)
        np.testing.assert_allclose(t.a[j], mirror_action(ctrl["foothold"][i], int(leg), (0, 2)), atol=1e-12)
    assert matched > 100
    _record(Simulation(), tmp_path / "starleth", _short_case(), InvertedPendulumPolicy())
    with pytest.raises(ValueError, match="different robots"):
        build_dataset([tmp_path / "go1", tmp_path / "starleth"], 0.5, 0.5, 0)


def test_preset_names_are_the_files_presets_and_its_comment_names_them():
    """PRESET_NAMES (the trainer node's preset parameter's choices) lists config/trainer.yaml's presets in their
    order, and the file's ``preset:`` line names every one."""
    import re

    from elm_footstep.trainer.presets import PRESET_NAMES, default_config_path, load_parameters

    assert tuple(load_parameters()["presets"]) == PRESET_NAMES
    comment = re.search(r"^    preset: tiny +# (.*)$", default_config_path().read_text(), re.M).group(1)
    assert tuple(n.strip() for n in comment.split("|")) == PRESET_NAMES
