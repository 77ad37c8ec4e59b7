"""A small, self-contained simulated measurement stream whose noise is exactly the estimators'
models (the odometry model's "std" reading, sigma_r = f r, a bearing std), for tests that need a
correctly specified filter (NEES) or run without the simulator."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimators import Measurements
from estimators.models import odometry_motion, wrap_angles

POLES = np.array([[-1.5, -1.0], [-1.5, 1.0], [0.0, -1.0], [0.0, 1.0], [1.5, -1.0], [1.5, 1.0]])
TWINS = np.array([1, 0, 3, 2, 5, 4])


@dataclass(frozen=True)
class Stream:
    """odometry (T, 3) (row 0 zero: the reset step), measurements (T,), poses (T, 3) true poses
    in the field frame, landmarks (6, 2) true poles, true_signatures per step."""

    odometry: np.ndarray
    measurements: list[Measurements]
    poses: np.ndarray
    landmarks: np.ndarray
    true_signatures: list[np.ndarray]

    @property
    def observations(self) -> int:
        return sum(len(m) for m in self.measurements)


def simulate(
    steps: int = 400,
    seed: int = 0,
    *,
    speed: float = 0.05,
    motion_noise: float = 0.1,
    turn_noise: float = 0.1,
    drift_noise: float = 0.1,
    range_noise: float = 0.1,
    bearing_noise: float = 0.035,
    detection_probability: float = 0.3,
    misidentification_rate: float = 0.0,
    fov: float = math.radians(120.0),
    max_range: float = 3.6,
    steps_per_round: int = 200,
) -> Stream:
    """Drive a loop around the field interior (an ellipse 2.5 m x 1.5 m) from (0, -0.75),
    heading along +x, observing each pole within +-``fov`` and ``max_range`` with probability
    ``detection_probability``; per-step odometry noise sigma_xy = motion_noise * D,
    sigma_theta = turn_noise * T + drift_noise * D."""
    rng = np.random.default_rng(seed)
    pose = np.array([0.0, -0.75, 0.0])
    poses = [pose.copy()]
    odometry = [np.zeros(3)]
    measurements = [None]
    signatures = [None]
    turn_per_step = 2.0 * math.pi / steps_per_round
    for step in range(steps + 1):
        if step > 0:
            # walk an ellipse-like loop: constant speed, turn rate modulated along the round
            phase = 2.0 * math.pi * step / steps_per_round
            dtheta = turn_per_step * (1.0 + 0.6 * math.cos(2.0 * phase))
            commanded = np.array([speed, 0.0, dtheta])
            pose = odometry_motion(pose, commanded)
            distance = abs(speed)
            noise = rng.standard_normal(3) * [
                motion_noise * distance,
                motion_noise * distance,
                turn_noise * abs(dtheta) + drift_noise * distance,
            ]
            odometry.append(commanded + noise)
            poses.append(pose.copy())
        delta = POLES - pose[:2]
        r = np.hypot(delta[:, 0], delta[:, 1])
        phi = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - pose[2])
        seen = (r <= max_range) & (np.abs(phi) <= fov) & (rng.random(6) < detection_probability)
        index = np.flatnonzero(seen)
        ranges = r[index] * (1.0 + range_noise * rng.standard_normal(index.size))
        bearings = wrap_angles(phi[index] + bearing_noise * rng.standard_normal(index.size))
        reported = np.where(
            rng.random(index.size) < misidentification_rate, TWINS[index], index
        ).astype(np.int64)
        measurement = Measurements(np.abs(ranges), bearings, reported)
        if step == 0:
            measurements[0], signatures[0] = measurement, index
        else:
            measurements.append(measurement)
            signatures.append(index)
    return Stream(np.array(odometry), measurements, np.array(poses), POLES.copy(), signatures)


def to_map_frame(poses: np.ndarray, points: np.ndarray | None, origin: np.ndarray):
    """Field-frame poses (T, 3) and points (n, 2) expressed in the frame of pose ``origin``
    (3,): the estimators' map frame when ``origin`` is the true first pose."""
    c, s = math.cos(origin[2]), math.sin(origin[2])
    rotation = np.array([[c, s], [-s, c]])  # field -> map
    mapped = np.empty_like(poses)
    mapped[:, :2] = (poses[:, :2] - origin[:2]) @ rotation.T
    mapped[:, 2] = wrap_angles(poses[:, 2] - origin[2])
    if points is None:
        return mapped, None
    return mapped, (points - origin[:2]) @ rotation.T


@dataclass(frozen=True)
class Run:
    """What an estimator produced over a stream: poses (T, 3), pose_covs (T, 3, 3), the final
    estimate, and the mean robot and landmark errors [m] in the map frame."""

    poses: np.ndarray
    pose_covs: np.ndarray
    final: object
    robot_error: float
    landmark_error: float


def run(estimator, stream: Stream, seed: int = 0, *, ids_are_signatures: bool = True) -> Run:
    """The driving loop of the contract: reset, update on the reset pair, then predict+update.
    The landmark error needs ``landmark_ids`` to be the poles' signatures."""
    estimator.reset(seed=seed)
    poses, covs = [], []
    for t, measurements in enumerate(stream.measurements):
        if t > 0:
            estimator.predict(stream.odometry[t])
        estimator.update(measurements)
        estimate = estimator.estimate()
        poses.append(estimate.pose)
        covs.append(estimate.pose_cov)
    poses = np.array(poses)
    truth, landmarks = to_map_frame(stream.poses, stream.landmarks, stream.poses[0])
    robot_error = float(np.mean(np.hypot(*(poses[:, :2] - truth[:, :2]).T)))
    final = estimator.estimate()
    if len(final.landmark_ids) and ids_are_signatures:
        errors = np.hypot(*(final.landmarks - landmarks[final.landmark_ids]).T)
        landmark_error = float(np.mean(errors))
    else:
        landmark_error = math.nan
    return Run(poses, np.array(covs), final, robot_error, landmark_error)
