"""FastSLAM 1.0 and 2.0 (thesis 3.2, 3.3; Montemerlo et al. 2002, 2003): a Rao-Blackwellised
particle filter, each particle a pose and one small EKF per landmark.

The two variants share the particle machinery of :class:`ParticleSlam` (the particle arrays,
log-space weights, N_eff and resampling, estimates); they differ in how a particle's pose is
drawn: FastSLAM 1.0 samples the motion model (3.25), FastSLAM 2.0 samples a proposal refined by
the current measurements (3.33-3.39). The per-particle work runs in compiled loops
(``estimators._fastslam_kernels``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from estimators import _fastslam_kernels as kernels
from estimators import validation
from estimators.association import Observations, Outcomes
from estimators.base import Measurements, SlamEstimate, UpdateDiagnostics
from estimators.config import (
    INITIAL_LANDMARK_CAPACITY,
    LandmarkLabels,
    ParticleParameters,
    expected_capacity,
    integer_parameter,
)
from estimators.registry import register
from estimators.resampling import SCHEMES

# from this many particles on, the kernels run on all of numba's threads
PARALLEL_PARTICLES = 2048

# numba's OpenMP threading layer lets a thread that finished its part of a parallel loop spin
# (busy-wait) for the next one; on cores busy with other work the spinning threads take the
# time of the ones still working, and an update on 2 threads ran 4 to 40 times slower than on
# one. Waiting passively (asleep until the next loop) keeps the parallel path at about the
# one-thread time or better on busy cores. OpenMP reads the setting when numba starts its
# threads (the first parallel kernel), so it is made on import, unless the user chose one.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# N_eff of equal weights, computed in floating point, falls short of M by a few ulps for many
# M; resample_threshold = 1 must still leave equal weights alone
N_EFF_ROUNDING = 1e-9

# bytes of one particle per landmark slot (mean 2, covariance 4 float64, tally 3 int64) and
# of its pose, count, weights and proposal (mean 3, covariance 6); its peak is about twice the
# set (resampling copies it)
_SLOT_BYTES = (2 + 4 + 3) * 8
_PARTICLE_BYTES = (3 + 1 + 2 + 3 + 6) * 8
_PEAK_FACTOR = 2

# FastSLAM 2.0's proposal right after reset, where the pose is certain: a point
_AT_REST = kernels.MotionModel(kernels.ODOMETRY, 0.0, np.zeros(8))
_NO_ODOMETRY = np.zeros(3)
_NO_MEASUREMENT = UpdateDiagnostics.empty()


class ParticleSlam(ParticleParameters):
    """The particle machinery of FastSLAM; keyword parameters those of
    :class:`~estimators.config.ParticleParameters` (``ekf``'s plus the particle set).

    ``reset(seed=...)`` seeds the filter's own ``numpy.random.Generator``: the same seed gives
    identical results, on any number of threads. The particle set itself is held as one
    ``_fastslam_kernels.ParticleSet``, read through the attributes ``poses`` (M, 3),
    ``landmark_means`` (M, C, 2), ``landmark_covariances`` (M, C, 2, 2), ``landmark_counts``
    (M,), ``landmark_tally`` (M, C, 3) and ``log_weights`` (M,) (landmark i of particle k in
    use for i < landmark_counts[k]; the tally counts its accepted and rejected measurements);
    ``estimate`` keeps the map it computes until the next ``update`` with measurements, so the
    set is changed through ``update`` only.
    """

    def __post_init__(self) -> None:
        super().__post_init__()
        self._resample = SCHEMES[self.resampling]
        motion = self.motion_config
        self._motion = kernels.MotionModel(
            kernels.MOTION_CODES[motion.model], motion.step_length, motion.coefficients
        )
        self._association = self.association_config.rule
        self.reset()

    @classmethod
    def memory_estimate(cls, params: Mapping[str, Any], landmarks: int) -> int | None:
        """Peak bytes of the particle set with ``params`` on data with ``landmarks``
        landmarks, before anything is allocated: M x (C slots x 72 + 120) bytes, twice (the
        set and its resampled copy); None where ``n_particles`` is no integer >= 1 (the
        constructor refuses it)."""
        m = integer_parameter(params, "n_particles", cls.n_particles)
        if m is None:
            return None
        return _PEAK_FACTOR * m * (expected_capacity(landmarks) * _SLOT_BYTES + _PARTICLE_BYTES)

    # -- state ---------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None) -> None:
        """M copies of the origin pose (the map frame) with empty maps and equal weights; seeds
        the filter's random generator."""
        m = self.n_particles
        capacity = INITIAL_LANDMARK_CAPACITY
        self._rng = np.random.default_rng(seed)
        self._particles = kernels.ParticleSet(
            poses=np.zeros((m, 3)),
            mu=np.zeros((m, capacity, 2)),
            Sigma=np.zeros((m, capacity, 2, 2)),
            n_landmarks=np.zeros(m, dtype=np.int64),
            tally=np.zeros((m, capacity, 3), dtype=np.int64),
            log_w=np.full(m, -np.log(m)),
            proposal_mu=np.zeros((m, 3)),
            proposal_Sigma=np.zeros((m, 6)),
        )
        self._weights = np.full(m, 1.0 / m)
        self._labels = LandmarkLabels(self.association_config.mode)
        self._largest = 0  # the most landmarks any particle holds
        self._last: tuple | None = None
        self._diagnostics: UpdateDiagnostics | None = _NO_MEASUREMENT
        self._map: tuple | None = None  # estimate's landmarks, until the next update
        self._pose: tuple | None = None  # estimate's pose and covariance, until the next step
        # the map's placement in the frame of the first pose (``_place_map``): the particles'
        # covariance of it now, the largest they have shown, the difference of the two and the
        # map's centroid
        self._placement = np.zeros((3, 3))
        self._anchor = np.zeros((3, 3))
        self._forgotten = np.zeros((3, 3))
        self._centroid = np.zeros(2)

    @property
    def poses(self) -> np.ndarray:
        """x^[k] (M, 3) of every particle."""
        return self._particles.poses

    @property
    def landmark_means(self) -> np.ndarray:
        """mu_i^[k] (M, C, 2)."""
        return self._particles.mu

    @property
    def landmark_covariances(self) -> np.ndarray:
        """Sigma_i^[k] (M, C, 2, 2)."""
        return self._particles.Sigma

    @property
    def landmark_counts(self) -> np.ndarray:
        """(M,) int64 landmarks in use per particle."""
        return self._particles.n_landmarks

    @property
    def landmark_tally(self) -> np.ndarray:
        """(M, C, 3) int64 per landmark: measurements accepted, rejected by the gate, and
        rejected since the last acceptance."""
        return self._particles.tally

    @property
    def log_weights(self) -> np.ndarray:
        """log w (M,), normalised so that sum(exp) = 1."""
        return self._particles.log_w

    def _random_key(self) -> np.uint64:
        """The key of one step's random streams (``estimators._random``): one 64-bit word of
        the filter's generator (``integers`` would cost eight times as long)."""
        return np.uint64(self._rng.bit_generator.random_raw())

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
        self._particles = self._particles._replace(mu=means, Sigma=covariances, tally=tally)

    # -- steps ---------------------------------------------------------------------------------

    def predict(self, odometry: np.ndarray) -> None:
        raise NotImplementedError

    def _measurement_update(
        self, observations: Observations, outcomes: Outcomes, n_min: float
    ) -> float:
        """The compiled update of every particle with k > 0 measurements, writing ``outcomes``
        (M, k) and the normalised weights; returns N_eff. Where N_eff < ``n_min`` the set is
        resampled next (then :meth:`_after_resampling`)."""
        raise NotImplementedError

    def _kernel(self, kernel, parallel, *args):
        """``kernel(*args)``, or its twin ``parallel(*args, chunks)`` on numba's threads for
        large sets, where the work outweighs the threads' start-up
        (``numba.set_num_threads(1)`` keeps it serial)."""
        if self.n_particles >= PARALLEL_PARTICLES and numba.get_num_threads() > 1:
            return parallel(*args, kernels.chunks(self.n_particles))
        return kernel(*args)

    def _step_motion(self, extra_variance: np.ndarray | None) -> kernels.MotionModel:
        """The motion model of one step whose odometry carries ``extra_variance`` (3,) beyond
        the model (``MotionConfig.for_step``), or the model itself."""
        if extra_variance is None:
            return self._motion
        return self._motion._replace(coefficients=self.motion_config.for_step(extra_variance))

    def _sample_motion(self, u: np.ndarray, motion: kernels.MotionModel) -> None:
        """x^[k] ~ p(x_t | x_{t-1}^[k], u_t) (3.25) for every particle; maps unchanged
        (3.26, 3.27)."""
        self._pose = None
        self._kernel(
            kernels.sample_motion,
            kernels.sample_motion_parallel,
            self.poses,
            self._particles.proposal_mu,
            self._particles.proposal_Sigma,
            motion,
            u,
            self._random_key(),
        )

    def update(self, measurements: Measurements) -> None:
        """Weight (and, for FastSLAM 2.0, propose) the particles with the measurements,
        resample if N_eff < N_min (5.5, 5.6), and update their landmark EKFs (FastSLAM 2.0:
        after drawing the poses, which follows the resampling)."""
        measurements = validation.measurements(measurements)
        k = len(measurements)
        if k == 0:
            self._settle()
            self._last, self._diagnostics = None, _NO_MEASUREMENT
            return
        targets = self._labels.targets(measurements.signatures)
        self._reserve(self._largest + k)
        outcomes = Outcomes.empty((self.n_particles, k))
        observations = Observations(measurements.ranges, measurements.bearings, targets)
        n_min = self.resample_threshold * self.n_particles * (1.0 - N_EFF_ROUNDING)
        n_eff = self._measurement_update(observations, outcomes, n_min)
        weights = self._weights  # resampling replaces, never overwrites, this array
        resampled = n_eff < n_min
        if resampled:
            self._after_resampling(observations, outcomes, self._resample_particles())
        self._map = self._pose = None
        if self._labels.by_signature:
            self._largest = len(self._labels.ids)  # every particle maps the same landmarks
            self._place_map()
        else:
            self._largest = int(self.landmark_counts.max())
        self._last = (outcomes.action, outcomes.nis, weights, resampled, n_eff)
        self._diagnostics = None

    def _place_map(self) -> None:
        """Track the covariance of the map's placement, the rigid displacement of the whole map
        in the frame of the first pose (``_fastslam_kernels.map_placement``), as the particles
        show it now and the covariance that covers all they have shown so far.

        Measurements are relative (robot to landmark): once the map is laid, a common rigid
        motion of the map and of the poses since leaves every later measurement unchanged, so
        they cannot tell where the map lies in the first pose's frame, and the true posterior's
        placement covariance stays at what the poses that laid it gave (the EKF's lower bound
        on the map covariance, Dissanayake et al. 2001). The particles' spread of it shrinks
        nonetheless, as resampling makes their paths share one ancestor (path degeneracy,
        Bailey, Nieto & Nebot 2006); the smallest growth of the kept covariance that covers
        every placement shown, less part of its Monte Carlo noise, from the second landmark
        on (``_fastslam_kernels.place_map``), is kept as its estimate."""
        n = len(self._labels.ids)
        if n == 0:
            return
        self._map = self._landmarks()  # the mixture map, which estimate() then reuses
        self._centroid, self._placement, self._anchor, self._forgotten = kernels.place_map(
            self.landmark_means, n, self._weights, self._map[1], self._anchor
        )

    def _after_resampling(
        self, observations: Observations, outcomes: Outcomes, ancestors: np.ndarray
    ) -> None:
        """What an update that resampled does then (nothing for FastSLAM 1.0); ``ancestors``
        (M,) the resampled particles' indices before it."""

    def _resample_particles(self) -> np.ndarray:
        """Draw M particles with replacement in proportion to their weights (3.23); fancy
        indexing copies each chosen particle's pose and map, so that copies are independent.
        Returns the chosen indices (M,)."""
        index = self._resample(self._weights, self._rng)
        chosen = self._particles
        self._particles = kernels.ParticleSet(
            poses=chosen.poses[index],
            mu=chosen.mu[index],
            Sigma=chosen.Sigma[index],
            n_landmarks=chosen.n_landmarks[index],
            tally=chosen.tally[index],
            log_w=np.full(self.n_particles, -np.log(self.n_particles)),
            proposal_mu=chosen.proposal_mu[index],
            proposal_Sigma=chosen.proposal_Sigma[index],
        )
        self._weights = np.full(self.n_particles, 1.0 / self.n_particles)
        return index

    # -- outputs -------------------------------------------------------------------------------

    @property
    def weights(self) -> np.ndarray:
        """The normalised importance weights w (M,), a copy."""
        return self._weights.copy()

    def estimate(self) -> SlamEstimate:
        """The pose and its covariance (:meth:`_pose_estimate`, plus the covariance of the map's
        placement that the particles no longer show, :meth:`_place_map`); the landmarks as the
        moment-matched mixture over the particles (``known``/``gated``), or the map of the most
        likely particle (``unknown``, where landmark labels differ between particles). Both are
        computed once, on the first call after a step that changed the particles."""
        self._settle()
        if self._pose is None:
            pose, pose_cov = self._pose_estimate()
            # the map's placement that path degeneracy hid from the particles (_place_map)
            kernels.add_placement(pose_cov, self._forgotten, pose[0], pose[1], self._centroid)
            self._pose = pose, pose_cov
        pose, pose_cov = self._pose
        if self._map is None:
            self._map = self._landmarks()
        ids, landmarks, covs = self._map
        return SlamEstimate(
            pose=pose.copy(),
            pose_cov=pose_cov.copy(),
            landmark_ids=ids.copy(),
            landmarks=landmarks.copy(),
            landmark_covs=covs.copy(),
            particles=self.poses.copy(),
            weights=self._weights.copy(),
        )

    def _pose_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """(mu (3,), its covariance (3, 3)) of the robot pose."""
        raise NotImplementedError

    def _landmarks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ids (n,), means (n, 2), covariances (n, 2, 2)) of the map estimate; they change
        only when an update with measurements changes the landmarks or the weights."""
        if self._labels.by_signature:
            ids = np.array(self._labels.ids, dtype=np.int64)
            arrays = (self.landmark_means, self.landmark_covariances, len(ids), self._weights)
            if self.n_particles >= PARALLEL_PARTICLES:  # on any number of threads, alike
                means, covs = kernels.landmark_mixture_parallel(
                    *arrays, kernels.chunks(self.n_particles)
                )
            else:
                means, covs = kernels.landmark_mixture(*arrays)
            return ids, means, covs
        best = int(np.argmax(self._weights))
        n = int(self.landmark_counts[best])
        return (
            np.arange(n, dtype=np.int64),
            self.landmark_means[best, :n],
            self.landmark_covariances[best, :n],
        )

    def _settle(self) -> None:
        """Hook for FastSLAM 2.0's pending motion."""

    def diagnostics(self) -> UpdateDiagnostics:
        """The last update: weight-averaged NIS over the particles that updated a landmark with
        each measurement, rejection and new-landmark flags held by more than half the weight,
        whether it resampled, and N_eff before resampling (computed on the first call after
        an update, in one compiled pass over the particles)."""
        if self._diagnostics is None:
            action, nis, weights, resampled, n_eff = self._last
            mean_nis, rejected, new_landmark = kernels.update_summary(action, nis, weights)
            self._diagnostics = UpdateDiagnostics(
                nis=mean_nis,
                rejected=rejected,
                new_landmark=new_landmark,
                resampled=bool(resampled),
                n_eff=float(n_eff),
            )
        return self._diagnostics


