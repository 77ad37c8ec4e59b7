"""FastSLAM 1.0 and 2.0 (thesis 3.2, 3.3; Montemerlo et al. 2002, 2003): a Rao-Blackwellised
particle filter, each particle a pose and one small EKF per landmark.

The two variants share the particle machinery of :class:`ParticleSlam` (the particle arrays,
log-space weights, N_eff and resampling, estimates); they differ in how a particle's pose is
drawn: FastSLAM 1.0 samples the motion model (3.25), FastSLAM 2.0 samples a proposal refined by
the current measurements (3.33-3.39). The per-particle work runs in compiled loops
(``estimators._fastslam_kernels``).
"""

from __future__ import annotations

import numba
import numpy as np

from estimators import _fastslam_kernels as kernels
from estimators import validation
from estimators.association import NEW_LANDMARK, REJECTED, REPLACED
from estimators.base import Measurements, SlamEstimate, UpdateDiagnostics
from estimators.config import AssociationConfig, LandmarkLabels, MeasurementConfig, MotionConfig
from estimators.ekf_slam import DEFAULTS as EKF_DEFAULTS
from estimators.ekf_slam import check_measurements
from estimators.registry import register
from estimators.resampling import SCHEMES

DEFAULTS = dict(
    EKF_DEFAULTS,
    n_particles=100,
    resample_threshold=0.5,
    resampling="stratified",
)


def _arguments(scope: dict) -> dict:
    """The keyword arguments of a subclass ``__init__`` from its ``locals()``."""
    return {name: value for name, value in scope.items() if name in DEFAULTS}


# from this many particles on, the kernels run on all of numba's threads
PARALLEL_PARTICLES = 2048

_NO_MOTION = (kernels.ODOMETRY, np.zeros(3), 0.0, np.zeros(6))


