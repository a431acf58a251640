"""LiveSimulation: commands, watchdog, external footholds with stale fallback, pushes, ball, falls."""
from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.live import LiveSimulation


def run(live: LiveSimulation, seconds: float) -> None:
    for _ in range(int(round(seconds / live.dt_s))):
        live.step()


def test_follows_the_command_and_decays_it_when_silent():
    live = LiveSimulation(command_timeout_s=0.5)
    live.set_command(0.4, 0.0, 0.0)
    x0 = live.snapshot().base_position_world[0]
    for _ in range(8):  # a command every 0.25 s keeps it alive
        run(live, 0.25)
        live.set_command(0.4, 0.0, 0.0)
    assert live.snapshot().base_position_world[0] - x0 > 0.4
    assert live.counters.command_timeouts == 0
    run(live, 2.5)  # silent: decays to zero
    assert live.counters.command_timeouts == 1
    assert max(abs(v) for v in live.snapshot().command) < 1e-9


def test_bad_commands_are_refused_or_clamped():
    live = LiveSimulation()
    with pytest.raises(ValueError, match="not finite"):
        live.set_command(float("nan"))
    assert live.counters.rejected_commands == 1
    live.set_command(5.0, 0.0, 0.0)  # clamped with a warning
    assert live.sim.controller.command.target[0] == pytest.approx(1.0)


def test_external_footholds_are_used_then_fall_back_to_ip_when_stale():
    live = LiveSimulation(foothold_timeout_s=0.05, command_timeout_s=0.0)
    live.set_command(0.3, 0.0, 0.0)
    run(live, 1.0)
    for _ in range(40):
        live.set_footholds(np.tile([0.06, 0.0], (4, 1)))
        live.step()
    assert live.snapshot().foothold_source == ("external",) * 4
    stale0 = live.external.stale_count
    run(live, 0.5)
    assert live.external.stale_count > stale0
    assert live.snapshot().foothold_source == ("fallback",) * 4
    with pytest.raises(ValueError, match="NaN"):
        live.set_footholds(np.full((4, 2), np.nan))
    assert live.counters.rejected_footholds == 1


def test_push_is_survived_and_counted():
    live = LiveSimulation(command_timeout_s=0.0)
    live.set_command(0.3, 0.0, 0.0)
    run(live, 1.5)
    live.push(0.0, 8.0)
    vy0 = live.snapshot().base_linear_velocity_body[1]
    run(live, 0.05)
    assert live.snapshot().base_linear_velocity_body[1] - vy0 > 0.15  # 8 N s on 26.8 kg ≈ 0.3 m/s
    run(live, 3.0)
    assert live.counters.impulses == 1 and live.counters.falls == 0
    with pytest.raises(ValueError, match="frame"):
        live.push(1.0, 0.0, frame="map")


def test_a_fall_is_counted_and_the_robot_restarts_with_time_running():
    live = LiveSimulation(command_timeout_s=0.0, reset_on_fall=True)
    run(live, 1.0)
    live.push(0.0, 150.0)  # far beyond anything the controller can take
    t_before = live.time_s
    for _ in range(2000):
        if live.step() is not None:
            break
    assert live.counters.falls == 1
    assert live.time_s > t_before  # /clock stays monotonic across the reset
    run(live, 0.1)
    assert live.snapshot().base_position_world[2] > 0.35  # standing again
