"""Every registered estimator: the protocol, the driving loop of the contract, determinism,
degenerate input without NaN or non-PSD covariances, clear errors for malformed input, and
convergence on a simulated stream with errors well below dead reckoning."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import estimators
from estimators import Measurements
from tests.estimators.estimator_stream import run, simulate

NAMES = estimators.names()
SLAM = [name for name in NAMES if name in ("ekf", "fastslam1", "fastslam2")]
GRAPH = [name for name in NAMES if name in estimators.GTSAM_ESTIMATORS]
MAPPING = SLAM + GRAPH
CAUSAL = [*SLAM, "isam2"]  # a useful estimate at every step (the smoother's is offline)
SMALL = {"fastslam1": {"n_particles": 25}, "fastslam2": {"n_particles": 25}}


def make(name: str, **params):
    return estimators.make(name, **{**SMALL.get(name, {}), **params})


def assert_sane(estimate: estimators.SlamEstimate) -> None:
    """Finite, well-shaped, symmetric positive semi-definite covariances."""
    n = estimate.landmark_ids.shape[0]
    assert estimate.pose.shape == (3,) and estimate.pose_cov.shape == (3, 3)
    assert estimate.landmarks.shape == (n, 2) and estimate.landmark_covs.shape == (n, 2, 2)
    assert estimate.landmark_ids.dtype == np.int64
    for array in (estimate.pose, estimate.pose_cov, estimate.landmarks, estimate.landmark_covs):
        assert np.all(np.isfinite(array))
    assert -math.pi < estimate.pose[2] <= math.pi
    for cov in [estimate.pose_cov, *estimate.landmark_covs]:
        assert np.allclose(cov, cov.T, atol=1e-12)
        assert np.linalg.eigvalsh(cov).min() >= -1e-9 * max(1.0, np.abs(cov).max())
    if estimate.particles is not None:
        assert estimate.particles.shape == (estimate.weights.shape[0], 3)
        assert np.all(np.isfinite(estimate.particles))
        assert estimate.weights.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("name", NAMES)
def test_protocol_and_initial_state(name):
    estimator = make(name)
    assert isinstance(estimator, estimators.Estimator)
    estimator.reset(seed=0)
    estimate = estimator.estimate()
    assert_sane(estimate)
    assert np.array_equal(estimate.pose, np.zeros(3))
    assert estimate.landmark_ids.shape == (0,)


@pytest.mark.parametrize("name", NAMES)
def test_update_right_after_reset_and_diagnostics(name):
    estimator = make(name)
    estimator.reset(seed=1)
    measurements = Measurements([1.0, 2.0, 1.5], [0.2, -1.0, 2.5], [0, 3, 5])
    estimator.update(measurements)
    estimate = estimator.estimate()
    assert_sane(estimate)
    if name in MAPPING:
        assert sorted(estimate.landmark_ids.tolist()) == [0, 3, 5]
        index = {i: k for k, i in enumerate(estimate.landmark_ids.tolist())}
        # from the origin pose a landmark is where the measurement puts it
        assert estimate.landmarks[index[3]] == pytest.approx(
            [2 * math.cos(-1.0), 2 * math.sin(-1.0)]
        )
    diagnostics = estimator.diagnostics()
    assert diagnostics.nis.shape == diagnostics.rejected.shape == (3,)
    assert diagnostics.new_landmark.tolist() == ([True] * 3 if name in MAPPING else [False] * 3)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_gives_identical_results(name):
    stream = simulate(60, seed=3)
    first = run(make(name), stream, seed=4)
    again = run(make(name), stream, seed=4)
    assert np.array_equal(first.poses, again.poses)
    assert np.array_equal(first.pose_covs, again.pose_covs)


@pytest.mark.parametrize("name", NAMES)
def test_empty_measurement_sets(name):
    estimator = make(name)
    estimator.reset(seed=0)
    for _ in range(20):
        estimator.predict(np.array([0.05, 0.0, 0.05]))
        estimator.update(Measurements.empty())
        assert estimator.diagnostics().nis.shape == (0,)
    estimate = estimator.estimate()
    assert_sane(estimate)
    assert np.linalg.norm(estimate.pose[:2]) > 0.5


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("association", ["known", "gated", "unknown"])
def test_degenerate_measurements_stay_finite_and_psd(name, association):
    """A landmark at range 0 and ~0, huge outliers, repeated and unidentified detections."""
    params = {} if name == "dead_reckoning" else {"association": association}
    if name in GRAPH and association == "unknown":
        with pytest.raises(estimators.ParameterError, match="association"):
            make(name, **params)
        return
    estimator = make(name, **params)
    estimator.reset(seed=2)
    estimator.update(Measurements([0.0, 1.0], [0.0, 0.5], [0, 1]))
    sequence = [
        Measurements([1e-12, 1.0, 1.0], [0.3, 0.5, 0.5], [0, 1, 1]),
        Measurements([1e9, 1.0], [3.0, 0.5], [1, 1]),
        Measurements([0.98, 2.0, 1e-300], [0.52, -2.0, 0.0], [-1, -1, -1]),
        Measurements([5e3, 1e-6], [-3.1, 3.1], [4, 4]),
        Measurements.empty(),
    ]
    for step in range(12):
        estimator.predict(
            np.array([0.0, 0.0, 0.0]) if step % 3 == 0 else np.array([0.02, 0.0, 0.01])
        )
        estimator.update(sequence[step % len(sequence)])
        estimate = estimator.estimate()
        assert_sane(estimate)
        diagnostics = estimator.diagnostics()
        assert not np.any(np.isinf(diagnostics.nis))
    smooth = estimators.smoothed_of(estimator)
    if smooth is not None:
        result = smooth()
        assert result.poses.shape == (13, 3) and np.all(np.isfinite(result.poses))
        assert np.all(np.isfinite(result.landmarks))
    if name in MAPPING and association == "gated":
        # the 1e9 m outlier of landmark 1 was rejected, not merged
        estimate = estimator.estimate()
        landmark = estimate.landmarks[estimate.landmark_ids.tolist().index(1)]
        assert np.linalg.norm(landmark) < 2.0


@pytest.mark.parametrize("name", SLAM)
def test_all_weights_underflowing(name):
    """Measurements that every particle (or the EKF) finds absurdly unlikely."""
    estimator = make(name, association="known")
    estimator.reset(seed=0)
    estimator.update(Measurements([1.0, 1.5], [0.0, 1.0], [0, 1]))
    for _ in range(5):
        estimator.predict(np.array([0.01, 0.0, 0.0]))
        estimator.update(Measurements([400.0, 1.5], [3.0, -2.0], [0, 1]))
        assert_sane(estimator.estimate())
    if name != "ekf":
        assert estimator.diagnostics().n_eff >= 1.0


@pytest.mark.parametrize("name", NAMES)
def test_malformed_input_raises_clear_errors(name):
    estimator = make(name)
    estimator.reset()
    with pytest.raises(estimators.MeasurementError, match="odometry"):
        estimator.predict(np.zeros(2))
    with pytest.raises(estimators.MeasurementError, match="odometry"):
        estimator.predict(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(estimators.MeasurementError, match="odometry"):
        estimator.predict("forward")
    with pytest.raises(estimators.MeasurementError, match="measurements"):
        estimator.update({"range": [1.0]})
    with pytest.raises(estimators.MeasurementError, match="ranges"):
        Measurements([np.nan], [0.0], [0])
    with pytest.raises(estimators.MeasurementError, match="ranges"):
        Measurements([-1.0], [0.0], [0])
    with pytest.raises(estimators.MeasurementError, match="bearings"):
        Measurements([1.0], [np.inf], [0])
    with pytest.raises(estimators.MeasurementError, match="same length"):
        Measurements([1.0, 2.0], [0.0], [0])
    with pytest.raises(estimators.MeasurementError, match="signatures"):
        Measurements([1.0], [0.0], [-2])
    with pytest.raises(estimators.MeasurementError, match="ranges: expected a 1-D array of"):
        Measurements(["near"], [0.0], [0])
    with pytest.raises(estimators.MeasurementError, match="bearings: expected a 1-D array of"):
        Measurements([1.0, 2.0], [0.0, [0.1, 0.2]], [0, 1])
    with pytest.raises(estimators.MeasurementError, match="signatures: expected integers"):
        Measurements([1.0], [0.0], ["pole 3"])
    assert_sane(estimator.estimate())  # nothing of the bad input got in


TAKING_EXTRA = [
    name
    for name in NAMES
    if "extra_variance" in inspect.signature(estimators.registry.factory(name).predict).parameters
]


def test_the_built_ins_honour_the_odometry_uncertainty():
    assert set(TAKING_EXTRA) >= {"ekf", "fastslam1", "fastslam2", "dead_reckoning"}


@pytest.mark.parametrize("name", TAKING_EXTRA)
def test_an_extra_odometry_variance_widens_the_step_by_itself(name):
    """From the known origin, a step with a noise-free model and an extra variance E ends with
    the pose covariance E (the translation's larger variance on both axes: the model is
    isotropic there); particle filters spread their particles by it."""
    quiet = {"motion_noise": 0.0, "turn_noise": 0.0, "drift_noise": 0.0}
    particles = {"n_particles": 4000} if "n_particles" in estimators.parameters(name) else {}
    estimator = estimators.make(name, **quiet, **particles)
    estimator.reset(seed=1)
    extra = np.array([1e-4, 0.5e-4, 4e-4])
    estimate = estimators.step(estimator, np.array([0.1, 0.0, 0.0]), Measurements.empty(), extra)
    expected = np.diag([1e-4, 1e-4, 4e-4])
    tolerance = 0.1 * 4e-4 if particles else 1e-15
    np.testing.assert_allclose(estimate.pose_cov, expected, atol=tolerance)
    plain = estimators.make(name, **quiet, **particles)
    plain.reset(seed=1)
    still = estimators.step(plain, np.array([0.1, 0.0, 0.0]), Measurements.empty())
    np.testing.assert_allclose(still.pose_cov, 0.0, atol=1e-15)
    with pytest.raises(estimators.MeasurementError, match="extra_variance"):
        estimator.predict(np.zeros(3), extra_variance=np.array([-1.0, 0.0, 0.0]))
    with pytest.raises(estimators.MeasurementError, match="extra_variance"):
        estimator.predict(np.zeros(3), extra_variance=np.zeros(2))


def test_range_bias_noise_adds_to_the_range_noise_in_quadrature():
    combined = estimators.make("ekf", range_noise=0.03, range_bias_noise=0.04)
    single = estimators.make("ekf", range_noise=0.05)
    np.testing.assert_allclose(
        combined.measurement_config.coefficients, single.measurement_config.coefficients
    )
    variance = estimators.make(
        "ekf", noise_reading="variance", range_noise=0.01, range_bias_noise=0.02
    )
    assert variance.measurement_config.coefficients[1] == pytest.approx(0.03)
    with pytest.raises(estimators.ParameterError, match="range_bias_noise"):
        estimators.make("ekf", range_bias_noise=-0.1)


def test_measurements_from_observation():
    observation = {
        "range": np.array([1.0, 0.0, 2.0]),
        "bearing": np.array([0.1, 0.0, -0.2]),
        "signature": np.array([3, -1, -1]),
        "valid": np.array([1, 0, 1], dtype=np.int8),
        "odometry": np.zeros(3),
    }
    measurements = Measurements.from_observation(observation)
    assert measurements.ranges.tolist() == [1.0, 2.0]
    assert measurements.signatures.tolist() == [3, -1]
    with pytest.raises(estimators.MeasurementError, match="missing"):
        Measurements.from_observation({"range": np.zeros(3)})
    with pytest.raises(estimators.MeasurementError, match="valid: expected 0 or 1"):
        Measurements.from_observation({**observation, "valid": np.array([1, 2, 0])})
    booleans = Measurements.from_observation({**observation, "valid": np.array([1, 0, 1]) > 0})
    assert booleans.ranges.tolist() == [1.0, 2.0]


@pytest.mark.parametrize("name", CAUSAL)
@pytest.mark.parametrize("motion_model", ["odometry", "move_forward"])
def test_converges_well_below_dead_reckoning(name, motion_model):
    """On a 40 m walk: with the odometry model errors far below dead reckoning's; with the
    thesis' move-forward model (no odometry at all) still below it."""
    stream = simulate(800, seed=21)
    params = {"range_noise": 0.1, "bearing_noise": 0.035}
    if name in ("fastslam1", "fastslam2"):
        params["n_particles"] = 50
    ratio, landmark_error = 0.6, 0.1
    if motion_model == "move_forward":
        params |= {
            "motion_model": "move_forward",
            "step_length": 0.05,
            "motion_noise": 0.01,
            "heading_noise": 0.06,
        }
        ratio, landmark_error = 0.8, 0.2
        if name == "isam2":
            # without odometry the prediction over 20 steps between solves is too poor for
            # the gate (docs/estimators.md): a solve every few steps
            params["update_every"] = 5
    dead = run(estimators.make("dead_reckoning"), stream)
    slam = run(estimators.make(name, **params), stream, seed=1)
    assert slam.robot_error < ratio * dead.robot_error, (slam.robot_error, dead.robot_error)
    assert slam.landmark_error < landmark_error
    assert sorted(slam.final.landmark_ids.tolist()) == list(range(6))


