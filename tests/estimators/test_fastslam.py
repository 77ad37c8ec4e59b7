"""FastSLAM 1.0 and 2.0: importance weights against their formulas (3.32, 3.40), the 2.0
proposal (3.37-3.39) sampled for real, resampling only below N_min and copying particles for
real, reproducibility under a seed."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import estimators
from estimators import _fastslam_kernels as kernels
from estimators import models
from estimators.association import GATED, NEW_LANDMARK, REJECTED, REPLACED, UNKNOWN, UPDATE
from estimators.config import MapParameters
from estimators.fastslam import N_EFF_ROUNDING
from tests.estimators.estimator_stream import run, simulate

MEASUREMENT = models.measurement_coefficients(0.1, 0.05, 0.01, "std")
ODOMETRY = models.odometry_coefficients(0.1, 0.1, 0.1, "std")
LANDMARK = np.array([1.2, 0.4])
LANDMARK_COV = np.array([[0.02, 0.005], [0.005, 0.01]])


def with_one_landmark(name: str, poses: np.ndarray, **params):
    """A filter whose particles sit at ``poses`` (M, 3), all holding landmark 0 at LANDMARK."""
    m = poses.shape[0]
    params = {"resample_threshold": 0.0, **params}
    slam = estimators.make(
        name, n_particles=m, association="known", range_noise=0.1, bearing_noise=0.05, **params
    )
    slam.reset(seed=5)
    slam._labels.targets(np.array([0]))
    slam.poses[:] = poses
    slam.landmark_means[:, 0] = LANDMARK
    slam.landmark_covariances[:, 0] = LANDMARK_COV
    slam.landmark_counts[:] = 1
    return slam


def gaussian(nu: np.ndarray, L: np.ndarray) -> float:
    return float(
        np.exp(-0.5 * nu @ np.linalg.solve(L, nu)) / (2 * np.pi * np.sqrt(np.linalg.det(L)))
    )


def measure(pose, noise=(0.05, -0.02)):
    z = models.measurement(pose, LANDMARK) + np.array(noise)
    return estimators.Measurements(z[:1], z[1:], np.array([0]))


def test_fastslam1_weights_are_measurement_likelihoods():
    """w^[k] proportional to N(z; h(x^[k], mu), H_m Sigma H_m^T + Q) (3.31, 3.32)."""
    poses = np.random.default_rng(0).normal([0.0, 0.0, 0.1], [0.1, 0.1, 0.05], (40, 3))
    slam = with_one_landmark("fastslam1", poses)
    z = measure(np.array([0.0, 0.0, 0.1]))
    expected = []
    for pose in poses:
        z_hat = models.measurement(pose, LANDMARK)
        _, H_m = models.measurement_jacobians(pose, LANDMARK)
        L = H_m @ LANDMARK_COV @ H_m.T + models.measurement_noise(z_hat[0], MEASUREMENT)
        nu = np.array([z.ranges[0], z.bearings[0]]) - z_hat
        nu[1] = models.wrap_angles(nu[1])
        expected.append(gaussian(nu, L))
    slam.update(z)
    assert slam.weights == pytest.approx(np.array(expected) / np.sum(expected), rel=1e-9)
    assert slam.diagnostics().n_eff == pytest.approx(1 / np.sum(slam.weights**2))


def test_fastslam2_weights_use_the_proposal_covariance():
    """w^[k] proportional to N(z; h(g(x^[k], u), mu), H_x R H_x^T + H_m Sigma H_m^T + Q)
    (3.40, corrected)."""
    poses = np.random.default_rng(1).normal([0.0, 0.0, 0.1], [0.1, 0.1, 0.05], (40, 3))
    slam = with_one_landmark("fastslam2", poses)
    u = np.array([0.05, 0.01, 0.1])
    z = measure(models.odometry_motion(np.array([0.0, 0.0, 0.1]), u))
    expected = []
    for pose in poses:
        prior = models.odometry_motion(pose, u)
        _, V = models.odometry_jacobians(pose, u)
        R = V @ models.odometry_noise(u, ODOMETRY) @ V.T
        z_hat = models.measurement(prior, LANDMARK)
        H_x, H_m = models.measurement_jacobians(prior, LANDMARK)
        Q = models.measurement_noise(z_hat[0], MEASUREMENT)
        L = H_x @ R @ H_x.T + H_m @ LANDMARK_COV @ H_m.T + Q
        nu = np.array([z.ranges[0], z.bearings[0]]) - z_hat
        nu[1] = models.wrap_angles(nu[1])
        expected.append(gaussian(nu, L))
    slam.predict(u)
    slam.update(z)
    assert slam.weights == pytest.approx(np.array(expected) / np.sum(expected), rel=1e-9)


def test_fastslam2_samples_its_proposal():
    """From one prior pose, the drawn poses have the mean and covariance of (3.37, 3.38)
    (information form, computed here independently), narrower than the motion prior."""
    m = 20000
    slam = with_one_landmark("fastslam2", np.zeros((m, 3)), motion_noise=0.3, turn_noise=0.3)
    u = np.array([0.1, 0.0, 0.2])
    prior = models.odometry_motion(np.zeros(3), u)
    z = measure(prior, noise=(0.1, 0.05))
    _, V = models.odometry_jacobians(np.zeros(3), u)
    R = V @ models.odometry_noise(u, models.odometry_coefficients(0.3, 0.3, 0.1, "std")) @ V.T
    z_hat = models.measurement(prior, LANDMARK)
    H_x, H_m = models.measurement_jacobians(prior, LANDMARK)
    Q = H_m @ LANDMARK_COV @ H_m.T + models.measurement_noise(z_hat[0], MEASUREMENT)  # (3.36)
    Sigma_x = np.linalg.inv(H_x.T @ np.linalg.inv(Q) @ H_x + np.linalg.inv(R))  # (3.37)
    nu = np.array([z.ranges[0], z.bearings[0]]) - z_hat
    mu_x = prior + Sigma_x @ H_x.T @ np.linalg.solve(Q, nu)  # (3.38)
    slam.predict(u)
    slam.update(z)
    samples = slam.poses
    standard_error = np.sqrt(np.diag(Sigma_x) / m)
    assert np.all(np.abs(samples.mean(axis=0) - mu_x) < 5 * standard_error)
    diagonal = np.diag(Sigma_x)
    covariance_error = np.sqrt((np.outer(diagonal, diagonal) + Sigma_x**2) / m)
    assert np.all(np.abs(np.cov(samples.T) - Sigma_x) < 5 * covariance_error)
    assert np.trace(Sigma_x) < 0.8 * np.trace(R)
    # the weights are all equal: every particle had the same prior
    assert np.ptp(slam.weights) < 1e-12


def proposal(pose: np.ndarray, u: np.ndarray, z: estimators.Measurements):
    """(mu_x (3,), Sigma_x (3, 3)) of FastSLAM 2.0's proposal from ``pose`` after the motion u
    and the one measurement z of LANDMARK, in the information form (3.37, 3.38)."""
    prior = models.odometry_motion(pose, u)
    _, V = models.odometry_jacobians(pose, u)
    R = V @ models.odometry_noise(u, ODOMETRY) @ V.T
    z_hat = models.measurement(prior, LANDMARK)
    H_x, H_m = models.measurement_jacobians(prior, LANDMARK)
    Q = H_m @ LANDMARK_COV @ H_m.T + models.measurement_noise(z_hat[0], MEASUREMENT)  # (3.36)
    Sigma_x = np.linalg.inv(H_x.T @ np.linalg.inv(Q) @ H_x + np.linalg.inv(R))
    nu = np.array([z.ranges[0], z.bearings[0]]) - z_hat
    nu[1] = models.wrap_angles(nu[1])
    return prior + Sigma_x @ H_x.T @ np.linalg.solve(Q, nu), Sigma_x


def test_fastslam2_reports_the_mixture_of_its_proposals():
    """pose = sum_k w_k mu_x^[k], pose_cov = sum_k w_k (Sigma_x^[k] + e_k e_k^T) with
    e_k = mu_x^[k] - pose, over the proposals (not the drawn poses)."""
    poses = np.random.default_rng(2).normal([0.0, 0.0, 0.1], [0.05, 0.05, 0.03], (40, 3))
    slam = with_one_landmark("fastslam2", poses)
    u = np.array([0.05, 0.01, 0.1])
    z = measure(models.odometry_motion(np.array([0.0, 0.0, 0.1]), u))
    slam.predict(u)
    slam.update(z)
    proposals = [proposal(pose, u, z) for pose in poses]
    w = slam.weights
    mean = sum(wk * mu for wk, (mu, _) in zip(w, proposals, strict=True))
    cov = sum(
        wk * (Sigma + np.outer(mu - mean, mu - mean))
        for wk, (mu, Sigma) in zip(w, proposals, strict=True)
    )
    estimate = slam.estimate()
    assert estimate.pose == pytest.approx(mean, abs=1e-12)
    assert estimate.pose_cov == pytest.approx(cov, rel=1e-8, abs=1e-15)
    drawn = kernels.weighted_pose(slam.poses, w)[1]
    assert not np.allclose(drawn, cov, rtol=1e-3)  # the drawn samples' spread is another thing


def test_fastslam2_copies_draw_their_own_poses_and_keep_their_proposals_covariance():
    """Resampling comes before the draw: the copies of one particle draw distinct poses from
    its proposal, and the pose covariance stays that proposal's instead of collapsing."""
    poses = np.zeros((8, 3))
    poses[3] = (0.0, 0.0, 0.1)  # the one pose the measurement agrees with
    poses[np.arange(8) != 3] = (0.6, -0.5, -0.6)
    slam = with_one_landmark("fastslam2", poses, resample_threshold=1.0)
    u = np.array([0.05, 0.01, 0.1])
    z = measure(models.odometry_motion(poses[3], u), noise=(0.0, 0.0))
    slam.predict(u)
    slam.update(z)
    assert slam.diagnostics().resampled and slam.diagnostics().n_eff < 1.01
    assert len({tuple(pose) for pose in slam.poses}) == 8  # eight copies, eight draws
    mu_x, Sigma_x = proposal(poses[3], u, z)
    estimate = slam.estimate()
    assert estimate.pose == pytest.approx(mu_x, abs=1e-12)
    assert estimate.pose_cov == pytest.approx(Sigma_x, rel=1e-8, abs=1e-15)
    assert np.all(np.linalg.eigvalsh(estimate.pose_cov) > 0)


