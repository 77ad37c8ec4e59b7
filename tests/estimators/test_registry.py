"""The registry: built-in names, ``make`` and ``parameters``, clear errors, parameter
validation, third-party discovery through the ``slam_env.estimators`` entry points."""

from __future__ import annotations

import importlib.metadata
import inspect
import subprocess
import sys

import numpy as np
import pytest

import estimators
from estimators import registry

BUILT_INS = ["dead_reckoning", "ekf", "fastslam1", "fastslam2"]
GTSAM_MODULES = ["estimators.factor_graph", "estimators.isam2", "estimators.smoother"]


def test_built_ins_are_registered_on_import():
    assert set(BUILT_INS) <= set(estimators.names())
    assert {"isam2", "smoother"} <= set(estimators.names())
    assert estimators.names() == sorted(estimators.names())


def test_importing_the_package_does_not_import_gtsam():
    code = "import sys, estimators; estimators.names(); print('gtsam' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip() == "False", result.stderr


@pytest.mark.parametrize("name", ["isam2", "smoother"])
def test_without_gtsam_the_factor_graph_estimators_name_the_extra(name, monkeypatch):
    """A gtsam-less install, simulated: the import of gtsam fails."""
    monkeypatch.setitem(sys.modules, "gtsam", None)  # `import gtsam` raises ImportError
    for module in GTSAM_MODULES:
        monkeypatch.delitem(sys.modules, module, raising=False)
    for registered in ("isam2", "smoother"):
        monkeypatch.delitem(registry._factories, registered, raising=False)
    assert name in estimators.names()
    for attempt in (lambda: estimators.make(name), lambda: estimators.parameters(name)):
        with pytest.raises(estimators.MissingDependencyError) as error:
            attempt()
        message = str(error.value)
        assert isinstance(error.value, estimators.EstimatorError)
        assert "\n" not in message
        assert f"estimator {name!r} needs the optional extra 'gtsam'" in message
        assert "pip install 'slam-env[gtsam]'" in message
    assert isinstance(estimators.make("ekf"), estimators.Estimator)  # the others still work


@pytest.mark.parametrize("name", BUILT_INS)
def test_every_parameter_has_a_default(name):
    parameters = estimators.parameters(name)
    assert parameters and all(v is not inspect.Parameter.empty for v in parameters.values())
    assert isinstance(estimators.make(name), estimators.Estimator)


def test_thesis_parameter_names():
    for name in ("fastslam1", "fastslam2"):
        assert {"n_particles", "resample_threshold", "resampling"} <= set(
            estimators.parameters(name)
        )
    for name in ("ekf", "fastslam1", "fastslam2"):
        assert {
            "motion_noise",
            "range_noise",
            "bearing_noise",
            "association",
            "motion_model",
            "step_length",
            "noise_reading",
            "gate_probability",
            "new_landmark_probability",
        } <= set(estimators.parameters(name))


def test_unknown_name_lists_the_registered_ones():
    with pytest.raises(estimators.UnknownEstimatorError, match="fastslam2") as error:
        estimators.make("fastslam3")
    assert "fastslam3" in str(error.value)
    assert isinstance(error.value, KeyError) and isinstance(error.value, estimators.EstimatorError)


def test_unknown_parameter_is_named():
    with pytest.raises(estimators.ParameterError, match=r"'n_particle'.*n_particles"):
        estimators.make("fastslam1", n_particle=10)


BAD_VALUES = [
    ("fastslam1", {"n_particles": 0}, "n_particles"),
    ("fastslam1", {"n_particles": 2.5}, "n_particles"),
    ("fastslam2", {"resample_threshold": 1.5}, "resample_threshold"),
    ("fastslam2", {"resampling": "roulette"}, "resampling"),
    ("ekf", {"association": "psychic"}, "association"),
    ("ekf", {"motion_model": "teleport"}, "motion_model"),
    ("ekf", {"range_noise": -0.1}, "range_noise"),
    ("ekf", {"bearing_noise": 0.0}, "bearing_noise"),
    ("ekf", {"bearing_noise": float("nan")}, "bearing_noise"),
    ("ekf", {"motion_noise": "big"}, "motion_noise"),
    ("ekf", {"noise_reading": "sigma"}, "noise_reading"),
    ("ekf", {"gate_probability": 1.0}, "gate_probability"),
    ("fastslam1", {"min_range_noise": 0.0}, "min_range_noise"),
    ("dead_reckoning", {"step_length": -1.0}, "step_length"),
]


@pytest.mark.parametrize(("name", "params", "named"), BAD_VALUES)
def test_bad_parameter_values_are_named(name, params, named):
    with pytest.raises(estimators.ParameterError, match=named):
        estimators.make(name, **params)


def test_register_refuses_a_taken_name(monkeypatch):
    monkeypatch.setattr(registry, "_factories", dict(registry._factories))
    with pytest.raises(estimators.ParameterError, match="already registered"):
        estimators.register("ekf", object)

    @estimators.register("mine")
    class Mine:
        def __init__(self, *, scale: float = 1.0) -> None:
            self.scale = scale

    assert estimators.make("mine", scale=2.0).scale == 2.0
    assert estimators.parameters("mine") == {"scale": 1.0}


