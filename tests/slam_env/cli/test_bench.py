"""Every benchmark runs (in its quick form) and writes the ``--json`` contract:
``[{"benchmark", "value", "unit"}, ...]``, each row with ``quick``, ``versions`` and
``machine``. Speeds are not asserted: timed tests are flaky on shared machines; the figures are
for people to read."""

import json
import math

import numpy as np
import pytest

import slam_env
from slam_env import bench
from slam_env.cli import main


@pytest.mark.parametrize("name", list(bench.BENCHMARKS))
def test_each_benchmark_prints_and_writes_its_figures(name, tmp_path, capsys):
    path = tmp_path / f"{name}.json"
    assert main(["bench", name, "--quick", "--json", str(path)]) == 0
    figures = json.loads(path.read_text())
    assert figures, f"benchmark {name} measured nothing"
    for figure in figures:
        assert set(figure) == {"benchmark", "value", "unit", "quick", "versions", "machine"}
        assert figure["quick"] is True
        assert figure["versions"]["slam-env"] == slam_env.__version__
        assert figure["versions"]["numpy"] == np.__version__
        assert figure["machine"]["cpus"] >= 1 and figure["machine"]["memory_bytes"] > 0
        assert figure["benchmark"].split()[0].split("/")[0] == name.split("_")[0]
        assert isinstance(figure["value"], int | float) and math.isfinite(figure["value"])
        assert figure["value"] >= 0
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == [f["benchmark"].split()[0] for f in figures]
