"""The ``run``, ``compare`` and ``sweep`` verbs on small cases (``reproduce``:
thesis/test_report.py)."""

import json
from pathlib import Path

import pytest

import scenarios
from slam_env.cli import main
from slam_env.cli.experiments import parse_value
from slam_env.dataset import import_gutmann, record
from slam_env.experiments import ScenarioSource
from tests.slam_env.experiments.experiment_fakes import ROW_KEYS

SHORT = ["--scenario", "thesis_synthetic", "--max-steps", "80"]


def test_parameter_values_are_parsed_as_int_float_bool_or_text():
    assert parse_value("100") == 100 and isinstance(parse_value("100"), int)
    assert parse_value("0.25") == 0.25 and parse_value("1e-3") == 0.001
    assert parse_value("True") is True and parse_value("false") is False
    assert parse_value("gated") == "gated"


def test_run_prints_errors_and_writes_one_row(tmp_path, capsys):
    path = tmp_path / "run.json"
    code = main(
        [
            "run",
            "--estimator",
            "ekf",
            *SHORT,
            "--seed",
            "3",
            "--param",
            "range_noise=0.2",
            "--json",
            str(path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "ekf on thesis_synthetic, seed 3: 80 motion steps; 81 of 81 poses" in out
    assert "robot position error" in out
    row = json.loads(path.read_text())
    assert ROW_KEYS <= set(row) and row["robot_error_std"] == 0 and row["seed"] == 3
    assert row["params"]["range_noise"] == 0.2 and row["runs"] == 1


def test_an_unknown_parameter_is_named_with_the_estimators_parameters(capsys):
    code = main(["run", "--estimator", "ekf", *SHORT, "--param", "n_particles=10"])
    assert code == 2
    err = capsys.readouterr().err
    assert "no parameter 'n_particles'" in err and "range_noise" in err


def test_compare_prints_the_table_and_writes_the_documented_json(tmp_path, capsys):
    path = tmp_path / "compare.json"
    code = main(
        [
            "compare",
            *SHORT,
            "--estimators",
            "ekf,dead_reckoning",
            "--seeds",
            "2",
            "--workers",
            "1",
            "--json",
            str(path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "thesis_synthetic: 2 seed(s), 80 motion steps per run" in out  # as --max-steps
    assert "ekf" in out and "dead_reckoning" in out
    document = json.loads(path.read_text())
    assert document["scenario"] == "thesis_synthetic" and document["seeds"] == 2
    assert [row["estimator"] for row in document["results"]] == ["ekf", "dead_reckoning"]
    assert all(ROW_KEYS <= set(row) for row in document["results"])


def test_compare_against_the_optimum_prints_and_writes_the_ratios(tmp_path, capsys):
    path = tmp_path / "optimum.json"
    code = main(
        [
            "compare",
            *SHORT,
            "--estimators",
            "ekf,dead_reckoning",
            "--seeds",
            "2",
            "--workers",
            "1",
            "--optimum",
            "--json",
            str(path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "smoothed trajectories (every pose given all the data):" in out
    assert "against the optimum, 2 seed(s)" in out and "isam2 (smoothed)" in out
    document = json.loads(path.read_text())
    names = [row["estimator"] for row in document["results"]]
    assert names == ["ekf", "dead_reckoning", "isam2", "smoother"]
    smoother = document["results"][3]
    assert (
        smoother["smoothed_robot_error_mean"] > 0
        and "smoothed_robot_error_mean" not in (document["results"][0])
    )
    optimum = document["optimum"]
    assert optimum["causal_optimum"]["estimator"] == "isam2"
    rows = {(row["estimator"], row["smoothed"]): row for row in optimum["rows"]}
    assert rows["isam2", False]["to_causal_optimum"]["robot"] == {
        "mean": 1.0,
        "min": 1.0,
        "max": 1.0,
        "seeds": 2,
    }
    assert rows["ekf", False]["to_smoothed_optimum"]["landmark"]["mean"] > 0
    assert rows["dead_reckoning", False]["to_causal_optimum"]["landmark"]["mean"] is None


def test_run_of_a_smoother_reports_its_smoothed_errors(tmp_path, capsys):
    path = tmp_path / "run.json"
    assert main(["run", "--estimator", "smoother", *SHORT, "--json", str(path)]) == 0
    assert "smoothed (all data)   robot mean" in capsys.readouterr().out
    row = json.loads(path.read_text())
    assert row["smoothed_robot_error_mean"] > 0 and row["smoothed_robot_error_std"] == 0


def test_compare_on_a_dataset_file_varies_only_the_estimators_randomness(tmp_path, capsys):
    path = tmp_path / "short.npz"
    record(ScenarioSource.load("thesis_synthetic", max_steps=80).scenario, 5).save(path)
    output = tmp_path / "compare.json"
    code = main(
        [
            "compare",
            "--dataset",
            str(path),
            "--estimators",
            "ekf,fastslam1",
            "--seeds",
            "2",
            "--workers",
            "1",
            "--json",
            str(output),
        ]
    )
    assert code == 0
    rows = {row["estimator"]: row for row in json.loads(output.read_text())["results"]}
    assert rows["ekf"]["robot_error_std"] == 0  # deterministic given the data
    assert rows["fastslam1"]["robot_error_std"] > 0


def test_max_steps_cuts_a_dataset_file_short(tmp_path, capsys):
    path = tmp_path / "short.npz"
    record(ScenarioSource.load("thesis_synthetic", max_steps=80).scenario, 5).save(path)
    output = tmp_path / "run.json"
    arguments = ["--estimator", "ekf", "--dataset", str(path), "--max-steps", "30"]
    code = main(["run", *arguments, "--json", str(output)])
    assert code == 0
    assert "ekf on short.npz, seed 0: 30 motion steps; 31 of 31 poses" in capsys.readouterr().out
    assert json.loads(output.read_text())["steps"] == 31


def test_sweep_prints_a_table_and_draws_error_versus_value(tmp_path, capsys):
    plot, path = tmp_path / "sweep.png", tmp_path / "sweep.json"
    code = main(
        [
            "sweep",
            *SHORT,
            "--param",
            "n_particles",
            "--values",
            "5,20",
            "--estimators",
            "ekf,fastslam1",
            "--seeds",
            "1",
            "--workers",
            "1",
            "--plot",
            str(plot),
            "--json",
            str(path),
        ]
    )
    assert code == 0
    captured = capsys.readouterr()
    assert "n_particles swept, 1 seed(s), 80 motion steps per run" in captured.out
    assert "ekf has no parameter 'n_particles'; left out" in captured.err
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    document = json.loads(path.read_text())
    assert [row["value"] for row in document["results"]] == [5, 20]
    assert [row["params"]["n_particles"] for row in document["results"]] == [5, 20]


def test_sweep_over_an_unknown_parameter_fails_before_any_work(capsys):
    code = main(
        [
            "sweep",
            "--scenario",
            "thesis_synthetic",
            "--param",
            "bogus",
            "--values",
            "1,2",
            "--estimators",
            "ekf,fastslam2",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "parameter 'bogus'" in err and "n_particles" in err


def test_compare_logs_the_first_seed_to_a_rerun_file(tmp_path, capsys):
    pytest.importorskip("rerun")
    path = tmp_path / "compare.rrd"
    code = main(
        [
            "compare",
            *SHORT,
            "--estimators",
            "ekf,fastslam2",
            "--seeds",
            "2",
            "--workers",
            "1",
            "--save",
            str(path),
        ]
    )
    assert code == 0 and path.stat().st_size > 1000
    assert "ekf" in capsys.readouterr().out


def test_run_on_a_log_with_truth_only_at_marked_points_says_it_aligned(tmp_path, capsys):
    log = Path(__file__).parents[1] / "dataset" / "fixtures" / "gutmann_small.log"
    if not log.is_file():
        pytest.skip(f"{log} is absent")
    path = tmp_path / "log.npz"
    import_gutmann(log).save(path)
    code = main(
        ["run", "--estimator", "ekf", "--dataset", str(path), "--json", str(tmp_path / "row.json")]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "4 motion steps; 3 of 5 poses with a true pose (truth aligned: trajectory)" in out
    assert json.loads((tmp_path / "row.json").read_text())["alignment"] == "trajectory"


def _without_timings(document):
    """A JSON document with its wall-clock and runtime figures zeroed (all else must agree)."""
    if isinstance(document, dict):
        return {
            key: 0 if key in ("wall_s", "runtime_s") else _without_timings(value)
            for key, value in document.items()
        }
    if isinstance(document, list):
        return [_without_timings(item) for item in document]
    return document


@pytest.mark.parametrize(
    "verb",
    [
        ["compare", "--estimators", "ekf,fastslam1", "--seeds", "3"],
        ["sweep", "--param", "n_particles", "--values", "3,9", "--estimators", "fastslam2"],
    ],
    ids=["compare", "sweep"],
)
def test_scheduler_runs_on_a_dask_cluster_with_the_local_numbers(
    verb, dask_cluster, tmp_path, capsys
):
    short = ["--scenario", "thesis_synthetic", "--max-steps", "30"]
    here, there = tmp_path / "here.json", tmp_path / "there.json"
    assert main([*verb, *short, "--workers", "1", "--json", str(here)]) == 0
    scheduler = dask_cluster.scheduler
    transitions = scheduler.transition_counter
    address = dask_cluster.scheduler_address
    assert main([*verb, *short, "--scheduler", address, "--json", str(there)]) == 0
    assert scheduler.transition_counter > transitions, "the cluster ran the tasks"
    local, on_dask = json.loads(here.read_text()), json.loads(there.read_text())
    assert _without_timings(on_dask) == _without_timings(local)
    assert len(local["results"]) == 2
    assert "30 motion steps per run" in capsys.readouterr().out


def test_a_bad_estimator_value_in_a_scenario_file_is_named_at_load(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(
        scenarios.load("thesis_synthetic").text.replace("n_particles = 100", "n_particles = 0", 1)
    )
    assert main(["run", "--estimator", "ekf", "--scenario", str(path), "--max-steps", "5"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: estimators.fastslam1.n_particles: expected an integer >= 1, got 0" in err
