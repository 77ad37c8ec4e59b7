"""Every benchmark runs (in its quick form) and writes the ``--json`` contract of DESIGN.md:
``[{"benchmark", "value", "unit"}, ...]``. Speeds are not asserted: timed tests are flaky on
shared machines; the figures are for people to read."""

import json
import math

import pytest

from slam_env import bench
from slam_env.cli import main


@pytest.mark.parametrize("name", list(bench.BENCHMARKS))
def test_each_benchmark_prints_and_writes_its_figures(name, tmp_path, capsys):
    path = tmp_path / f"{name}.json"
    assert main(["bench", name, "--quick", "--json", str(path)]) == 0
    figures = json.loads(path.read_text())
    assert figures, f"benchmark {name} measured nothing"
    for figure in figures:
        assert set(figure) == {"benchmark", "value", "unit"}
        assert figure["benchmark"].split()[0].split("/")[0] == name.split("_")[0]
        assert isinstance(figure["value"], int | float) and math.isfinite(figure["value"])
        assert figure["value"] >= 0
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == [f["benchmark"].split()[0] for f in figures]
