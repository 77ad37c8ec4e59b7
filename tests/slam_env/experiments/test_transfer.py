"""The transfer test on a short simulated log (a stand-in for a real one that always exists):
rows for every estimator with real and simulated figures and their ratios, the rankings rule,
the error models switched off one at a time, the printed table."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

import scenarios
from slam_env.dataset import import_mrclam, record
from slam_env.errors import ExperimentError
from slam_env.experiments import transfer as experiment
from slam_env.experiments.transfer import QUANTITIES, Transfer, TransferRow
from tests.slam_env.dataset.dataset_helpers import MRCLAM_FIXTURE

STEPS = 120


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    scenario = scenarios.load("mrclam").with_overrides({"max_episode_steps": STEPS})
    return record(scenario, 7).save(tmp_path_factory.mktemp("transfer") / "log.npz")


def test_transfer_compares_every_estimator_on_the_log_and_its_simulations(log):
    result = experiment.transfer(
        [log], "mrclam", seeds=2, estimators=["ekf", "dead_reckoning"], workers=1, progress=False
    )
    assert [row.estimator for row in result.rows] == ["ekf", "dead_reckoning"]
    ekf, dead_reckoning = result.rows
    for quantity in ("robot_error", "nees_median", "nis_mean"):
        assert math.isfinite(ekf.real[quantity]) and math.isfinite(ekf.simulated[quantity])
        assert ekf.ratio(quantity) == pytest.approx(ekf.simulated[quantity] / ekf.real[quantity])
        assert math.isfinite(ekf.spread[quantity])
    assert math.isnan(dead_reckoning.real["landmark_error"])  # it makes no map
    assert math.isnan(dead_reckoning.ratio("landmark_error"))
    record_ = json.loads(json.dumps(result.to_dict()))
    assert record_["rows"][0]["ratio"]["robot_error"] == pytest.approx(ekf.ratio("robot_error"))
    text = experiment.format_transfer(result)
    assert "robot_error within 1.3x" in text and "dead_reckoning" in text


def test_real_and_simulated_runs_share_one_set_of_parameters(tmp_path):
    scenario = scenarios.load("mrclam").with_overrides(
        {"max_episode_steps": 20, "estimators.ekf.association": "gated"}
    )
    other = record(scenario, 0).save(tmp_path / "other.npz")
    with pytest.raises(ExperimentError, match="association"):
        experiment.transfer([other], "mrclam", seeds=1, estimators=["ekf"], workers=1)


def test_a_fresh_mrclam_import_shares_the_scenarios_parameters(tmp_path):
    # the importer's EKF table sets jcbb's quantile: the scenario's must set it too
    imported = import_mrclam(MRCLAM_FIXTURE, 1).save(tmp_path / "r1.npz")
    result = experiment.transfer(
        [imported], "mrclam", seeds=1, estimators=["ekf"], workers=1, progress=False
    )
    assert [row.estimator for row in result.rows] == ["ekf"]


def _row(estimator: str, real: float, simulated: float, spread: float) -> TransferRow:
    """A row whose two simulations have mean ``simulated`` and sample deviation ``spread``."""
    half = spread / math.sqrt(2.0)
    return TransferRow(
        log="r.npz",
        estimator=estimator,
        real=dict.fromkeys(QUANTITIES, math.nan) | {"robot_error": real},
        draws=dict.fromkeys(QUANTITIES, (math.nan,))
        | {"robot_error": (simulated - half, simulated + half)},
    )


def test_rankings_count_only_differences_beyond_the_seed_spread():
    rows = [_row("a", 0.10, 0.12, 0.01), _row("b", 0.30, 0.11, 0.01), _row("c", 0.105, 0.5, 0.01)]
    rankings = experiment._rankings(rows)
    pairs = {(r.better, r.worse): r.agrees for r in rankings}
    # a and c differ by less than the spread: no ranking. b is worse than a and c on the log,
    # but the simulations put b below both: two rankings, both disagreeing.
    assert pairs == {("a", "b"): False, ("c", "b"): False}
    assert rows[1].simulated["robot_error"] == pytest.approx(0.11)
    assert rows[1].spread["robot_error"] == pytest.approx(0.01)
    result = Transfer("mrclam", 2, tuple(rows), tuple(rankings))
    assert result.within("robot_error", 1.3) == (1, 3)
    assert result.expected_within("robot_error", 1.3) == (0.0, 0)  # two draws: no reference


def test_a_simulation_in_the_real_logs_place_is_scored_against_the_others():
    # draws 1, 1, 1, 2: leaving each out, the others' means are 4/3, 4/3, 4/3 and 1, so the
    # ratios to the left-out draw are 1.33, 1.33, 1.33 (outside 1.3) and 0.5 (outside)
    row = TransferRow(
        log="r.npz",
        estimator="ekf",
        real=dict.fromkeys(QUANTITIES, 1.0),
        draws=dict.fromkeys(QUANTITIES, (1.0, 1.0, 1.0, 2.0)),
    )
    assert row.self_agreement("robot_error", 1.3) == 0.0
    assert row.self_agreement("robot_error", 1.4) == 0.75
    assert row.self_agreement("robot_error", 2.0) == 1.0
    close = dataclasses.replace(row, draws=dict.fromkeys(QUANTITIES, (1.0, 1.1, 0.9, math.nan)))
    assert close.self_agreement("nees_median", 1.3) == 1.0  # NaN draws are left out
    result = Transfer("mrclam", 4, (row, close), ())
    assert result.expected_within("robot_error", 1.4) == (1.75, 2)
    assert result.to_dict()["expected_within"]["robot_error"] == 1.0  # at 1.3: 0 + 1


def test_error_models_switch_off_one_at_a_time():
    scenario = scenarios.load("mrclam")
    present = [m for m in experiment.ERROR_MODELS if experiment.has_model(scenario, m)]
    # every model but the shared bearing error, which mrclam leaves off (docs/transfer.md)
    assert set(experiment.ERROR_MODELS) - set(present) == {"sensor.correlated_bearing"}
    for model in present:
        reduced = experiment.without_model(scenario, model)
        assert not experiment.has_model(reduced, model)
        others = [m for m in present if m != model]
        assert all(experiment.has_model(reduced, other) for other in others)
        assert scenarios.loads(reduced.text) == reduced
    with pytest.raises(ExperimentError, match=r"error model 'sensor\.noise'"):
        experiment.without_model(scenario, "sensor.noise")
    with pytest.raises(scenarios.ScenarioError, match="not an error model"):
        scenario.without_error_models("sensor.fov")


def test_ablation_table_lists_every_model():
    rows = (_row("ekf", 0.1, 0.2, 0.01),)
    full = Transfer("mrclam", 2, rows, ())
    text = experiment.format_ablation(full, {"odometry.gaps": full})
    assert "(none: all on)" in text and "odometry.gaps" in text and "2.00" in text
