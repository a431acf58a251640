"""Fit the foothold model: OP-ELM on the dataset, test reconstruction error in mm, model files + card."""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from elm_footstep.features import ACTION_NAMES, ACTION_UNITS, FEATURE_NAMES, FEATURE_UNITS
from elm_footstep.policy import TARGETS

from .dataset import Dataset
from .presets import TrainerPreset

logger = logging.getLogger(__name__)


@dataclass
class FitResult:
    """The fitted model's files and figures."""

    xml_path: Path
    binary_path: Path
    test_rmse_mm: float  # RMS of the Euclidean foothold error on the held-out bags
    test_mean_error_mm: float  # mean Euclidean error
    train_rmse_mm: float
    fit_s: float
    n_kernels: int
    card: dict[str, str]


def foothold_errors_mm(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Euclidean foothold errors (mm) of (n, 2) predictions against targets (m)."""
    return 1000.0 * np.linalg.norm(np.asarray(pred) - np.asarray(target), axis=1)


def fit_model(dataset: Dataset, preset: TrainerPreset, out_dir: str | os.PathLike[str], seed: int,
              card_extra: Mapping[str, str] | None = None) -> FitResult:
    """OP-ELM with the preset's pool (linear + ``n_sigmoid`` tanh) and budget; writes model.xml and model.slfn.

    With ``preset.ensemble`` = K > 1, K fits on the same tuples with pool seeds ``seed + 1000 i`` (i = 0 .. K − 1;
    the first is the single fit's) averaged into one SLFN (:func:`elm_footstep.opelm.average_models`).
    """
    from elm_footstep.opelm import OPELM, average_models, save_model

    n = len(dataset.X_train)
    if n < 2:
        raise ValueError(f"only {n} training tuples: too few to fit a model")
    budget = min(preset.n_kernels, n - 1)
    if budget < preset.n_kernels:
        logger.warning("only %d training tuples: keeping %d kernels instead of %d", n, budget, preset.n_kernels)
    t0 = time.perf_counter()
    pool_seeds = [seed + 1000 * i for i in range(preset.ensemble)]
    members = []
    for i, pool_seed in enumerate(pool_seeds):
        est = OPELM(n_kernels=budget, n_sigmoid=preset.n_sigmoid, linear=True, sigmoid_gain=preset.sigmoid_gain,
                    random_state=pool_seed, input_names=FEATURE_NAMES, input_units=FEATURE_UNITS,
                    output_names=ACTION_NAMES, output_units=ACTION_UNITS).fit(dataset.X_train, dataset.a_train)
        members.append(est.model_)
        if len(pool_seeds) > 1:
            logger.info("ensemble member %d of %d (pool seed %d) fitted", i + 1, len(pool_seeds), pool_seed)
    fit_s = time.perf_counter() - t0
    model = members[0]
    ensemble_card: dict[str, str] = {}
    if len(members) > 1:
        member_rmse = [float(np.sqrt(np.mean(foothold_errors_mm(m.predict(dataset.X_test), dataset.a_test) ** 2)))
                       for m in members]
        model = average_models(members)  # its card: the first member's, with ensemble_members
        ensemble_card = {
            "kernels": str(model.n_kernels), "kernels_per_member": str(members[0].n_kernels),
            "random_state": " ".join(map(str, pool_seeds)),
            "ensemble_member_test_rmse_mm": " ".join(f"{r:.3f}" for r in member_rmse),
        }
    test_err = foothold_errors_mm(model.predict(dataset.X_test), dataset.a_test)
    train_err = foothold_errors_mm(model.predict(dataset.X_train), dataset.a_train)
    rmse = float(np.sqrt(np.mean(test_err ** 2)))
    card = dict(model.card)
    card.update(ensemble_card)
    card.update({
        "data_train_tuples": str(n), "data_raw_train_tuples": str(dataset.raw_train_tuples),
        "data_test_tuples": str(len(dataset.X_test)), "data_train_bags": str(len(dataset.train_bags)),
        "data_test_bags": str(len(dataset.test_bags)), "data_skipped_bags": str(len(dataset.skipped)),
        "data_damaged_bags": str(len(dataset.damaged)),
        "sparsify_threshold_mahalanobis": repr(dataset.threshold),
        "test_rmse_mm": f"{rmse:.3f}", "test_mean_error_mm": f"{float(np.mean(test_err)):.3f}",
        "train_rmse_mm": f"{float(np.sqrt(np.mean(train_err ** 2))):.3f}",
        "fit_s": f"{fit_s:.2f}", "target": dataset.target,
        "target_meaning": TARGETS[dataset.target], "symmetry": "right legs mirrored onto the left (y -> -y); fore and hind shared",
    })
    if dataset.base_rule:
        card["base_rule"] = dataset.base_rule  # the policy adds this rule's footholds back
    card.update({str(k): str(v) for k, v in (card_extra or {}).items()})
    model.card = card
    out = Path(out_dir)
    xml, binary = out / "model.xml", out / "model.slfn"
    save_model(model, xml)
    save_model(model, binary)
    logger.info("model: %d kernels, test error %.2f mm RMS (%.2f mm mean) on %d tuples, fit %.1f s -> %s",
                model.n_kernels, rmse, float(np.mean(test_err)), len(test_err), fit_s, xml)
    return FitResult(xml, binary, rmse, float(np.mean(test_err)), float(card["train_rmse_mm"]), fit_s,
                     model.n_kernels, card)
