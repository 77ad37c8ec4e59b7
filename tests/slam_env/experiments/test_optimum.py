"""Causal and smoothed estimates in the experiments, and the yardstick: a run asks an estimator
with ``smoothed()`` once, at the end, and scores it beside its per-step estimates; every
estimator's errors are divided, seed by seed, by the optima's on the same recordings."""

import math

import numpy as np
import pytest

import scenarios
from scenarios.noise import matched_noise
from slam_env.errors import ExperimentError
from slam_env.experiments import (
    Comparison,
    EstimatorSpec,
    RunResult,
    ScenarioSource,
    collect,
    monte_carlo,
    run,
)
from slam_env.experiments.optimum import (
    Ratio,
    against_optimum,
    optimum_parameters,
    with_optima,
)
from tests.slam_env.experiments.experiment_fakes import CircleDataset, CircleSource, HindsightOracle

HINDSIGHT = EstimatorSpec("hindsight", factory=HindsightOracle)


def test_collect_asks_for_the_smoothed_estimate_once_at_the_end():
    estimator = HindsightOracle()
    data = CircleDataset(seed=2, steps=40)
    history = collect(estimator, data.steps(), seed=0)
    assert estimator.smoothed_calls == 1
    assert history.smoothed.poses.shape == (41, 3)
    assert history.smoothed_seconds > 0
    assert history.total_seconds == pytest.approx(history.runtime.sum() + history.smoothed_seconds)


def test_a_run_scores_the_smoothed_trajectory_beside_the_per_step_estimates():
    result = run(HINDSIGHT, CircleDataset(seed=3, steps=60), seed=0)
    metrics = result.metrics
    assert metrics["robot_error_mean"] > 0 and metrics["smoothed_robot_error_mean"] > 0
    assert metrics["smoothed_robot_error_mean"] != metrics["robot_error_mean"]
    # same map, same matching: the same landmark errors
    assert metrics["smoothed_landmark_error_mean"] == pytest.approx(metrics["landmark_error_mean"])
    assert result.series["smoothed_robot_error"].shape == (61,)
    assert "smoothed_robot_error_mean" not in run("ekf", CircleDataset(seed=3, steps=60)).metrics
    assert RunResult.from_dict(result.to_dict()) == result


def test_rows_carry_the_smoothed_statistics_of_estimators_that_have_them():
    comparison = monte_carlo(CircleSource(60), ["ekf", HINDSIGHT], seeds=3, workers=1)
    ekf, hindsight = comparison.rows
    assert ekf.smoothed == {} and "smoothed_robot_error_mean" not in ekf.to_dict()
    values = [r.metrics["smoothed_robot_error_mean"] for r in comparison.runs[3:]]
    assert hindsight.smoothed["smoothed_robot_error_mean"] == pytest.approx(np.mean(values))
    assert hindsight.smoothed["smoothed_robot_error_std"] == pytest.approx(np.std(values, ddof=1))
    row = hindsight.to_dict()
    assert row["smoothed_landmark_error_mean"] == pytest.approx(row["landmark_error_mean"])


def test_the_optima_get_the_scenarios_generating_noise():
    source = ScenarioSource.load("gutmann")
    matched = matched_noise(scenarios.load("gutmann"))
    for name in ("isam2", "smoother"):
        assert optimum_parameters(source, name) == matched
    specs = with_optima([EstimatorSpec("ekf", {"range_noise": 0.3})], source)
    assert [spec.title for spec in specs] == ["ekf", "isam2", "smoother"]
    assert specs[0].params == {"range_noise": 0.3}  # the compared estimator's own
    own = EstimatorSpec("isam2", {"update_every": 5})
    assert with_optima([own], source)[0] is own  # an optimum already asked for is used


def test_on_a_dataset_the_optima_take_its_ekf_noise():
    assert optimum_parameters(CircleSource(), "isam2") == {
        "motion_noise": 0.05,
        "range_noise": 0.05,
    }


def fake_run(label: str, seed: int, robot: float, landmark: float, smoothed=None) -> RunResult:
    metrics = {"robot_error_mean": robot, "landmark_error_mean": landmark}
    if smoothed is not None:
        metrics |= {
            "smoothed_robot_error_mean": smoothed[0],
            "smoothed_landmark_error_mean": smoothed[1],
        }
    return RunResult(label, label, {}, "data", seed, 10, 1.0, metrics)


def test_the_ratios_are_per_seed_then_averaged():
    runs = [
        fake_run("ekf", 0, 0.012, 0.020),
        fake_run("ekf", 1, 0.030, 0.010),
        fake_run("isam2", 0, 0.010, 0.010, (0.008, 0.009)),
        fake_run("isam2", 1, 0.020, 0.010, (0.016, 0.010)),
        fake_run("smoother", 0, 0.5, 0.5, (0.006, 0.010)),
        fake_run("smoother", 1, 0.5, 0.5, (0.015, 0.005)),
    ]
    comparison = Comparison("data", (0, 1), tuple(runs), (), 1.0)
    result = against_optimum(comparison)
    assert result.causal == {"robot": 0.015, "landmark": 0.010}
    assert result.smoothed == pytest.approx({"robot": 0.0105, "landmark": 0.0075})
    rows = {(row.estimator, row.smoothed): row for row in result.rows}
    assert ("smoother", False) not in rows  # dead reckoning between its solves
    ekf = rows["ekf", False]
    assert ekf.causal["robot"] == Ratio(pytest.approx(1.35), 1.2, 1.5, 2)
    assert ekf.causal["landmark"].mean == pytest.approx(1.5)
    assert ekf.smoothed_optimum["robot"].mean == pytest.approx((2.0 + 2.0) / 2)
    assert ekf.smoothed_optimum["landmark"].mean == pytest.approx((2.0 + 2.0) / 2)
    assert rows["isam2", False].causal["robot"].mean == 1.0
    assert rows["smoother", True].smoothed_optimum["robot"] == Ratio(1.0, 1.0, 1.0, 2)
    assert rows["isam2", True].smoothed_optimum["robot"].mean == pytest.approx(
        (0.008 / 0.006 + 0.016 / 0.015) / 2
    )
    document = result.to_dict()
    assert document["causal_optimum"] == {
        "estimator": "isam2",
        "robot_error_mean": 0.015,
        "landmark_error_mean": 0.010,
    }
    assert document["rows"][0]["to_causal_optimum"]["robot"]["min"] == pytest.approx(1.2)


def test_a_ratio_without_finite_seeds_is_undefined_and_the_optima_are_required():
    ratio = Ratio.of(np.array([math.nan, 1.0]), np.array([1.0, math.nan]))
    assert math.isnan(ratio.mean) and ratio.seeds == 0
    comparison = Comparison("data", (0,), (fake_run("ekf", 0, 0.01, 0.01),), (), 1.0)
    with pytest.raises(ExperimentError, match=r"needs runs of \['isam2', 'smoother'\]"):
        against_optimum(comparison)
