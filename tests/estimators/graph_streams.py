"""Short measurement streams for the factor-graph estimators' tests, and an independent
least-squares solution of the smoother's problem (``scipy.optimize.least_squares`` on the same
residuals, written here from the models, with the same fixed-point range weighting)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from estimators import Measurements
from estimators.models import wrap_angles
from tests.estimators.estimator_stream import TWINS, Stream, simulate

MATCHED = {
    "motion_noise": 0.1,
    "turn_noise": 0.1,
    "drift_noise": 0.1,
    "range_noise": 0.1,
    "bearing_noise": 0.035,
    "min_range_noise": 0.001,
}
"""The noise of ``estimator_stream.simulate``'s defaults, as estimator parameters."""
MOTION = {key: MATCHED[key] for key in ("motion_noise", "turn_noise", "drift_noise")}


def with_repeats(stream: Stream, seed: int = 0) -> Stream:
    """``stream`` with every third step's detections seen twice (a second noisy reading of
    each), so that a step holds several measurements of one landmark, as the simulator's
    camera frames give them."""
    rng = np.random.default_rng(seed)
    measurements = []
    for t, m in enumerate(stream.measurements):
        if t % 3 == 0 and len(m):
            ranges = m.ranges * (1.0 + 0.1 * rng.standard_normal(len(m)))
            bearings = wrap_angles(m.bearings + 0.035 * rng.standard_normal(len(m)))
            m = Measurements(
                np.concatenate((m.ranges, np.abs(ranges))),
                np.concatenate((m.bearings, bearings)),
                np.concatenate((m.signatures, m.signatures)),
            )
        measurements.append(m)
    return Stream(stream.odometry, measurements, stream.poses, stream.landmarks, [])


def with_first_sighting_swapped(stream: Stream) -> Stream:
    """``stream`` with its first detections reporting the mirror twins of the poles seen, so
    that the landmarks they start sit at the wrong pole (every later detection is right)."""
    first = stream.measurements[0]
    assert len(first), "the stream's first step sees no pole"
    measurements = list(stream.measurements)
    measurements[0] = Measurements(first.ranges, first.bearings, TWINS[first.signatures])
    return Stream(stream.odometry, measurements, stream.poses, stream.landmarks, [])


def short_stream(steps: int = 150, seed: int = 5) -> Stream:
    return with_repeats(simulate(steps, seed=seed, detection_probability=0.5), seed)


def drive(estimator, stream: Stream, steps: int | None = None) -> list:
    """Reset, then the contract's loop over the first ``steps`` pairs; the estimates."""
    estimator.reset(seed=0)
    estimates = []
    for t, measurements in enumerate(stream.measurements[:steps]):
        if t:
            estimator.predict(stream.odometry[t])
        estimator.update(measurements)
        estimates.append(estimator.estimate())
    return estimates


# ----------------------------------------------------------------------- the reference solve


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Poses a (n, 3) composed with b (n, 3)."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    return np.column_stack(
        (
            a[:, 0] + c * b[:, 0] - s * b[:, 1],
            a[:, 1] + s * b[:, 0] + c * b[:, 1],
            a[:, 2] + b[:, 2],
        )
    )


