"""What the viewer draws, as numpy arrays (field frame, metres and radians): covariance
ellipses, robot outlines, camera cones, arrows, trail segments, observation rays and their
classes, and estimates moved from an estimator's map frame onto the field. No rerun here."""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from slam_env.rays import ray_classes as ray_classes  # the rays' classes, shared with render
from slam_env.rays import ray_codes as ray_codes
from slam_env.se2 import apply_to_poses, apply_to_positions, rotation
from slam_env.viz.style import CONE_ARC_POINTS, ELLIPSE_POINTS, SIGMA_SCALE


def covariance_ellipses(
    means: np.ndarray,
    covariances: np.ndarray,
    *,
    scale: float = SIGMA_SCALE,
    points: int = ELLIPSE_POINTS,
) -> np.ndarray:
    """Closed outlines of the ``scale``-sigma ellipses of 2-D Gaussians, rotated with their
    principal axes (Rerun's ``Ellipses2D`` is axis-aligned, hence line strips).

    Args:
        means: (N, 2) centres [m].
        covariances: (N, 2, 2) covariances [m^2]; symmetrised, negative eigenvalues clipped.
        scale: Mahalanobis radius of the outline.
        points: points per outline; the last equals the first.

    Returns:
        (N, points, 2) outline points ``p`` with ``(p - m)^T Sigma^-1 (p - m) = scale^2``.
    """
    means = np.asarray(means, dtype=np.float64)
    covariances = np.asarray(covariances, dtype=np.float64)
    a, c = covariances[:, 0, 0], covariances[:, 1, 1]
    b = 0.5 * (covariances[:, 0, 1] + covariances[:, 1, 0])
    # Closed-form eigen-decomposition of the symmetric 2x2 matrices (much faster than eigh).
    mid, radius = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    major = scale * np.sqrt(np.clip(mid + radius, 0.0, None))
    minor = scale * np.sqrt(np.clip(mid - radius, 0.0, None))
    tilt = 0.5 * np.arctan2(2.0 * b, a - c)
    cos, sin = np.cos(tilt), np.sin(tilt)
    # Columns: the principal axes scaled to the semi-axes, so that axes @ unit circle = outline.
    axes = np.stack(
        [np.stack([cos * major, -sin * minor], axis=-1), np.stack([sin * major, cos * minor], -1)],
        axis=-2,
    )
    angles = np.linspace(0.0, 2.0 * np.pi, points)
    circle = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return means[:, None, :] + circle @ np.swapaxes(axes, -1, -2)


def robot_outlines(poses: np.ndarray, length: float, width: float) -> np.ndarray:
    """(T, 6, 2) the robot's body as a closed strip pointed at the front, for poses (T, 3)."""
    half_length, half_width = 0.5 * length, 0.5 * width
    body = np.array(
        [
            [-half_length, half_width],
            [half_length, half_width],
            [half_length + half_width, 0.0],
            [half_length, -half_width],
            [-half_length, -half_width],
            [-half_length, half_width],
        ]
    )
    return _place(body[None], poses[:, None, :2], poses[:, 2])


def fov_cones(
    positions: np.ndarray, directions: np.ndarray, field_of_view: float, reach: float
) -> np.ndarray:
    """(T, arc + 2, 2) the camera's field of view as a closed strip: apex, arc, apex.

    Args:
        positions: (T, 2) apex [m]; directions: (T,) viewing direction [rad], field frame.
        field_of_view: the cone's opening angle [rad]; reach: its drawn length [m].
    """
    offsets = np.linspace(-0.5 * field_of_view, 0.5 * field_of_view, CONE_ARC_POINTS)
    angles = directions[:, None] + offsets
    arc = positions[:, None, :] + reach * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    apex = positions[:, None, :]
    return np.concatenate([apex, arc, apex], axis=1)


def arrows(directions: np.ndarray, length: float) -> np.ndarray:
    """(T, 2) vectors of ``length`` [m] pointing along ``directions`` (T,) [rad]."""
    return length * np.stack([np.cos(directions), np.sin(directions)], axis=-1)


