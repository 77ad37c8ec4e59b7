"""The error model tables: left out by default, validated with messages naming the key,
written back and read again unchanged."""

from __future__ import annotations

import pytest

import scenarios
from scenarios import ScenarioError
from scenarios.error_models import (
    Clutter,
    CorrelatedOdometryNoise,
    DetectionFalloff,
    OdometryGaps,
    OdometryHeadingBias,
    OdometryScale,
    Outliers,
    RangeBias,
)

GUTMANN = scenarios.load("gutmann")

TABLES = {
    "odometry.scale": {"turning": [1.0, 1.0, 1.3], "turn_rate": 0.2},
    "odometry.correlated": {"correlation_time": 4.0, "std": [0.01, 0.0, 0.02]},
    "odometry.heading_bias": {"per_meter_mean": 0.04, "per_meter_std": 0.01},
    "odometry.gaps": {"rate": 0.1, "mode": "lost", "length_weights": [1.0, 2.0]},
    "sensor.range_bias": {"mean": 0.01, "std": 0.05, "ids": [2], "values": [-0.1]},
    "sensor.outliers": {"rate": 0.05, "range_std_fraction": 1.0, "bearing_std_deg": 30.0},
    "sensor.clutter": {"rate": 0.5, "min_range": 0.2, "identified_fraction": 0.3},
    "sensor.detection_falloff": {"shape": "logistic", "midpoint": 2.0, "width": 0.4},
}
CLASSES = {
    "odometry.scale": OdometryScale,
    "odometry.correlated": CorrelatedOdometryNoise,
    "odometry.heading_bias": OdometryHeadingBias,
    "odometry.gaps": OdometryGaps,
    "sensor.range_bias": RangeBias,
    "sensor.outliers": Outliers,
    "sensor.clutter": Clutter,
    "sensor.detection_falloff": DetectionFalloff,
}


def _model(scenario: scenarios.Scenario, key: str):
    table, name = key.split(".")
    return getattr(getattr(scenario, table), name)


#: The shipped scenarios of a real robot, whose error models are calibrated from its logs.
CALIBRATED_SCENARIOS = ("mrclam",)


@pytest.mark.parametrize("name", [n for n in scenarios.names() if n not in CALIBRATED_SCENARIOS])
def test_shipped_aibo_scenarios_have_no_error_model(name):
    scenario = scenarios.load(name)
    for key in TABLES:
        assert _model(scenario, key) is None
    assert "scale" not in scenarios.dumps(scenario).split("[odometry]")[1].split("[")[0]


@pytest.mark.parametrize("name", CALIBRATED_SCENARIOS)
def test_calibrated_scenarios_have_every_error_model(name):
    scenario = scenarios.load(name)
    for key in TABLES:
        assert isinstance(_model(scenario, key), CLASSES[key])


@pytest.mark.parametrize("key", sorted(TABLES))
def test_an_error_model_table_round_trips(key):
    scenario = GUTMANN.with_overrides({key: TABLES[key]})
    model = _model(scenario, key)
    assert isinstance(model, CLASSES[key])
    for item, value in TABLES[key].items():
        expected = tuple(value) if isinstance(value, list) else value
        assert getattr(model, item) == expected
    assert scenarios.loads(scenario.text) == scenario
    assert scenarios.loads(scenarios.dumps(scenario)) == scenario


