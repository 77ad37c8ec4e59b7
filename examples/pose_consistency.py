"""Are the estimators' pose covariances honest? The Monte Carlo pose-NEES check on both shipped
scenarios, with the noise of the simulator's own models (the ``matched`` profile).

Over N runs the pose NEES averaged per step of a consistent filter is chi-square(3N) / N: for
N = 100 inside [2.54, 3.50] with 95% probability at each step. Target: inside on at least 90%
of the 400 motion steps, for EKF-SLAM and the particle filters at M = 100.

    python examples/pose_consistency.py [--seeds 100] [--first-seed 0] [--steps 400]
        [--particles 100] [--estimators ekf,fastslam1,fastslam2]
        [--scenarios thesis_synthetic,gutmann]

``--first-seed 100`` runs seeds 100-199: a check on seeds apart from those the placement
cover's ``COVER_STANDARD_ERRORS`` was chosen on (docs/estimators.md).
"""

from __future__ import annotations

import argparse
import time

from slam_env.experiments.consistency import pose_consistency

TARGET_INSIDE = 0.9
"""The fraction of steps whose average NEES must lie inside the band."""


def main(
    scenarios: list[str],
    estimators: list[str],
    seeds: range,
    steps: int,
    particles: int,
) -> None:
    print(
        f"pose NEES, noise matched, M = {particles}, seeds {seeds.start}-{seeds.stop - 1} x "
        f"{steps} motion steps; "
        f"target: the average over the seeds inside its 95% band on >= {TARGET_INSIDE:.0%} of "
        "the steps"
    )
    print(f"{'scenario':<17} {'estimator':<10} {'band':>13} {'mean':>7} {'inside':>7}  target")
    for scenario in scenarios:
        start = time.perf_counter()
        checks = pose_consistency(
            scenario, estimators, seeds, steps, params={"n_particles": particles}
        )
        for check in checks:
            verdict = "met" if check.inside >= TARGET_INSIDE else "not met"
            band = f"[{check.band[0]:.2f}, {check.band[1]:.2f}]"
            print(
                f"{scenario:<17} {check.estimator:<10} {band:>13} {check.mean:>7.2f} "
                f"{check.inside:>7.0%}  {verdict}"
            )
        print(f"  ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="thesis_synthetic,gutmann")
    parser.add_argument("--estimators", default="ekf,fastslam1,fastslam2")
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed run")
    parser.add_argument("--steps", type=int, default=400, help="motion steps per run")
    parser.add_argument("--particles", type=int, default=100, help="M of the particle filters")
    arguments = parser.parse_args()
    main(
        arguments.scenarios.split(","),
        arguments.estimators.split(","),
        range(arguments.first_seed, arguments.first_seed + arguments.seeds),
        arguments.steps,
        arguments.particles,
    )
