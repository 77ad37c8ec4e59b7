"""Evaluation of SLAM runs against ground truth: errors in the estimator's map frame, SE(2)
alignment (an explicit option), consistency (NEES, NIS) with chi-square bands. The metrics are
always those of the per-step (causal) estimates; a smoother's trajectory given all the data is
scored the same way, beside them, as ``smoothed_*`` numbers."""

from slam_env.evaluation.alignment import umeyama_se2
from slam_env.evaluation.consistency import average_nees, chi2_band, nees, pose_nees
from slam_env.evaluation.history import History, HistoryRecorder, StepDiagnostics, strided_particles
from slam_env.evaluation.metrics import (
    ALIGNMENTS,
    MATCHINGS,
    SMOOTHED_METRICS,
    Evaluation,
    GroundTruth,
    PoseErrors,
    evaluate,
    finite_mean,
    nis_from_diagnostics,
    pose_errors,
    position_errors,
    smoothed_summary,
)

__all__ = [
    "ALIGNMENTS",
    "MATCHINGS",
    "SMOOTHED_METRICS",
    "Evaluation",
    "GroundTruth",
    "History",
    "HistoryRecorder",
    "PoseErrors",
    "StepDiagnostics",
    "average_nees",
    "chi2_band",
    "evaluate",
    "finite_mean",
    "nees",
    "nis_from_diagnostics",
    "pose_errors",
    "pose_nees",
    "position_errors",
    "smoothed_summary",
    "strided_particles",
    "umeyama_se2",
]