def _inverse(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    return np.column_stack((-c * a[:, 0] - s * a[:, 1], s * a[:, 0] - c * a[:, 1], -a[:, 2]))


def _logmap(a: np.ndarray) -> np.ndarray:
    """The SE(2) logarithm (n, 3) of poses a (n, 3): (V^-1 t, w), V = [[sin w / w,
    -(1 - cos w) / w], [(1 - cos w) / w, sin w / w]]."""
    w = wrap_angles(a[:, 2])
    small = np.abs(w) < 1e-10
    safe = np.where(small, 1.0, w)
    sin_term = np.where(small, 1.0, np.sin(safe) / safe)
    cos_term = np.where(small, 0.0, (1.0 - np.cos(safe)) / safe)
    determinant = sin_term**2 + cos_term**2
    v_x = (sin_term * a[:, 0] + cos_term * a[:, 1]) / determinant
    v_y = (-cos_term * a[:, 0] + sin_term * a[:, 1]) / determinant
    return np.column_stack((v_x, v_y, w))


@dataclass(frozen=True)
class Problem:
    """The smoother's least-squares problem, written out: odometry (T, 3) (row 0 unused),
    motion sigmas (T, 3); measurements: step (n,), landmark (n,) in 0..L-1 (the ``ids`` (L,)
    seen, sorted), range, bearing."""

    odometry: np.ndarray
    motion_sigmas: np.ndarray
    step: np.ndarray
    landmark: np.ndarray
    ranges: np.ndarray
    bearings: np.ndarray
    ids: np.ndarray


def problem(stream: Stream, params: dict, floor: float) -> Problem:
    """The stream's problem with the odometry noise of ``params`` (the ``std`` reading)."""
    odometry = stream.odometry
    distance = np.hypot(odometry[:, 0], odometry[:, 1])
    sigma_xy = params["motion_noise"] * distance
    sigma_theta = params["turn_noise"] * np.abs(odometry[:, 2]) + params["drift_noise"] * distance
    sigmas = np.maximum(np.column_stack((sigma_xy, sigma_xy, sigma_theta)), floor)
    rows = [
        (t, s, r, b)
        for t, m in enumerate(stream.measurements)
        for r, b, s in zip(m.ranges, m.bearings, m.signatures, strict=True)
    ]
    step, signature, ranges, bearings = (np.array(column) for column in zip(*rows, strict=True))
    ids, landmark = np.unique(signature.astype(int), return_inverse=True)
    return Problem(odometry, sigmas, step.astype(int), landmark, ranges, bearings, ids)


def least_squares_solution(
    problem: Problem, params: dict, start_poses: np.ndarray, start_landmarks: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(poses (T, 3), landmarks (L, 2)) minimising the whitened residuals with x_0 at the
    origin, sigma_r re-evaluated at the solution's predicted ranges until it settles."""
    steps = problem.odometry.shape[0]
    sigma_phi = params["bearing_noise"]

    def unpack(z):
        poses = np.vstack((np.zeros(3), z[: 3 * (steps - 1)].reshape(-1, 3)))
        return poses, z[3 * (steps - 1) :].reshape(-1, 2)

    def predicted_ranges(z):
        poses, landmarks = unpack(z)
        delta = landmarks[problem.landmark] - poses[problem.step, :2]
        return np.hypot(delta[:, 0], delta[:, 1])

    def residuals(z, sigma_r):
        poses, landmarks = unpack(z)
        relative = _compose(_inverse(poses[:-1]), poses[1:])
        error = _logmap(_compose(_inverse(problem.odometry[1:]), relative))
        motion = (error / problem.motion_sigmas[1:]).ravel()
        delta = landmarks[problem.landmark] - poses[problem.step, :2]
        r_hat = np.hypot(delta[:, 0], delta[:, 1])
        phi_hat = np.arctan2(delta[:, 1], delta[:, 0]) - poses[problem.step, 2]
        bearing = wrap_angles(problem.bearings - phi_hat) / sigma_phi
        distance = (problem.ranges - r_hat) / sigma_r
        return np.concatenate((motion, bearing, distance))

    def jacobian(z, sigma_r):
        # central differences, perturbing at once the unknowns that share no residual: every
        # third pose's same coordinate (a pose meets only its neighbours and its landmarks),
        # then each landmark coordinate alone
        columns = []
        unknowns = 3 * (steps - 1)
        for colour in range(3):
            for coordinate in range(3):
                columns.append(np.arange(3 * colour + coordinate, unknowns, 9))
        columns += [[unknowns + j] for j in range(z.size - unknowns)]
        owner = np.concatenate((np.repeat(np.arange(steps - 1), 3), np.full(z.size - unknowns, -1)))
        J = np.zeros((residuals(z, sigma_r).size, z.size))
        rows_of = _rows_by_pose(problem, steps)
        for group in columns:
            delta = np.zeros(z.size)
            delta[group] = 1e-6
            difference = (residuals(z + delta, sigma_r) - residuals(z - delta, sigma_r)) / 2e-6
            for column in np.atleast_1d(group):
                rows = rows_of[owner[column]] if owner[column] >= 0 else slice(None)
                J[rows, column] = difference[rows]
        return J

    z = np.concatenate((start_poses[1:].ravel(), start_landmarks.ravel()))
    sigma_r = None
    for _ in range(50):
        r_hat = predicted_ranges(z)
        new_sigma = np.sqrt((params["range_noise"] * r_hat) ** 2 + params["min_range_noise"] ** 2)
        if sigma_r is not None and np.max(np.abs(new_sigma / sigma_r - 1.0)) < 1e-12:
            break
        sigma_r = new_sigma
        z = least_squares(
            residuals,
            z,
            jac=jacobian,
            args=(sigma_r,),
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
        ).x
    poses, landmarks = unpack(z)
    poses[:, 2] = wrap_angles(poses[:, 2])
    return poses, landmarks


def _rows_by_pose(problem: Problem, steps: int) -> list[np.ndarray]:
    """Per unknown pose x_1 .. x_{T-1}, the residual rows it enters: its two odometry factors
    and its measurements (bearing rows, then range rows)."""
    measured = problem.step.size
    rows = []
    for t in range(1, steps):
        motion = np.arange(3 * (t - 1), 3 * min(t + 1, steps - 1))
        mine = np.flatnonzero(problem.step == t)
        rows.append(
            np.concatenate((motion, 3 * (steps - 1) + mine, 3 * (steps - 1) + measured + mine))
        )
    return rows


def to_map(stream: Stream) -> tuple[np.ndarray, np.ndarray]:
    """The stream's true poses (T, 3) and poles (6, 2) in the map frame (the first pose)."""
    origin = stream.poses[0]
    c, s = math.cos(origin[2]), math.sin(origin[2])
    rotation = np.array([[c, s], [-s, c]])
    poses = np.column_stack(
        (
            (stream.poses[:, :2] - origin[:2]) @ rotation.T,
            wrap_angles(stream.poses[:, 2] - origin[2]),
        )
    )
    return poses, (stream.landmarks - origin[:2]) @ rotation.T
