"""The null model of a learned correction: a base policy plus corrections drawn at random from a model's own.

``null:BASE:MODEL`` (:mod:`elm_footstep.policies`) is the policy BASE plus, per swing, one correction
drawn at random from MODEL's *correction pool*, held over the swing. A learned correction model that
changes which pushes are survived no more than this one has not learned *where* to step for a state:
the null has the model's corrections -- the same sizes, tails and left/right structure -- but no
dependence on the state.

The pool (:func:`correction_pool`): MODEL (a model file whose card's ``target`` is ``ip_correction``
or ``base_correction``) runs :data:`POOL_CASES` cases of the calibrated protocol (:data:`POOL_PROTOCOL`)
of seed :data:`POOL_SEED` -- a seed no evaluation, campaign or grid uses -- on the nominal physics; at
the touch-down of every swing (the last time the controller asks for that swing's foothold) the
correction MODEL applied is recorded: its foothold (clamped as the policy clamps it) minus its base's
foothold on the same state, in the left-leg frame (a right leg's y mirrored, as the model itself
mirrors them). Warm-up swings are included: the null is applied to every swing of a run too.

The draw: the correction of swing event ``e`` (``state.swing_event``, counted over all legs from the
start of the run) of the run ``run_seed`` (:attr:`sim_bridge.Case.run_seed`, the protocol's (seed,
case index), passed by ``start_run``) is pool row ``default_rng((*run_seed, 2, e)).integers(n)``,
mirrored back for a right leg; so a case gives the same rollout whichever worker runs it, in whatever
order. The foothold is clamped to :attr:`SLFNFootholdPolicy.DEFAULT_CLAMP_M` like the model's.

The pool is built once per model file and pool settings and cached on disk, keyed by the file's
SHA-256, the settings and the simulation's sources, in ``$ELM_FOOTSTEP_CACHE_DIR`` (default
``$XDG_CACHE_HOME/elm_footstep`` or ``~/.cache/elm_footstep``), so that worker processes load it
instead of building it again (an unwritable cache directory only costs the rebuild); a
:class:`NullModelPolicy` keeps its pool, and a worker keeps its policies
(:class:`elm_footstep.worker.RolloutWorker`), so a process reads it once.
"""
from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sim_bridge import FootholdPolicy, FootholdState, SimConfig, Simulation
from sim_bridge.footholds import foothold_xy_caller
from sim_bridge.gait import GaitPattern

from .policy import SLFNFootholdPolicy
from .protocol import ProtocolParameters, sample_cases

logger = logging.getLogger(__name__)

#: The pool's cases: seed (used for nothing else), count and protocol (StarlETH's calibrated one, impulses
#: x3; another robot's model: that robot's calibrated protocol, its robot.yaml's).
POOL_SEED = 1616
POOL_CASES = 16
POOL_PROTOCOL = ProtocolParameters(impulse_scale=3.0)
#: The stream of a run's draws: default_rng((*run_seed, _DRAW_STREAM, swing_event)).
_DRAW_STREAM = 2
_POOL_FORMAT = 1  # part of the cache key: change it when the pool's definition changes
#: What opens a model file for the pool: (its learned policy, the base policy its outputs are added to, or
#: None for a model of footholds); :func:`elm_footstep.policies.open_model`, passed in by the policy names.
ModelOpener = Callable[[Path], tuple[FootholdPolicy, "FootholdPolicy | None"]]


