"""The simulator's results must not move: short rollouts against reference values in test/data/.

The trainer's data and the evaluation figures depend on the exact trajectories of the simulation, so
performance work on ``sim_bridge`` must leave them unchanged. Each case here runs a short rollout and
compares cost (and its terms), failure, events, the foothold samples, the decimated log and the final
``qpos``/``qvel`` to values recorded from the reference code; the tolerance is 1e-9
relative (a trotting robot amplifies any difference, so the final state is a sharp test). The test
also reports, without failing on it, whether everything is bitwise identical.

The rollouts run in a subprocess pinned to one BLAS kernel, so that the references apply on any x86-64
CPU of our machines: the force QP's matrix products go through numpy's OpenBLAS, which picks its kernels
by CPU (the SkylakeX kernels use AVX-512 fused multiply-adds; other kernels can round differently), so the
subprocess gets ``OPENBLAS_CORETYPE=Haswell`` (AVX2 + FMA, which every x86-64 CPU here has) and one
BLAS thread. Its ``fingerprint`` (machine, numpy and MuJoCo versions, BLAS and the kernel threadpoolctl
reports) selects the references in the file; the test checks that the subprocess really runs the
Haswell kernel and fails, never skips, when no reference applies (another BLAS, numpy or MuJoCo
version, or a machine that is not x86-64).

Re-record (only on a deliberate behaviour change, with a note in the commit message)::

    ./run env python test/sim_bridge/test_simulation_determinism.py --record
"""
from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

if __name__ == "__main__":  # run as a script (the pinned subprocess, --record): the helpers are one folder up
    sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

import sim_bridge
from sim_bridge import (BallThrow, Case, CorrectedPolicy, Impulse, InvertedPendulumPolicy, PhysicsVariant,
                        SimConfig, Simulation)

from repo_paths import DATA

REFERENCE = DATA / "sim_determinism.json"
#: the BLAS kernel the rollouts run under (OpenBLAS's name, as threadpoolctl reports it), and the
#: environment that pins it and a single BLAS thread (the thread count can split the products too)
PINNED_KERNEL = "Haswell"
PINNED_ENV = {"OPENBLAS_CORETYPE": PINNED_KERNEL, "OPENBLAS_NUM_THREADS": "1"}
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
        "impulse_applied_kgmps": list(res.impulse_applied_kgmps), "impulse_cycle_phase": res.impulse_cycle_phase,
        "qpos": d.qpos.tolist(), "qvel": d.qvel.tolist(),
    }
    if res.footholds is not None:
        out["footholds"] = {k: np.asarray(v).tolist() for k, v in res.footholds.items()}
    if res.log is not None:
        out["log"] = {k: np.asarray(v, dtype=float).tolist() for k, v in res.log.items()}
    return out


def numpy_blas() -> list[dict]:
    """threadpoolctl's records of numpy's own BLAS (scipy's, loaded or not depending on what was
    imported first, is not used by the simulation)."""
    import threadpoolctl

    return [i for i in threadpoolctl.threadpool_info()
            if i.get("user_api") == "blas" and "numpy" in str(i.get("filepath", ""))]


def fingerprint() -> str:
    """What the trajectories' rounding depends on besides the code: BLAS kernels, versions, CPU."""
    import mujoco

    blas = sorted(f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}" for i in numpy_blas())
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


def pinned_rollouts() -> dict:
    """Every case run in a subprocess under the pinned BLAS kernel: its ``fingerprint``, its ``blas``
    (threadpoolctl's records) and the ``results`` of the cases, through JSON.

    The subprocess imports the same ``sim_bridge`` as this process (its folder first on PYTHONPATH)."""
    code_root = str(Path(sim_bridge.__file__).resolve().parents[1])
    env = dict(os.environ, **PINNED_ENV)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (code_root, env.get("PYTHONPATH", "")) if p)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rollouts.json"
        run = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--emit", str(out)], env=env,
                             capture_output=True, text=True, timeout=300)
        if run.returncode != 0:
            raise RuntimeError(f"the pinned rollouts failed (exit {run.returncode}):\n{run.stdout}{run.stderr}")
        return json.loads(out.read_text())


def pinned_platform_problem(rollouts: dict) -> str | None:
    """Why the pinned subprocess that produced ``rollouts`` is not a platform the references can apply to."""
    fp = rollouts["fingerprint"]
    if platform.machine() not in ("x86_64", "AMD64"):
        return (f"this machine is {platform.machine()}: the references are recorded under OpenBLAS's "
                f"{PINNED_KERNEL} kernel, which only x86-64 has ({fp})")
    kernels = [(i.get("internal_api"), i.get("architecture")) for i in rollouts["blas"]]
    if kernels != [("openblas", PINNED_KERNEL)]:
        return (f"the subprocess did not run numpy's OpenBLAS on the {PINNED_KERNEL} kernel with {PINNED_ENV} "
                f"(BLAS and kernel: {kernels}): numpy is built with another BLAS, or the CPU lacks AVX2/FMA")
    return None


@pytest.fixture(scope="module")
def pinned() -> dict:
    got = pinned_rollouts()
    problem = pinned_platform_problem(got)
    if problem:
        pytest.fail(f"determinism references cannot be checked: {problem}", pytrace=False)
    return got


@pytest.fixture(scope="module")
def reference(pinned) -> dict:
    platforms = json.loads(REFERENCE.read_text())["platforms"]
    here = pinned["fingerprint"]
    if here not in platforms:
        pytest.fail(f"no determinism reference for this platform ({here}; recorded: {sorted(platforms)}). "
                    "Record references from the code before your change (a checkout of that commit): "
                    "./run env python test/sim_bridge/test_simulation_determinism.py --record", pytrace=False)
    return platforms[here]


@pytest.mark.parametrize("name", sorted(CASES))
def test_rollout_matches_the_reference(name, reference, pinned):
    got = pinned["results"][name]  # through JSON, the same float round trip as the stored file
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
    if sys.argv[1:2] == ["--emit"] and len(sys.argv) == 3:  # the pinned subprocess
        Path(sys.argv[2]).write_text(json.dumps({"fingerprint": fingerprint(), "blas": numpy_blas(),
                                                 "results": {name: _run(name) for name in sorted(CASES)}}))
    elif sys.argv[1:] == ["--record"]:
        rollouts = pinned_rollouts()
        problem = pinned_platform_problem(rollouts)
        if problem:
            sys.exit(f"not recorded: {problem}")
        stored = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {"platforms": {}}
        stored["platforms"][rollouts["fingerprint"]] = rollouts["results"]
        REFERENCE.parent.mkdir(parents=True, exist_ok=True)
        REFERENCE.write_text(json.dumps(stored, sort_keys=True) + "\n")
        print(f"recorded for {rollouts['fingerprint']}")
        for name, v in rollouts["results"].items():
            print(f"{name}: cost {v['cost']:.6g} failed {v['failed']} ({v['failure_reason']})")
    else:
        sys.exit("usage: ./run env python test/sim_bridge/test_simulation_determinism.py --record")
