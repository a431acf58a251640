"""The offline trainer: disturbed trajectory optimisations → rosbag2 bags → dataset → OP-ELM model.

    from elm_footstep.trainer import load_preset, train
    summary = train(load_preset("tiny"), "/tmp/campaign", seed=1, workers=2)

Modules: ``presets`` (config/trainer.yaml), ``campaign`` (cases, waves, warm starts, CMA-ES, executor
fan-out, resume), ``recording`` (a rollout as a bag with the online topics), ``dataset`` (bags →
mirrored (X, a) tuples, Mahalanobis sparsification, held-out bags), ``fit`` (OP-ELM, test error,
model files), ``pipeline`` (all of it). Workers never import rclpy's runtime (only message classes).
"""
from .campaign import (CampaignCase, CampaignSummary, CaseResult, CaseTask, finished_cases, make_executor,
                       make_waves, run_campaign, sample_campaign, solve_case, warm_start)
from .dataset import BagTuples, Dataset, bag_tuples, build_dataset, sparsify, split_bags
from .fit import FitResult, fit_model
from .pipeline import quick_evaluation, train
from .presets import PRESET_NAMES, TrainerPreset, load_parameters, load_preset
from .recording import ONLINE_TOPICS, TRAINER_TOPICS, record_rollout, snapshot

__all__ = [
    "BagTuples", "CampaignCase", "CampaignSummary", "CaseResult", "CaseTask", "Dataset", "FitResult",
    "ONLINE_TOPICS", "PRESET_NAMES", "TRAINER_TOPICS", "TrainerPreset", "bag_tuples", "build_dataset",
    "finished_cases", "fit_model", "load_parameters", "load_preset", "make_executor", "make_waves",
    "quick_evaluation", "record_rollout", "run_campaign", "sample_campaign", "snapshot", "solve_case",
    "sparsify", "split_bags", "train", "warm_start",
]