class ParticleSlam:
    """The particle machinery of FastSLAM, parametrised like ``ekf`` plus:

    Args:
        n_particles: M.
        resample_threshold: N_min as a fraction of M: resample when N_eff < N_min (5.5, 5.6);
            0 never resamples, 1 resamples whenever the weights are not all equal.
        resampling: ``"stratified"`` (default, as the thesis), ``"systematic"``,
            ``"multinomial"`` or ``"residual"`` (``estimators.resampling``).

    ``reset(seed=...)`` seeds the filter's own ``numpy.random.Generator``: the same seed gives
    identical results. Attributes ``poses`` (M, 3), ``landmark_means`` (M, C, 2),
    ``landmark_covariances`` (M, C, 2, 2), ``landmark_counts`` (M,), ``landmark_tally``
    (M, C, 3) and ``log_weights`` (M,) are the particle set itself (landmark i of particle k in
    use for i < landmark_counts[k]; the tally counts its accepted and rejected measurements).
    """

    def __init__(
        self,
        *,
        n_particles: int,
        resample_threshold: float,
        resampling: str,
        association: str,
        motion_model: str,
        motion_noise: float,
        turn_noise: float,
        drift_noise: float,
        heading_noise: float,
        step_length: float,
        range_noise: float,
        bearing_noise: float,
        min_range_noise: float,
        noise_reading: str,
        gate_probability: float,
        new_landmark_probability: float,
        replace_after: int,
    ) -> None:
        self.n_particles = validation.positive_int("n_particles", n_particles)
        self.resample_threshold = validation.fraction("resample_threshold", resample_threshold)
        self.resampling = validation.choice("resampling", resampling, tuple(SCHEMES))
        self._resample = SCHEMES[self.resampling]
        self.motion = MotionConfig.build(
            motion_model=motion_model,
            step_length=step_length,
            motion_noise=motion_noise,
            turn_noise=turn_noise,
            drift_noise=drift_noise,
            heading_noise=heading_noise,
            noise_reading=noise_reading,
        )
        self._motion_code = kernels.MOTION_CODES[self.motion.model]
        self.measurement = MeasurementConfig.build(
            range_noise=range_noise,
            bearing_noise=bearing_noise,
            min_range_noise=min_range_noise,
            noise_reading=noise_reading,
        )
        self.association = AssociationConfig.build(
            association=association,
            gate_probability=gate_probability,
            new_landmark_probability=new_landmark_probability,
            replace_after=replace_after,
        )
        self.reset()

    # -- state ---------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None) -> None:
        """M copies of the origin pose (the map frame) with empty maps and equal weights; seeds
        the filter's random generator."""
        m = self.n_particles
        capacity = 8
        self._rng = np.random.default_rng(seed)
        self._normals = np.empty((m, 3))
        self.poses = np.zeros((m, 3))
        self.landmark_means = np.zeros((m, capacity, 2))
        self.landmark_covariances = np.zeros((m, capacity, 2, 2))
        self.landmark_counts = np.zeros(m, dtype=np.int64)
        self.landmark_tally = np.zeros((m, capacity, 3), dtype=np.int64)
        self.log_weights = np.full(m, -np.log(m))
        self._weights = np.full(m, 1.0 / m)
        self._labels = LandmarkLabels(self.association.mode)
        self._largest = 0  # the most landmarks any particle holds
        self._last: tuple | None = None
        self._diagnostics: UpdateDiagnostics | None = UpdateDiagnostics.empty()

    def _draw_normals(self) -> np.ndarray:
        """Standard normals (M, 3) for one step's pose draws, in a reused buffer."""
        return self._rng.standard_normal(out=self._normals)

    def _reserve(self, landmarks: int) -> None:
        """Grow the landmark capacity C to hold ``landmarks`` per particle."""
        capacity = self.landmark_means.shape[1]
        if landmarks <= capacity:
            return
        while capacity < landmarks:
            capacity *= 2
        m, used = self.n_particles, self.landmark_means.shape[1]
        means = np.zeros((m, capacity, 2))
        covariances = np.zeros((m, capacity, 2, 2))
        tally = np.zeros((m, capacity, 3), dtype=np.int64)
        means[:, :used] = self.landmark_means
        covariances[:, :used] = self.landmark_covariances
        tally[:, :used] = self.landmark_tally
        self.landmark_means, self.landmark_covariances = means, covariances
        self.landmark_tally = tally

    # -- steps ---------------------------------------------------------------------------------

    def predict(self, odometry: np.ndarray) -> None:
        raise NotImplementedError

    def _measurement_update(self, measurements: Measurements, targets, outputs) -> None:
        raise NotImplementedError

    def _kernel(self, serial, parallel, *args) -> None:
        """Run a particle kernel: spread over numba's threads for large sets, where the work
        outweighs the threads' start-up (``numba.set_num_threads(1)`` keeps it serial)."""
        threads = numba.get_num_threads()
        if self.n_particles >= PARALLEL_PARTICLES and threads > 1:
            parallel(*args, threads)
        else:
            serial(*args, 0, self.n_particles)

    def update(self, measurements: Measurements) -> None:
        """Weight (and, for FastSLAM 2.0, first draw) the particles with the measurements,
        update their landmark EKFs, then resample if N_eff < N_min (5.5, 5.6)."""
        measurements = check_measurements(measurements)
        k = len(measurements)
        targets = self._labels.targets(measurements.signatures)
        self._reserve(self._largest + k)
        action = np.empty((self.n_particles, k), dtype=np.int64)
        nis = np.empty((self.n_particles, k))
        slots = np.empty((self.n_particles, k), dtype=np.int64)
        self._measurement_update(measurements, targets, (action, nis, slots))
        if k == 0:
            self._last, self._diagnostics = None, UpdateDiagnostics.empty()
            return
        if self._labels.by_signature:
            self._largest = len(self._labels.ids)  # every particle maps the same landmarks
        else:
            self._largest = int(self.landmark_counts.max())
        n_eff = kernels.normalise_weights(self.log_weights, self._weights)
        weights = self._weights  # resampling replaces, never overwrites, this array
        resampled = n_eff < self.resample_threshold * self.n_particles
        if resampled:
            self._resample_particles()
        self._last = (action, nis, weights, resampled, n_eff)
        self._diagnostics = None

    def _resample_particles(self) -> None:
        """Draw M particles with replacement in proportion to their weights (3.23); fancy
        indexing copies each chosen particle's pose and map, so that copies are independent."""
        index = self._resample(self._weights, self._rng)
        self.poses = self.poses[index]
        self.landmark_means = self.landmark_means[index]
        self.landmark_covariances = self.landmark_covariances[index]
        self.landmark_counts = self.landmark_counts[index]
        self.landmark_tally = self.landmark_tally[index]
        self.log_weights = np.full(self.n_particles, -np.log(self.n_particles))
        self._weights = np.full(self.n_particles, 1.0 / self.n_particles)

    # -- outputs -------------------------------------------------------------------------------

    @property
    def weights(self) -> np.ndarray:
        """The normalised importance weights w (M,), a copy."""
        return self._weights.copy()

    def estimate(self) -> SlamEstimate:
        """The weighted mean pose and covariance of the particles; the landmarks as the
        moment-matched mixture over the particles (``known``/``gated``), or the map of the most
        likely particle (``unknown``, where landmark labels differ between particles)."""
        self._settle()
        pose, pose_cov = kernels.weighted_pose(self.poses, self._weights)
        if self._labels.by_signature:
            n = len(self._labels.ids)
            ids = np.array(self._labels.ids, dtype=np.int64)
            landmarks, covs = kernels.landmark_mixture(
                self.landmark_means, self.landmark_covariances, n, self._weights
            )
        else:
            best = int(np.argmax(self._weights))
            n = int(self.landmark_counts[best])
            ids = np.arange(n, dtype=np.int64)
            landmarks = self.landmark_means[best, :n].copy()
            covs = self.landmark_covariances[best, :n].copy()
        return SlamEstimate(
            pose=pose,
            pose_cov=pose_cov,
            landmark_ids=ids,
            landmarks=landmarks,
            landmark_covs=covs,
            particles=self.poses.copy(),
            weights=self._weights.copy(),
        )

    def _settle(self) -> None:
        """Hook for FastSLAM 2.0's pending motion."""

    def diagnostics(self) -> UpdateDiagnostics:
        """The last update: weight-averaged NIS over the particles that updated a landmark with
        each measurement, rejection and new-landmark flags held by more than half the weight,
        whether it resampled, and N_eff before resampling."""
        if self._diagnostics is None:
            action, nis, weights, resampled, n_eff = self._last
            updated = np.isfinite(nis)
            mass = weights @ updated
            with np.errstate(invalid="ignore", divide="ignore"):
                mean_nis = np.where(
                    mass > 0, (weights @ np.where(updated, nis, 0.0)) / mass, np.nan
                )
            self._diagnostics = UpdateDiagnostics(
                nis=mean_nis,
                rejected=weights @ (action == REJECTED) > 0.5,
                new_landmark=weights @ ((action == NEW_LANDMARK) | (action == REPLACED)) > 0.5,
                resampled=bool(resampled),
                n_eff=float(n_eff),
            )
        return self._diagnostics


