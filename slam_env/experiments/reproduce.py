"""``slam_env.experiments.reproduce``: the documented path of ``slam-env reproduce`` from Python
(``reproduce(output, seeds=..., quick=...)``) and of the sweep figure (``plot_sweep``). The code
lives in ``slam_env.experiments.thesis`` (the thesis' facts, the parameter mapping, the figures,
the report) and ``slam_env.experiments.plots`` (the only matplotlib importer)."""

from slam_env.experiments.plots import plot_sweep, require_matplotlib
from slam_env.experiments.thesis.report import (
    DEFAULT_SEEDS,
    QUICK_SEEDS,
    QUICK_STEPS,
    output_names,
    reproduce,
)
from slam_env.experiments.thesis.results import Report

__all__ = [
    "DEFAULT_SEEDS",
    "QUICK_SEEDS",
    "QUICK_STEPS",
    "Report",
    "output_names",
    "plot_sweep",
    "reproduce",
    "require_matplotlib",
]
