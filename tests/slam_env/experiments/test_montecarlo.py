"""Runs, Monte Carlo, sweeps and executors on the in-memory circle data (no simulator)."""

import json

import numpy as np
import pytest

import estimators
from slam_env import files
from slam_env.errors import ExperimentError, ResourceLimitError, UnknownParameterError
from slam_env.experiments import (
    EstimatorSpec,
    RunOptions,
    RunResult,
    ScenarioSource,
    monte_carlo,
    plan,
    run,
    sweep,
)
from slam_env.experiments.montecarlo import resolve_specs
from tests.slam_env.experiments.experiment_fakes import (
    ROW_KEYS,
    CircleDataset,
    CircleSource,
    NoisyOracle,
)

ORACLE = EstimatorSpec("oracle", factory=NoisyOracle)


class UntouchableSource(CircleSource):
    """A source whose data must not be asked for (the experiment should fail before)."""

    def dataset(self, seed):
        raise AssertionError("work started before the parameters were checked")


def test_a_run_is_evaluated_against_the_truth_and_survives_a_json_round_trip(tmp_path):
    result = run("ekf", CircleDataset(seed=1), seed=1)
    assert result.estimator == "ekf" and result.steps == 301 and result.seed == 1
    assert result.params["motion_noise"] == 0.05  # the data's defaults reach the estimator
    assert 0 < result.robot_error < 0.2 and 0 < result.landmark_error < 0.2
    assert result.series["robot_error"].shape == (301,)
    assert result.runtime_s > 0
    path = tmp_path / "run.json"
    files.write_json(path, result.to_dict())
    again = RunResult.from_dict(json.loads(path.read_text()))
    assert again == result
    np.testing.assert_array_equal(again.series["nees"], result.series["nees"])
    assert np.isnan(again.series["nees"][0])  # the exactly known first pose has no NEES
    with pytest.raises(ExperimentError, match="not a run result"):
        RunResult.from_dict({"estimator": "ekf"})


def test_ekf_beats_dead_reckoning_and_rows_are_mean_and_std_over_seeds():
    comparison = monte_carlo(CircleSource(), ["ekf", "dead_reckoning", ORACLE], seeds=3, workers=1)
    assert [row.estimator for row in comparison.rows] == ["ekf", "dead_reckoning", "oracle"]
    assert [run.seed for run in comparison.runs] == [0, 1, 2] * 3
    ekf, dead_reckoning, _oracle = comparison.rows
    assert ekf.runs == 3 and ekf.robot_error_mean < dead_reckoning.robot_error_mean
    per_run = [run.robot_error for run in comparison.runs if run.estimator == "ekf"]
    assert ekf.robot_error_mean == pytest.approx(np.mean(per_run))
    assert ekf.robot_error_std == pytest.approx(np.std(per_run, ddof=1))
    mean_over_seeds = comparison.series_mean("ekf", "robot_error")
    np.testing.assert_allclose(
        mean_over_seeds, np.mean([r.series["robot_error"] for r in comparison.runs[:3]], axis=0)
    )
    with pytest.raises(ExperimentError, match="no 'bogus' series"):
        comparison.series_mean("ekf", "bogus")
    document = comparison.to_dict()
    json.dumps(document, allow_nan=False)
    assert document["seeds"] == 3 and document["scenario"] == "circles"
    assert set(document["results"][0]) >= ROW_KEYS


def test_a_sweep_varies_one_parameter_and_leaves_out_estimators_without_it():
    result = sweep(
        CircleSource(120), "jitter", [0.0, 0.05], [ORACLE, "dead_reckoning"], 2, workers=1
    )
    assert result.skipped == ("dead_reckoning",)
    (low, low_row), (high, high_row) = result.rows_of("oracle")
    assert (low, high) == (0.0, 0.05)
    assert low_row.params["jitter"] == 0.0 and high_row.params["jitter"] == 0.05
    assert low_row.robot_error_mean < high_row.robot_error_mean
    json.dumps(result.to_dict(), allow_nan=False)


def test_an_unknown_parameter_fails_clearly_before_any_work_starts():
    with pytest.raises(UnknownParameterError, match=r"'bogus'.*motion_noise"):
        sweep(UntouchableSource(), "bogus", [1, 2], ["ekf", "dead_reckoning"], 2, workers=1)
    with pytest.raises(UnknownParameterError, match=r"ekf.*no parameter 'n_particle'"):
        monte_carlo(UntouchableSource(), [EstimatorSpec("ekf", {"n_particle": 10})], 2)