def test_fastslam1_reports_its_drawn_poses_weighted():
    poses = np.random.default_rng(3).normal([0.0, 0.0, 0.1], [0.05, 0.05, 0.03], (30, 3))
    slam = with_one_landmark("fastslam1", poses)
    slam.predict(np.array([0.05, 0.01, 0.1]))
    slam.update(measure(np.array([0.05, 0.0, 0.2])))
    mean, cov = kernels.weighted_pose(slam.poses, slam.weights)
    estimate = slam.estimate()
    assert np.array_equal(estimate.pose, mean) and np.array_equal(estimate.pose_cov, cov)


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
def test_resampled_particles_are_independent_copies(name):
    slam = estimators.make(name, n_particles=6, resample_threshold=1.0, association="known")
    slam.reset(seed=3)
    slam.update(estimators.Measurements([1.0, 2.0], [0.3, -0.4], [0, 1]))
    # concentrate all weight on particle 2, then resample: six copies of it
    slam.log_weights[:] = -1e3
    slam.log_weights[2] = 0.0
    slam._weights[:] = 0.0
    slam._weights[2] = 1.0
    slam._resample_particles()
    assert np.all(slam.landmark_means == slam.landmark_means[2])
    before = slam.landmark_means.copy()
    slam.landmark_means[1, 0] += 1.0
    slam.landmark_covariances[1, 0] *= 2.0
    slam.poses[1] += 1.0
    others = [k for k in range(6) if k != 1]
    assert np.array_equal(slam.landmark_means[others], before[others])
    assert np.all(slam.landmark_covariances[others, 0] == slam.landmark_covariances[0, 0])
    # and the filter keeps them apart: new poses and updates give each copy its own map
    slam.predict(np.array([0.1, 0.0, 0.1]))
    slam.update(estimators.Measurements([0.95, 2.0], [0.35, -0.45], [0, 1]))
    means = slam.landmark_means[:, :2].reshape(6, -1)
    assert len({tuple(row) for row in np.round(means, 12)}) > 1


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
def test_resampling_happens_only_below_the_threshold(name):
    stream = simulate(80, seed=2)
    for threshold, expect_any in [(0.0, False), (1.0, True)]:
        slam = estimators.make(name, n_particles=30, resample_threshold=threshold)
        slam.reset(seed=0)
        resampled = []
        for t, measurements in enumerate(stream.measurements):
            if t:
                slam.predict(stream.odometry[t])
            slam.update(measurements)
            d = slam.diagnostics()
            if len(measurements):
                assert d.n_eff is not None and 1.0 <= d.n_eff <= 30.0 + 1e-9
                assert d.resampled == (d.n_eff < threshold * 30 * (1 - N_EFF_ROUNDING))
                resampled.append(d.resampled)
        assert any(resampled) == expect_any


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
@pytest.mark.parametrize("m", [5, 6, 10, 100])
def test_threshold_one_leaves_equal_weights_alone(name, m):
    """The first sight of landmarks weighs every particle alike; N_eff = M up to rounding,
    which for these M falls a few ulps short of M."""
    slam = estimators.make(name, n_particles=m, resample_threshold=1.0, association="known")
    slam.reset(seed=0)
    slam.update(estimators.Measurements([1.0, 2.0], [0.3, -0.4], [0, 1]))
    assert np.ptp(slam.weights) == 0.0
    assert not slam.diagnostics().resampled


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
def test_same_seed_same_result_other_seed_differs(name):
    stream = simulate(100, seed=4)
    slam = estimators.make(name, n_particles=20)
    first = run(slam, stream, seed=9)
    again = run(slam, stream, seed=9)
    other = run(slam, stream, seed=10)
    assert np.array_equal(first.poses, again.poses)
    assert np.array_equal(first.final.particles, again.final.particles)
    assert not np.array_equal(first.poses, other.poses)


