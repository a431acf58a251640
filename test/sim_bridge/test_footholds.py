"""The IP foothold rule against hand-computed values, and the other foothold policies."""
import math

import numpy as np
import pytest

from sim_bridge.footholds import (FEATURE_NAMES, CorrectedPolicy, ExternalPolicy, FootholdState,
                                  InvertedPendulumPolicy)


def make_state(yaw=0.0):
    st = FootholdState()
    st.yaw_rad = yaw
    st.gravity_mps2 = 9.81
    st.stance_duration_s = 0.3
    st.command_vx_mps = 0.4
    st.base_linear_velocity_world[:] = (0.5, 0.1, 0.0)
    st.hip_velocity_world[0] = (0.7, -0.1, 0.0)
    st.hip_position_world[0] = (0.25, 0.185, 0.41)
    return st


def test_ip_rule_hand_computed():
    st = make_state()
    a = InvertedPendulumPolicy().foothold(st, 0)
    t = math.sqrt(0.41 / 9.81)  # 0.2044 s
    # v_ref = ((0.7 + 0.5)/2, (-0.1 + 0.1)/2) = (0.6, 0.0); ff = 0.4 * 0.3 / 2 = 0.06
    expected = (0.06 + 1.1 * (0.6 - 0.4) * t, 1.1 * (0.0 - 0.0) * t)
    assert a == pytest.approx(expected, abs=1e-12)
    assert a[0] == pytest.approx(0.10497, abs=1e-4)


