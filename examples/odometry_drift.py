"""The heading drift of a robot's odometry against its ground truth, on real logs and on
simulations of them (docs/transfer.md, "The odometry's heading drift"): per log, the heading
bias per metre that ``slam-env calibrate --scenario-tables`` fits
(``slam_env.calibration.simulator.fit_heading_bias``) and the root mean square of the heading
error of the integrated odometry over windows of 10 s to 5 min, against the same figures on
``--seeds`` replays of the log's commands by ``--scenario`` (mean ± sd over the replays).

A white or Gauss-Markov heading error grows over a window of n steps as sqrt(n) at most; a
heading bias per metre grows as n. Where a log's long windows drift more than its replays, the
simulator lacks a drift the robot has.

    python examples/odometry_drift.py r1.npz r2.npz ... [--scenario mrclam] [--seeds 4]
        [--without odometry.heading_bias]
"""

from __future__ import annotations

import argparse

import numpy as np

import scenarios
from slam_env.calibration.simulator import fit_heading_bias
from slam_env.dataset import Dataset, load
from slam_env.dataset.replay import replay
from slam_env.se2 import wrap_angles

WINDOWS = (100, 300, 1000, 3000)
"""[steps] the windows the heading drift is measured over (10 s to 5 min at 0.1 s)."""


def heading_drift(dataset: Dataset, steps: int) -> float:
    """[rad] the rms over windows of ``steps`` steps (starting every tenth of a window, both
    ends with a true pose, no step without one between) of the heading the odometry turns by
    less the true heading change."""
    poses = np.asarray(dataset.infos["pose"], dtype=np.float64)
    turns = np.asarray(dataset.observations["odometry"], dtype=np.float64)[1:, 2]
    true_turns = wrap_angles(np.diff(poses[:, 2]))
    errors = turns - true_turns
    unknown = ~np.isfinite(errors)
    total = np.concatenate(([0.0], np.cumsum(np.where(unknown, 0.0, errors))))
    holes = np.concatenate(([0], np.cumsum(unknown)))
    starts = np.arange(0, errors.size - steps, max(1, steps // 10))
    whole = holes[starts + steps] == holes[starts]
    drift = total[starts + steps][whole] - total[starts][whole]
    return float(np.sqrt(np.mean(drift**2))) if drift.size else float("nan")


def figures(dataset: Dataset) -> list[float]:
    """The heading bias per metre [rad/m] and the drift over each of :data:`WINDOWS` [rad]."""
    return [fit_heading_bias(dataset)[0]] + [heading_drift(dataset, n) for n in WINDOWS]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+", help="imported logs with dense truth and commands")
    parser.add_argument("--scenario", default="mrclam")
    parser.add_argument("--seeds", type=int, default=4, help="replays per log (seeds 0..N-1)")
    parser.add_argument(
        "--without", action="append", default=[], help="switch this error model off"
    )
    args = parser.parse_args()
    scenario = scenarios.load(args.scenario)
    if args.without:
        scenario = scenario.without_error_models(*args.without)
    header = "  ".join(f"{f'{n} steps':>15}" for n in WINDOWS)
    print(f"heading drift rms [rad] of the odometry against the truth; {scenario.source}")
    print(f"{'log':<10} {'data':<10} {'bias [rad/m]':>15}  {header}")
    for path in args.logs:
        log = load(path)
        name = path.rsplit("/", 1)[-1]
        print(f"{name:<10} {'real':<10} " + "  ".join(f"{v:15.4f}" for v in figures(log)))
        simulated = np.array([figures(replay(scenario, log, seed)) for seed in range(args.seeds)])
        cells = [
            f"{m:7.4f}±{s:<7.4f}"
            for m, s in zip(simulated.mean(axis=0), simulated.std(axis=0, ddof=1), strict=True)
        ]
        print(f"{name:<10} {f'{args.seeds} sims':<10} " + "  ".join(cells))


if __name__ == "__main__":
    main()
