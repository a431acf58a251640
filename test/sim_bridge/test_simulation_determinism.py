"""The simulator's results must not move: short rollouts against reference values in test/data/.

The trainer's data and the evaluation figures depend on the exact trajectories of the simulation, so
performance work on ``sim_bridge`` must leave them unchanged. Each case here runs a short rollout and
compares cost (and its terms), failure, events, the foothold samples, the decimated log and the final
``qpos``/``qvel`` to values recorded from the code before the optimisations; the tolerance is 1e-9
relative (a trotting robot amplifies any difference, so the final state is a sharp test). The test
also reports, without failing on it, whether everything is bitwise identical.

The references hold for the platform they were recorded on (``fingerprint`` in the file: numpy's
BLAS and its CPU kernels, numpy and MuJoCo versions): the force QP's matrix products go through
OpenBLAS, whose kernels round differently on other CPUs (the SkylakeX kernels here use fused
multiply-adds), so elsewhere the test skips with the reason. On a new platform, record the
references from the code *before* a change (a checkout of that commit) and keep both entries.

Re-record (only on a deliberate behaviour change, with a note in the commit message)::

    python test/sim_bridge/test_simulation_determinism.py --record
"""
from __future__ import annotations

import json
import math
import platform
import sys

import numpy as np
import pytest

from sim_bridge import (BallThrow, Case, CorrectedPolicy, Impulse, InvertedPendulumPolicy, PhysicsVariant,
                        SimConfig, Simulation)

from repo_paths import DATA

REFERENCE = DATA / "sim_determinism.json"
RTOL = 1e-9
ATOL = 1e-12  # for values that are (near) zero

_SIMS: dict[str, Simulation] = {}


def _sim(kind: str) -> Simulation:
    if kind not in _SIMS:
        if kind == "perturbed":
            _SIMS[kind] = Simulation(SimConfig(physics=PhysicsVariant.named("perturbed")))
        elif kind == "ball":
            _SIMS[kind] = Simulation(with_ball=True)
        else:
            _SIMS[kind] = Simulation()
    return _SIMS[kind]


def _corrected_case() -> tuple[Case, CorrectedPolicy]:
    corrections = np.array([[0.03, -0.02], [-0.04, 0.05], [0.02, 0.02], [-0.01, -0.03], [0.05, 0.0],
                            [0.0, -0.05], [0.03, 0.03], [-0.02, 0.01]])
    case = Case(command=(0.4, 0.0, 0.0), impulse=Impulse(-12.0, 8.0, time_s=1.31), warmup_s=1.0, duration_s=1.5)
    return case, CorrectedPolicy(InvertedPendulumPolicy(), corrections, first_event=9)


#: name -> (simulation kind, case, policy factory or None, run keywords)
CASES = {
    "trot_0.4": ("plain", Case(command=(0.4, 0.0, 0.0), warmup_s=1.0, duration_s=1.5), None,
                 {"record_footholds": True, "record_every_ticks": 20}),
    "trot_0.4_impulse": ("plain", Case(command=(0.4, 0.0, 0.0), impulse=Impulse(15.0, 10.0, time_s=1.27),
                                       warmup_s=1.0, duration_s=1.5), None,
                                       {"record_footholds": True, "record_every_ticks": 20}),
    "turning_logged": ("plain", Case(command=(0.3, 0.1, 0.4), warmup_s=0.8, duration_s=1.5,
                                     initial_cycle_phase=0.3), None, {"log_every_ticks": 40}),
    "corrected_policy": ("plain", None, "corrected", {"record_footholds": True, "record_every_ticks": 20}),
    "fall": ("plain", Case(command=(0.6, 0.0, -0.3), impulse=Impulse(-30.0, 25.0, time_s=1.2),
                           warmup_s=1.0, duration_s=2.0), None, {}),
    "perturbed_physics": ("perturbed", Case(command=(0.2, 0.0, 0.0), impulse=Impulse(8.0, -6.0, time_s=1.1),
                                            warmup_s=1.0, duration_s=1.0), None, {}),
    "ball": ("ball", Case(command=(0.3, 0.0, 0.0), ball=BallThrow(time_s=1.2), warmup_s=1.0, duration_s=1.0),
             None, {"log_every_ticks": 40}),
}