def test_fastslam2_predict_twice_draws_the_first_motion():
    slam = estimators.make("fastslam2", n_particles=50)
    slam.reset(seed=1)
    slam.predict(np.array([0.1, 0.0, 0.0]))
    slam.predict(np.array([0.1, 0.0, 0.0]))
    estimate = slam.estimate()
    assert estimate.pose[0] == pytest.approx(0.2, abs=0.05)
    assert np.ptp(estimate.particles[:, 0]) > 0


def test_association_config_validates_thresholds():
    config = MapParameters(
        association="gated", gate_probability=0.99, new_landmark_probability=0.999
    ).association_config
    assert config.gate == pytest.approx(9.2103, abs=1e-3)
    assert config.new_threshold == pytest.approx(13.8155, abs=1e-3)
    with pytest.raises(estimators.ParameterError, match="new_landmark_probability"):
        MapParameters(association="unknown", gate_probability=0.99, new_landmark_probability=0.9)
    with pytest.raises(estimators.ParameterError, match="replace_after"):
        MapParameters(association="gated", replace_after=-1)


@pytest.mark.parametrize("mode", [GATED, UNKNOWN])
def test_maximum_likelihood_association_chooses_among_the_landmarks_inside_the_gate(mode):
    """An unidentified measurement (and every one under ``unknown``) goes to the most likely
    landmark among those inside the gate, as in EKF-SLAM: here a precise landmark is the most
    likely overall but outside the gate, and a vague one holds the measurement well inside it."""
    config = MapParameters(association="unknown").association_config
    mu = np.array([[[1.0, 0.0], [1.0, 0.3]]])
    Sigma = np.array([[np.eye(2) * 1e-8, np.eye(2) * 50.0]])
    pose, z = (0.0, 0.0, 0.0), (1.0, 0.173)  # d^2 about 12 to the precise landmark
    belief = kernels.PoseGaussian(*pose, kernels.ZERO_COVARIANCE)
    innovations = [kernels._innovation(mu, Sigma, 0, i, belief, *z, MEASUREMENT) for i in range(2)]
    d2 = [innovation.d2 for innovation in innovations]
    log_likelihood = [-0.5 * innovation.d2 - 0.5 * innovation.log_det for innovation in innovations]
    assert d2[0] > config.gate > d2[1] and log_likelihood[0] > log_likelihood[1]
    decision, slot = kernels._resolve_target(
        mu, Sigma, 0, 2, 0, -1, belief, *z, MEASUREMENT, config.rule._replace(mode=mode)
    )
    assert (decision, slot) == (UPDATE, 1)