@register("fastslam1")
class FastSlam1(ParticleSlam):
    """FastSLAM 1.0 (thesis 3.2): each particle's pose is drawn from the motion model (3.25),
    its weight is the likelihood of the measurements (3.31, 3.32), its landmarks are updated by
    EKFs (3.28-3.30); parameters those of :class:`ParticleSlam`."""

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        """Draw every particle's pose from the motion model (3.25). odometry: (3,)
        (dx, dy, dtheta), ignored by ``move_forward``; extra_variance: optional (3,) added to
        the step's motion noise (``estimators.step``)."""
        u = validation.odometry(odometry)
        self._sample_motion(u, self._step_motion(validation.extra_variance(extra_variance)))

    def _pose_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """The weighted mean and covariance of the particles' drawn poses x^[k]: FastSLAM 1.0
        weighs each particle by the likelihood at its drawn pose (3.32), so the samples, not
        the motion prior they were drawn from, carry the weights. Right after resampling,
        copies of one particle count as one point: the covariance shrinks with the number of
        distinct poses and recovers with the next motion step's spread."""
        return kernels.weighted_pose(self.poses, self._weights)

    def _measurement_update(
        self, observations: Observations, outcomes: Outcomes, n_min: float
    ) -> float:
        return self._kernel(
            kernels.fastslam1_update,
            kernels.fastslam1_update_parallel,
            self._particles,
            observations,
            self.measurement_config.coefficients,
            self._association,
            outcomes,
            self._weights,
        )