@pytest.mark.parametrize("name", CAUSAL)
def test_gated_association_resists_mirror_twin_misidentification(name):
    """With 15% of detections reporting the mirror twin, ``known`` merges them into the map,
    ``gated`` rejects them and stays near the clean result."""
    clean_stream = simulate(500, seed=31)
    noisy_stream = simulate(500, seed=31, misidentification_rate=0.15)
    params = {"range_noise": 0.1, "bearing_noise": 0.035}
    clean = run(make(name, association="gated", **params), clean_stream, seed=2)
    known = run(make(name, association="known", **params), noisy_stream, seed=2)
    gated = run(make(name, association="gated", **params), noisy_stream, seed=2)
    assert gated.landmark_error < 2.0 * clean.landmark_error + 0.05
    assert known.landmark_error > 2.0 * gated.landmark_error
    rejected = 0
    estimator = make(name, association="gated", **params)
    estimator.reset(seed=2)
    for t, measurements in enumerate(noisy_stream.measurements):
        if t:
            estimator.predict(noisy_stream.odometry[t])
        estimator.update(measurements)
        rejected += int(estimator.diagnostics().rejected.sum())
    swapped = sum(
        int(np.sum(m.signatures != truth))
        for m, truth in zip(noisy_stream.measurements, noisy_stream.true_signatures, strict=True)
    )
    assert rejected >= 0.7 * swapped


