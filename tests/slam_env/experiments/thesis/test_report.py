"""``reproduce``: its argument checks, and the whole quick report through the command line."""

import json

import pytest

from slam_env.cli import main
from slam_env.errors import ExperimentError
from slam_env.experiments import reproduce as documented
from slam_env.experiments.thesis.report import output_names, reproduce


@pytest.mark.parametrize("seeds", [0, -2, True, 2.0])
def test_an_invalid_seed_count_fails_before_any_work(tmp_path, seeds):
    output = tmp_path / "report"
    with pytest.raises(ExperimentError, match="--seeds: expected an integer >= 1"):
        reproduce(output, seeds=seeds, quick=True, workers=1)
    assert not output.exists()


def test_the_documented_module_path_still_offers_reproduce_and_the_sweep_figure():
    assert documented.reproduce is reproduce and documented.output_names is output_names
    assert (documented.DEFAULT_SEEDS, documented.QUICK_SEEDS, documented.QUICK_STEPS) == (5, 2, 100)
    assert callable(documented.plot_sweep) and callable(documented.require_matplotlib)


def test_the_output_names_are_the_report_the_numbers_and_nine_figures():
    names = output_names()
    assert names[:2] == ["report.md", "results.json"]
    assert sorted(names[2:]) == [f"figure_5_{n}.png" for n in range(1, 10)]


def test_reproduce_quick_writes_the_report_with_figures_and_the_thesis_numbers(tmp_path, capsys):
    code = main(["reproduce", "--quick", "--output", str(tmp_path), "--workers", "1"])
    assert code == 0
    report = (tmp_path / "report.md").read_text()
    for figure in ("5_1", "5_2", "5_3", "5_4", "5_5", "5_6", "5_7", "5_8", "5_9"):
        assert (tmp_path / f"figure_{figure}.png").read_bytes()[:4] == b"\x89PNG"
        assert f"figure_{figure}.png" in report
    assert "| EKF-SLAM |" in report and "| 116 |" in report and "| 810 | 94 |" in report
    assert report.count("| optimum, causal (iSAM2) |") == 2
    assert report.count("| optimum, smoothed (batch MAP) |") == 2
    assert "### Against the optimum" in report and "| EKF-SLAM | ours | " in report
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["datasets"]) == {"synthetic", "gutmann"} and results["quick"] is True
    assert set(results["optimum"]) == {"synthetic", "gutmann"}
    rows = results["optimum"]["gutmann"]["rows"]
    assert {row["estimator"] for row in rows} >= {"ekf", "ekf[thesis]", "isam2", "smoother"}
    assert "report:" in capsys.readouterr().out
