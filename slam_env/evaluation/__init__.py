"""Evaluation of SLAM runs against ground truth: errors in the estimator's map frame, SE(2)
alignment (an explicit option), consistency (NEES, NIS) with chi-square bands."""

from slam_env.evaluation.alignment import umeyama_se2
from slam_env.evaluation.consistency import average_nees, chi2_band, nees, pose_nees
from slam_env.evaluation.metrics import (
    ALIGNMENTS,
    MATCHINGS,
    Evaluation,
    GroundTruth,
    evaluate,
    finite_mean,
    nis_from_diagnostics,
)
from slam_env.se2 import apply_to_poses, apply_to_positions, inverse_of_pose
from slam_env.se2 import wrap_angles as wrap_angle

__all__ = [
    "ALIGNMENTS",
    "MATCHINGS",
    "Evaluation",
    "GroundTruth",
    "apply_to_poses",
    "apply_to_positions",
    "average_nees",
    "chi2_band",
    "evaluate",
    "finite_mean",
    "inverse_of_pose",
    "nees",
    "nis_from_diagnostics",
    "pose_nees",
    "umeyama_se2",
    "wrap_angle",
]
