"""Inspect a run in the Rerun viewer: your own estimator next to the built-in ones.

    python examples/rerun_inspection.py                  # saves rerun_inspection.rrd
    rerun rerun_inspection.rrd                           # ... and opens it
    python examples/rerun_inspection.py --spawn          # or straight into a viewer
    python examples/rerun_inspection.py --steps 500 --save short.rrd

The custom estimator, ``OdometryMapper``, is dead reckoning that also maps: each pole is the
running mean of where its measurements put it from the dead-reckoned pose. It never corrects
the pose, so in the viewer its map smears as the odometry drifts, while EKF-SLAM and FastSLAM
2.0 pull pose and map back together; the error plots and NEES show the same story.
"""

from __future__ import annotations

import argparse

import numpy as np

from estimators import Measurements, SlamEstimate
from slam_env import viz
from slam_env.experiments import EstimatorSpec, RunOptions, ScenarioSource, monte_carlo
from slam_env.se2 import wrap_angle

DEFAULT_FILE = "rerun_inspection.rrd"


class OdometryMapper:
    """Dead reckoning plus a running-mean map. Needs no base class: the four methods are the
    estimator protocol.

    Args:
        motion_noise: (3,) odometry noise standard deviation per unit of motion (per metre for
            x and y, per radian for theta), for the pose covariance.
    """

    def __init__(self, motion_noise: tuple[float, float, float] = (0.1, 0.1, 0.1)) -> None:
        self.motion_noise = np.asarray(motion_noise, dtype=np.float64)
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        self.pose = np.zeros(3)
        self.pose_cov = np.zeros((3, 3))
        self.points: dict[int, list[np.ndarray]] = {}

    def predict(self, odometry: np.ndarray) -> None:
        dx, dy, dtheta = odometry
        x, y, theta = self.pose
        cos, sin = np.cos(theta), np.sin(theta)
        self.pose = np.array(
            [x + cos * dx - sin * dy, y + sin * dx + cos * dy, wrap_angle(theta + dtheta)]
        )
        spread = self.motion_noise * np.abs([np.hypot(dx, dy), np.hypot(dx, dy), dtheta])
        self.pose_cov = self.pose_cov + np.diag(spread**2)

    def update(self, measurements: Measurements) -> None:
        x, y, theta = self.pose
        for r, bearing, signature in zip(
            measurements.ranges, measurements.bearings, measurements.signatures, strict=True
        ):
            if signature >= 0:
                point = [x + r * np.cos(theta + bearing), y + r * np.sin(theta + bearing)]
                self.points.setdefault(int(signature), []).append(np.array(point))

    def estimate(self) -> SlamEstimate:
        ids = np.array(sorted(self.points), dtype=np.int64)
        clouds = [np.array(self.points[i]) for i in ids]
        means = np.array([cloud.mean(axis=0) for cloud in clouds]).reshape(-1, 2)
        covs = np.array(
            [
                np.cov(cloud.T) + 1e-4 * np.eye(2) if len(cloud) > 1 else np.eye(2)
                for cloud in clouds
            ]
        ).reshape(-1, 2, 2)
        return SlamEstimate(self.pose.copy(), self.pose_cov.copy(), ids, means, covs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="thesis_synthetic", help="scenario name or path")
    parser.add_argument("--seed", type=int, default=0, help="simulation and estimator seed")
    parser.add_argument("--steps", type=int, help="only the first N motion steps")
    viz.add_rerun_args(parser)
    args = parser.parse_args()
    if not viz.rerun_requested(args):
        args.save = DEFAULT_FILE

    options = RunOptions(max_steps=args.steps)
    estimators = [EstimatorSpec("odometry_mapper", factory=OdometryMapper), "ekf", "fastslam2"]
    with viz.rerun_session(args) as recording:
        comparison = monte_carlo(
            ScenarioSource.load(args.scenario, max_steps=args.steps),
            estimators,
            [args.seed],
            options=options,
            workers=1,
            histories=True,
        )
        for row in comparison.rows:
            print(
                f"{row.estimator:>16}: robot error {row.robot_error_mean:.3f} m, "
                f"landmark error {row.landmark_error_mean:.3f} m"
            )
        viz.log_comparison(comparison, recording=recording)
    if args.save:
        print(f"saved {args.save}; open it with: rerun {args.save}")


if __name__ == "__main__":
    main()
