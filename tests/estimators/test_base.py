"""The protocol's helpers: one step as every driver takes it, the optional diagnostics."""

import numpy as np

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
