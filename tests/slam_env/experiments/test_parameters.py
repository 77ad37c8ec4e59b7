"""The parameter layers of a run: the data's defaults, the noise profile, a parameters file and
the user's NAME / EST.NAME values, resolved in that order by one function."""

from pathlib import Path

import pytest

import estimators
import scenarios
from scenarios.noise import matched_noise
from slam_env.dataset import import_gutmann, record
from slam_env.errors import DatasetError, ExperimentError, UnknownParameterError
from slam_env.experiments import (
    EstimatorSpec,
    InMemorySource,
    ParameterSettings,
    ScenarioSource,
    read_parameters_file,
    resolve_parameters,
    run,
)
from slam_env.experiments.parameters import IMPORTER
from tests.slam_env.experiments.experiment_fakes import CircleSource

GUTMANN_LOG = Path(__file__).parents[1] / "dataset" / "fixtures" / "gutmann_small.log"
NOISE_KEYS = ("motion_noise", "turn_noise", "drift_noise", "range_noise", "bearing_noise")


def resolved(names, source=None, **settings):
    """{label: (profile, parameters)} of the estimators ``names`` on ``source``."""
    source = source or ScenarioSource.load("gutmann", max_steps=5)
    specs = [name if isinstance(name, EstimatorSpec) else EstimatorSpec(name) for name in names]
    return {
        spec.title: (spec.noise, params)
        for spec, params in resolve_parameters(specs, source, ParameterSettings(**settings))
    }


@pytest.mark.parametrize("scenario", scenarios.names())
@pytest.mark.parametrize("name", estimators.names())
def test_matched_noise_replaces_the_tables_noise_of_every_estimator_that_names_it(scenario, name):
    source = ScenarioSource.load(scenario, max_steps=5)
    accepted = estimators.parameters(name)
    tables = source.estimator_defaults()
    # without a table of its own (the factor graphs), an estimator reads the EKF's
    table = dict(tables.get(name, {k: v for k, v in tables["ekf"].items() if k in accepted}))
    profile, params = resolved([name], source)[name]  # matched: the default on simulated data
    assert profile == "matched"
    for key, value in matched_noise(source.scenario).items():
        if key in accepted:
            assert params[key] == value
        else:
            assert key not in params  # dead reckoning takes no range noise
    for key, value in table.items():  # what is not noise stays the table's
        if key not in matched_noise(source.scenario):
            assert params[key] == value
    estimators.make(name, **params)
    thesis_profile, thesis = resolved([name], source, noise="thesis")[name]
    assert thesis_profile == "thesis" and thesis == table


def test_the_layers_stack_in_order_data_noise_file_name_estimator_name_spec():
    table = scenarios.load("gutmann").estimators["fastslam2"]
    file = {"fastslam2": {"n_particles": 7, "range_noise": 0.3}, "ekf": {"range_noise": 0.4}}
    layers = resolved(
        ["ekf", "fastslam2", EstimatorSpec("fastslam2", {"n_particles": 9}, label="mine")],
        tables=file,
        params={"range_noise": 0.5, "fastslam2.bearing_noise": 0.25, "mine.gate_probability": 0.9},
    )
    _, ekf = layers["ekf"]
    _, fastslam2 = layers["fastslam2"]
    _, mine = layers["mine"]
    assert ekf["range_noise"] == 0.5 and ekf["bearing_noise"] != 0.25  # NAME beats the file
    assert (
        fastslam2["n_particles"] == 7
        and fastslam2["resample_threshold"] == table["resample_threshold"]
    )  # the file beats the table, the table stays where nothing else speaks
    assert fastslam2["bearing_noise"] == 0.25 and mine["bearing_noise"] == 0.25  # by name
    assert mine["gate_probability"] == 0.9 and "gate_probability" not in fastslam2  # by label
    assert mine["n_particles"] == 9  # the configuration's own values on top
    assert fastslam2["turn_noise"] == matched_noise(scenarios.load("gutmann"))["turn_noise"]


def test_a_name_goes_to_every_estimator_that_takes_it_and_fails_only_if_none_does():
    layers = resolved(["ekf", "fastslam2", "dead_reckoning"], params={"n_particles": 1000})
    assert layers["fastslam2"][1]["n_particles"] == 1000
    assert "n_particles" not in layers["ekf"][1] | layers["dead_reckoning"][1]
    with pytest.raises(UnknownParameterError, match="no estimator of ekf, dead_reckoning") as error:
        resolved(["ekf", "dead_reckoning"], params={"n_particles": 1000})
    assert "range_noise" in str(error.value)  # lists what they do take


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"ekf.n_particles": 10}, "parameter ekf.n_particles: estimator 'ekf' has no parameter"),
        ({"isam2.range_noise": 0.1}, "estimator 'isam2' is not among those listed"),
        ({"ekf.": 0.1}, "expected NAME or ESTIMATOR.NAME"),
    ],
)
def test_a_targeted_parameter_names_a_listed_estimator_that_takes_it(params, message):
    with pytest.raises(UnknownParameterError, match=message):
        resolved(["ekf", "fastslam2"], params=params)