@register("fastslam1")
class FastSlam1(ParticleSlam):
    """FastSLAM 1.0 (thesis 3.2): each particle's pose is drawn from the motion model (3.25),
    its weight is the likelihood of the measurements (3.31, 3.32), its landmarks are updated by
    EKFs (3.28-3.30); parameters as ``ekf`` plus those of :class:`ParticleSlam`."""

    def __init__(
        self,
        *,
        n_particles: int = DEFAULTS["n_particles"],
        resample_threshold: float = DEFAULTS["resample_threshold"],
        resampling: str = DEFAULTS["resampling"],
        association: str = DEFAULTS["association"],
        motion_model: str = DEFAULTS["motion_model"],
        motion_noise: float = DEFAULTS["motion_noise"],
        turn_noise: float = DEFAULTS["turn_noise"],
        drift_noise: float = DEFAULTS["drift_noise"],
        heading_noise: float = DEFAULTS["heading_noise"],
        step_length: float = DEFAULTS["step_length"],
        range_noise: float = DEFAULTS["range_noise"],
        bearing_noise: float = DEFAULTS["bearing_noise"],
        min_range_noise: float = DEFAULTS["min_range_noise"],
        noise_reading: str = DEFAULTS["noise_reading"],
        gate_probability: float = DEFAULTS["gate_probability"],
        new_landmark_probability: float = DEFAULTS["new_landmark_probability"],
        replace_after: int = DEFAULTS["replace_after"],
    ) -> None:
        super().__init__(**_arguments(locals()))

    def predict(self, odometry: np.ndarray) -> None:
        """x^[k] ~ p(x_t | x_{t-1}^[k], u_t) (3.25) for every particle; maps unchanged
        (3.26, 3.27). odometry: (3,) (dx, dy, dtheta), ignored by ``move_forward``."""
        u = validation.odometry(odometry)
        kernels.sample_motion(
            self.poses,
            self._motion_code,
            u,
            self.motion.step_length,
            self.motion.coefficients,
            self._draw_normals(),
        )

    def _measurement_update(self, measurements, targets, outputs) -> None:
        if len(measurements) == 0:
            return
        self._kernel(
            kernels.fastslam1_update,
            kernels.fastslam1_update_parallel,
            self.poses,
            self.landmark_means,
            self.landmark_covariances,
            self.landmark_counts,
            self.landmark_tally,
            self.log_weights,
            measurements.ranges,
            measurements.bearings,
            targets,
            self.measurement.coefficients,
            self.association.code,
            self.association.gate,
            self.association.new_threshold,
            self.association.replace_after,
            *outputs,
        )