class PluginEstimator:
    """A third-party estimator found through an entry point (dead reckoning without noise)."""

    def __init__(self, *, gain: float = 1.0) -> None:
        self.gain = gain
        self.reset()

    def reset(self, *, seed=None) -> None:
        self.pose = np.zeros(3)

    def predict(self, odometry) -> None:
        self.pose = self.pose + self.gain * np.asarray(odometry)

    def update(self, measurements) -> None:
        pass

    def estimate(self) -> estimators.SlamEstimate:
        return estimators.SlamEstimate(
            self.pose.copy(),
            np.eye(3),
            np.empty(0, np.int64),
            np.empty((0, 2)),
            np.empty((0, 2, 2)),
        )


def test_entry_point_plugins_are_discovered(monkeypatch):
    monkeypatch.setattr(registry, "_factories", dict(registry._factories))
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    entry_point = importlib.metadata.EntryPoint(
        name="third_party", value=f"{__name__}:PluginEstimator", group=registry.ENTRY_POINT_GROUP
    )
    groups = []

    def fake_entry_points(*, group):
        groups.append(group)
        return [entry_point] if group == registry.ENTRY_POINT_GROUP else []

    monkeypatch.setattr(registry, "entry_points", fake_entry_points)
    assert "third_party" in estimators.names()
    assert groups == ["slam_env.estimators"]
    plugin = estimators.make("third_party", gain=2.0)
    plugin.predict([0.1, 0.0, 0.0])
    assert plugin.estimate().pose[0] == pytest.approx(0.2)
    assert estimators.parameters("third_party") == {"gain": 1.0}
    estimators.names()
    assert groups == ["slam_env.estimators"]  # entry points are read once


def test_a_broken_plugin_is_named_and_leaves_the_others_working(monkeypatch):
    monkeypatch.setattr(registry, "_factories", dict(registry._factories))
    monkeypatch.setattr(registry, "_broken", {})
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    broken = importlib.metadata.EntryPoint(
        name="broken", value="no_such_module_anywhere:Estimator", group=registry.ENTRY_POINT_GROUP
    )
    monkeypatch.setattr(registry, "entry_points", lambda *, group: [broken])
    with pytest.warns(UserWarning, match=r"'broken'.*no_such_module_anywhere"):
        names = estimators.names()
    assert "broken" not in names and "ekf" in names
    with pytest.raises(estimators.PluginError, match=r"no_such_module_anywhere.*failed to load"):
        estimators.make("broken")
    assert isinstance(estimators.make("ekf"), estimators.Estimator)


@pytest.mark.parametrize("name", estimators.names())
def test_check_parameters_accepts_every_parameter_with_its_default(name):
    defaults = estimators.parameters(name)
    registry.check_parameters(name, {})
    registry.check_parameters(name, defaults)
    assert all(registry.takes_parameter(name, parameter) for parameter in defaults)
    assert not registry.takes_parameter(name, "no_such_parameter")


@pytest.mark.parametrize("name", estimators.names())
def test_check_parameters_names_an_unknown_parameter_as_make_does(name):
    params = {"no_such_parameter": 1, "another_one": 2}
    with pytest.raises(estimators.ParameterError) as checked:
        registry.check_parameters(name, params)
    with pytest.raises(estimators.ParameterError) as made:
        estimators.make(name, **params)
    assert str(checked.value) == str(made.value)
    assert str(checked.value) == (
        f"estimator {name!r} has no parameter 'another_one', 'no_such_parameter'; "
        f"its parameters are: {', '.join(sorted(estimators.parameters(name)))}"
    )


@pytest.mark.parametrize(("name", "params", "named"), BAD_VALUES)
def test_check_parameters_refuses_a_bad_value_as_make_does_without_building(
    name, params, named, monkeypatch
):
    with pytest.raises(estimators.ParameterError) as made:
        estimators.make(name, **params)
    build = registry.factory(name)
    monkeypatch.setattr(build, "reset", lambda self, **_: pytest.fail("built the estimator"))
    assert registry.parameter_class(name) is not None
    with pytest.raises(estimators.ParameterError, match=named) as checked:
        registry.check_parameters(name, params)
    assert str(checked.value) == str(made.value)
    registry.check_parameters(name, params, values=False)  # names only


def test_check_parameters_of_a_user_factory():
    def factory(*, gain: float = 1.0):
        raise AssertionError("a factory's values are checked by building it, not here")

    def anything(**params):
        return params

    registry.check_parameters(factory, {"gain": -5.0})
    assert registry.parameter_class(factory) is None
    assert registry.parameters(factory) == {"gain": 1.0}
    with pytest.raises(estimators.ParameterError, match=r"estimator 'factory' has no parameter"):
        registry.check_parameters(factory, {"gian": 2.0})
    with pytest.raises(estimators.ParameterError, match=r"estimator 'mine' has no parameter"):
        registry.check_parameters(factory, {"gian": 2.0}, name="mine")
    registry.check_parameters(anything, {"whatever": 1})
    assert registry.takes_parameter(anything, "whatever")
    with pytest.raises(estimators.UnknownEstimatorError, match="fastslam3"):
        registry.check_parameters("fastslam3", {})