@register("fastslam2")
class FastSlam2(ParticleSlam):
    """FastSLAM 2.0 (thesis 3.3): each particle's pose is drawn from the motion model refined by
    the step's measurements (3.33-3.39), its weight uses L of (3.40, corrected); parameters
    those of :class:`ParticleSlam`.

    ``predict`` only records the motion: the pose is drawn in the following ``update``, where the
    measurements are known (or when the next ``predict`` or ``estimate`` comes first, from the
    motion model alone).
    """

    def reset(self, *, seed: int | None = None) -> None:
        super().reset(seed=seed)
        self._pending: tuple[np.ndarray, kernels.MotionModel] | None = None
        self._step_key = np.uint64(0)  # the random key of the last update's draws

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        """Record the motion u_t (3,) (dx, dy, dtheta), and its noise with the optional
        ``extra_variance`` (3,) (``estimators.step``), for the next update's proposal."""
        u = validation.odometry(odometry)
        motion = self._step_motion(validation.extra_variance(extra_variance))
        self._settle()
        self._pending = (u, motion)

    def _settle(self) -> None:
        """Draw a pending motion from the motion model alone (no measurements came)."""
        if self._pending is not None:
            self._sample_motion(*self._pending)
            self._pending = None

    def _pose_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """The moment-matched mixture sum_k w_k N(mu_x^[k], Sigma_x^[k]) of the proposals the
        poses were drawn from (3.39) (``_fastslam_kernels.pose_mixture``): FastSLAM 2.0's
        weight of a particle does not depend on its draw (3.40), so the mixture, not the
        drawn samples, is its belief about x_t. The samples' own spread already holds one
        Sigma_x each (a draw's scatter), so adding Sigma_x to it would count it twice; and
        after resampling, copies of one particle keep their proposal's covariance instead of
        collapsing to a point."""
        return kernels.pose_mixture(
            self._particles.proposal_mu, self._particles.proposal_Sigma, self._weights
        )

    def _measurement_update(
        self, observations: Observations, outcomes: Outcomes, n_min: float
    ) -> float:
        """Propose and weigh every particle; draw the poses and update the landmarks in the
        same compiled call unless N_eff < ``n_min``, where :meth:`_after_resampling` draws
        them after the resampling."""
        if self._pending is None:  # right after reset
            motion, u = _AT_REST, _NO_ODOMETRY
        else:
            u, motion = self._pending
        self._pending = None
        self._step_key = self._random_key()
        return self._kernel(
            kernels.fastslam2_update,
            kernels.fastslam2_update_parallel,
            self._particles,
            motion,
            u,
            self._step_key,
            observations,
            self.measurement_config.coefficients,
            self._association,
            outcomes,
            self._weights,
            n_min,
        )

    def _after_resampling(
        self, observations: Observations, outcomes: Outcomes, ancestors: np.ndarray
    ) -> None:
        """Draw every pose from its proposal (3.39) and update the landmark EKFs from it, after
        the resampling, so that copies of one particle draw poses of their own; each copy
        follows its ancestor's association decisions."""
        self._kernel(
            kernels.fastslam2_draw,
            kernels.fastslam2_draw_parallel,
            self._particles,
            self._step_key,
            observations,
            self.measurement_config.coefficients,
            outcomes.action[ancestors],
            outcomes.slots[ancestors],
        )