@register("fastslam2")
class FastSlam2(ParticleSlam):
    """FastSLAM 2.0 (thesis 3.3): each particle's pose is drawn from the motion model refined by
    the step's measurements (3.33-3.39), its weight uses L of (3.40, corrected); parameters as
    ``ekf`` plus those of :class:`ParticleSlam`.

    ``predict`` only records the motion: the pose is drawn in the following ``update``, where the
    measurements are known (or when the next ``predict`` or ``estimate`` comes first, from the
    motion model alone).
    """

    def __init__(
        self,
        *,
        n_particles: int = DEFAULTS["n_particles"],
        resample_threshold: float = DEFAULTS["resample_threshold"],
        resampling: str = DEFAULTS["resampling"],
        association: str = DEFAULTS["association"],
        motion_model: str = DEFAULTS["motion_model"],
        motion_noise: float = DEFAULTS["motion_noise"],
        turn_noise: float = DEFAULTS["turn_noise"],
        drift_noise: float = DEFAULTS["drift_noise"],
        heading_noise: float = DEFAULTS["heading_noise"],
        step_length: float = DEFAULTS["step_length"],
        range_noise: float = DEFAULTS["range_noise"],
        bearing_noise: float = DEFAULTS["bearing_noise"],
        min_range_noise: float = DEFAULTS["min_range_noise"],
        noise_reading: str = DEFAULTS["noise_reading"],
        gate_probability: float = DEFAULTS["gate_probability"],
        new_landmark_probability: float = DEFAULTS["new_landmark_probability"],
        replace_after: int = DEFAULTS["replace_after"],
    ) -> None:
        super().__init__(**_arguments(locals()))

    def reset(self, *, seed: int | None = None) -> None:
        super().reset(seed=seed)
        self._pending: np.ndarray | None = None

    def predict(self, odometry: np.ndarray) -> None:
        """Record the motion u_t (3,) (dx, dy, dtheta) for the next update's proposal."""
        u = validation.odometry(odometry)
        self._settle()
        self._pending = u

    def _settle(self) -> None:
        """Draw a pending motion from the motion model alone (no measurements came)."""
        if self._pending is not None:
            kernels.sample_motion(
                self.poses,
                self._motion_code,
                self._pending,
                self.motion.step_length,
                self.motion.coefficients,
                self._draw_normals(),
            )
            self._pending = None

    def _measurement_update(self, measurements, targets, outputs) -> None:
        if len(measurements) == 0:
            self._settle()
            return
        if self._pending is None:
            # right after reset: the pose is certain, the proposal is a point
            model, u, d, coefficients = _NO_MOTION
        else:
            model, u = self._motion_code, self._pending
            d, coefficients = self.motion.step_length, self.motion.coefficients
        self._pending = None
        self._kernel(
            kernels.fastslam2_update,
            kernels.fastslam2_update_parallel,
            self.poses,
            self.landmark_means,
            self.landmark_covariances,
            self.landmark_counts,
            self.landmark_tally,
            self.log_weights,
            model,
            u,
            d,
            coefficients,
            self._draw_normals(),
            measurements.ranges,
            measurements.bearings,
            targets,
            self.measurement.coefficients,
            self.association.code,
            self.association.gate,
            self.association.new_threshold,
            self.association.replace_after,
            *outputs,
        )