@pytest.mark.parametrize("name", SLAM)
def test_unknown_association_maps_the_poles(name):
    stream = simulate(500, seed=41)
    slam = make(name, association="unknown", range_noise=0.1, bearing_noise=0.035)
    result = run(slam, stream, ids_are_signatures=False)
    final = result.final
    assert 5 <= final.landmark_ids.shape[0] <= 8
    truth = stream.landmarks - stream.poses[0, :2]  # start heading is 0: map = field shifted
    nearest = np.min(np.linalg.norm(final.landmarks[:, None] - truth[None], axis=2), axis=1)
    assert np.median(nearest) < 0.15


@pytest.mark.parametrize("name", NAMES)
def test_extra_odometry_variance_widens_the_pose_belief(name):
    """A step whose odometry carries more variance than the model leaves the pose less
    certain, by about that much for the Gaussian estimators."""
    extra = np.array([4e-4, 1e-4, 9e-4])
    odometry = np.array([0.05, 0.0, 0.02])
    covs = []
    for variance in (None, extra):
        estimator = make(name, n_particles=2000) if name.startswith("fastslam") else make(name)
        estimator.reset(seed=3)
        estimators.step(estimator, odometry, Measurements.empty(), variance)
        covs.append(estimator.estimate().pose_cov)
    plain, wide = covs
    added = np.diag(wide - plain)
    # (dx, dy) gets the larger of the two translation variances (M is isotropic there)
    expected = np.array([extra[0], extra[0], extra[2]])
    tolerance = 0.15 if name.startswith("fastslam") else 1e-9
    assert added == pytest.approx(expected, rel=tolerance, abs=1e-12)