def cache_dir() -> Path:
    """Where pools are cached on disk (see the module docstring)."""
    explicit = os.environ.get("ELM_FOOTSTEP_CACHE_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "elm_footstep"


class _TouchdownCorrections(FootholdPolicy):
    """Answers with the learned policy's footholds and keeps, per swing event, the last correction it
    applied (foothold minus base foothold, left-leg frame): after a run, the touch-down corrections."""

    def __init__(self, learned: FootholdPolicy, base: FootholdPolicy) -> None:
        self.learned, self.base = learned, base
        self.by_event: dict[int, tuple[float, float]] = {}

    def reset(self) -> None:
        self.learned.reset()
        self.base.reset()
        self.by_event = {}

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        a = self.learned.foothold(state, leg)
        bx, by = self.base.foothold_xy(state, leg)
        cy = float(a[1]) - by
        self.by_event[int(state.swing_event[leg])] = (float(a[0]) - bx, -cy if leg in state.right_legs else cy)
        return a


def _settings(cases: int | None, seed: int | None, protocol: ProtocolParameters | None,
              robot: str = "starleth") -> tuple[int, int, ProtocolParameters]:
    """The pool's settings, the module's (read when called) where not given; the protocol of a model of
    another robot than StarlETH is that robot's."""
    from .protocol import protocol_for

    if protocol is None:
        protocol = POOL_PROTOCOL if robot == "starleth" else protocol_for(robot)
    return POOL_CASES if cases is None else int(cases), POOL_SEED if seed is None else int(seed), protocol


def build_pool(model_path: str | os.PathLike[str], open_model: ModelOpener, cases: int | None = None,
               seed: int | None = None, protocol: ProtocolParameters | None = None,
               config: SimConfig | None = None) -> np.ndarray:
    """The touch-down corrections (n, 2) of MODEL on ``cases`` protocol cases of ``seed`` (module docstring;
    defaults :data:`POOL_CASES`, :data:`POOL_SEED`, :data:`POOL_PROTOCOL`); ``ValueError`` for a model whose
    outputs are footholds rather than corrections. The simulation is the model's robot's (its card)."""
    learned, base = open_model(Path(model_path))
    robot = str(getattr(learned, "robot", "starleth"))
    cases, seed, protocol = _settings(cases, seed, protocol, robot)
    if base is None:
        raise ValueError(f"{model_path}: a null model needs a correction model (card target ip_correction or "
                         f"base_correction), this one outputs footholds")
    recorder = _TouchdownCorrections(learned, base)
    if config is None:
        from sim_bridge.config import sim_config_for

        config = sim_config_for(robot)
    sim = Simulation(config, policy=recorder)
    rows: list[tuple[float, float]] = []
    for case in sample_cases(cases, seed, protocol, GaitPattern(config.controller.gait)):
        sim.run(case)
        rows.extend(recorder.by_event[e] for e in sorted(recorder.by_event))
    if not rows:
        raise ValueError(f"{model_path}: the pool's runs had no swings")
    return np.array(rows, dtype=float)


def _cache_key(model_path: Path, cases: int, seed: int, protocol: ProtocolParameters) -> str:
    """The model file's bytes, the pool settings and the simulation's sources (the states the model visits
    are the simulation's): a pool cached before any of them changed is not read."""
    import sim_bridge
    from sim_bridge.robots import robots_dir

    h = hashlib.sha256(model_path.read_bytes())
    root, robots = Path(sim_bridge.__file__).parent, robots_dir()
    for source in sorted([*root.glob("*.py"), *robots.glob("*/*.xml"), *robots.glob("*/*.yaml")]):
        h.update(source.read_bytes())
    h.update(repr((_POOL_FORMAT, cases, seed, sorted(protocol.figures().items()))).encode())
    return h.hexdigest()[:24]


def correction_pool(model_path: str | os.PathLike[str], open_model: ModelOpener, cases: int | None = None,
                    seed: int | None = None, protocol: ProtocolParameters | None = None) -> np.ndarray:
    """MODEL's correction pool (n, 2), left-leg frame, m: from the disk cache, or built (:func:`build_pool`)
    and cached."""
    path = Path(model_path)
    cases, seed, protocol = _settings(cases, seed, protocol, str(getattr(open_model(path)[0], "robot", "starleth")))
    file = cache_dir() / f"null_pool_{_cache_key(path, cases, seed, protocol)}.npy"
    try:
        pool = np.load(file)
    except (OSError, ValueError):
        pool = None
    if pool is None or pool.ndim != 2 or pool.shape[1] != 2 or not len(pool):
        logger.info("building the null model's correction pool of %s (%d cases)", path, cases)
        pool = build_pool(path, open_model, cases, seed, protocol)
        try:
            file.parent.mkdir(parents=True, exist_ok=True)
            tmp = file.with_name(f"{file.stem}.{os.getpid()}.tmp.npy")
            np.save(tmp, pool)
            os.replace(tmp, file)
        except OSError as exc:
            logger.warning("cannot cache the null model's pool in %s (%s): each process builds it", file, exc)
    return pool


def pool_statistics(pool: np.ndarray) -> dict[str, Any]:
    """The pool's size figures: how many, median / mean / RMS / 90th and 99th percentile / largest
    |correction| (Euclidean, m) and the mean correction (left-leg frame, m)."""
    norm = np.hypot(pool[:, 0], pool[:, 1])
    return {"n": int(len(pool)), "median_abs_m": float(np.median(norm)), "mean_abs_m": float(norm.mean()),
            "rms_m": float(np.sqrt(np.mean(norm ** 2))), "p90_abs_m": float(np.percentile(norm, 90)),
            "p99_abs_m": float(np.percentile(norm, 99)), "max_abs_m": float(norm.max()),
            "mean_x_m": float(pool[:, 0].mean()), "mean_y_left_m": float(pool[:, 1].mean())}


class NullModelPolicy(FootholdPolicy):
    """``base`` plus, per swing, a correction drawn from ``model_path``'s correction pool (module docstring).

    The pool is read (or built) on the first draw, so naming the policy costs nothing; :meth:`pool` gets
    it at once.
    """

    def __init__(self, base: FootholdPolicy, model_path: str | os.PathLike[str], open_model: ModelOpener,
                 clamp_m: float = SLFNFootholdPolicy.DEFAULT_CLAMP_M) -> None:
        self.base = base
        self.model_path = Path(model_path)
        self.open_model = open_model
        self.clamp_m = float(clamp_m)
        self._base_xy = foothold_xy_caller(base)
        self._pool: np.ndarray | None = None
        self._run_seed: tuple[int, ...] = ()
        self._drawn: dict[int, tuple[float, float]] = {}

    def pool(self) -> np.ndarray:
        if self._pool is None:
            self._pool = correction_pool(self.model_path, self.open_model)
        return self._pool

    def pool_statistics(self) -> dict[str, Any]:
        return pool_statistics(self.pool())

    def reset(self) -> None:
        self.base.reset()
        self._drawn.clear()

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        self.base.start_run(run_seed)
        self._run_seed = tuple(int(v) for v in run_seed)
        self._drawn.clear()

    def correction(self, event: int, leg: int, right_legs: tuple[int, ...]) -> tuple[float, float]:
        """The correction of swing ``event`` (of ``leg``; ``right_legs``: the robot's, a
        :class:`FootholdState`'s) in this run, heading frame, m."""
        c = self._drawn.get(event)
        if c is None:
            pool = self.pool()
            k = int(np.random.default_rng((*self._run_seed, _DRAW_STREAM, event)).integers(len(pool)))
            cx, cy = pool[k].tolist()
            c = self._drawn[event] = (cx, -cy if leg in right_legs else cy)
        return c

    def engine_stages(self) -> list[tuple]:
        """This policy as parts of the batched rollout engine's programs (``sim_bridge.engine``): its
        base's parts, then the drawn corrections (left-leg frame, mirrored for the right legs), clamped."""
        from sim_bridge.engine import stages_of

        def draws(run_seed: tuple, n: int) -> np.ndarray:
            pool = self.pool()
            seed = tuple(int(v) for v in run_seed)
            rows = [int(np.random.default_rng((*seed, _DRAW_STREAM, e)).integers(len(pool))) for e in range(n)]
            return pool[rows]
        return stages_of(self.base) + [("random", draws, self.clamp_m, True)]

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        return np.array(self.foothold_xy(state, leg))

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        ax, ay = self._base_xy(state, leg)
        cx, cy = self.correction(int(state.swing_event[leg]), leg, state.right_legs)
        c = self.clamp_m
        return min(max(ax + cx, -c), c), min(max(ay + cy, -c), c)