def _run(name: str) -> dict:
    kind, case, policy, kw = CASES[name]
    sim = _sim(kind)
    if policy == "corrected":
        case, sim.policy = _corrected_case()
    else:
        sim.policy = InvertedPendulumPolicy()
    res = sim.run(case, **kw)
    d = sim.robot.data
    out = {
        "cost": res.cost, "cost_terms": res.cost_terms, "failed": res.failed,
        "failure_reason": res.failure_reason, "failure_time_s": res.failure_time_s,
        "sim_time_s": res.sim_time_s, "events": res.events, "swing_events": res.swing_events,
        "first_window_swing_event": res.first_window_swing_event,
        "impulse_applied_nsec": list(res.impulse_applied_nsec), "impulse_cycle_phase": res.impulse_cycle_phase,
        "qpos": d.qpos.tolist(), "qvel": d.qvel.tolist(),
    }
    if res.footholds is not None:
        out["footholds"] = {k: np.asarray(v).tolist() for k, v in res.footholds.items()}
    if res.log is not None:
        out["log"] = {k: np.asarray(v, dtype=float).tolist() for k, v in res.log.items()}
    return out


def fingerprint() -> str:
    """What the trajectories' rounding depends on besides the code: BLAS kernels, versions, CPU."""
    import mujoco
    import threadpoolctl

    # numpy's own BLAS only: scipy's (loaded or not, depending on what was imported first) is not used
    # by the simulation
    blas = sorted(f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
                  for i in threadpoolctl.threadpool_info()
                  if i.get("user_api") == "blas" and "numpy" in str(i.get("filepath", "")))
    return f"{platform.machine()}; numpy {np.__version__}; mujoco {mujoco.__version__}; blas {', '.join(blas)}"


def _compare(ref, got, path: str, mismatches: list[str], inexact: list[str]) -> None:
    if isinstance(ref, dict):
        if set(ref) != set(got):
            mismatches.append(f"{path}: keys {sorted(ref)} != {sorted(got)}")
            return
        for k in ref:
            _compare(ref[k], got[k], f"{path}.{k}", mismatches, inexact)
    elif isinstance(ref, list):
        if len(ref) != len(got):
            mismatches.append(f"{path}: length {len(ref)} != {len(got)}")
            return
        for i, (a, b) in enumerate(zip(ref, got)):
            _compare(a, b, f"{path}[{i}]", mismatches, inexact)
    elif isinstance(ref, float) or isinstance(got, float):
        a, b = float(ref), float(got)
        if a == b or (math.isnan(a) and math.isnan(b)):
            return
        inexact.append(path)
        if not abs(a - b) <= ATOL + RTOL * abs(a):
            mismatches.append(f"{path}: {a!r} != {b!r}")
    elif ref != got:
        mismatches.append(f"{path}: {ref!r} != {got!r}")


@pytest.fixture(scope="module")
def reference() -> dict:
    platforms = json.loads(REFERENCE.read_text())["platforms"]
    here = fingerprint()
    if here not in platforms:
        pytest.skip(f"no reference recorded for this platform ({here}; recorded: {sorted(platforms)})")
    return platforms[here]


@pytest.mark.parametrize("name", sorted(CASES))
def test_rollout_matches_the_reference(name, reference):
    got = json.loads(json.dumps(_run(name)))  # the same float round trip as the stored file
    mismatches: list[str] = []
    inexact: list[str] = []
    _compare(reference[name], got, name, mismatches, inexact)
    assert not mismatches, f"{len(mismatches)} values moved beyond {RTOL:g} relative: {mismatches[:10]}"
    if inexact:  # within tolerance but not bitwise: say so in the test log
        print(f"{name}: {len(inexact)} values within tolerance but not bitwise identical, e.g. {inexact[:3]}")


def test_reference_covers_falls_and_successes(reference):
    assert reference["fall"]["failed"] and not reference["trot_0.4"]["failed"]
    assert reference["trot_0.4_impulse"]["impulse_cycle_phase"] is not None


if __name__ == "__main__":
    if "--record" not in sys.argv:
        sys.exit("usage: python test/sim_bridge/test_simulation_determinism.py --record")
    data = {name: _run(name) for name in sorted(CASES)}
    stored = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {"platforms": {}}
    stored["platforms"][fingerprint()] = data
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    REFERENCE.write_text(json.dumps(stored, sort_keys=True) + "\n")
    print(f"recorded for {fingerprint()}")
    for name, v in data.items():
        print(f"{name}: cost {v['cost']:.6g} failed {v['failed']} ({v['failure_reason']})")
