"""Planar geometry shared by the simulator, the importers, the evaluation and the viewer: the
angle convention and SE(2) transforms and motions.

Angles are wrapped to (-pi, pi]. A transform is a (3,) array ``(tx, ty, phi)`` acting on
positions as ``p' = R(phi) p + t`` and on headings as ``theta' = theta + phi``. A motion (an
odometry row) is ``(dx, dy, dtheta)`` in the frame of the pose it starts from.
"""

from __future__ import annotations

import math

import numpy as np

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped to (-pi, pi]: the scalar form, for the simulator's per-detection
    Python loops, where a numpy call would cost more than the arithmetic."""
    wrapped = math.remainder(angle, _TWO_PI)
    return math.pi if wrapped == -math.pi else wrapped


def clip_symmetric(value: float, limit: float) -> float:
    """``value`` clipped to [-limit, limit]: the scalar form, for a motion or speed component
    held to its limit."""
    if -limit <= value <= limit:
        return value
    return math.copysign(limit, value)


def wrap_angles(angles: np.ndarray | float) -> np.ndarray:
    """Angles [rad] of any shape wrapped to (-pi, pi], as float64."""
    wrapped = np.remainder(np.asarray(angles, dtype=np.float64) + math.pi, _TWO_PI) - math.pi
    return np.where(wrapped == -math.pi, math.pi, wrapped)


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
    mapped[..., 2] = wrap_angles(poses[..., 2] + transform[2])
    return mapped


def inverse_of_pose(pose: np.ndarray) -> np.ndarray:
    """The transform that maps the frame in which ``pose`` (3,) is given into the frame of that
    pose: ``pose`` itself becomes (0, 0, 0). This is how ground truth enters the estimator's map
    frame, which is the robot's true pose at reset (thesis 2.1)."""
    x, y, theta = pose
    c, s = np.cos(theta), np.sin(theta)
    return np.array([-(c * x + s * y), s * x - c * y, -theta])


def relative_motion(poses: np.ndarray) -> np.ndarray:
    """Per-step odometry of a pose sequence (the inverse of :func:`integrate_odometry`).

    Args:
        poses: (T, 3) cumulative poses (theta may be unwrapped).

    Returns:
        (T, 3): row 0 zero, row k the motion from pose k-1 to pose k, dtheta wrapped.
    """
    motion = np.zeros_like(poses, dtype=np.float64)
    delta = np.diff(poses, axis=0)
    cos, sin = np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])
    motion[1:, 0] = cos * delta[:, 0] + sin * delta[:, 1]
    motion[1:, 1] = -sin * delta[:, 0] + cos * delta[:, 1]
    motion[1:, 2] = wrap_angles(delta[:, 2])
    return motion


def integrate_odometry(start: np.ndarray, odometry: np.ndarray) -> np.ndarray:
    """Dead reckoning: (T, 3) poses from ``start`` (3,) composing odometry (T, 3), each row in
    the frame of the pose before it (so the reset pair's zero row leaves ``start``); headings
    wrapped. The inverse of :func:`relative_motion`."""
    odometry = np.asarray(odometry, dtype=np.float64)
    headings = start[2] + np.cumsum(odometry[:, 2])
    before = np.concatenate([[start[2]], headings[:-1]])
    cos, sin = np.cos(before), np.sin(before)
    steps = np.stack(
        [cos * odometry[:, 0] - sin * odometry[:, 1], sin * odometry[:, 0] + cos * odometry[:, 1]],
        axis=-1,
    )
    poses = np.empty((odometry.shape[0], 3))
    poses[:, :2] = start[:2] + np.cumsum(steps, axis=0)
    poses[:, 2] = wrap_angles(headings)
    return poses