def test_ip_rule_is_in_the_heading_frame():
    yaw = 0.7
    st = make_state(yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    for arr in (st.base_linear_velocity_world, st.hip_velocity_world[0]):
        arr[:2] = rot @ arr[:2]  # the same motion, seen from a yawed torso
    a = InvertedPendulumPolicy().foothold(st, 0)
    assert a == pytest.approx(InvertedPendulumPolicy().foothold(make_state(), 0), abs=1e-12)


def test_ip_rule_clamps_each_component():
    st = make_state()
    st.base_linear_velocity_world[:] = (5.0, -4.0, 0.0)
    st.hip_velocity_world[0] = (5.0, -4.0, 0.0)
    a = InvertedPendulumPolicy(clamp_m=0.25).foothold(st, 0)
    assert a == pytest.approx((0.25, -0.25))


def test_corrected_policy_adds_per_swing_event():
    st = make_state()
    base = InvertedPendulumPolicy()
    pol = CorrectedPolicy(base, [[0.01, -0.02], [0.03, 0.04]], first_event=5)
    st.swing_event[0] = 6
    assert pol.foothold(st, 0) == pytest.approx(base.foothold(st, 0) + np.array([0.03, 0.04]))
    st.swing_event[0] = 4  # before the first corrected event: the base foothold
    assert pol.foothold(st, 0) == pytest.approx(base.foothold(st, 0))


def test_external_policy_falls_back_when_stale():
    st = make_state()
    pol = ExternalPolicy(max_age_s=0.05)
    st.time_s = 1.0
    pol.set_foothold(0, (0.1, 0.02), stamp_s=0.98)
    assert pol.foothold(st, 0) == pytest.approx((0.1, 0.02))
    st.time_s = 1.2
    assert pol.foothold(st, 0) == pytest.approx(InvertedPendulumPolicy().foothold(st, 0))
    assert pol.stale_count == 1
    with pytest.raises(ValueError):
        pol.set_foothold(0, (float("nan"), 0.0), 1.0)


def test_features_order():
    st = make_state()
    st.base_linear_velocity_body[:] = (1, 2, 3)
    st.base_angular_velocity_body[:] = (4, 5, 6)
    st.base_height_m, st.roll_rad, st.pitch_rad = 7, 8, 9
    st.command_vx_mps, st.command_wz_radps = 10, 11
    st.swing_phase[2] = 12
    assert len(FEATURE_NAMES) == 12
    assert list(st.features(2)) == list(range(1, 13))


def test_fast_foothold_path_never_bypasses_an_override():
    """The controller calls foothold_xy; a subclass that overrides only foothold keeps being asked."""
    from sim_bridge.footholds import foothold_xy_caller

    st = make_state()

    class Shifted(InvertedPendulumPolicy):
        def foothold(self, state, leg):
            return super().foothold(state, leg) + 0.01

    ip = InvertedPendulumPolicy()
    assert foothold_xy_caller(Shifted())(st, 0) == pytest.approx(tuple(ip.foothold(st, 0) + 0.01))
    assert foothold_xy_caller(ip)(st, 0) == tuple(ip.foothold(st, 0))
    pol = CorrectedPolicy(Shifted(), [[0.03, 0.04]], first_event=0)
    st.swing_event[0] = 0
    assert foothold_xy_caller(pol)(st, 0) == tuple(pol.foothold(st, 0))


def test_estimated_state_ip_rule():
    """The IP rule on a delayed, erroneous velocity estimate: exact IP at zero, deterministic per run."""
    from sim_bridge import Case, EstimatedStateIPPolicy, InvertedPendulumPolicy, Simulation

    sim = Simulation()
    case = Case(command=(0.3, 0.0, 0.1), warmup_s=0.6, duration_s=0.6)
    sim.policy = InvertedPendulumPolicy()
    exact = sim.run(case).cost
    sim.policy = EstimatedStateIPPolicy(delay_s=0.0, error_mps=0.0)
    assert sim.run(case).cost == pytest.approx(exact, rel=1e-12)
    sim.policy = EstimatedStateIPPolicy(delay_s=0.04, error_mps=0.15, seed=3)
    first, again = sim.run(case).cost, sim.run(case).cost
    assert first == again and first != pytest.approx(exact, rel=1e-6)  # same error sequence every run
    for bad in (dict(delay_s=-1.0), dict(error_mps=float("nan")), dict(error_correlation_s=0.0)):
        with pytest.raises(ValueError):
            EstimatedStateIPPolicy(**bad)


def test_random_correction_ip_rule():
    """The null model: exact IP at sigma 0, one fixed random vector per swing, the same every run."""
    from sim_bridge import Case, InvertedPendulumPolicy, RandomCorrectionIPPolicy, Simulation

    sim = Simulation()
    case = Case(command=(0.3, 0.0, 0.1), warmup_s=0.6, duration_s=0.6)
    sim.policy = InvertedPendulumPolicy()
    exact = sim.run(case).cost
    sim.policy = RandomCorrectionIPPolicy(sigma_m=0.0)
    assert sim.run(case).cost == pytest.approx(exact, rel=1e-12)
    pol = RandomCorrectionIPPolicy(sigma_m=0.03, seed=2)
    sim.policy = pol
    first, again = sim.run(case).cost, sim.run(case).cost
    assert first == again and first != pytest.approx(exact, rel=1e-6)
    c = np.array([pol.correction(k) for k in range(400)])
    assert np.array_equal(c[5], RandomCorrectionIPPolicy(sigma_m=0.03, seed=2).correction(5))  # from (seed, event)
    assert 0.025 < c.std() < 0.035 and abs(c.mean()) < 0.005
    assert not np.array_equal(c[5], RandomCorrectionIPPolicy(sigma_m=0.03, seed=3).correction(5))
    with pytest.raises(ValueError):
        RandomCorrectionIPPolicy(sigma_m=-0.01)


def test_ip_rule_lateral_gain_and_stance_forward_offsets():
    """lateral_gain changes only the y component of the IP rule; the stance's forward offsets move the fore
    legs' and the hind legs' footholds along the heading, on top of the outward offset."""
    from sim_bridge import InvertedPendulumPolicy, StanceOffsetPolicy
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation(command_timeout_s=0.0)
    live.set_command(0.3, 0.0, 0.1)
    live.sim.robot.data.qvel[1] += 0.4  # a sideways velocity error, so both feedback terms act
    for _ in range(500):
        live.step()
    st = live.sim.controller.state
    ip = InvertedPendulumPolicy()
    assert InvertedPendulumPolicy(lateral_gain=1.1).foothold(st, 0).tolist() == ip.foothold(st, 0).tolist()
    same_gains = InvertedPendulumPolicy(feedback_gain=0.9, lateral_gain=0.9)
    np.testing.assert_allclose(same_gains.foothold(st, 2), InvertedPendulumPolicy(feedback_gain=0.9).foothold(st, 2))
    lat = InvertedPendulumPolicy(lateral_gain=0.5)
    for leg in range(4):
        a, b = ip.foothold(st, leg), lat.foothold(st, leg)
        assert a[0] == b[0]  # forward: k_fb 1.1 in both
        t_pend = np.sqrt((st.hip_position_world[leg, 2] - st.terrain_height_m) / st.gravity_mps2)
        v_ref_y = (b[1] - st.command_vy_mps * 0.5 * st.stance_duration_s) / (0.5 * t_pend)  # (v_ref - v_des)_y
        np.testing.assert_allclose(a[1], st.command_vy_mps * 0.5 * st.stance_duration_s + 1.1 * v_ref_y * t_pend,
                                   atol=1e-12)
        assert abs(a[1] - b[1]) > 1e-4  # the lateral error is there, and the gain acts on it
    long_stance = StanceOffsetPolicy(0.1, base=lat, forward_front_m=0.02, forward_hind_m=-0.03)
    for leg, side, fwd in ((0, 1.0, 0.02), (1, -1.0, 0.02), (2, 1.0, -0.03), (3, -1.0, -0.03)):  # LF, RF, LH, RH
        want = np.clip(lat.foothold(st, leg) + [fwd, side * 0.1], -0.40, 0.40)
        np.testing.assert_allclose(long_stance.foothold(st, leg), want, atol=1e-12)
        assert long_stance.foothold_xy(st, leg) == tuple(long_stance.foothold(st, leg))
    for bad in (float("nan"), 0.5, -0.41):
        with pytest.raises(ValueError, match="forward_hind_m"):
            StanceOffsetPolicy(0.1, forward_hind_m=bad)
    for bad in (float("nan"), -0.1, float("inf")):
        with pytest.raises(ValueError, match="lateral_gain"):
            InvertedPendulumPolicy(lateral_gain=bad)


def test_stance_offset_policy_widens_the_stance_symmetrically():
    """Left legs' footholds move +y, right legs' -y, by the offset, on top of the IP rule; then clamped."""
    from sim_bridge import InvertedPendulumPolicy, Simulation, StanceOffsetPolicy
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation(command_timeout_s=0.0)
    live.set_command(0.3, 0.0, 0.1)
    for _ in range(600):
        live.step()
    st = live.sim.controller.state
    ip = InvertedPendulumPolicy()
    wide = StanceOffsetPolicy(0.05)
    for leg, side in ((0, 1.0), (1, -1.0), (2, 1.0), (3, -1.0)):  # LF, RF, LH, RH
        want = np.clip(ip.foothold(st, leg) + [0.0, side * 0.05], -0.40, 0.40)
        np.testing.assert_allclose(wide.foothold(st, leg), want, atol=1e-12)
    np.testing.assert_allclose(StanceOffsetPolicy(0.0).foothold(st, 1), ip.foothold(st, 1), atol=1e-12)
    for leg in range(4):  # the controller's fast path gives the same numbers
        assert wide.foothold_xy(st, leg) == tuple(wide.foothold(st, leg))
    outer = StanceOffsetPolicy(0.02, base=StanceOffsetPolicy(0.03))  # any base policy
    np.testing.assert_allclose(outer.foothold(st, 0), wide.foothold(st, 0), atol=1e-12)
    assert StanceOffsetPolicy(0.39).foothold(st, 0)[1] <= 0.40
    for bad in (float("nan"), 0.5):
        with pytest.raises(ValueError):
            StanceOffsetPolicy(bad)
    sim = Simulation(policy=wide)  # the controller steps with it
    from sim_bridge import Case
    res = sim.run(Case(command=(0.3, 0.0, 0.0), warmup_s=0.5, duration_s=0.5))
    assert not res.failed


def test_disturbance_gated_policy_blends_from_the_ip_rule_to_its_policy():
    """Below low_mps of velocity error the gate gives the IP rule's footholds exactly, above high_mps its
    policy's, linearly in between; an undisturbed trot stays below the gate, so its rollout is the IP
    rule's bit for bit."""
    from sim_bridge import Case, DisturbanceGatedPolicy, Simulation, StanceOffsetPolicy

    st = make_state()  # v_ref - v* = (0.6 - 0.4, 0.0): e = 0.2 m/s for leg 0
    ip, wide = InvertedPendulumPolicy(), StanceOffsetPolicy(0.1)
    assert DisturbanceGatedPolicy.disturbance_mps(st, 0) == pytest.approx(0.2, abs=1e-12)
    closed = DisturbanceGatedPolicy(wide, 0.25, 0.5)
    assert closed.foothold_xy(st, 0) == ip.foothold_xy(st, 0)
    assert DisturbanceGatedPolicy(wide, 0.0, 0.15).foothold_xy(st, 0) == wide.foothold_xy(st, 0)
    half = DisturbanceGatedPolicy(wide, 0.1, 0.3)  # g = 0.5
    np.testing.assert_allclose(half.foothold(st, 0), 0.5 * (ip.foothold(st, 0) + wide.foothold(st, 0)), atol=1e-12)
    for lo, hi in ((0.3, 0.3), (-0.1, 0.2), (float("nan"), 1.0)):
        with pytest.raises(ValueError, match="low_mps < high_mps"):
            DisturbanceGatedPolicy(wide, lo, hi)
    case = Case(command=(0.4, 0.0, 0.2), warmup_s=1.0, duration_s=1.5)
    gated = Simulation(policy=DisturbanceGatedPolicy(wide, 0.35, 0.7)).run(case)
    plain = Simulation(policy=InvertedPendulumPolicy()).run(case)
    assert (gated.cost, gated.failed) == (plain.cost, plain.failed)
    assert Simulation(policy=wide).run(case).cost != plain.cost  # the policy inside does differ


def test_a_gate_with_another_quiet_rule_hands_over_from_it():
    """``quiet``: the rule below the gate, exactly (a stance rule here, asked as the controller asks it);
    the undisturbed trot is that rule's rollout bit for bit."""
    from sim_bridge import Case, DisturbanceGatedPolicy, Simulation, StanceOffsetPolicy
    from sim_bridge.footholds import stance_rule

    st = make_state()  # e = 0.2 m/s for leg 0
    quiet, wide = stance_rule(0.05, 0.0, 0.0, 0.8, 0.8), StanceOffsetPolicy(0.1, forward_front_m=0.03)
    for leg in range(4):
        assert DisturbanceGatedPolicy(wide, 0.25, 0.5, quiet=quiet).foothold_xy(st, leg) == quiet.foothold_xy(st, leg)
    assert DisturbanceGatedPolicy(wide, 0.0, 0.15, quiet=quiet).foothold_xy(st, 0) == wide.foothold_xy(st, 0)
    half = DisturbanceGatedPolicy(wide, 0.1, 0.3, quiet=quiet)  # g = 0.5
    np.testing.assert_allclose(half.foothold(st, 0), 0.5 * (quiet.foothold(st, 0) + wide.foothold(st, 0)), atol=1e-12)
    case = Case(command=(0.4, 0.0, 0.2), warmup_s=1.0, duration_s=1.5)
    gated = Simulation(policy=DisturbanceGatedPolicy(wide, 0.35, 0.7, quiet=quiet)).run(case)
    alone = Simulation(policy=stance_rule(0.05, 0.0, 0.0, 0.8, 0.8)).run(case)
    assert (gated.cost, gated.failed) == (alone.cost, alone.failed)


def test_a_held_gate_stays_open_for_hold_s_after_it_opened_fully():
    """``hold_s``: g = 1 from a query at which the gate was fully open until hold_s later, whatever e is
    meanwhile; then the gate of e again. A reset, or a query earlier than the hold's time (a new run), ends
    the hold; hold_s 0 (the default) holds nothing."""
    from sim_bridge import DisturbanceGatedPolicy, StanceOffsetPolicy

    st = make_state()  # e = 0.2 m/s for leg 0: fully open in a 0.05-0.15 gate
    ip, wide = InvertedPendulumPolicy(), StanceOffsetPolicy(0.1)
    held, plain = DisturbanceGatedPolicy(wide, 0.05, 0.15, hold_s=0.5), DisturbanceGatedPolicy(wide, 0.05, 0.15)
    st.time_s = 1.0
    assert held.foothold_xy(st, 0) == plain.foothold_xy(st, 0) == wide.foothold_xy(st, 0)
    st.command_vx_mps = 0.6  # e = 0: closed, but held open until 1.5 s
    for t, want in ((1.2, wide), (1.5, wide), (1.51, ip)):
        st.time_s = t
        assert held.foothold_xy(st, 0) == want.foothold_xy(st, 0), t
        assert plain.foothold_xy(st, 0) == ip.foothold_xy(st, 0)
    st.command_vx_mps, st.time_s = 0.4, 2.0
    held.foothold_xy(st, 0)  # open again at 2.0 s
    st.command_vx_mps, st.time_s = 0.6, 0.1  # an earlier time: a new run, no hold
    assert held.foothold_xy(st, 0) == ip.foothold_xy(st, 0)
    st.time_s = 0.2
    assert held.foothold_xy(st, 0) == ip.foothold_xy(st, 0)
    st.command_vx_mps, st.time_s = 0.4, 2.0
    held.foothold_xy(st, 0)
    held.reset()
    st.command_vx_mps, st.time_s = 0.6, 2.1
    assert held.foothold_xy(st, 0) == ip.foothold_xy(st, 0)
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="hold_s must be finite and >= 0"):
            DisturbanceGatedPolicy(wide, 0.05, 0.15, hold_s=bad)


