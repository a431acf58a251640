"""Physics set-ups written out (``PhysicsVariant.named("friction=0.4,torso_mass=1.2")``): what they set, what
they refuse, and that a rollout runs on them (the engine and the serial path alike)."""
import math

import pytest

from sim_bridge import Case, Impulse, InvertedPendulumPolicy, SimConfig, Simulation
from sim_bridge.engine import RolloutEngine
from sim_bridge.simulation import PhysicsVariant


def test_named_set_ups_and_written_out_ones():
    assert PhysicsVariant.named("nominal") == PhysicsVariant()
    perturbed = PhysicsVariant.named("perturbed")
    v = PhysicsVariant.named("friction=0.4, torso_mass=1.25")
    assert (v.name, v.foot_friction, v.torso_mass_scale, v.timestep_s, v.contact_timeconst_s) == (
        "friction=0.4, torso_mass=1.25", 0.4, 1.25, None, None)  # the rest: the MJCF's
    w = PhysicsVariant.named("perturbed,friction=0.4")  # perturbed, with its friction replaced
    assert w.foot_friction == 0.4 and (w.timestep_s, w.contact_timeconst_s, w.torso_mass_scale) == (
        perturbed.timestep_s, perturbed.contact_timeconst_s, perturbed.torso_mass_scale)
    assert PhysicsVariant.named("timestep=0.00125,contact_timeconst=0.03").contact_timeconst_s == 0.03


@pytest.mark.parametrize("spec, says", [
    ("moon", "unknown physics set-up"), ("", "unknown physics set-up"), ("friction", "unknown physics set-up"),
    ("gravity=3", "not KEY=VALUE with a key"), ("friction=0.4,,torso_mass=1", "unknown physics set-up"),
    ("friction=low", "not a number"), ("friction=0", "> 0"), ("torso_mass=-1", "> 0"), ("friction=nan", "> 0"),
    ("friction=inf", "> 0"), ("friction=0.4,friction=0.5", "given twice"), ("timestep=0.05", "more than 10 ms"),
    ("nominal,perturbed", "unknown physics set-up"), ("friction=0.4,perturbed", "not KEY=VALUE"),
])
def test_what_is_wrong_is_named(spec, says):
    with pytest.raises(ValueError, match=says):
        PhysicsVariant.named(spec)


def test_the_physics_step_must_divide_the_control_period():
    PhysicsVariant.named("timestep=0.00125").check_timestep(0.0025)
    PhysicsVariant.named("friction=0.4").check_timestep(0.0025)  # the MJCF's step: checked where it is known
    with pytest.raises(ValueError, match="whole number of physics steps"):
        PhysicsVariant.named("timestep=0.0007").check_timestep(0.0025)
    with pytest.raises(ValueError, match="whole number of physics steps"):
        PhysicsVariant.named("timestep=0.005").check_timestep(0.0025)


def test_a_harsher_set_up_changes_the_rollout_the_same_way_on_both_paths():
    case = Case(command=(0.3, 0.0, 0.0), impulse=Impulse(30.0, 20.0, time_s=1.0), warmup_s=0.8, duration_s=1.2)
    costs = {}
    for spec in ("nominal", "friction=0.3,torso_mass=1.3"):
        config = SimConfig(physics=PhysicsVariant.named(spec))
        serial = Simulation(config, policy=InvertedPendulumPolicy()).run(case)
        batched = RolloutEngine(config, batch_size=2).run([(case, InvertedPendulumPolicy())])[0]
        assert serial.cost == batched.cost and serial.failed == batched.failed
        assert math.isfinite(serial.cost)
        costs[spec] = serial.cost
    assert costs["nominal"] != costs["friction=0.3,torso_mass=1.3"]