def drive_on_threads(name: str, threads: int, stream, monkeypatch, **params):
    """A run with the large-set code paths (particle chunks of 16 on ``threads`` threads) on a
    small set; returns (the run, the final particle set)."""
    import numba

    from estimators import fastslam

    monkeypatch.setattr(fastslam, "PARALLEL_PARTICLES", 16)
    monkeypatch.setattr(kernels, "CHUNK", 16)
    previous = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        slam = estimators.make(name, n_particles=64, **params)
        result = run(slam, stream, seed=3)
    finally:
        numba.set_num_threads(previous)
        monkeypatch.undo()
    return result, (slam.poses, slam.landmark_means, slam.landmark_covariances, slam.weights)


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
@pytest.mark.parametrize("association", ["gated", "unknown"])
def test_parallel_kernels_give_the_same_bits_on_any_number_of_threads(
    name, association, monkeypatch
):
    """Large particle sets run in chunks on numba's threads. The particles are independent and
    draw from streams of their own, so the particle set is bit-identical to the serial loop's;
    the chunked sums of the estimate (landmark mixture) are bit-identical on 1 and 2
    threads."""
    stream = simulate(60, seed=8)
    slam = estimators.make(name, n_particles=64, association=association)
    serial = run(slam, stream, seed=3)
    serial_set = (slam.poses, slam.landmark_means, slam.landmark_covariances, slam.weights)
    one, one_set = drive_on_threads(name, 1, stream, monkeypatch, association=association)
    two, two_set = drive_on_threads(name, 2, stream, monkeypatch, association=association)
    for serial_array, one_array, two_array in zip(serial_set, one_set, two_set, strict=True):
        assert np.array_equal(serial_array, two_array)
        assert np.array_equal(one_array, two_array)
    assert np.array_equal(one.poses, two.poses)
    assert np.array_equal(one.final.landmarks, two.final.landmarks)
    assert np.array_equal(one.final.landmark_covs, two.final.landmark_covs)
    np.testing.assert_allclose(serial.final.landmarks, two.final.landmarks, rtol=1e-12)


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
@pytest.mark.parametrize("association", ["gated", "unknown"])
def test_diagnostics_are_the_weighted_particle_decisions(name, association):
    """diagnostics() against its definition in numpy, from the update's per-particle outputs:
    the weight-averaged NIS of the particles that updated, and the flags held by more than
    half the weight."""
    stream = simulate(120, seed=6, misidentification_rate=0.1)
    slam = estimators.make(name, n_particles=50, association=association)
    slam.reset(seed=2)
    checked = 0
    for t, measurements in enumerate(stream.measurements):
        if t:
            slam.predict(stream.odometry[t])
        slam.update(measurements)
        d = slam.diagnostics()
        if not len(measurements):
            assert d.nis.shape == (0,) and d.n_eff is None
            continue
        action, nis, weights, resampled, n_eff = slam._last
        updated = np.isfinite(nis)
        mass = weights @ updated
        with np.errstate(invalid="ignore", divide="ignore"):
            expected = np.where(mass > 0, (weights @ np.where(updated, nis, 0.0)) / mass, np.nan)
        np.testing.assert_allclose(d.nis, expected, rtol=1e-12)
        assert np.array_equal(d.rejected, weights @ (action == REJECTED) > 0.5)
        new = (action == NEW_LANDMARK) | (action == REPLACED)
        assert np.array_equal(d.new_landmark, weights @ new > 0.5)
        assert (d.resampled, d.n_eff) == (resampled, n_eff)
        assert slam.diagnostics() is d  # computed once per update
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
def test_estimate_keeps_its_map_until_an_update_changes_it(name):
    """Between updates with measurements the landmarks and weights stand still, so estimate()
    reuses its map; what it returns are copies."""
    stream = simulate(60, seed=1)
    slam = estimators.make(name, n_particles=40)
    slam.reset(seed=4)
    for t, measurements in enumerate(stream.measurements):
        if t:
            slam.predict(stream.odometry[t])
        slam.update(measurements)
        estimate = slam.estimate()
        n = len(estimate.landmark_ids)
        means, covs = kernels.landmark_mixture(
            slam.landmark_means, slam.landmark_covariances, n, slam.weights
        )
        assert np.array_equal(estimate.landmarks, means)
        assert np.array_equal(estimate.landmark_covs, covs)
        estimate.landmarks[:] = np.nan
        estimate.landmark_covs[:] = np.nan
        assert np.array_equal(slam.estimate().landmarks, means)