def segments(positions: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """(T, 2, 2) trail segments from the previous positions (T, 2) to the current ones (T, 2)."""
    return np.stack([previous, positions], axis=1)


def previous(values: np.ndarray) -> np.ndarray:
    """Each row's predecessor; the first row is its own."""
    return np.concatenate([values[:1], values[:-1]])


def observation_rays(
    valid: np.ndarray,
    detection_pose: np.ndarray,
    reference: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Rays of T steps of K detection slots, from the camera (the true pose at the detection's
    frame) to where the measured range and bearing put the pole, measured from ``reference``.

    Args:
        valid: (T, K) bool, the slots holding a detection.
        detection_pose: (T, K, 3) the true pose at each detection's camera frame.
        reference: (T, K, 3) the pose the range and bearing are expressed at.
        ranges: (T, K) [m]; bearings: (T, K) [rad], robot frame.

    Returns:
        ``drawn`` (T, K) bool, the valid slots whose poses are known, and their rays
        (``drawn.sum()``, 2, 2), in row-major slot order.
    """
    drawn = valid & np.isfinite(detection_pose).all(axis=-1) & np.isfinite(reference).all(axis=-1)
    origins, reference = detection_pose[drawn], reference[drawn]
    angles = reference[:, 2] + bearings[drawn]
    ends = reference[:, :2] + ranges[drawn][:, None] * np.stack(
        [np.cos(angles), np.sin(angles)], axis=-1
    )
    return drawn, segments(ends, origins[:, :2])


def rotate_covariances(covariances: np.ndarray, phi: float) -> np.ndarray:
    """(..., 2, 2) covariances of positions rotated by ``phi`` [rad]: R Sigma R^T."""
    turn = rotation(phi)
    return turn @ covariances @ turn.T


class MapEstimates(Protocol):
    """What an estimator believed over T rows, map frame: a
    :class:`~slam_env.evaluation.History`, or one estimate shaped as a one-row series."""

    @property
    def poses(self) -> np.ndarray:
        """(T, 3) [m, m, rad]."""

    @property
    def pose_covs(self) -> np.ndarray:
        """(T, 3, 3)."""

    @property
    def landmark_ids(self) -> np.ndarray:
        """(n,) int64."""

    @property
    def landmarks(self) -> np.ndarray:
        """(T, n, 2) [m], NaN where not in the map."""

    @property
    def landmark_covs(self) -> np.ndarray:
        """(T, n, 2, 2) [m^2]."""

    @property
    def particles(self) -> np.ndarray | None:
        """(T, k, 3), NaN-padded, or None."""

    @property
    def weights(self) -> np.ndarray | None:
        """(T, k), or None."""


@dataclasses.dataclass(frozen=True)
class FieldEstimates:
    """Estimates of T rows moved into the field frame (see :func:`to_field`)."""

    poses: np.ndarray  # (T, 3)
    pose_covs: np.ndarray  # (T, 2, 2) position part
    landmark_ids: np.ndarray  # (n,)
    landmarks: np.ndarray  # (T, n, 2), NaN where not in the map
    landmark_covs: np.ndarray  # (T, n, 2, 2)
    particles: np.ndarray | None  # (T, k, 3), NaN-padded
    weights: np.ndarray | None  # (T, k)


def to_field(field_from_map: np.ndarray, estimates: MapEstimates) -> FieldEstimates:
    """``estimates`` moved by the transform ``field_from_map`` (3,) (the inverse of the one
    the evaluation applies to the truth), covariances rotated with them."""
    phi = float(field_from_map[2])
    poses = apply_to_poses(field_from_map, np.asarray(estimates.poses, dtype=np.float64))
    pose_covs = np.asarray(estimates.pose_covs, dtype=np.float64)[:, :2, :2]
    landmarks = np.asarray(estimates.landmarks, dtype=np.float64)
    particles = estimates.particles
    if particles is not None:
        particles = apply_to_poses(field_from_map, np.asarray(particles, dtype=np.float64))
    weights = estimates.weights
    return FieldEstimates(
        poses=poses,
        pose_covs=rotate_covariances(pose_covs, phi),
        landmark_ids=np.asarray(estimates.landmark_ids, dtype=np.int64),
        landmarks=apply_to_positions(field_from_map, landmarks),
        landmark_covs=rotate_covariances(
            np.asarray(estimates.landmark_covs, dtype=np.float64), phi
        ),
        particles=particles,
        weights=None if weights is None else np.asarray(weights, dtype=np.float64),
    )


def _place(shape: np.ndarray, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Body-frame points (1 or T, P, 2) rotated by ``headings`` (T,) and moved to ``positions``
    (T, 1, 2)."""
    cos, sin = np.cos(headings)[:, None], np.sin(headings)[:, None]
    x, y = shape[..., 0], shape[..., 1]
    return positions + np.stack([cos * x - sin * y, sin * x + cos * y], axis=-1)
