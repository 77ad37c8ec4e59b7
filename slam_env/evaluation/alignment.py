"""SE(2) Umeyama alignment of ground truth to estimates (an explicit option of the evaluation;
the transforms it returns act as those of :mod:`slam_env.se2`)."""

from __future__ import annotations

import numpy as np

from slam_env.errors import EvaluationError


def umeyama_se2(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rigid SE(2) transform (no scale) that best maps ``source`` onto ``target`` in the
    least-squares sense (Umeyama 1991, with the reflection guard).

    Args:
        source: (N, 2) points.
        target: (N, 2) corresponding points.

    Returns:
        (3,) transform ``(tx, ty, phi)`` minimising ``sum |target - (R(phi) source + t)|^2``.

    Raises:
        EvaluationError: fewer than two finite correspondences, or all source points equal
            (the rotation is then undetermined).
    """
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    if source.shape != target.shape or source.ndim != 2 or source.shape[1] != 2:
        raise EvaluationError(
            f"alignment: expected two (N, 2) arrays, got {source.shape} and {target.shape}"
        )
    finite = np.isfinite(source).all(axis=1) & np.isfinite(target).all(axis=1)
    source, target = source[finite], target[finite]
    if source.shape[0] < 2:
        raise EvaluationError(
            f"alignment: needs at least 2 points with ground truth and an estimate, got "
            f"{source.shape[0]}"
        )
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    source_centred, target_centred = source - source_mean, target - target_mean
    if np.allclose(source_centred, 0.0):
        raise EvaluationError("alignment: all ground-truth points coincide; rotation undefined")
    covariance = target_centred.T @ source_centred / source.shape[0]
    u, _, vt = np.linalg.svd(covariance)
    guard = np.diag([1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0])
    r = u @ guard @ vt
    t = target_mean - r @ source_mean
    return np.array([t[0], t[1], np.arctan2(r[1, 0], r[0, 0])])