def test_the_estimators_share_one_parameter_list():
    """Each parameter is declared once (estimators.config): fastslam1 and fastslam2 take ekf's
    map parameters plus the particle set's, ekf its linearisation too, dead reckoning the
    motion model's, all with the same defaults."""
    motion = estimators.parameters("dead_reckoning")
    ekf = estimators.parameters("ekf")
    particles = estimators.parameters("fastslam1")
    mapping = {name: value for name, value in ekf.items() if name != "jacobians"}
    assert set(ekf) - set(mapping) == {"jacobians"}
    assert motion.items() <= mapping.items() <= particles.items()
    assert set(particles) - set(mapping) == {"n_particles", "resample_threshold", "resampling"}
    assert estimators.parameters("fastslam2") == particles
    slam = estimators.make("fastslam2", n_particles=7, range_noise=0.2, motion_model="odometry")
    assert (slam.n_particles, slam.range_noise) == (7, 0.2)
    assert "n_particles=7" in repr(slam)


@pytest.mark.parametrize(("chosen", "expected"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_openmp_threads_wait_passively_unless_the_user_chose_otherwise(chosen, expected):
    """Spinning OpenMP threads took the busy cores' time from the threads still working (a
    parallel update ran many times slower than on one thread); importing the estimators makes
    them wait passively, before numba starts them, but keeps a policy the user set."""
    environment = {key: value for key, value in os.environ.items() if key != "OMP_WAIT_POLICY"}
    if chosen is not None:
        environment["OMP_WAIT_POLICY"] = chosen
    script = "import os, estimators; print(os.environ['OMP_WAIT_POLICY'])"
    result = subprocess.run(
        [sys.executable, "-c", script], env=environment, capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == expected


def rigid(points: np.ndarray, displacement: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """points (n, 2) rotated by displacement[2] about centre, then moved by displacement[:2]."""
    c, s = np.cos(displacement[2]), np.sin(displacement[2])
    return (points - centre) @ np.array([[c, s], [-s, c]]) + centre + displacement[:2]


def test_map_placement_recovers_the_particles_rigid_displacements():
    """Particle maps that are rigid displacements of one map: the kernel's covariance is the
    weighted covariance of those displacements, about the mixture map's centroid."""
    rng = np.random.default_rng(4)
    base = rng.uniform(-2.0, 2.0, (5, 2))
    displacements = rng.normal(0.0, [0.03, 0.02, 0.01], (50, 3))
    displacements -= displacements.mean(0)  # the mixture map is then the base map
    w = np.full(50, 1.0 / 50)
    centre = base.mean(0)
    mu = np.stack([rigid(base, d, centre) for d in displacements])
    means, _ = kernels.landmark_mixture(mu, np.zeros((50, 5, 2, 2)), 5, w)
    centroid, cov = kernels.map_placement(mu, 5, w, means)
    expected = np.cov(displacements.T, bias=True)
    assert centroid == pytest.approx(centre, abs=1e-4)
    assert cov == pytest.approx(expected, rel=0.02, abs=1e-8)


def placed_slam(name: str, displacements: np.ndarray, base: np.ndarray):
    """A filter whose particles hold ``base`` (n, 2) each moved rigidly by its row of
    ``displacements`` (M, 3), never resampling, after one update that saw landmark 0."""
    slam = estimators.make(
        name, n_particles=len(displacements), association="known", resample_threshold=0.0,
        range_noise=0.1, bearing_noise=0.05,
    )  # fmt: skip
    slam.reset(seed=5)
    n = len(base)
    slam._labels.targets(np.arange(n))
    slam.landmark_means[:, :n] = [rigid(base, d, base.mean(0)) for d in displacements]
    slam.landmark_covariances[:, :n] = LANDMARK_COV
    slam.landmark_counts[:] = n
    slam.update(estimators.Measurements(np.array([1.3]), np.array([0.3]), np.array([0])))
    return slam


def collapse(slam) -> None:
    """Every particle takes particle 0's map (path degeneracy), then one more update."""
    slam.landmark_means[:] = slam.landmark_means[0]
    slam.update(estimators.Measurements(np.array([1.3]), np.array([0.3]), np.array([0])))


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
def test_a_placement_the_particles_no_longer_show_stays_in_the_pose_covariance(name):
    """Once the particles' maps agree (path degeneracy), the spread of the map's placement
    they showed before, less COVER_STANDARD_ERRORS standard errors of its estimate from N_eff
    samples, is still carried to the pose: pose_cov = the particles' own + J (A - P_now) J^T."""
    rng = np.random.default_rng(6)
    displacements = rng.normal(0.0, [0.05, 0.05, 0.02], (40, 3))
    slam = placed_slam(name, displacements, np.array([[1.2, 0.4], [0.3, 1.5]]))
    shown = slam._placement.copy()
    n_eff = 1.0 / np.sum(slam.weights**2)
    assert np.trace(shown[:2, :2]) > 1e-3
    collapse(slam)
    means = slam.estimate().landmarks
    centroid, now = kernels.map_placement(slam.landmark_means, 2, slam.weights, means)
    assert np.trace(now[:2, :2]) < 1e-3 * np.trace(shown[:2, :2])
    pose, own = slam._pose_estimate()
    J = np.eye(3)
    J[0, 2], J[1, 2] = -(pose[1] - centroid[1]), pose[0] - centroid[0]
    kept = shown * (1.0 - kernels.COVER_STANDARD_ERRORS * np.sqrt(2.0 / n_eff))
    assert slam.estimate().pose_cov == pytest.approx(own + J @ (kept - now) @ J.T, rel=1e-6)


@pytest.mark.parametrize("name", ["fastslam1", "fastslam2"])
def test_a_one_landmark_map_has_no_placement_to_keep(name):
    """A map of one landmark has no rotation to fit: its spread is that landmark's, which later
    measurements refine, so none of it is kept once the particles agree."""
    rng = np.random.default_rng(6)
    slam = placed_slam(name, rng.normal(0.0, [0.05, 0.05, 0.0], (40, 3)), np.array([[1.2, 0.4]]))
    assert np.trace(slam._placement[:2, :2]) > 1e-4
    collapse(slam)
    assert slam.estimate().pose_cov == pytest.approx(slam._pose_estimate()[1], rel=1e-12)


def test_the_cover_leaves_out_the_monte_carlo_noise_of_what_it_was_shown():
    """place_map keeps each shown placement covariance P less z standard errors,
    (1 - z sqrt(2 / N_eff)) P, and never shrinks what it keeps."""
    rng = np.random.default_rng(4)
    base = rng.uniform(-2.0, 2.0, (4, 2))
    mu = np.stack([rigid(base, d, base.mean(0)) for d in rng.normal(0.0, 0.02, (25, 3))])
    w = rng.uniform(0.5, 1.5, 25)
    w /= w.sum()
    means, _ = kernels.landmark_mixture(mu, np.zeros((25, 4, 2, 2)), 4, w)
    _c, shown, kept, hidden = kernels.place_map(mu, 4, w, means, np.zeros((3, 3)))
    factor = 1.0 - kernels.COVER_STANDARD_ERRORS * np.sqrt(2.0 * np.sum(w**2))
    assert kept == pytest.approx(factor * shown, rel=1e-9)
    assert hidden == pytest.approx(np.zeros((3, 3)), abs=1e-15)
    larger = 4.0 * shown
    _c, _p, again, hidden = kernels.place_map(mu, 4, w, means, larger)
    assert again == pytest.approx(larger, rel=1e-12)
    assert hidden == pytest.approx(larger - shown, rel=1e-9)