BAD = {
    "scale of two components": (
        {"odometry.scale": {"turning": [1.0, 1.3]}},
        r"odometry\.scale\.turning: expected an array of 3 items",
    ),
    "correlation time zero": (
        {"odometry.correlated": {"correlation_time": 0.0, "std": [0.1, 0.1, 0.1]}},
        r"odometry\.correlated\.correlation_time: expected a number > 0",
    ),
    "negative correlated std": (
        {"odometry.correlated": {"correlation_time": 1.0, "std": [0.1, -0.1, 0.1]}},
        r"odometry\.correlated\.std\.1: expected a number >= 0",
    ),
    "negative heading bias spread": (
        {"odometry.heading_bias": {"per_meter_std": -0.01}},
        r"odometry\.heading_bias\.per_meter_std: expected a number >= 0",
    ),
    "gaps without a length law": (
        {"odometry.gaps": {"rate": 0.1, "mode": "held"}},
        r"odometry\.gaps: expected exactly one of odometry\.gaps\.mean_length",
    ),
    "gaps with both length laws": (
        {
            "odometry.gaps": {
                "rate": 0.1,
                "mode": "held",
                "mean_length": 2.0,
                "length_weights": [1.0],
            }
        },
        r"odometry\.gaps: expected exactly one of",
    ),
    "gap weights all zero": (
        {"odometry.gaps": {"rate": 0.1, "mode": "lost", "length_weights": [0.0, 0.0]}},
        r"odometry\.gaps\.length_weights: expected weights with a positive sum",
    ),
    "gap mean below one step": (
        {"odometry.gaps": {"rate": 0.1, "mode": "lost", "mean_length": 0.5}},
        r"odometry\.gaps\.mean_length: expected a number >= 1",
    ),
    "unknown gap mode": (
        {"odometry.gaps": {"rate": 0.1, "mode": "repeated", "mean_length": 2.0}},
        r'odometry\.gaps\.mode: expected one of "lost", "held", "command"',
    ),
    "bias of an unknown landmark": (
        {"sensor.range_bias": {"ids": [9], "values": [0.1]}},
        r"sensor\.range_bias\.ids\.0: expected the id of a landmark, got 9",
    ),
    "biases not one per id": (
        {"sensor.range_bias": {"ids": [1, 2], "values": [0.1]}},
        r"sensor\.range_bias\.values: expected 2 biases, one per id",
    ),
    "bias given twice": (
        {"sensor.range_bias": {"ids": [1, 1], "values": [0.1, 0.2]}},
        r"sensor\.range_bias\.ids\.1: expected an id given once",
    ),
    "outlier rate above one": (
        {"sensor.outliers": {"rate": 1.5, "range_std_fraction": 1.0, "bearing_std_deg": 1.0}},
        r"sensor\.outliers\.rate: expected a number in \[0, 1\]",
    ),
    "unknown outlier law": (
        {
            "sensor.outliers": {
                "rate": 0.1,
                "distribution": "cauchy",
                "range_std_fraction": 1.0,
                "bearing_std_deg": 1.0,
            }
        },
        r'sensor\.outliers\.distribution: expected one of "student_t", "gaussian"',
    ),
    "clutter beyond the range": (
        {"sensor.clutter": {"rate": 0.1, "min_range": 3.6}},
        r"sensor\.clutter\.min_range: expected a range < sensor\.max_range = 3\.6",
    ),
    "clutter rate too high": (
        {"sensor.clutter": {"rate": 1e6}},
        r"sensor\.clutter\.rate: expected a number in \[0, 100\]",
    ),
    "logistic without width": (
        {"sensor.detection_falloff": {"shape": "logistic", "midpoint": 1.0}},
        r"sensor\.detection_falloff\.width: missing; expected a number \(shape 'logistic'\)",
    ),
    "linear with a logistic key": (
        {"sensor.detection_falloff": {"shape": "linear", "start": 1.0, "end": 2.0, "width": 1}},
        r"sensor\.detection_falloff\.width: unknown key for shape 'linear'",
    ),
    "linear falling backwards": (
        {"sensor.detection_falloff": {"shape": "linear", "start": 2.0, "end": 1.0}},
        r"sensor\.detection_falloff\.end: expected a range > start = 2",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_error_model_tables_are_refused_naming_the_key(case):
    overrides, expected = BAD[case]
    with pytest.raises(ScenarioError, match=expected):
        GUTMANN.with_overrides(overrides)


def test_falloff_factor_is_one_near_and_falls_to_zero():
    logistic = DetectionFalloff(shape="logistic", midpoint=2.0, width=0.5)
    assert logistic.factor(2.0) == 0.5 and logistic.factor(0.0) > 0.98
    assert logistic.factor(1e6) == 0.0
    linear = DetectionFalloff(shape="linear", start=1.0, end=3.0)
    assert [linear.factor(r) for r in (0.5, 1.0, 2.0, 3.0, 4.0)] == [1.0, 1.0, 0.5, 0.0, 0.0]