def test_a_configurations_own_parameter_must_be_one_it_takes():
    with pytest.raises(UnknownParameterError, match="'ekf' has no parameter 'n_particles'"):
        resolved([EstimatorSpec("ekf", {"n_particles": 3})])


def test_an_unknown_profile_is_refused():
    with pytest.raises(ExperimentError, match="noise: expected one of thesis, matched"):
        ParameterSettings(noise="true")


def test_data_that_was_not_simulated_keeps_its_defaults_and_refuses_matched_noise():
    source = CircleSource()
    profile, params = resolved(["ekf"], source)["ekf"]
    assert profile == IMPORTER and params == source.estimator_defaults()["ekf"]
    assert resolved(["ekf"], source, noise="thesis")["ekf"][0] == IMPORTER
    with pytest.raises(ExperimentError, match="'matched' needs simulated data"):
        resolved(["ekf"], source, noise="matched")


def test_an_estimator_without_a_table_of_its_own_reads_the_ekfs():
    source = CircleSource()  # its data has an EKF table only
    ekf = source.estimator_defaults()["ekf"]
    got = resolved(["isam2", "smoother", "dead_reckoning"], source)
    assert got["isam2"] == got["smoother"] == (IMPORTER, dict(ekf))
    taken = estimators.parameters("dead_reckoning")
    assert got["dead_reckoning"] == (IMPORTER, {k: v for k, v in ekf.items() if k in taken})
    assert "range_noise" not in got["dead_reckoning"][1]


def test_a_recorded_simulation_matches_its_scenario_and_a_real_log_refuses(tmp_path):
    simulated = record(scenarios.load("gutmann").with_overrides({"max_episode_steps": 3}), 0)
    profile, params = resolved(["ekf"], InMemorySource(simulated))["ekf"]
    assert (
        profile == "matched"
        and params["bearing_noise"] == matched_noise(simulated.scenario)["bearing_noise"]
    )
    if not GUTMANN_LOG.is_file():
        pytest.skip(f"{GUTMANN_LOG} is absent")
    log = InMemorySource(import_gutmann(GUTMANN_LOG))
    assert resolved(["ekf"], log)["ekf"] == (IMPORTER, dict(log.estimator_defaults()["ekf"]))
    with pytest.raises(ExperimentError, match="of kind 'gutmann': its noise was not generated"):
        resolved(["ekf"], log, noise="matched")


PARAMETERS_FILE = """
# what slam-env calibrate writes
[estimators.ekf]
range_noise = 0.12
bearing_noise = 0.04

[estimators.fastslam2]
n_particles = 50
"""


def test_a_parameters_file_is_read_and_used_by_the_python_api(tmp_path):
    path = tmp_path / "fitted.toml"
    path.write_text(PARAMETERS_FILE)
    tables = read_parameters_file(path)
    assert tables == {
        "ekf": {"range_noise": 0.12, "bearing_noise": 0.04},
        "fastslam2": {"n_particles": 50},
    }
    result = run("ekf", ScenarioSource.load("thesis_synthetic", max_steps=20), params_file=path)
    assert result.params["range_noise"] == 0.12 and result.noise == "matched"
    assert result.to_dict()["noise"] == "matched"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[estimators.ekff]\nrange_noise = 0.1\n", "estimators.ekff: unknown estimator 'ekff'"),
        ("[estimators.ekf]\nn_particles = 10\n", "estimators.ekf.n_particles: estimator 'ekf'"),
        ("[estimators.fastslam2]\nn_particles = 0\n", "estimators.fastslam2.n_particles: expected"),
        (
            "[estimators.ekf]\nrange_noise = [0.1]\n",
            "estimators.ekf.range_noise: expected a scalar",
        ),
        ("[sensor]\nbearing_std_deg = 2.0\n", "sensor: unknown key; a parameters file holds only"),
        ("[estimators.ekf\n", "malformed TOML"),
    ],
)
def test_a_bad_parameters_file_is_named_with_its_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(scenarios.ScenarioError, match=message) as error:
        read_parameters_file(path)
    assert str(error.value).startswith(str(path))


def test_a_missing_parameters_file_is_named(tmp_path):
    with pytest.raises(DatasetError, match="no such parameters file"):
        read_parameters_file(tmp_path / "absent.toml")