@pytest.mark.parametrize("policy_of", [
    lambda c: InvertedPendulumPolicy(clamp_m=c),
    lambda c: __import__("sim_bridge.footholds").footholds.StanceOffsetPolicy(0.0, clamp_m=c,
                                                                             base=InvertedPendulumPolicy(clamp_m=1e308)),
])
def test_clamp_is_min_of_max_bit_for_bit(policy_of):
    """The rules' clamp (conditional expressions, cheaper than min(max(...)) in the policy node's path)
    gives min(max(v, -c), c) exactly: NaN stays NaN, -0.0 stays -0.0, inf and huge values are clamped."""
    rng = np.random.default_rng(3)
    specials = [float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 0.0, -0.0, 0.25, -0.25]
    clamped, free = policy_of(0.25), policy_of(1e308)
    for _ in range(400):
        st = make_state(float(rng.uniform(-3, 3)))
        for arr in (st.hip_velocity_world, st.base_linear_velocity_world, st.hip_position_world):
            arr[...] = rng.uniform(-3, 3, arr.shape)
            flat = arr.reshape(-1)
            for j in range(flat.size):
                if rng.random() < 0.2:
                    flat[j] = specials[rng.integers(len(specials))]
        for leg in range(4):
            got = clamped.foothold_xy(st, leg)
            want = tuple(min(max(v, -0.25), 0.25) for v in free.foothold_xy(st, leg))
            assert tuple(map(float.hex, got)) == tuple(map(float.hex, want)), (got, want)


