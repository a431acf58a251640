"""Bags → the paper's training tuples (X ∈ R¹², a ∈ R²), sparsified, with a held-out test set.

Each bag is read with :class:`elm_footstep.bags.BagReader`; every state (``/odom`` and
``/gait_state`` with the same stamp, and the latest ``/cmd_vel``) goes through the policy node's
feature map (:func:`elm_footstep.features.state_from_messages` and ``FootholdState.features``) and is
paired with the ``/footholds`` message of the same stamp. Only legs in swing give tuples (the
foothold of a stance leg is never used), and only states inside the costed window (from the
impulse on, ``window_start_s`` of ``/trainer/case``; a bag without it is used whole). The right legs
are mirrored onto the left (``mirror_features`` / ``mirror_action``): one model for all four feet.

Sparsification (:func:`sparsify`): the states are whitened with the training set's covariance
(Mahalanobis metric, z = L⁻¹(x − μ) with Σ = L Lᵀ); a tuple is kept when its state is at least
``threshold`` (in Mahalanobis units: standard deviations) from every tuple kept before it, in bag
order. Consecutive 400 Hz states are nearly identical, so most of them go; distinct states stay.
The test set is whole bags (separate trajectories), chosen by a seeded shuffle, and is not sparsified.

A damaged bag (truncated: its recorder was killed mid-write; or corrupt) gives the tuples of its
complete messages before the damage; the damaged rest is skipped with a warning naming the bag and
the byte where the damage starts (kept in ``Dataset.damaged``). A trainer bag carries its window
(``/trainer/case``) at its end, so a damaged one is used whole up to the damage. A path that is no
bag at all is skipped with a warning naming it (``Dataset.skipped``).
"""
from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from numba import njit

from elm_footstep.features import StateError, mirror_action, mirror_features, state_from_messages
from elm_footstep.policy import TARGETS
from sim_bridge.footholds import N_FEATURES, FootholdPolicy, FootholdState, InvertedPendulumPolicy

from elm_footstep.bags.metadata import bag_robot

from .recording import TOPIC_CASE, TOPIC_CMD, TOPIC_FOOTHOLDS, TOPIC_GAIT, TOPIC_ODOM, case_summary_from_status

logger = logging.getLogger(__name__)


@dataclass
class BagTuples:
    """The tuples of one bag: X (n, 12), a (n, 2), and which leg / stamp each came from."""

    path: Path
    X: np.ndarray
    a: np.ndarray
    leg: np.ndarray
    stamp_ns: np.ndarray
    damage: Exception | None = None  # BagDamagedError: where the bag's damaged part starts (None: intact)
    case_failed: bool = False  # /trainer/case says the optimised rollout fell anyway
    a_ip: np.ndarray | None = None  # (n, 2) the IP rule's foothold on the same (mirrored) states
    a_base: np.ndarray | None = None  # (n, 2) the base rule's (bag_tuples' base_rule), when one was given
    robot: str = "starleth"  # the robot the bag was recorded on (its custom_data, bag_robot)

    def targets(self, target: str) -> np.ndarray:
        """What a model learns: ``"foothold"`` (the optimised foothold, the paper's choice),
        ``"ip_correction"`` (the optimised foothold minus the IP rule's on the same state) or
        ``"base_correction"`` (minus the base rule's that :func:`bag_tuples` was given)."""
        if target == "foothold":
            return self.a
        if target == "ip_correction":
            return self.a - self.a_ip
        if target == "base_correction":
            if self.a_base is None:
                raise ValueError(f"{self.path}: target base_correction needs the base rule's footholds (base_rule)")
            return self.a - self.a_base
        raise ValueError(f"unknown target {target!r}: use one of {', '.join(TARGETS)}")


