"""Live logging: :class:`RerunLogger`, a Gymnasium wrapper that sends the same entities as the
finished-run functions (:mod:`slam_env.viz.recorded`) for every ``reset`` and ``step``.

Rows are buffered and sent as columns (``rr.send_columns``, one chunk per entity and batch): a
chunk per row and entity would cost more than the step itself and bloat the recording. A batch
goes out at most :data:`FLUSH_INTERVAL_S` after its first row (from a timer thread, so that the
viewer stays live when the loop pauses), at every ``reset``, ``flush`` and ``close``, and when
the wrapper is collected or the interpreter exits.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import weakref
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import rerun as rr

import estimators
from estimators import Estimator, Measurements, diagnostics_of
from slam_env.errors import VizError
from slam_env.evaluation import History, HistoryRecorder, StepDiagnostics, pose_errors
from slam_env.se2 import apply_to_poses, inverse_of_pose, wrap_angle
from slam_env.viz import entities, geometry
from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.columns import TimeIndex
from slam_env.viz.entities import entity_name
from slam_env.viz.layout import FieldLayout

Observation = Mapping[str, np.ndarray]
Info = Mapping[str, Any]

FLUSH_INTERVAL_S = 0.25
"""[s] the longest a logged row waits in the buffer before it is sent."""
OBSERVATION_KEYS = ("valid", "range", "bearing", "signature")
"""The observation's (K,) arrays the rays are drawn from."""
INFO_KEYS = ("pose", "detection_pose", "true_signature")
"""The info's arrays the rays are drawn from."""


class RerunLogger(gymnasium.Wrapper):
    """Logs every ``reset`` and ``step`` of a ``slam_env/AiboField-v0`` env to Rerun as it
    happens: the field (once), true pose, head and camera cone, observation rays; with
    ``estimators``, it also steps them on the observations (``reset`` with the env's seed, then
    :func:`estimators.step` on every pair, without odometry for the reset pair) and logs their
    estimates, errors and NEES (:func:`slam_env.evaluation.pose_errors`) and events. Live, the
    landmark error is not plotted: matching an estimator's labels to the poles needs the whole
    run.

    Rows reach the recording at most ``flush_interval`` seconds after they were logged, and at
    every ``reset``, :meth:`flush` and ``close``.

    Args:
        env: the env (or a wrapper of it); its ``unwrapped.scenario`` gives the field.
        recording: where to log; None is Rerun's current recording.
        estimators: name -> estimator (any object with the estimator protocol's methods).
        max_particles: particles drawn per estimator and step (evenly strided subset).
        send_blueprint: send :func:`~slam_env.viz.blueprint.default_blueprint` for these
            estimators at the first reset.
        flush_interval: [s] the longest a row is buffered; 0 sends every row at once.

    Example::

        rec = rr.RecordingStream("slam_env"); rec.save("live.rrd")
        env = RerunLogger(gymnasium.make("slam_env/AiboField-v0", scenario="gutmann"),
                          recording=rec, estimators={"ekf": estimators.make("ekf")})
        obs, info = env.reset(seed=1)
        pilot = slam_env.autopilot(env)
        for _ in range(500):
            obs, reward, terminated, truncated, info = env.step(pilot(info))
        env.close()
    """

    def __init__(
        self,
        env: gymnasium.Env,
        *,
        recording: rr.RecordingStream | None = None,
        estimators: Mapping[str, Estimator] | None = None,
        max_particles: int = 200,
        send_blueprint: bool = True,
        flush_interval: float = FLUSH_INTERVAL_S,
    ) -> None:
        super().__init__(env)
        if max_particles < 0:
            raise VizError(f"max_particles: expected an integer >= 0, got {max_particles}")
        if not flush_interval >= 0.0:
            raise VizError(f"flush_interval: expected seconds >= 0, got {flush_interval}")
        self._recording = recording
        self._estimators = {entity_name(name): value for name, value in (estimators or {}).items()}
        self._diagnose = {name: diagnostics_of(value) for name, value in self._estimators.items()}
        self._send_blueprint = send_blueprint
        self._layout = FieldLayout.from_scenario(env.unwrapped.scenario)
        self._field_logged = False
        self._step = 0
        self._previous_pose = np.full(3, np.nan)
        self._reckoned = np.full(3, np.nan)
        self._rows = _Batches(
            recording,
            self._layout,
            list(self._estimators),
            max_particles=int(max_particles),
            detections_at_step_end=env.unwrapped.scenario.sensor.motion_compensation,
            interval=float(flush_interval),
        )
        weakref.finalize(self, self._rows.flush)  # rows still buffered when it is dropped

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, Info]:
        observation, info = self.env.reset(seed=seed, options=options)
        self._rows.flush()  # the last rows of the previous episode
        if not self._field_logged:
            self._log_static()
            self._field_logged = True
        self._step = 0
        pose = np.asarray(info["pose"], dtype=np.float64)
        self._previous_pose = pose
        self._reckoned = pose
        self._rows.start_episode(pose)
        for estimator in self._estimators.values():
            estimator.reset(seed=seed)
        self._log_row(observation, info, reset=True)
        self._rows.flush()  # the new episode shows at once
        return observation, info

    def step(self, action: np.ndarray) -> tuple[Observation, float, bool, bool, Info]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._step += 1
        self._log_row(observation, info, reset=False)
        return observation, reward, terminated, truncated, info

    def flush(self) -> None:
        """Send the buffered rows now."""
        self._rows.flush()

    def close(self) -> None:
        self._rows.flush()
        super().close()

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
        """Buffer this pair's row (copies of what the env may reuse) and step the estimators."""
        pose = np.array(info["pose"], dtype=np.float64)
        reckoned = _reckon(self._reckoned, observation["odometry"])
        estimates = {}
        signatures = None
        if self._estimators:
            measurements = Measurements.from_observation(observation)
            odometry = None if reset else observation["odometry"]  # nothing to predict at reset
            extra_variance = estimators.odometry_extra_variance(observation)
            for name, estimator in self._estimators.items():
                estimate = estimators.step(estimator, odometry, measurements, extra_variance)
                diagnose = self._diagnose[name]
                estimates[name] = (estimate, diagnose() if diagnose else None)
            signatures = measurements.signatures
        row = _Row(
            step=self._step,
            time=float(info["time"]),
            pose=pose,
            previous_pose=self._previous_pose,
            head_pan=float(np.asarray(observation["head_pan"]).reshape(-1)[0]),
            reckoned=reckoned,
            previous_reckoned=self._reckoned,
            observation={key: np.array(observation[key]) for key in OBSERVATION_KEYS},
            info={key: np.array(info[key]) for key in INFO_KEYS},
            marker=int(info["marker"]),
            signatures=signatures,
        )
        self._previous_pose, self._reckoned = pose, reckoned
        self._rows.add(row, estimates)


