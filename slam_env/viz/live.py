"""Live logging: :class:`RerunLogger`, a Gymnasium wrapper that sends the same entities as the
finished-run functions (:mod:`slam_env.viz.recorded`), one row per ``reset`` and ``step``."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import rerun as rr

import estimators
from estimators import Estimator, Measurements, SlamEstimate, diagnostics_of
from slam_env.errors import VizError
from slam_env.evaluation import StepDiagnostics, pose_errors, strided_particles
from slam_env.se2 import apply_to_poses, integrate_odometry, inverse_of_pose
from slam_env.viz import entities, geometry
from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.columns import TimeIndex
from slam_env.viz.entities import entity_name
from slam_env.viz.layout import FieldLayout

Observation = Mapping[str, np.ndarray]
Info = Mapping[str, Any]

NO_LANDMARK_ERROR = np.array([np.nan])
"""Live, the landmark error is not plotted: matching an estimator's labels to the poles needs
the whole run."""


class RerunLogger(gymnasium.Wrapper):
    """Logs every ``reset`` and ``step`` of a ``slam_env/AiboField-v0`` env to Rerun as it
    happens: the field (once), true pose, head and camera cone, observation rays; with
    ``estimators``, it also steps them on the observations (``reset`` with the env's seed, then
    :func:`estimators.step` on every pair, without odometry for the reset pair) and logs their
    estimates, errors and NEES (:func:`slam_env.evaluation.pose_errors`) and events.

    Args:
        env: the env (or a wrapper of it); its ``unwrapped.scenario`` gives the field.
        recording: where to log; None is Rerun's current recording.
        estimators: name -> estimator (any object with the estimator protocol's methods).
        max_particles: particles drawn per estimator and step (evenly strided subset).
        send_blueprint: send :func:`~slam_env.viz.blueprint.default_blueprint` for these
            estimators at the first reset.

    Example::

        rec = rr.RecordingStream("slam_env"); rec.save("live.rrd")
        env = RerunLogger(gymnasium.make("slam_env/AiboField-v0", scenario="gutmann"),
                          recording=rec, estimators={"ekf": estimators.make("ekf")})
        obs, info = env.reset(seed=1)
        pilot = slam_env.autopilot(env)
        for _ in range(500):
            obs, reward, terminated, truncated, info = env.step(pilot(info))
    """

    def __init__(
        self,
        env: gymnasium.Env,
        *,
        recording: rr.RecordingStream | None = None,
        estimators: Mapping[str, Estimator] | None = None,
        max_particles: int = 200,
        send_blueprint: bool = True,
    ) -> None:
        super().__init__(env)
        if max_particles < 0:
            raise VizError(f"max_particles: expected an integer >= 0, got {max_particles}")
        self._recording = recording
        self._estimators = {entity_name(name): value for name, value in (estimators or {}).items()}
        self._diagnose = {name: diagnostics_of(value) for name, value in self._estimators.items()}
        self._max_particles = int(max_particles)
        self._send_blueprint = send_blueprint
        self._layout = FieldLayout.from_scenario(env.unwrapped.scenario)
        self._detections_at_step_end = env.unwrapped.scenario.sensor.motion_compensation
        self._field_logged = False
        self._step = 0
        self._previous_pose = np.full(3, np.nan)
        self._reckoned = np.full(3, np.nan)
        self._previous_estimates: dict[str, np.ndarray] = {}
        self._map_from_field = np.zeros(3)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, Info]:
        observation, info = self.env.reset(seed=seed, options=options)
        if not self._field_logged:
            self._log_static()
            self._field_logged = True
        self._step = 0
        pose = np.asarray(info["pose"], dtype=np.float64)
        self._previous_pose = pose
        self._reckoned = pose
        self._map_from_field = inverse_of_pose(pose)
        self._previous_estimates = {}
        for estimator in self._estimators.values():
            estimator.reset(seed=seed)
        self._log_row(observation, info, reset=True)
        return observation, info

    def step(self, action: np.ndarray) -> tuple[Observation, float, bool, bool, Info]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._step += 1
        self._log_row(observation, info, reset=False)
        return observation, reward, terminated, truncated, info

    def _log_static(self) -> None:
        recording = self._recording
        if self._send_blueprint:
            rr.send_blueprint(
                default_blueprint(self._layout, list(self._estimators)), recording=recording
            )
        entities.log_field(self._layout, recording=recording)
        entities.log_truth_styles(recording)
        entities.log_ray_style(recording)
        entities.log_dead_reckoning_styles(recording)
        entities.log_nees_band_styles(recording)
        for name in self._estimators:
            entities.log_estimator_styles(recording, name)

    def _log_row(self, observation: Observation, info: Info, *, reset: bool) -> None:
        recording = self._recording
        index = TimeIndex.of(np.array([self._step]), np.array([float(info["time"])]))
        pose = np.asarray(info["pose"], dtype=np.float64)
        head_pan = np.asarray(observation["head_pan"], dtype=np.float64).reshape(1)
        entities.send_truth(
            recording, index, self._layout, pose[None], self._previous_pose[None], head_pan
        )
        self._previous_pose = pose
        motion = np.asarray(observation["odometry"], dtype=np.float64)[None]
        reckoned = integrate_odometry(self._reckoned, motion)
        entities.send_dead_reckoning(recording, index, reckoned, self._reckoned[None])
        self._reckoned = reckoned[0]
        entities.send_rays(
            recording,
            index,
            {key: np.asarray(value)[None] for key, value in observation.items()},
            {
                key: np.asarray(info[key])[None]
                for key in ("pose", "detection_pose", "true_signature")
            },
            at_step_end=self._detections_at_step_end,
        )
        entities.send_markers(recording, index, np.array([int(info["marker"])]), self._layout)
        if self._estimators:
            measurements = Measurements.from_observation(observation)
            odometry = None if reset else observation["odometry"]  # nothing to predict at reset
            extra_variance = estimators.odometry_extra_variance(observation)
            true_pose = apply_to_poses(self._map_from_field, pose)[None]
            for name, estimator in self._estimators.items():
                estimate = estimators.step(estimator, odometry, measurements, extra_variance)
                diagnose = self._diagnose[name]
                diagnostics = diagnose() if diagnose else None
                self._log_estimate(name, index, estimate, diagnostics, measurements, true_pose)
            entities.send_nees_band(recording, index, np.array([0]))

    def _log_estimate(
        self,
        name: str,
        index: TimeIndex,
        estimate: SlamEstimate,
        diagnostics: StepDiagnostics | None,
        measurements: Measurements,
        true_pose: np.ndarray,
    ) -> None:
        """One estimator's row; ``true_pose`` (1, 3) in its map frame."""
        recording = self._recording
        row = _EstimateRow.of(estimate, self._max_particles)
        estimates = geometry.to_field(inverse_of_pose(self._map_from_field), row)
        previous = self._previous_estimates.get(name, estimates.poses[0])
        entities.send_estimates(recording, index, name, estimates, previous[None])
        self._previous_estimates[name] = estimates.poses[0]
        errors = pose_errors(row.poses, row.pose_covs, true_pose)
        entities.send_errors(
            recording, index, name, errors.position, errors.heading, NO_LANDMARK_ERROR, errors.nees
        )
        entities.send_estimator_events(
            recording, index, name, [diagnostics], [measurements.signatures]
        )


@dataclasses.dataclass(frozen=True)
class _EstimateRow:
    """One ``SlamEstimate`` shaped as a one-row series (a :class:`~slam_env.viz.geometry.
    MapEstimates`), its particles strided as a History keeps them."""

    poses: np.ndarray  # (1, 3)
    pose_covs: np.ndarray  # (1, 3, 3)
    landmark_ids: np.ndarray  # (n,)
    landmarks: np.ndarray  # (1, n, 2)
    landmark_covs: np.ndarray  # (1, n, 2, 2)
    particles: np.ndarray | None  # (1, k, 3)
    weights: np.ndarray | None  # (1, k)

    @classmethod
    def of(cls, estimate: SlamEstimate, max_particles: int) -> _EstimateRow:
        particles, weights = strided_particles(estimate, max_particles)
        return cls(
            poses=np.asarray(estimate.pose, dtype=np.float64)[None],
            pose_covs=np.asarray(estimate.pose_cov, dtype=np.float64)[None],
            landmark_ids=np.asarray(estimate.landmark_ids, dtype=np.int64),
            landmarks=np.asarray(estimate.landmarks, dtype=np.float64).reshape(1, -1, 2),
            landmark_covs=np.asarray(estimate.landmark_covs, dtype=np.float64).reshape(1, -1, 2, 2),
            particles=None if particles is None else particles[None],
            weights=None if weights is None else weights[None],
        )