def test_an_impossible_value_or_unknown_estimator_fails_before_any_work_starts():
    with pytest.raises(estimators.ParameterError, match="range_noise"):
        monte_carlo(UntouchableSource(), [EstimatorSpec("ekf", {"range_noise": -1.0})], 2)
    with pytest.raises(estimators.UnknownEstimatorError, match="nope"):
        monte_carlo(UntouchableSource(), ["nope"], 2)


@pytest.mark.parametrize("seeds", [0, -1, True, False])
def test_a_seed_count_is_an_integer_of_at_least_one(seeds):
    with pytest.raises(ExperimentError, match="--seeds: expected an integer >= 1"):
        monte_carlo(UntouchableSource(), ["ekf"], seeds)


def test_the_plan_splits_seeds_only_to_keep_every_slot_busy():
    # plenty of seeds, or few configurations: one task per seed, the recording made once
    assert plan([0, 1, 2, 3], configs=4, slots=2) == [(s, (0, 1, 2, 3)) for s in range(4)]
    assert plan(range(20), configs=1, slots=2) == [(s, (0,)) for s in range(20)]
    # fewer seeds than slots: split so that every slot has work
    assert plan([0], configs=4, slots=2) == [(0, (0, 2)), (0, (1, 3))]
    # many configurations over few seeds: dealt round-robin into balanced parts
    tasks = plan([0, 1, 2, 3, 4], configs=68, slots=2)
    assert len(tasks) == 10 and [seed for seed, _ in tasks[:2]] == [0, 0]
    assert sorted(i for seed, configs in tasks if seed == 0 for i in configs) == list(range(68))
    assert tasks[0][1][:3] == (0, 2, 4)


def test_this_process_local_processes_and_a_dask_cluster_give_identical_numbers(dask_cluster):
    options = RunOptions(series=False, max_steps=60)
    simulated = ScenarioSource.load("thesis_synthetic", max_steps=60)
    configs = ["ekf", "fastslam1", ORACLE]

    def numbers(comparison):
        return [run.to_dict() | {"runtime_s": 0} for run in comparison.runs]

    here = monte_carlo(simulated, configs, 3, workers=1, options=options)
    local = monte_carlo(simulated, configs, 3, workers=2, options=options)
    on_dask = monte_carlo(
        simulated, configs, 3, scheduler=dask_cluster.scheduler_address, options=options
    )
    assert numbers(here) == numbers(local) == numbers(on_dask)
    assert len({run.robot_error for run in local.runs if run.estimator == "fastslam1"}) == 3


def test_runs_too_large_for_the_machine_are_refused_before_an_estimator_is_built(monkeypatch):
    def forbidden(self, params):
        raise AssertionError("an estimator was built before the memory was checked")

    monkeypatch.setattr(EstimatorSpec, "build", forbidden)
    source = ScenarioSource.load("thesis_synthetic", max_steps=20)
    huge = EstimatorSpec("fastslam2", {"n_particles": 10**9})
    for attempt in (
        lambda: monte_carlo(source, [huge], 2, workers=1),
        lambda: run(huge, source),
    ):
        with pytest.raises(ResourceLimitError) as caught:
            attempt()
        message = str(caught.value)
        assert message.startswith(
            "running fastslam2 (n_particles=1000000000) on thesis_synthetic (20 steps) needs "
            "about 4.7 TB of memory, more than the "
        )
        assert message.endswith("; use fewer particles, steps or workers")


def test_parallel_workers_multiply_the_estimate(monkeypatch):
    source = ScenarioSource.load("thesis_synthetic", max_steps=20)
    spec = EstimatorSpec("fastslam2", {"n_particles": 20_000})
    params = spec.resolve(source.estimator_defaults())
    one = source.size().peak_bytes + spec.memory_bytes(params, source.size(), 0)
    monkeypatch.setenv("SLAM_ENV_MEMORY_LIMIT", str(int(1.5 * one)))
    monkeypatch.setattr(EstimatorSpec, "build", lambda self, params: None)
    resolve_specs([spec], source, max_steps=20, parallel=1)
    with pytest.raises(ResourceLimitError, match=r"\(20 steps, 2 at a time\)"):
        resolve_specs([spec], source, max_steps=20, parallel=2)