@dataclasses.dataclass(frozen=True)
class _Row:
    """What one pair adds to the recording, apart from the estimates."""

    step: int
    time: float
    pose: np.ndarray  # (3,) true, field frame
    previous_pose: np.ndarray  # (3,)
    head_pan: float
    reckoned: np.ndarray  # (3,) dead reckoning, field frame
    previous_reckoned: np.ndarray  # (3,)
    observation: dict[str, np.ndarray]  # OBSERVATION_KEYS, (K,)
    info: dict[str, np.ndarray]  # INFO_KEYS
    marker: int
    signatures: np.ndarray | None = None  # (k,) the measured signatures, in update order


class _Batches:
    """The buffered rows of one episode and how they are sent; thread-safe (a timer thread
    sends a batch at most ``interval`` seconds after its first row)."""

    def __init__(
        self,
        recording: rr.RecordingStream | None,
        layout: FieldLayout,
        names: list[str],
        *,
        max_particles: int,
        detections_at_step_end: bool,
        interval: float,
    ) -> None:
        self._recording = recording
        self._layout = layout
        self._names = names
        self._max_particles = max_particles
        self._detections_at_step_end = detections_at_step_end
        self._interval = interval
        self._lock = threading.Lock()
        self._timer: threading.Timer | None = None
        self._map_from_field = self._field_from_map = np.zeros(3)
        self._previous_estimates: dict[str, np.ndarray] = {}
        self._clear()

    def _clear(self) -> None:
        self._rows: list[_Row] = []
        self._histories = {
            name: HistoryRecorder(max_particles=self._max_particles) for name in self._names
        }

    def start_episode(self, first_pose: np.ndarray) -> None:
        """A new episode (after :meth:`flush`): the estimators' map frame is its first true
        pose (3,) (thesis 2.1); the estimate trails start anew."""
        with self._lock:
            self._map_from_field = inverse_of_pose(first_pose)
            self._field_from_map = inverse_of_pose(self._map_from_field)
            self._previous_estimates = {}

    def add(
        self,
        row: _Row,
        estimates: Mapping[str, tuple[estimators.SlamEstimate, StepDiagnostics | None]],
    ) -> None:
        """Buffer a row and each estimator's (estimate, diagnostics) of it."""
        with self._lock:
            self._rows.append(row)
            for name, (estimate, diagnostics) in estimates.items():
                self._histories[name].append(estimate, np.nan, diagnostics)
            if self._interval == 0.0:
                self._send()
            elif self._timer is None:
                self._timer = threading.Timer(self._interval, self.flush)
                self._timer.daemon = True
                self._timer.start()

    def flush(self) -> None:
        """Send the buffered rows now."""
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            self._send()

    def _send(self) -> None:
        """The buffered rows as one batch of columns per entity (the lock held)."""
        rows = self._rows
        if not rows:
            return
        histories = {name: recorder.finish() for name, recorder in self._histories.items()}
        self._clear()
        recording, layout = self._recording, self._layout
        index = TimeIndex.of(
            np.array([row.step for row in rows]), np.array([row.time for row in rows])
        )
        poses = np.array([row.pose for row in rows])
        entities.send_truth(
            recording,
            index,
            layout,
            poses,
            np.array([row.previous_pose for row in rows]),
            np.array([row.head_pan for row in rows]),
        )
        entities.send_dead_reckoning(
            recording,
            index,
            np.array([row.reckoned for row in rows]),
            np.array([row.previous_reckoned for row in rows]),
        )
        entities.send_rays(
            recording,
            index,
            {key: np.array([row.observation[key] for row in rows]) for key in OBSERVATION_KEYS},
            {key: np.array([row.info[key] for row in rows]) for key in INFO_KEYS},
            at_step_end=self._detections_at_step_end,
        )
        entities.send_markers(recording, index, np.array([row.marker for row in rows]), layout)
        if not histories:
            return
        true_poses = apply_to_poses(self._map_from_field, poses)
        signatures = [row.signatures for row in rows]
        for name, history in histories.items():
            self._send_estimates(index, name, history, true_poses, signatures)
        entities.send_nees_band(recording, index, np.arange(len(rows)))

    def _send_estimates(
        self,
        index: TimeIndex,
        name: str,
        history: History,
        true_poses: np.ndarray,
        signatures: list[np.ndarray],
    ) -> None:
        """One estimator's rows; ``true_poses`` (T, 3) in its map frame."""
        recording = self._recording
        estimates = geometry.to_field(self._field_from_map, history)
        first = self._previous_estimates.get(name, estimates.poses[0])
        previous = np.concatenate([first[None], estimates.poses[:-1]])
        self._previous_estimates[name] = estimates.poses[-1]
        entities.send_estimates(recording, index, name, estimates, previous)
        errors = pose_errors(history.poses, history.pose_covs, true_poses)
        entities.send_errors(
            recording,
            index,
            name,
            errors.position,
            errors.heading,
            np.full(len(index), np.nan),  # live: no landmark error (see RerunLogger)
            errors.nees,
        )
        diagnostics: list[StepDiagnostics | None] = list(history.diagnostics or [None] * len(index))
        entities.send_estimator_events(recording, index, name, diagnostics, signatures)


def _reckon(pose: np.ndarray, odometry: np.ndarray) -> np.ndarray:
    """The dead-reckoned pose (3,) after one more odometry row (3,): one step of
    :func:`slam_env.se2.integrate_odometry` in scalars (its numpy calls cost more than the
    whole row's logging)."""
    x, y, theta = pose.tolist()
    dx, dy, dtheta = np.asarray(odometry, dtype=np.float64).tolist()
    c, s = math.cos(theta), math.sin(theta)
    return np.array([x + (c * dx - s * dy), y + (s * dx + c * dy), wrap_angle(theta + dtheta)])
