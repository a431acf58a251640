"""Gait pattern (phases, diagonal pairs) and the speed adaptation law of loco's WalkingTrotSim."""
import pytest

from sim_bridge.gait import GaitPattern


def test_speed_adaptation_matches_loco_values():
    g = GaitPattern()
    assert g.cycle_duration_s(0.0) == pytest.approx(0.8)
    assert g.cycle_duration_s(0.8) == pytest.approx(0.47)
    assert g.cycle_duration_s(0.4) == pytest.approx(0.60, abs=0.005)
    assert g.duty_factor(0.0) == pytest.approx(0.5)
    assert g.duty_factor(0.8) == pytest.approx(0.4)
    assert g.duty_factor(0.4) == pytest.approx(0.44, abs=0.005)
    assert g.cycle_duration_s(2.0) == pytest.approx(0.47)  # saturated above 0.8 m/s
    assert g.cycle_duration_s(-0.4) == g.cycle_duration_s(0.4)


def test_diagonal_pairs_and_phases():
    g = GaitPattern()
    g.reset(0.0)
    dt = 0.0025
    seen_swing = [0.0] * 4
    for _ in range(int(0.8 / dt)):
        g.advance(dt, 0.0)
        assert g.in_stance[0] == g.in_stance[3] and g.in_stance[1] == g.in_stance[2]
        assert g.in_stance[0] != g.in_stance[1]  # duty 0.5: exactly one pair in stance
        for leg in range(4):
            assert 0.0 <= g.swing_phase[leg] <= 1.0 and 0.0 <= g.stance_phase[leg] <= 1.0
            if g.in_stance[leg]:
                assert g.swing_phase[leg] == 0.0
            else:
                seen_swing[leg] = max(seen_swing[leg], g.swing_phase[leg])
    assert all(s > 0.99 for s in seen_swing)
    assert g.cycle_phase == pytest.approx(0.0, abs=1e-6) or g.cycle_phase == pytest.approx(1.0, abs=1e-6)


def test_flight_phases_at_speed():
    g = GaitPattern()
    g.reset(0.0)
    dt = 0.0025
    flight = 0
    n = int(g.cycle_duration_s(0.8) / dt)
    for _ in range(n):
        g.advance(dt, 0.8)
        flight += not any(g.in_stance)
    # duty 0.4 per pair -> 20 % of the cycle without a planned stance leg
    assert flight / n == pytest.approx(0.2, abs=0.02)