def test_velocity_trim_integrates_the_clipped_error_once_per_time_and_saturates():
    """The trim's integral advances only when the state's time moves on, by the clipped heading-frame error
    of the torso times the time since its last advance (the first query only starts the clock); the
    shift saturates at limit_m and the integral stops there (no wind-up); reset forgets it."""
    from sim_bridge import VelocityTrimPolicy

    ip = InvertedPendulumPolicy()
    st = make_state(yaw=0.5)  # torso (0.5, 0.1) world, command (0.4, 0) heading
    c, s = math.cos(0.5), math.sin(0.5)
    ex, ey = c * 0.5 + s * 0.1 - 0.4, -s * 0.5 + c * 0.1  # 0.0347..., -0.1519...
    trim = VelocityTrimPolicy(InvertedPendulumPolicy(), gain=0.2, lateral_gain=0.2, error_limit_mps=0.1, limit_m=0.05)
    st.time_s = 1.0
    assert trim.foothold_xy(st, 0) == ip.foothold_xy(st, 0)  # the clock starts, nothing integrated
    st.time_s = 1.5
    trim.foothold_xy(st, 0)
    assert trim.foothold_xy(st, 1) == pytest.approx(  # the second leg of the same tick adds nothing more
        np.add(ip.foothold_xy(st, 1), (0.2 * 0.5 * ex, 0.2 * 0.5 * -0.1)), abs=1e-15)
    assert trim.trim_m == pytest.approx((0.2 * 0.5 * ex, -0.01), abs=1e-15)
    st.time_s = 0.2  # time going back (a restarted sim bridge): the integral starts again
    assert trim.foothold_xy(st, 0) == ip.foothold_xy(st, 0) and trim.trim_m == (0.0, 0.0)
    st.time_s = 0.7
    trim.foothold_xy(st, 0)
    assert trim.trim_m == pytest.approx((0.2 * 0.5 * ex, -0.01), abs=1e-15)
    for t in (5.0, 100.0):  # ey clipped to -0.1: -0.1 * 0.2 per second saturates at -0.05 m
        st.time_s = t
        trim.foothold_xy(st, 0)
    assert trim.trim_m[1] == -0.05 and trim.trim_m[0] == pytest.approx(0.05)
    st.base_linear_velocity_world[:2] = (c * 0.4, s * 0.4)  # now on command: the error is 0
    st.time_s = 101.0
    trim.foothold_xy(st, 0)
    assert trim.trim_m[1] == -0.05  # not wound past the limit: it does not linger
    st.base_linear_velocity_world[:2] = (c * 0.4 - s * 0.1, s * 0.4 + c * 0.1)  # +0.1 m/s sideways
    st.time_s = 102.0
    trim.foothold_xy(st, 0)
    assert trim.trim_m[1] == pytest.approx(-0.05 + 0.2 * 0.1, abs=1e-12)
    trim.reset()
    assert trim.trim_m == (0.0, 0.0)
    st.time_s = 200.0
    assert trim.foothold_xy(st, 0) == ip.foothold_xy(st, 0)
    forward = VelocityTrimPolicy(InvertedPendulumPolicy(), gain=0.2)  # lateral_gain 0: forward only
    st = make_state(yaw=0.5)
    for t in (0.0, 1.0):
        st.time_s = t
        forward.foothold_xy(st, 0)
    assert forward.trim_m == pytest.approx((0.2 * ex, 0.0), abs=1e-15) and forward.trim_m[1] == 0.0
    for bad in ({"gain": -0.1}, {"gain": float("nan")}, {"gain": 0.1, "error_limit_mps": -1.0},
                {"gain": 0.1, "limit_m": float("inf")}, {"gain": 0.1, "lateral_gain": -1.0}):
        with pytest.raises(ValueError, match="finite and >= 0"):
            VelocityTrimPolicy(ip, **{"gain": 0.1, **bad})


