"""SE(2) frames: expressing ground truth in the estimator's map frame, and Umeyama alignment.

A transform is a (3,) array ``(tx, ty, phi)`` acting on positions as ``p' = R(phi) p + t`` and
on headings as ``theta' = theta + phi``.
"""

from __future__ import annotations

import numpy as np

from slam_env.errors import EvaluationError


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    wrapped = np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def rotation(phi: float) -> np.ndarray:
    """(2, 2) counter-clockwise rotation by ``phi`` [rad]."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def apply_to_positions(transform: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``positions`` (..., 2) mapped by ``transform`` (3,); NaN stays NaN."""
    return positions @ rotation(transform[2]).T + transform[:2]


def apply_to_poses(transform: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """``poses`` (..., 3) mapped by ``transform`` (3,), headings wrapped; NaN stays NaN."""
    mapped = np.empty_like(poses, dtype=np.float64)
    mapped[..., :2] = apply_to_positions(transform, poses[..., :2])
    mapped[..., 2] = wrap_angle(poses[..., 2] + transform[2])
    return mapped


def inverse_of_pose(pose: np.ndarray) -> np.ndarray:
    """The transform that maps the frame in which ``pose`` (3,) is given into the frame of that
    pose: ``pose`` itself becomes (0, 0, 0). This is how ground truth enters the estimator's map
    frame, which is the robot's true pose at reset (thesis 2.1)."""
    x, y, theta = pose
    c, s = np.cos(theta), np.sin(theta)
    return np.array([-(c * x + s * y), s * x - c * y, -theta])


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
