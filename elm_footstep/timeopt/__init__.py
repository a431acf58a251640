"""The paper's simple task (Section III): time-optimal control solved by Pontryagin's principle, an
OP-ELM policy learnt from the optimal trajectories, and the MDP + value iteration baseline (Table I, Fig. 1).

    from elm_footstep.timeopt import solve_time_optimal, PRESETS, run_experiment
    tr = solve_time_optimal((1.0, -0.5)); tr.T, tr.action(0.0)
    run_experiment(PRESETS["tiny"], seed=0, out_dir="out")   # elm-footstep table1 --preset tiny

Heavy pieces (OP-ELM, matplotlib) are imported only where they are used.
"""
from .closedloop import ClosedLoopResult, simulate
from .mdp import GridMDP, MDPPolicy, MDPSolution, build_mdp, value_iteration
from .problem import OptimalTrajectory, dynamics, project_to_disk, solve_many, solve_time_optimal, zoh_step

__all__ = [
    "ClosedLoopResult", "GridMDP", "MDPPolicy", "MDPSolution", "OptimalTrajectory", "PRESETS", "Preset",
    "build_mdp", "dynamics", "project_to_disk", "run_experiment", "simulate", "solve_many",
    "solve_time_optimal", "value_iteration", "zoh_step",
]


def __getattr__(name: str):  # the experiment pulls in OP-ELM: load it on first use only
    if name in ("PRESETS", "Preset", "run_experiment"):
        from . import experiment
        return getattr(experiment, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
