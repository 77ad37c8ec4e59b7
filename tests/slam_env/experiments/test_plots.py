"""The plotting primitives and the sweep figure; plots is the only matplotlib importer."""

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

import slam_env
from slam_env.errors import ExperimentError
from slam_env.experiments import EstimatorSpec, plots, sweep
from tests.slam_env.experiments.experiment_fakes import CircleSource, NoisyOracle

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("parameter", "values", "estimator"),
    [
        ("jitter", [0.0, 0.05], EstimatorSpec("oracle", factory=NoisyOracle)),
        ("association", ["known", "gated"], EstimatorSpec("ekf")),
    ],
    ids=["numbers", "text"],
)
def test_a_sweep_is_drawn_as_error_versus_value(tmp_path, parameter, values, estimator):
    result = sweep(CircleSource(40), parameter, values, [estimator], 1, workers=1)
    path = tmp_path / "deep" / "sweep.png"
    plots.plot_sweep(result, path)
    assert path.read_bytes()[:8] == PNG
    assert sorted(p.name for p in path.parent.iterdir()) == ["sweep.png"]


def test_a_figure_is_saved_atomically_and_closed(tmp_path):
    plt = plots.require_matplotlib()
    figure, axis = plots.new_figure((4, 3))
    series = np.array([np.nan, 1.0, 2.0, np.nan, 3.0])
    plots.line_over_steps(axis, series, "--", "C1", "a line")
    plots.error_bars(axis, [1, 2], [1.0, 2.0], [0.1, 0.2], "bars")
    plots.finish_axis(axis, xlabel="step", ylabel="error [m]", log_y=True, legend_size="small")
    x, y = axis.lines[0].get_data()
    assert list(x) == [1, 2, 4] and list(y) == [1.0, 2.0, 3.0]  # finite values only
    assert axis.get_yscale() == "log" and axis.get_legend() is not None
    plots.save(figure, tmp_path / "figure.png")
    assert (tmp_path / "figure.png").read_bytes()[:8] == PNG
    assert [p.name for p in tmp_path.iterdir()] == ["figure.png"]
    assert figure.number not in plt.get_fignums()


def test_a_missing_matplotlib_names_the_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises
    with pytest.raises(ExperimentError, match=r"pip install 'slam-env\[plot\]'"):
        plots.require_matplotlib()


def test_plots_is_the_only_module_that_imports_matplotlib():
    package = Path(slam_env.__file__).parent
    importers = set()
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                modules = [node.module or ""]
            else:
                continue
            if any(module.split(".")[0] == "matplotlib" for module in modules):
                importers.add(path.relative_to(package).as_posix())
    assert importers == {"experiments/plots.py"}
