"""Evaluation of SLAM runs against ground truth: errors in the estimator's map frame, SE(2)
alignment (an explicit option), consistency (NEES, NIS) with chi-square bands."""

from slam_env.evaluation.alignment import umeyama_se2
from slam_env.evaluation.consistency import average_nees, chi2_band, nees, pose_nees
from slam_env.evaluation.history import History, HistoryRecorder, StepDiagnostics, strided_particles
from slam_env.evaluation.metrics import (
    ALIGNMENTS,
    MATCHINGS,
    Evaluation,
    GroundTruth,
    PoseErrors,
    evaluate,
    finite_mean,
    nis_from_diagnostics,
    pose_errors,
    position_errors,
)

__all__ = [
    "ALIGNMENTS",
    "MATCHINGS",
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
    "strided_particles",
    "umeyama_se2",
]
