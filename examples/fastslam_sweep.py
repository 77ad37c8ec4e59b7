"""How far are the particle filters from the causal optimum? FastSLAM 1.0 and 2.0 over the
number of particles M, each run paired per seed with a reference estimator on the same
recording, with the noise of the simulator's own models (the ``matched`` profile).

The reference is the causal optimum ``isam2`` where it is installed (``slam-env[gtsam]``),
else EKF-SLAM with matched noise, which issue 12's measurements put at 1.00-1.04x iSAM2's
causal error (with ``isam2``, the EKF's row shows how close it is). Each row prints the mean
robot error, the paired per-seed ratio of robot errors (mean, [min, max] and standard
deviation over the seeds), the ratio of the mean landmark errors and the seconds per run.
Targets: FastSLAM 2.0 at M = 1,000 within 1.2x on thesis_synthetic and 1.3x on gutmann.

    python examples/fastslam_sweep.py --scenario gutmann [--seeds 8] [--particles 10,100,1000]
        [--estimators fastslam1,fastslam2] [--reference isam2|ekf] [--param NAME=V ...]
        [--workers 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import estimators
from slam_env.experiments import EstimatorSpec, RunOptions, monte_carlo
from slam_env.experiments.runs import RunResult

TARGETS = {("thesis_synthetic", "fastslam2", 1000): 1.2, ("gutmann", "fastslam2", 1000): 1.3}
"""Issue 12's targets: (scenario, estimator, M) -> the largest ratio to the causal optimum."""


def _value(text: str) -> int | float | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _ratios(runs: list[RunResult], reference: dict[int, RunResult]) -> np.ndarray:
    """Per seed, the run's robot error over the reference's on the same recording."""
    return np.array([run.robot_error / reference[run.seed].robot_error for run in runs])


def main(
    scenario: str,
    filters: list[str],
    particles: list[int],
    seeds: int,
    reference: str,
    params: dict[str, int | float | str],
    workers: int,
) -> None:
    specs = [EstimatorSpec(reference)]
    if reference != "ekf":  # the stand-in, held against the optimum too
        specs.append(EstimatorSpec("ekf"))
    for name in filters:
        for m in particles:
            specs.append(EstimatorSpec(name, {"n_particles": m}, label=f"{name}[M={m}]"))
    start = time.perf_counter()
    comparison = monte_carlo(
        scenario,
        specs,
        seeds,
        params=params,
        options=RunOptions(series=False),
        workers=workers,
        progress=False,
        max_particles=max(particles),
    )
    by_label: dict[str, list[RunResult]] = {}
    for run in comparison.runs:
        by_label.setdefault(run.estimator, []).append(run)
    base = {run.seed: run for run in by_label[reference]}
    noise = {run.noise for run in comparison.runs}
    print(
        f"{scenario}, {seeds} seeds, noise {', '.join(sorted(map(str, noise)))}, "
        f"params {params or '{}'}, reference {reference} ({time.perf_counter() - start:.0f} s)"
    )
    base_robot = np.mean([run.robot_error for run in base.values()])
    base_landmarks = np.mean([run.landmark_error for run in base.values()])
    print(f"{reference}: robot {1e3 * base_robot:.2f} mm, landmarks {1e3 * base_landmarks:.2f} mm")
    print(
        f"{'estimator':<20} {'robot mm':>8} {'ratio':>6} {'[min, max]':>13} {'sd':>6} "
        f"{'landmarks':>9} {'s/run':>7}  target"
    )
    for spec in specs[1:]:
        runs = by_label[spec.title]
        ratio = _ratios(runs, base)
        landmarks = np.mean([run.landmark_error for run in runs]) / base_landmarks
        target = TARGETS.get((scenario, spec.name, spec.params.get("n_particles")))
        verdict = (
            ""
            if target is None
            else f"{target}x " + ("met" if ratio.mean() <= target else "not met")
        )
        spread = f"[{ratio.min():.2f}, {ratio.max():.2f}]"
        sd = ratio.std(ddof=1) if len(ratio) > 1 else float("nan")
        print(
            f"{spec.title:<20} {1e3 * np.mean([run.robot_error for run in runs]):>8.2f} "
            f"{ratio.mean():>6.3f} {spread:>13} {sd:>6.3f} {landmarks:>9.3f} "
            f"{np.mean([run.runtime_s for run in runs]):>7.1f}  {verdict}".rstrip()
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="thesis_synthetic")
    parser.add_argument("--estimators", default="fastslam1,fastslam2")
    parser.add_argument("--particles", default="10,100,1000", help="the values of M")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument(
        "--reference",
        default="isam2" if "isam2" in estimators.names() else "ekf",
        help="the estimator each run is paired with (default: isam2 if installed, else ekf)",
    )
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=V", help="as in slam-env compare"
    )
    parser.add_argument("--workers", type=int, default=2)
    arguments = parser.parse_args()
    main(
        arguments.scenario,
        arguments.estimators.split(","),
        [int(m) for m in arguments.particles.split(",")],
        arguments.seeds,
        arguments.reference,
        dict(
            (key, _value(value))
            for key, _eq, value in (item.partition("=") for item in arguments.param)
        ),
        arguments.workers,
    )
