"""Bring your own estimator and compare it with the built-in ones on the same data.

An estimator is any object with ``reset``, ``predict``, ``update`` and ``estimate`` (see
``estimators.base``); registering it under a name makes it usable everywhere the built-ins are
(``estimators.make``, ``slam_env.experiments``, a scenario's ``[estimators.<name>]`` table).
A package can also publish one through the entry-point group ``slam_env.estimators``.

Here: dead reckoning that places each pole at the running mean of where it was seen from the
dead-reckoned poses, no feedback from the map to the pose. It maps the poles, but every
sighting carries the pose's drift, which the SLAM estimators correct.

    python examples/custom_estimator.py [--scenario thesis_synthetic] [--seeds 2] [--steps N]
"""

from __future__ import annotations

import argparse

import numpy as np

import estimators
from estimators import Measurements, SlamEstimate
from estimators.models import inverse_measurement


class SightingAverage:
    """Dead reckoning plus landmark positions averaged over their sightings.

    Args:
        motion_noise, turn_noise, drift_noise: the odometry noise (as ``dead_reckoning``).
    """

    def __init__(
        self, *, motion_noise: float = 0.1, turn_noise: float = 0.1, drift_noise: float = 0.1
    ) -> None:
        self._odometry = estimators.make(
            "dead_reckoning",
            motion_noise=motion_noise,
            turn_noise=turn_noise,
            drift_noise=drift_noise,
        )
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        self._odometry.reset(seed=seed)
        self._count: dict[int, int] = {}
        self._sum: dict[int, np.ndarray] = {}  # sum of the sightings (2,)
        self._outer: dict[int, np.ndarray] = {}  # sum of their outer products (2, 2)

    def predict(self, odometry: np.ndarray) -> None:
        self._odometry.predict(odometry)

    def update(self, measurements: Measurements) -> None:
        pose = self._odometry.estimate().pose
        for r, phi, signature in zip(
            measurements.ranges, measurements.bearings, measurements.signatures, strict=True
        ):
            if signature < 0:
                continue
            seen = inverse_measurement(pose, (r, phi))
            key = int(signature)
            self._count[key] = self._count.get(key, 0) + 1
            self._sum[key] = self._sum.get(key, 0.0) + seen
            self._outer[key] = self._outer.get(key, 0.0) + np.outer(seen, seen)

    def estimate(self) -> SlamEstimate:
        odometry = self._odometry.estimate()
        ids = sorted(self._count)
        means, covs = [], []
        for key in ids:
            n = self._count[key]
            mean = self._sum[key] / n
            means.append(mean)
            if n > 1:  # the covariance of the mean of n sightings
                spread = (self._outer[key] - n * np.outer(mean, mean)) / (n - 1)
                covs.append(spread / n)
            else:  # one sighting: a generous 0.5 m standard deviation
                covs.append(0.25 * np.eye(2))
        return SlamEstimate(
            pose=odometry.pose,
            pose_cov=odometry.pose_cov,
            landmark_ids=np.array(ids, dtype=np.int64),
            landmarks=np.array(means).reshape(-1, 2),
            landmark_covs=np.array(covs).reshape(-1, 2, 2),
        )


estimators.register("sighting_average", SightingAverage)


def main(scenario: str = "thesis_synthetic", seeds: int = 2, steps: int | None = None):
    """Compare the custom estimator with dead reckoning and the three SLAM estimators on
    ``seeds`` recordings of ``scenario`` (the first ``steps`` motion steps); print the table
    and return the ``slam_env.experiments.Comparison``."""
    from slam_env.experiments import RunOptions, monte_carlo

    names = ["dead_reckoning", "sighting_average", "ekf", "fastslam1", "fastslam2"]
    comparison = monte_carlo(
        scenario, names, seeds, options=RunOptions(max_steps=steps), workers=1, progress=False
    )
    print(f"{scenario}, {len(comparison.seeds)} seed(s), errors in mm (mean over seeds)")
    print(f"{'estimator':<18} {'robot':>8} {'landmarks':>10} {'runtime [s]':>12}")
    for row in comparison.rows:
        print(
            f"{row.estimator:<18} {1e3 * row.robot_error_mean:>8.0f} "
            f"{1e3 * row.landmark_error_mean:>10.0f} {row.runtime_s:>12.2f}"
        )
    return comparison


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="thesis_synthetic")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=None, help="motion steps per run")
    arguments = parser.parse_args()
    main(arguments.scenario, arguments.seeds, arguments.steps)
