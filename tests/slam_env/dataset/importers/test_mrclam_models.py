"""The MRCLAM importer's models on a log with a known gap in its odometry records: the motion
across the gap, its extra uncertainty in the observation (the one channel to the estimators),
the gap statistics; the lag, the gains per kind of motion, the range's bearing curve."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from estimators import ODOMETRY_EXTRA_VARIANCE
from slam_env.dataset import import_mrclam
from slam_env.dataset.importers.common import GAP_EXTRA
from slam_env.dataset.importers.mrclam_models import (
    CALIBRATED_COMMANDS,
    CALIBRATED_RANGE_BIAS,
    NO_RANGE_BIAS,
    RAW_COMMANDS,
    CommandModel,
    RangeBias,
    read_importer_model,
)
from slam_env.errors import DatasetError
from tests.slam_env.dataset.dataset_helpers import MRCLAM_FIXTURE

T0 = 1000.0
V, OMEGA = 0.1, 0.2  # turning: |omega| above the 0.1 rad/s of CommandModel.turning_rate
GAP = (0.3, 0.8)  # [s] no record between these: the command of 0.3 s is held for 0.5 s


@pytest.fixture(scope="module")
def gap_log(tmp_path_factory):
    """The fixture directory with an odometry file of records every 10 ms for 1 s, but for one
    gap of 0.5 s, all at (V, OMEGA)."""
    directory = tmp_path_factory.mktemp("gap") / "mrclam"
    shutil.copytree(MRCLAM_FIXTURE, directory)
    times = np.round(np.arange(0.0, 1.0001, 0.01), 2)
    times = times[(times <= GAP[0]) | (times >= GAP[1])]
    lines = ["# Time [s]    forward velocity [m/s]    angular velocity[rad/s]"]
    lines += [f"{T0 + t:.3f} {V:.3f} {OMEGA:.3f}" for t in times]
    (directory / "Robot1_Odometry.dat").write_text("\n".join(lines) + "\n")
    return directory


def _model(**values) -> CommandModel:
    return CommandModel(**{"gap_interval": 0.1, **values})


def test_across_a_gap_the_robot_covers_the_gap_scale_of_the_held_command(gap_log):
    model = _model(gap_scale=0.5, gap_distance_noise=0.4, gap_turn_noise=0.2)
    ds = import_mrclam(gap_log, 1, commands=model, range_bias=NO_RANGE_BIAS)
    turn = ds.observations["odometry"][:, 2]
    inside = np.arange(len(ds))[4:9]  # steps ending at 0.4 .. 0.8 s lie in the gap
    np.testing.assert_allclose(turn[inside], 0.5 * OMEGA * 0.1, atol=1e-12)
    np.testing.assert_allclose(turn[[1, 2, 3, 9, 10]], OMEGA * 0.1, atol=1e-12)
    gap = ds.extras[GAP_EXTRA]
    np.testing.assert_allclose(gap[inside], [[V * 0.1, OMEGA * 0.1, 0.1]] * 5, atol=1e-12)
    assert np.abs(gap[[0, 1, 2, 3, 9, 10]]).max() < 1e-12
    variance = ds.observations[ODOMETRY_EXTRA_VARIANCE]
    expected = [(0.4 * V * 0.1) ** 2, (0.4 * V * 0.1) ** 2, (0.2 * OMEGA * 0.1) ** 2]
    np.testing.assert_allclose(variance[inside], [expected] * 5, rtol=1e-9)
    assert np.abs(variance[[0, 1, 2, 3, 9, 10]]).max() < 1e-20
    gaps = ds.source["gaps"]
    assert gaps["count"] == 1 and gaps["steps_with_gap"] == 5
    assert gaps["seconds"] == pytest.approx(0.5) == gaps["longest"]
    assert gaps["fraction_of_time"] == pytest.approx(0.5)
    assert gaps["held_distance"] == pytest.approx(0.5 * V)
    assert gaps["held_turn"] == pytest.approx(0.5 * OMEGA)
    assert ds.source["commands"] == model.describe()


def test_held_as_logged_the_gap_is_the_command_and_carries_nothing_extra(gap_log):
    ds = import_mrclam(gap_log, 1, commands=RAW_COMMANDS, range_bias=NO_RANGE_BIAS)
    np.testing.assert_allclose(ds.observations["odometry"][1:, 2], OMEGA * 0.1, atol=1e-12)
    assert not ds.observations[ODOMETRY_EXTRA_VARIANCE].any()
    assert ds.source["gaps"]["count"] == 1  # still found and counted


def test_the_lag_and_the_gains(gap_log):
    ds = import_mrclam(
        gap_log,
        1,
        commands=_model(delay=0.2, turning_gain=0.5, turn_gain=0.8),
        range_bias=NO_RANGE_BIAS,
    )
    odometry = ds.observations["odometry"]
    # nothing moves for the first 0.2 s, then the gains apply (the gap's scale is 1)
    assert not odometry[1:3].any()
    np.testing.assert_allclose(odometry[3:, 2], 0.8 * OMEGA * 0.1, atol=1e-12)
    np.testing.assert_allclose(ds.actions[3:, 0], 0.5 * V, atol=1e-12)


def test_the_defaults_are_the_calibrated_models():
    ds = import_mrclam(MRCLAM_FIXTURE, 1)
    assert ds.source["commands"] == CALIBRATED_COMMANDS.describe()
    assert ds.source["range_bias"] == CALIBRATED_RANGE_BIAS.describe()
    assert ds.estimator_defaults["ekf"]["range_bias_noise"] > 0


def test_range_bias():
    bias = RangeBias(offset=0.03, curvature=-0.45, bearing_limit=0.6)
    phi = np.array([0.0, 0.3, -0.6, 2.0])
    np.testing.assert_allclose(bias.relative_error(phi), [0.03, 0.03 - 0.45 * 0.09, -0.132, -0.132])
    np.testing.assert_allclose(bias.correct(1.03 * np.ones(1), np.zeros(1)), [1.0])
    assert NO_RANGE_BIAS.correct(np.array([2.0]), np.array([0.4]))[0] == 2.0
    with pytest.raises(DatasetError, match="-100%"):
        RangeBias(offset=0.0, curvature=-3.0, bearing_limit=0.6)
    with pytest.raises(DatasetError, match="offset"):
        RangeBias(offset=float("nan"))


@pytest.mark.parametrize(
    "values, message",
    [
        ({"delay": -0.1}, "delay"),
        ({"gap_scale": "x"}, "gap_scale"),
        ({"gap_interval": 0}, "gap_interval"),
    ],
)
def test_bad_command_models(values, message):
    with pytest.raises(DatasetError, match=message):
        CommandModel(**values)


def test_read_importer_model(tmp_path):
    path = tmp_path / "calibration.json"
    path.write_text(
        json.dumps(
            {
                "importer_model": {
                    "commands": CALIBRATED_COMMANDS.describe(),
                    "range_bias": CALIBRATED_RANGE_BIAS.describe(),
                }
            }
        )
    )
    assert read_importer_model(path) == {
        "commands": CALIBRATED_COMMANDS,
        "range_bias": CALIBRATED_RANGE_BIAS,
    }
    path.write_text(json.dumps({"importer_model": None}))
    with pytest.raises(DatasetError, match="importer_model"):
        read_importer_model(path)