def bag_tuples(path: str | os.PathLike[str], window_only: bool = True, strict: bool = True,
               base_rule: FootholdPolicy | None = None) -> BagTuples:
    """All swing-leg tuples of one bag.

    ``strict``: a damaged bag raises ``BagDamagedError``; else its tuples before the damage are
    returned with the error in ``damage``. ``BagError`` when the path is no bag. ``base_rule``: also
    its footholds on the same states (``a_base``, for the ``base_correction`` target).
    """
    from elm_footstep.bags import BagReader
    from elm_footstep.messages import footholds_from_msg

    from elm_footstep.features import robot_frame

    path = Path(path)
    reader = BagReader(path, strict=strict)
    robot = bag_robot(reader)
    frame = robot_frame(robot)
    window_start_ns = None
    case_failed = False
    if TOPIC_CASE in reader.topics:
        for _t, _ty, _s, msg in reader.messages([TOPIC_CASE]):
            info = case_summary_from_status(msg)
            if window_only and "window_start_s" in info:
                window_start_ns = int(round(float(info["window_start_s"]) * 1e9))
            case_failed = info.get("failed") == "True"
    odom: dict[int, object] = {}
    gait: dict[int, object] = {}
    feet: dict[int, np.ndarray] = {}
    cmd = (0.0, 0.0, 0.0)
    cmd_at: dict[int, tuple[float, float, float]] = {}
    rows_x: list[np.ndarray] = []
    rows_a: list[np.ndarray] = []
    rows_ip: list[np.ndarray] = []
    rows_base: list[np.ndarray] = []
    ip = InvertedPendulumPolicy()
    legs: list[int] = []
    stamps: list[int] = []
    state = FootholdState()
    x = np.empty(N_FEATURES)

    def emit(stamp: int) -> None:
        o, g, f, c = odom.pop(stamp), gait.pop(stamp), feet.pop(stamp), cmd_at.pop(stamp)
        if window_start_ns is not None and stamp < window_start_ns:
            return
        try:
            st = state_from_messages(o, g, c, state, frame=frame)
        except StateError as exc:
            logger.warning("%s: state at %d ns rejected: %s", path, stamp, exc)
            return
        for leg in range(4):
            if st.swing_phase[leg] <= 0.0:
                continue
            rows_x.append(mirror_features(st.features(leg, out=x), leg, st.right_legs).copy())
            rows_a.append(mirror_action(f[leg], leg, st.right_legs))
            rows_ip.append(mirror_action(ip.foothold(st, leg), leg, st.right_legs))
            if base_rule is not None:
                rows_base.append(mirror_action(base_rule.foothold(st, leg), leg, st.right_legs))
            legs.append(leg)
            stamps.append(stamp)

    wanted = [TOPIC_CMD, TOPIC_ODOM, TOPIC_GAIT, TOPIC_FOOTHOLDS]
    if not strict:  # a bag cut early may not have reached some topics: none of their messages survive
        wanted = [t for t in wanted if t in reader.topics]
    for topic, _type, _stamp, msg in reader.messages(wanted) if wanted else ():
        if topic == TOPIC_CMD:
            tw = msg.twist if hasattr(msg, "twist") else msg
            cmd = (tw.linear.x, tw.linear.y, tw.angular.z)
            continue
        hs = msg.header.stamp
        stamp = hs.sec * 1_000_000_000 + hs.nanosec
        if topic == TOPIC_ODOM:
            odom[stamp] = msg
        elif topic == TOPIC_GAIT:
            gait[stamp] = msg
        else:
            xy, _ = footholds_from_msg(msg)
            feet[stamp] = xy
        if stamp not in cmd_at:
            cmd_at[stamp] = cmd  # the command in force when the state was published
        if stamp in odom and stamp in gait and stamp in feet:
            emit(stamp)
    X = np.array(rows_x).reshape(-1, N_FEATURES)
    a = np.array(rows_a).reshape(-1, 2)
    return BagTuples(path, X, a, np.array(legs, dtype=np.int64), np.array(stamps, dtype=np.int64), reader.damage,
                     case_failed, np.array(rows_ip).reshape(-1, 2),
                     np.array(rows_base).reshape(-1, 2) if base_rule is not None else None, robot)


