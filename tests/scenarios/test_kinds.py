"""The value kinds of the schema: the ``[estimators.<name>]`` tables, checked against the
estimator registry."""

from __future__ import annotations

import re

import pytest

import estimators
import scenarios
from estimators.dead_reckoning import DeadReckoning
from estimators.ekf_slam import EkfSlam
from estimators.fastslam import ParticleSlam
from scenarios import ScenarioError
from tests.scenarios.texts import BASE

BUILT_INS = ("dead_reckoning", "ekf", "fastslam1", "fastslam2")


def _fake_estimator(*, n_particles: int = 100, range_noise: float = 0.15, association="known"):
    """A plug-in that validates as the built-ins do: one message names its parameter, the
    other does not."""
    if range_noise > 10:
        raise estimators.ParameterError(f"range_noise: expected at most 10, got {range_noise}")
    if association == "known" and n_particles == 13:
        raise estimators.ParameterError("13 particles bring bad luck with known association")
    if n_particles == 0:
        raise ValueError("no particles")  # a plug-in's own error, not of estimators' hierarchy
    return object()


def test_estimator_tables_are_checked_against_the_registry(monkeypatch):
    monkeypatch.setitem(estimators.registry._factories, "fake_for_scenarios", _fake_estimator)
    good = BASE + "\n[estimators.fake_for_scenarios]\nn_particles = 10\nrange_noise = 1\n"
    scenario = scenarios.loads(good)
    assert dict(scenario.estimators["fake_for_scenarios"]) == {
        "n_particles": 10,
        "range_noise": 1,
    }
    assert scenarios.loads(scenario.text) == scenario
    assert scenarios.loads(scenarios.dumps(scenario)) == scenario
    cases = {
        "n_particles = 10.5": r"fake_for_scenarios\.n_particles: expected a value of the type",
        "sigma = 1.0": r"fake_for_scenarios\.sigma: estimator 'fake_for_scenarios' has no",
        "n_particles = [1, 2]": r"fake_for_scenarios\.n_particles: expected a scalar",
        "range_noise = 11.0": r"fake_for_scenarios\.range_noise: expected at most 10, got 11",
        "n_particles = 13": r"estimators\.fake_for_scenarios: estimator 'fake_for_scenarios' "
        r"refuses these values: 13 particles bring bad luck",
        "n_particles = 0": r"estimators\.fake_for_scenarios: estimator 'fake_for_scenarios' "
        r"refuses these values: ValueError: no particles",
    }
    for line, expected in cases.items():
        with pytest.raises(ScenarioError, match=expected):
            scenarios.loads(BASE + f"\n[estimators.fake_for_scenarios]\n{line}\n")


@pytest.mark.parametrize(
    "name", [name for name in estimators.names() if "motion_noise" in estimators.parameters(name)]
)
def test_every_estimators_own_validation_runs_at_load(name):
    # the base's own table of the estimator (where it has one) goes, the bad one comes last
    text = re.sub(rf"^\[estimators\.{name}\]$(.|\n)*?(?=^\[|\Z)", "", BASE, count=1, flags=re.M)
    text += f"\n[estimators.{name}]\nmotion_noise = -0.5\n"
    with pytest.raises(ScenarioError, match=rf"<string>: estimators\.{name}\.motion_noise: "):
        scenarios.loads(text)


def test_an_estimator_table_is_built_once_however_often_it_is_loaded(monkeypatch):
    built = []

    def counting(*, n_particles: int = 100):
        built.append({"n_particles": n_particles})
        return object()

    monkeypatch.setitem(estimators.registry._factories, "counting_for_scenarios", counting)
    text = BASE + "\n[estimators.counting_for_scenarios]\nn_particles = 7\n"
    first = scenarios.loads(text)
    assert scenarios.loads(text) == first
    assert first.with_overrides({"sensor.misidentification_rate": 0.1}).estimators == (
        first.estimators
    )
    assert built == [{"n_particles": 7}]
    scenarios.loads(text.replace("n_particles = 7", "n_particles = 8"))
    assert built == [{"n_particles": 7}, {"n_particles": 8}]


def _never_built(self):
    raise AssertionError(f"scenario load built {type(self).__name__}")


def test_load_checks_the_built_in_tables_without_building_an_estimator(monkeypatch):
    for estimator in (DeadReckoning, EkfSlam, ParticleSlam):
        monkeypatch.setattr(estimator, "reset", _never_built)  # every constructor calls it
    overrides = {f"estimators.{name}.motion_noise": 0.0123 for name in BUILT_INS}
    overrides["estimators.fastslam1.n_particles"] = 10**9
    overrides["estimators.fastslam2.n_particles"] = 1_000_000
    huge = scenarios.load("gutmann").with_overrides(overrides)
    assert huge.estimators["fastslam2"]["n_particles"] == 1_000_000
    assert {huge.estimators[name]["motion_noise"] for name in BUILT_INS} == {0.0123}
    assert scenarios.loads(huge.text) == huge
    with pytest.raises(ScenarioError, match=r"estimators\.fastslam2\.n_particles: expected an"):
        huge.with_overrides({"estimators.fastslam2.n_particles": 0})
    with pytest.raises(ScenarioError, match=r"estimators\.ekf\.new_landmark_probability: "):
        huge.with_overrides({"estimators.ekf.new_landmark_probability": 0.5})
