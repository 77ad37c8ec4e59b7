"""The protocol's helpers and its input: one step as every driver takes it, the optional
diagnostics, the measurements of an env observation."""

import numpy as np
import pytest

import estimators


class Recorder:
    """An estimator that notes the calls it gets."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def reset(self, *, seed=None) -> None:
        self.calls.append(("reset",))

    def predict(self, odometry) -> None:
        self.calls.append(("predict", tuple(float(v) for v in odometry)))

    def update(self, measurements) -> None:
        self.calls.append(("update", len(measurements)))

    def estimate(self) -> estimators.SlamEstimate:
        self.calls.append(("estimate",))
        return estimators.SlamEstimate(
            np.zeros(3), np.zeros((3, 3)), np.empty(0, int), np.empty((0, 2)), np.empty((0, 2, 2))
        )


def test_step_skips_predict_for_the_reset_pair_then_predicts_updates_and_estimates():
    recorder = Recorder()
    measurements = estimators.Measurements(np.array([1.0]), np.array([0.1]), np.array([2]))
    first = estimators.step(recorder, None, measurements)
    estimators.step(recorder, np.array([0.1, 0.0, 0.2]), estimators.Measurements.empty())
    assert isinstance(first, estimators.SlamEstimate)
    assert recorder.calls == [
        ("update", 1),
        ("estimate",),
        ("predict", (0.1, 0.0, 0.2)),
        ("update", 0),
        ("estimate",),
    ]


def test_diagnostics_of_finds_the_optional_method_or_none():
    assert estimators.diagnostics_of(Recorder()) is None
    ekf = estimators.make("ekf")
    assert estimators.diagnostics_of(ekf)() is ekf.diagnostics()


def observation(**changes):
    """An env observation of K = 4 slots, two of them valid."""
    base = {
        "range": np.array([1.0, 0.0, 2.0, 0.0]),
        "bearing": np.array([0.1, 0.0, -0.2, 0.0]),
        "signature": np.array([3, -1, -1, -1]),
        "valid": np.array([1, 0, 1, 0], dtype=np.int8),
    }
    return base | changes


def test_from_observation_picks_the_valid_slots_into_arrays_of_its_own():
    seen = observation()
    measurements = estimators.Measurements.from_observation(seen)
    assert measurements.ranges.tolist() == [1.0, 2.0]
    assert measurements.bearings.tolist() == [0.1, -0.2]
    assert measurements.signatures.tolist() == [3, -1]
    assert (measurements.ranges.dtype, measurements.signatures.dtype) == (np.float64, np.int64)
    seen["range"][0] = 9.0  # the env reuses its buffers: the measurements must not follow
    assert measurements.ranges[0] == 1.0
    # other dtypes and plain lists give the same measurements
    converted = estimators.Measurements.from_observation(
        observation(
            range=[1.0, 0.0, 2.0, 0.0],
            bearing=np.array([0.1, 0.0, -0.2, 0.0], dtype=np.float32),
            signature=np.array([3.0, -1.0, -1.0, -1.0]),
            valid=[True, False, True, False],
        )
    )
    assert converted.ranges.tolist() == [1.0, 2.0]
    assert converted.signatures.dtype == np.int64 and converted.signatures.tolist() == [3, -1]
    np.testing.assert_allclose(converted.bearings, [0.1, -0.2], rtol=1e-6)


def test_from_observation_without_detections_is_the_shared_empty_one():
    none = observation(valid=np.zeros(4, dtype=np.int8))
    first = estimators.Measurements.from_observation(none)
    assert len(first) == 0 and first is estimators.Measurements.from_observation(none)
    assert first.ranges.dtype == np.float64 and first.signatures.dtype == np.int64


def test_from_observation_checks_the_valid_slots_once_and_ignores_the_others():
    # what an invalid slot holds does not matter
    garbage = observation(range=np.array([1.0, np.nan, 2.0, -5.0]))
    assert len(estimators.Measurements.from_observation(garbage)) == 2
    cases = {
        "ranges: expected finite values >= 0": observation(range=np.array([-1.0, 0, 2, 0])),
        "bearings: expected finite values": observation(bearing=np.array([np.inf, 0, 0, 0])),
        "signatures: expected values >= -1": observation(signature=np.array([-2, 0, 0, 0])),
        "valid: expected 0 or 1": observation(valid=np.array([1, 0, 0.5, 0])),
        r"valid: expected shape \(K,\)": observation(valid=np.zeros((2, 2))),
        r"range: expected shape \(4,\) like 'valid'": observation(range=np.zeros(3)),
        r"signature: expected shape \(4,\) like 'valid'": observation(signature=[1, 2]),
        "missing keys": {"range": np.zeros(4)},
        "signatures: expected integers": observation(signature=np.array([2.5, 0, 0, 0])),
    }
    for message, bad in cases.items():
        with pytest.raises(estimators.MeasurementError, match=message):
            estimators.Measurements.from_observation(bad)


class Honouring(Recorder):
    """A Recorder whose predict takes the optional odometry uncertainty."""

    def predict(self, odometry, extra_variance=None) -> None:
        self.calls.append(("predict", None if extra_variance is None else tuple(extra_variance)))


def test_step_hands_the_extra_variance_to_an_estimator_that_takes_it_only():
    extra = np.array([1e-4, 1e-4, 4e-4])
    honouring, plain = Honouring(), Recorder()
    for estimator in (honouring, plain):
        estimators.step(estimator, np.zeros(3), estimators.Measurements.empty(), extra)
    assert honouring.calls[0] == ("predict", (1e-4, 1e-4, 4e-4))
    assert plain.calls[0] == ("predict", (0.0, 0.0, 0.0))


def test_odometry_extra_variance_of_an_observation():
    key = estimators.ODOMETRY_EXTRA_VARIANCE
    assert estimators.odometry_extra_variance({"odometry": np.zeros(3)}) is None
    assert estimators.odometry_extra_variance({key: np.zeros(3)}) is None
    np.testing.assert_array_equal(
        estimators.odometry_extra_variance({key: np.array([0.0, 1e-4, 0.0])}), [0.0, 1e-4, 0.0]
    )
