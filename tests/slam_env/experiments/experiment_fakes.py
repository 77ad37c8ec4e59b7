"""Small stand-ins for the simulator's datasets and for users' estimators, so that the
experiment machinery is tested on its own: a robot driving circles among six poles with
Gaussian odometry and range-bearing noise, in memory, with full ground truth."""

from __future__ import annotations

import numpy as np

from estimators import SlamEstimate, SmoothedEstimate
from slam_env.se2 import wrap_angles

ROW_KEYS = {
    "estimator",
    "robot_error_mean",
    "robot_error_std",
    "landmark_error_mean",
    "landmark_error_std",
    "runtime_s",
}
"""Keys every row of a ``compare --json`` / ``Comparison.to_dict`` table has (docs)."""

POLE_IDS = np.arange(6)
POLES = np.array([[-1.5, -1.0], [0.0, -1.0], [1.5, -1.0], [-1.5, 1.0], [0.0, 1.0], [1.5, 1.0]])
K = 3


class CircleDataset:
    """The ``slam_env.dataset.Dataset`` surface the experiments use: ``steps()``, ``infos``,
    ``landmark_ids``, ``landmark_positions``, ``estimator_defaults``, ``name``, ``len``."""

    def __init__(self, seed: int, steps: int = 300) -> None:
        rng = np.random.default_rng(seed)
        self.name = "circles"
        self.estimator_defaults = {"ekf": {"motion_noise": 0.05, "range_noise": 0.05}}
        poses = np.zeros((steps + 1, 3))
        poses[0] = (0.3, -0.2, 0.4)
        observations = {
            "odometry": np.zeros((steps + 1, 3)),
            "range": np.zeros((steps + 1, K)),
            "bearing": np.zeros((steps + 1, K)),
            "signature": -np.ones((steps + 1, K), dtype=np.int64),
            "valid": np.zeros((steps + 1, K), dtype=np.int8),
            "head_pan": np.zeros((steps + 1, 1)),
        }
        for t in range(steps + 1):
            if t:
                forward, turn = 0.02, 0.03
                x, y, theta = poses[t - 1]
                poses[t] = (
                    x + forward * np.cos(theta),
                    y + forward * np.sin(theta),
                    wrap_angles(theta + turn),
                )
                observations["odometry"][t] = (
                    forward + rng.normal(0, 0.001),
                    rng.normal(0, 0.001),
                    turn + rng.normal(0, 0.002),
                )
            delta = POLES - poses[t, :2]
            ranges = np.hypot(delta[:, 0], delta[:, 1])
            bearings = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - poses[t, 2])
            visible = np.flatnonzero(np.abs(bearings) < 1.0)[:K]
            if t % 3 == 0:  # the camera sees something every third step
                count = visible.size
                observations["range"][t, :count] = ranges[visible] * (
                    1 + rng.normal(0, 0.03, count)
                )
                observations["bearing"][t, :count] = bearings[visible] + rng.normal(0, 0.02, count)
                observations["signature"][t, :count] = POLE_IDS[visible]
                observations["valid"][t, :count] = 1
        self.observations = observations
        self.infos = {"pose": poses}
        self.landmark_ids = POLE_IDS
        self.landmark_positions = POLES

    def __len__(self) -> int:
        return self.infos["pose"].shape[0]

    def steps(self):
        for t in range(len(self)):
            yield (
                {key: array[t] for key, array in self.observations.items()},
                {"pose": self.infos["pose"][t]},
            )


class CircleSource:
    """A data source of ``CircleDataset``s, one per seed (the ``ScenarioSource`` surface)."""

    label = "circles"
    varies_with_seed = True

    def __init__(self, steps: int = 300) -> None:
        self.steps = steps

    def estimator_defaults(self):
        return CircleDataset(0, 1).estimator_defaults

    def dataset(self, seed: int) -> CircleDataset:
        return CircleDataset(seed, self.steps)


class NoisyOracle:
    """A user's estimator (no base class): dead reckoning with its own seeded jitter, so that
    results depend on the seed it is reset with; landmarks placed at their first sighting."""

    def __init__(self, *, jitter: float = 0.001) -> None:
        self.jitter = jitter

    def reset(self, *, seed=None):
        self.rng = np.random.default_rng(seed)
        self.pose = np.zeros(3)
        self.map: dict[int, np.ndarray] = {}

    def predict(self, odometry):
        dx, dy, dtheta = np.asarray(odometry) + self.rng.normal(0, self.jitter, 3)
        c, s = np.cos(self.pose[2]), np.sin(self.pose[2])
        self.pose = self.pose + np.array([c * dx - s * dy, s * dx + c * dy, dtheta])
        self.pose[2] = wrap_angles(self.pose[2])

    def update(self, measurements):
        for r, phi, signature in zip(
            measurements.ranges, measurements.bearings, measurements.signatures, strict=True
        ):
            angle = self.pose[2] + phi
            self.map.setdefault(
                int(signature), self.pose[:2] + r * np.array([np.cos(angle), np.sin(angle)])
            )

    def estimate(self):
        ids = np.array(sorted(self.map), dtype=np.int64)
        return SlamEstimate(
            pose=self.pose.copy(),
            pose_cov=np.eye(3) * 1e-3,
            landmark_ids=ids,
            landmarks=np.array([self.map[i] for i in ids]).reshape(-1, 2),
            landmark_covs=np.broadcast_to(np.eye(2) * 1e-2, (ids.size, 2, 2)),
        )


class HindsightOracle(NoisyOracle):
    """A ``NoisyOracle`` that also offers ``smoothed()``: its trajectory as it went (the poses
    it reported), moved halfway to the origin, with its map; counts the calls."""

    def reset(self, *, seed=None):
        super().reset(seed=seed)
        self.trajectory: list[np.ndarray] = []
        self.smoothed_calls = 0

    def estimate(self):
        estimate = super().estimate()
        self.trajectory.append(estimate.pose)
        return estimate

    def smoothed(self):
        self.smoothed_calls += 1
        final = super().estimate()
        poses = 0.5 * np.array(self.trajectory)
        return SmoothedEstimate(
            poses=poses,
            pose_covs=np.broadcast_to(np.eye(3) * 1e-3, (poses.shape[0], 3, 3)),
            landmark_ids=final.landmark_ids,
            landmarks=final.landmarks,
            landmark_covs=final.landmark_covs,
        )
