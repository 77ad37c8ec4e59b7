"""Evaluation of SLAM runs against ground truth: errors in the estimator's map frame, SE(2)
alignment (an explicit option), consistency (NEES, NIS) with chi-square bands."""

from slam_env.evaluation.alignment import (
    apply_to_poses,
    apply_to_positions,
    inverse_of_pose,
    umeyama_se2,
    wrap_angle,
)
from slam_env.evaluation.consistency import average_nees, chi2_band, nees, pose_nees
from slam_env.evaluation.metrics import (
    ALIGNMENTS,
    MATCHINGS,
    Evaluation,
    GroundTruth,
    evaluate,
    nis_from_diagnostics,
)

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
    "inverse_of_pose",
    "nees",
    "nis_from_diagnostics",
    "pose_nees",
    "umeyama_se2",
    "wrap_angle",
]
