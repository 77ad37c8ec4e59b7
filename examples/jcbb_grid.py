"""The grid behind ``jcbb``'s defaults (``docs/estimators.md``, "jcbb"): EKF-SLAM with
``association="jcbb"`` (signatures ignored) on real logs with ground truth, against ``gated``
with signatures on the same log, over a grid of ``jcbb_new_landmark_probability`` x
``ambiguity_margin``, each log with its importer's calibrated defaults, trajectory-aligned,
seed 0.

A log is *clean* when its map ends with at most 1 spurious and at most 1 missing landmark. The
rule: the values that give the most clean logs, then the smallest mean ratio of robot error to
``gated``'s. Printed: each cell's spurious/missing and ratio per log, then, leaving each log out
in turn, the values the rule picks on the others and the held-out log's figures there.

    python examples/jcbb_grid.py r1.npz r2.npz r3.npz r4.npz r5.npz
        [--new 0.999,0.9999,0.99999] [--margin 0,1,2]
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from slam_env.dataset import load
from slam_env.experiments.runs import EstimatorSpec, RunOptions, run_on_dataset

ALIGNED = RunOptions(alignment="trajectory", series=False)
MOST_SPURIOUS = MOST_MISSING = 1
"""A clean map: at most this many spurious and missing landmarks at the end of the log."""

Cell = tuple[float, float]  # (jcbb_new_landmark_probability, ambiguity_margin)
Figures = tuple[int, int, float]  # (spurious, missing, ratio of robot error to gated's)


def _robot_error(dataset, params: dict) -> tuple[float, int, int]:
    result, _, _ = run_on_dataset(EstimatorSpec("ekf"), params, dataset, 0, ALIGNED)
    metrics = result.metrics
    return (
        metrics["robot_error_mean"],
        metrics["landmarks_spurious"],
        metrics["landmarks_missing"],
    )


def _clean(figures: Figures) -> bool:
    return figures[0] <= MOST_SPURIOUS and figures[1] <= MOST_MISSING


def best_cell(grid: dict[Cell, list[Figures]], logs: list[int]) -> Cell:
    """The rule on the ``logs`` (indices): most clean maps, then the smallest mean ratio."""

    def score(cell: Cell) -> tuple[int, float]:
        rows = [grid[cell][log] for log in logs]
        return (-sum(_clean(row) for row in rows), float(np.mean([row[2] for row in rows])))

    return min(grid, key=score)


def main(paths: list[Path], news: list[float], margins: list[float]) -> None:
    datasets = [load(path) for path in paths]
    defaults = [dict(dataset.estimator_defaults["ekf"]) for dataset in datasets]
    gated = [
        _robot_error(dataset, {**params, "association": "gated"})[0]
        for dataset, params in zip(datasets, defaults, strict=True)
    ]
    grid: dict[Cell, list[Figures]] = {}
    for new, margin in itertools.product(news, margins):
        row = []
        for dataset, params, reference in zip(datasets, defaults, gated, strict=True):
            error, spurious, missing = _robot_error(
                dataset,
                {
                    **params,
                    "association": "jcbb",
                    "jcbb_new_landmark_probability": new,
                    "ambiguity_margin": margin,
                },
            )
            row.append((spurious, missing, error / reference))
        grid[(new, margin)] = row
        cells = " | ".join(f"{s}/{m}, {ratio:.2f}" for s, m, ratio in row)
        print(
            f"| {new} | {margin} | {cells} | {sum(map(_clean, row))} | "
            f"{np.mean([ratio for _, _, ratio in row]):.2f} |",
            flush=True,
        )
    logs = list(range(len(datasets)))
    new, margin = best_cell(grid, logs)
    print(f"chosen on all logs: jcbb_new_landmark_probability {new}, ambiguity_margin {margin}")
    for held_out in logs:
        cell = best_cell(grid, [log for log in logs if log != held_out])
        spurious, missing, ratio = grid[cell][held_out]
        print(
            f"leave out {paths[held_out].name}: jcbb_new_landmark_probability {cell[0]}, "
            f"ambiguity_margin {cell[1]} -> {spurious}/{missing}, {ratio:.2f}"
        )


def _floats(text: str) -> list[float]:
    return [float(value) for value in text.split(",")]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("datasets", nargs="+", type=Path)
    parser.add_argument("--new", type=_floats, default=[0.999, 0.9995, 0.9999, 0.99995, 0.99999])
    parser.add_argument("--margin", type=_floats, default=[0.0, 0.5, 1.0, 2.0, 4.0])
    arguments = parser.parse_args()
    main(arguments.datasets, arguments.new, arguments.margin)