def _whitened(X: np.ndarray) -> np.ndarray:
    """``X`` in the coordinates where the Mahalanobis distance of the sparsification is Euclidean."""
    mu = X.mean(axis=0)
    cov = np.cov(X, rowvar=False) + 1e-9 * np.eye(X.shape[1])
    # constant features (e.g. a fixed command) have zero variance: give them unit scale
    d = np.diag(cov).copy()
    flat = d < 1e-12
    cov[flat, :] = 0.0
    cov[:, flat] = 0.0
    cov[flat, flat] = 1.0
    L = np.linalg.cholesky(cov)
    return np.ascontiguousarray(np.linalg.solve(L, (X - mu).T).T)


def averaged_targets(X: np.ndarray, a: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The targets of the kept tuples ``keep`` (:func:`sparsify` of ``X``), each the mean of the targets of
    every tuple whose nearest kept state (Mahalanobis) it is: every tuple lies within the threshold of one,
    so this is a local average over the neighbourhood a kept state stands for, which smooths the
    optimiser's per-case noise instead of keeping one draw of it (``sparsify_average`` of a preset)."""
    return _neighbourhood_means(_whitened(X), a, keep)


def _neighbourhood_means(Z: np.ndarray, a: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """:func:`averaged_targets` of the whitened states ``Z``."""
    from scipy.spatial import cKDTree

    if keep.size == 0:
        return a[keep]
    _, nearest = cKDTree(Z[keep]).query(Z, k=1)
    sums = np.zeros((keep.size, a.shape[1]))
    np.add.at(sums, nearest, a)
    counts = np.bincount(nearest, minlength=keep.size).astype(float)
    return sums / counts[:, None]  # a kept state is its own nearest: no count is 0


def sparsify(X: np.ndarray, threshold: float, chunk: int = 2048) -> np.ndarray:
    """Indices of the tuples kept by greedy Mahalanobis sparsification (see the module docstring)."""
    return _sparsify_whitened(_whitened(X) if X.shape[0] else X, threshold, chunk)


def _sparsify_whitened(Z: np.ndarray, threshold: float, chunk: int = 2048) -> np.ndarray:
    """:func:`sparsify` of the whitened states ``Z`` (the Mahalanobis distance is Euclidean there)."""
    from scipy.spatial import cKDTree

    if not (threshold > 0 and math.isfinite(threshold)):
        raise ValueError(f"sparsification threshold must be positive, got {threshold}")
    n = Z.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    # the kept states: kept_z[:n_tree] in one k-d tree, the ones kept since in a small second tree rebuilt per
    # chunk; the big tree is rebuilt when the recent ones reach an eighth of it (a few rebuilds in all). A
    # state is checked against both: the same answers as one tree of every kept state.
    kept = np.zeros(n, dtype=np.int64)
    kept_z = np.empty_like(Z)
    n_kept = n_tree = 0
    tree = None
    for s in range(0, n, chunk):
        zc = Z[s:s + chunk]
        # most states lie near one of the last states kept (consecutive states of a trajectory): those are
        # settled first, by brute force; the trees answer for the rest
        far = _far_from(zc, kept_z[max(0, n_kept - 256):n_kept], threshold)
        if n_kept - n_tree > max(chunk, n_tree // 8):
            tree, n_tree = cKDTree(kept_z[:n_kept]), n_kept
        for part in (tree, cKDTree(kept_z[n_tree:n_kept]) if n_kept > n_tree else None):
            # an approximate nearest neighbour (eps 2: within 3 x the nearest's distance) that lies within the
            # threshold settles a state for certain, at a tenth of an exact search's cost; the exact search
            # answers for the few left
            for eps in (2.0, 0.0):
                if part is not None and far.any():
                    dist, _ = part.query(zc[far], k=1, eps=eps, distance_upper_bound=threshold)
                    far[np.flatnonzero(far)[dist < threshold]] = False
        new = _greedy(zc, np.flatnonzero(far), threshold)  # greedy within the chunk, in order
        kept[n_kept:n_kept + len(new)] = s + new
        kept_z[n_kept:n_kept + len(new)] = zc[new]
        n_kept += len(new)
    return kept[:n_kept].copy()


@njit(cache=True, inline="always")
def _within(u: np.ndarray, v: np.ndarray, threshold: float) -> bool:
    """Euclidean distance of two rows below ``threshold`` (the sparsification's test, one definition)."""
    d2 = 0.0
    for c in range(u.shape[0]):
        t = u[c] - v[c]
        d2 += t * t
    return math.sqrt(d2) < threshold


@njit(cache=True)
def _far_from(zc: np.ndarray, recent: np.ndarray, threshold: float) -> np.ndarray:
    """For each row of ``zc``: no row of ``recent`` lies within ``threshold`` (the last rows tried first)."""
    far = np.ones(zc.shape[0], dtype=np.bool_)
    for i in range(zc.shape[0]):
        for j in range(recent.shape[0] - 1, -1, -1):
            if _within(zc[i], recent[j], threshold):
                far[i] = False
                break
    return far


@njit(cache=True)
def _greedy(zc: np.ndarray, candidates: np.ndarray, threshold: float) -> np.ndarray:
    """The candidates (rows of ``zc``, in order) at least ``threshold`` from every one kept before them."""
    out = np.empty(len(candidates), dtype=np.int64)
    n = 0
    for i in candidates:
        far = True
        for j in range(n):
            if _within(zc[i], zc[out[j]], threshold):
                far = False
                break
        if far:
            out[n] = i
            n += 1
    return out[:n]


@dataclass
class Dataset:
    """Training (sparsified) and test (whole held-out bags) tuples."""

    X_train: np.ndarray
    a_train: np.ndarray
    X_test: np.ndarray
    a_test: np.ndarray
    train_bags: list[Path]
    test_bags: list[Path]
    raw_train_tuples: int
    skipped: list[tuple[Path, str]] = field(default_factory=list)  # no bag at all: not used
    threshold: float = 0.0
    damaged: list[tuple[Path, str]] = field(default_factory=list)  # used up to the damage, which the text names
    failed_cases: list[Path] = field(default_factory=list)  # optimised rollouts that fell: not imitated
    target: str = "foothold"  # what a_train / a_test hold (BagTuples.targets)
    base_rule: str = ""  # the base rule of a base_correction target (a policy name, elm_footstep.policies)

    def figures(self) -> dict[str, float]:
        return {"train_tuples": float(len(self.X_train)), "raw_train_tuples": float(self.raw_train_tuples),
                "test_tuples": float(len(self.X_test)), "train_bags": float(len(self.train_bags)),
                "test_bags": float(len(self.test_bags)), "skipped_bags": float(len(self.skipped)),
                "damaged_bags": float(len(self.damaged)), "failed_case_bags": float(len(self.failed_cases)),
                "sparsify_threshold": self.threshold}


def split_bags(bags: Sequence[Path], test_fraction: float, seed: int) -> tuple[list[Path], list[Path]]:
    """(train, test): at least one bag on each side when there are two or more; seeded, order-free."""
    bags = sorted(Path(b) for b in bags)
    if len(bags) < 2:
        raise ValueError(f"need at least 2 bags for a train/test split, got {len(bags)}")
    n_test = min(len(bags) - 1, max(1, int(round(test_fraction * len(bags)))))
    order = np.random.default_rng(seed).permutation(len(bags))
    test = sorted(bags[i] for i in order[:n_test])
    train = sorted(bags[i] for i in order[n_test:])
    return train, test


def _read_bag(job: tuple[Path, FootholdPolicy | None]) -> tuple[BagTuples | None, str]:
    """A bag's tuples, or why it cannot be read: one bag of :func:`build_dataset` (in a worker process)."""
    from elm_footstep.bags import BagError

    try:
        return bag_tuples(job[0], strict=False, base_rule=job[1]), ""
    except (BagError, OSError, ValueError) as exc:
        return None, str(exc)


def build_dataset(bags: Iterable[str | os.PathLike[str]], threshold: float, test_fraction: float,
                  seed: int, use_failed_cases: bool = False, target: str = "foothold",
                  base_rule_spec: str = "", workers: int = 1, mp_context: object = None,
                  average_targets: bool = False) -> Dataset:
    """Read ``bags`` (damaged parts and non-bags skipped, warnings naming each), split by bag, sparsify.

    A bag whose optimised rollout still fell (``failed`` in ``/trainer/case``) is left out unless
    ``use_failed_cases``: its footholds did not keep the robot up, and its states after the impulse
    (tumbling, tipping) are ones no foothold helps in, so imitating them only spends the model's
    kernels on noise. ``target``: what ``a_train`` / ``a_test`` hold (:meth:`BagTuples.targets`);
    ``base_rule_spec``: the base rule of ``base_correction`` (a rule's name, :func:`elm_footstep.policies.card_base`).
    ``workers``: processes reading the bags (``mp_context``: their multiprocessing context); the dataset is
    the same for any number. ``average_targets``: each kept tuple's target is the mean over the tuples it
    stands for (:func:`averaged_targets`) instead of its own.
    """
    from elm_footstep.policies import card_base

    if target == "base_correction" and not base_rule_spec:
        raise ValueError("target base_correction needs base_rule_spec (the campaign's base rule)")
    rule = card_base({"target": target, "base_rule": base_rule_spec}) if target == "base_correction" else None

    tuples: dict[Path, BagTuples] = {}
    skipped: list[tuple[Path, str]] = []
    damaged: list[tuple[Path, str]] = []
    paths = sorted(Path(p) for p in bags)
    jobs = [(b, rule) for b in paths]
    if workers > 1 and len(paths) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=min(workers, len(paths)), mp_context=mp_context) as pool:
            read = list(pool.map(_read_bag, jobs, chunksize=max(1, len(jobs) // (8 * workers))))
    else:
        read = [_read_bag(j) for j in jobs]
    for b, (t, why) in zip(paths, read):
        if t is None:
            logger.warning("skipping bag %s: %s", b, why)
            skipped.append((b, why))
            continue
        tuples[b] = t
        if t.damage is not None:
            logger.warning("bag %s is damaged: %d tuples from before the damage used, the rest skipped (%s)",
                           b, len(t.X), t.damage)
            damaged.append((b, str(t.damage)))
    failed = [b for b, t in tuples.items() if t.case_failed and not use_failed_cases]
    if failed:
        logger.info("%d bags of optimisations that fell anyway are not imitated: %s", len(failed),
                    ", ".join(f"{b.parent.parent.name}/{b.name}" for b in failed))  # case names repeat across campaigns
    usable = [b for b, t in tuples.items() if len(t.X) and b not in failed]
    robots = sorted({tuples[b].robot for b in usable})
    if len(robots) > 1:
        raise ValueError(f"the bags were recorded on different robots ({', '.join(robots)}): one model per robot")
    for b in tuples:
        if b not in usable and b not in failed:
            logger.warning("bag %s has no swing-leg tuples in its window: not used", b)
    if len(usable) < 2 and failed:
        raise ValueError(f"need at least 2 bags for a train/test split, got {len(usable)} after leaving out "
                         f"{len(failed)} optimisations that fell (use_failed_cases keeps them)")
    train, test = split_bags(usable, test_fraction, seed)

    def stack(names: Sequence[Path]) -> tuple[np.ndarray, np.ndarray]:
        return (np.vstack([tuples[b].X for b in names]), np.vstack([tuples[b].targets(target) for b in names]))
    X_tr, a_tr = stack(train)
    X_te, a_te = stack(test)
    Z_tr = _whitened(X_tr) if len(X_tr) else X_tr  # once, for the sparsification and the averages
    keep = _sparsify_whitened(Z_tr, threshold)
    a_kept = _neighbourhood_means(Z_tr, a_tr, keep) if average_targets else a_tr[keep]
    logger.info("dataset: %d bags (%d damaged, %d skipped), %d training tuples -> %d after sparsification (threshold %.3g), "
                "%d test tuples from %d held-out bags", len(usable), len(damaged), len(skipped), len(X_tr), keep.size, threshold,
                len(X_te), len(test))
    return Dataset(X_tr[keep], a_kept, X_te, a_te, train, test, len(X_tr), skipped, threshold, damaged, failed,
                   target, base_rule_spec if rule is not None else "")