def test_velocity_trim_stops_the_drift_of_a_biased_rule():
    """A rule whose fore and hind offsets do not cancel (on average 0.5 cm behind the hips) drifts forward
    when told to trot in place (the IP rule's feedback balances the bias with a steady velocity); with the
    trim it holds its place, and with gain 0 it is the rule itself, bit for bit."""
    from sim_bridge import Case, Simulation, StanceOffsetPolicy, VelocityTrimPolicy

    def biased():
        return StanceOffsetPolicy(0.0, forward_front_m=0.015, forward_hind_m=-0.025)

    case = Case(command=(0.0, 0.0, 0.0), warmup_s=1.0, duration_s=9.0)

    def travel(policy) -> tuple[float, object]:
        sim = Simulation(policy=policy)
        res = sim.run(case)
        return float(np.hypot(*sim.robot.base_position[:2])), res

    drift, plain = travel(biased())
    held, _ = travel(VelocityTrimPolicy(biased(), gain=0.1))
    assert drift > 0.1 and held < 0.3 * drift, (drift, held)
    _, off = travel(VelocityTrimPolicy(biased(), gain=0.0))
    assert (off.cost, off.events) == (plain.cost, plain.events)


def test_velocity_trim_answers_all_four_legs_as_leg_by_leg():
    """``footholds`` (the policy node's call) gives what ``foothold`` gives per leg, with one advance."""
    from sim_bridge import StanceOffsetPolicy, VelocityTrimPolicy

    one = VelocityTrimPolicy(StanceOffsetPolicy(0.05, forward_front_m=0.01), gain=0.3, lateral_gain=0.2)
    four = VelocityTrimPolicy(StanceOffsetPolicy(0.05, forward_front_m=0.01), gain=0.3, lateral_gain=0.2)
    st = make_state(yaw=0.2)
    for t in (0.0, 0.25, 0.5):
        st.time_s = t
        want = np.array([one.foothold(st, leg) for leg in range(4)])
        np.testing.assert_array_equal(four.footholds(st), want)
    assert four.trim_m == one.trim_m != (0.0, 0.0)
