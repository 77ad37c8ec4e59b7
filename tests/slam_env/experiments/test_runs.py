"""Runs with the label-free association modes: ``--matching auto`` evaluates ``unknown`` and
``jcbb`` by assignment, jcbb maps thesis_synthetic with signatures ignored, and the MRCLAM 6
jcbb table and the EKF's Jacobian rules there (skipped where the shared recording is absent)."""

from __future__ import annotations

import pytest

from slam_env.dataset import import_mrclam
from slam_env.experiments.runs import (
    EstimatorSpec,
    RunOptions,
    matching_for,
    run,
    run_on_dataset,
)
from tests.slam_env.dataset.dataset_helpers import SHARED_MRCLAM

ALIGNED = RunOptions(alignment="trajectory", series=False)
MAP_FRAME = RunOptions(alignment="none", series=False)


@pytest.mark.parametrize(
    ("association", "matching"),
    [
        ("unknown", "assignment"),
        ("jcbb", "assignment"),
        ("gated", "identity"),
        ("known", "identity"),
    ],
)
def test_auto_matching_follows_the_association(association, matching):
    assert matching_for({"association": association}, "auto") == matching
    assert matching_for({"association": association}, "identity") == "identity"


def test_jcbb_maps_thesis_synthetic_without_signatures():
    """The whole recording, signatures ignored: every pole mapped, at most one duplicate (the
    ambiguity margin chosen on MRCLAM 6 trades one here, ``docs/estimators.md``), errors near
    gated association's with signatures."""
    options = RunOptions(alignment="none", series=False)
    jcbb = run("ekf", "thesis_synthetic", 0, params={"association": "jcbb"}, options=options)
    gated = run("ekf", "thesis_synthetic", 0, options=options)
    assert jcbb.metrics["landmarks_missing"] == 0
    assert jcbb.metrics["landmarks_spurious"] <= 1
    assert jcbb.metrics["robot_error_mean"] < 2.0 * gated.metrics["robot_error_mean"]
    assert jcbb.metrics["landmark_error_mean"] < 0.05


needs_mrclam6 = pytest.mark.skipif(
    not SHARED_MRCLAM.is_dir(), reason=f"{SHARED_MRCLAM} is not present"
)


@needs_mrclam6
def test_mrclam6_jcbb_table():
    """jcbb (signatures ignored) against gated (with them) on robots 1-5 with the importer's
    calibrated defaults: the map of every robot ends with at most 1 spurious and 1 missing
    landmark (``docs/estimators.md``); the table is printed."""
    clean = 0
    for robot in range(1, 6):
        data = import_mrclam(SHARED_MRCLAM, robot)
        defaults = dict(data.estimator_defaults["ekf"])
        metrics = {}
        for association in ("gated", "jcbb"):
            params = {**defaults, "association": association}
            result, _, _ = run_on_dataset(EstimatorSpec("ekf"), params, data, 0, ALIGNED)
            metrics[association] = result.metrics
        jcbb, gated = metrics["jcbb"], metrics["gated"]
        ratio = jcbb["robot_error_mean"] / gated["robot_error_mean"]
        print(
            f"robot {robot}: spurious {jcbb['landmarks_spurious']} missing "
            f"{jcbb['landmarks_missing']} jcbb {jcbb['robot_error_mean']:.3f} m gated "
            f"{gated['robot_error_mean']:.3f} m ratio {ratio:.2f}"
        )
        assert gated["landmarks_spurious"] == gated["landmarks_missing"] == 0
        clean += jcbb["landmarks_spurious"] <= 1 and jcbb["landmarks_missing"] <= 1
    assert clean == 5


@needs_mrclam6
def test_mrclam6_ekf_jacobians():
    """The EKF's map-frame consistency on robots 1-5 with the importer's defaults and each
    Jacobian rule (``docs/estimators.md``, "Jacobians and the unobservable directions"): the
    observability-constrained H brings the map-frame pose NEES into [1.5, 6] on at least four
    robots (the standard EKF: three) and lowers the map-frame error on every robot; the table
    is printed."""
    in_band = {"current": 0, "constrained": 0}
    for robot in range(1, 6):
        data = import_mrclam(SHARED_MRCLAM, robot)
        errors = {}
        for jacobians in in_band:
            params = {**data.estimator_defaults["ekf"], "jacobians": jacobians}
            result, _, _ = run_on_dataset(EstimatorSpec("ekf"), params, data, 0, MAP_FRAME)
            nees, errors[jacobians] = (
                result.metrics["nees_mean"],
                result.metrics["robot_error_mean"],
            )
            print(f"robot {robot} {jacobians}: NEES {nees:.2f} error {errors[jacobians]:.3f} m")
            in_band[jacobians] += 1.5 <= nees <= 6.0
        assert errors["constrained"] < errors["current"]
    assert in_band == {"current": 3, "constrained": 4}
