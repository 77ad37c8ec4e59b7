"""``examples/custom_estimator.py`` runs: its estimator registers, obeys the protocol and is
compared with the built-in ones on a short recording."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import estimators

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "custom_estimator.py"


@pytest.fixture(scope="module")
def example():
    """The example, run; its registration is undone afterwards, so that later tests see the
    built-in registry (calibrate writes a table for every registered estimator)."""
    estimators.names()  # the entry-point plug-ins load first, so that they stay registered
    registered = dict(estimators.registry._factories)
    spec = importlib.util.spec_from_file_location("custom_estimator_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    yield module
    estimators.registry._factories.clear()
    estimators.registry._factories.update(registered)


def test_the_example_registers_a_working_estimator(example):
    assert "sighting_average" in estimators.names()
    estimator = estimators.make("sighting_average", motion_noise=0.05)
    assert isinstance(estimator, estimators.Estimator)
    estimator.reset(seed=0)
    estimator.update(estimators.Measurements([1.0, 1.2], [0.0, 0.5], [2, 2]))
    estimate = estimator.estimate()
    assert estimate.landmark_ids.tolist() == [2]
    assert estimate.landmarks[0] == pytest.approx([0.5 + 0.6 * np.cos(0.5), 0.6 * np.sin(0.5)])


def test_the_example_main_compares_it_with_the_built_ins(example, capsys):
    comparison = example.main("thesis_synthetic", seeds=1, steps=300)
    rows = {row.estimator: row for row in comparison.rows}
    assert {"sighting_average", "dead_reckoning", "ekf", "fastslam1", "fastslam2"} <= set(rows)
    assert np.isfinite(rows["sighting_average"].landmark_error_mean)
    # its pose is dead reckoning's
    assert rows["sighting_average"].robot_error_mean == pytest.approx(
        rows["dead_reckoning"].robot_error_mean
    )
    assert "sighting_average" in capsys.readouterr().out
