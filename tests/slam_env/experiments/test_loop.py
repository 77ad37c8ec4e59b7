"""The driving loop and the History recorder, against a scripted fake estimator."""

import numpy as np
import pytest

from estimators import SlamEstimate
from estimators.base import UpdateDiagnostics
from slam_env.errors import ExperimentError
from slam_env.experiments import HistoryRecorder, collect, drive

K = 3


def observation(step: int, signatures=()) -> dict:
    """One env observation with the detections ``signatures`` (at most K)."""
    count = len(signatures)
    return {
        "odometry": np.array([0.01 * step, 0.0, 0.001]) if step else np.zeros(3),
        "range": np.r_[np.full(count, 1.0 + step), np.zeros(K - count)],
        "bearing": np.r_[np.full(count, 0.1), np.zeros(K - count)],
        "signature": np.r_[np.asarray(signatures, dtype=np.int64), -np.ones(K - count, np.int64)],
        "valid": np.r_[np.ones(count, np.int8), np.zeros(K - count, np.int8)],
        "head_pan": np.zeros(1),
    }


def stream(steps: int) -> list:
    """Pairs where landmark 4 appears at step 2 and landmark 1 at step 5."""
    pairs = []
    for step in range(steps):
        seen = [4] if 2 <= step < 5 else [4, 1] if step >= 5 else []
        pairs.append((observation(step, seen), {"pose": np.zeros(3)}))
    return pairs


class ScriptedEstimator:
    """Logs every call; its map holds the signatures it has seen at x = their range."""

    def __init__(self, particles: int | None = None, diagnose: bool = False) -> None:
        self.calls: list = []
        self.particle_count = particles
        if diagnose:
            self.diagnostics = self._diagnostics

    def reset(self, *, seed=None):
        self.calls = [("reset", seed)]
        self.map: dict[int, float] = {}
        self.x = 0.0

    def predict(self, odometry):
        self.calls.append(("predict", float(odometry[0])))
        self.x += odometry[0]

    def update(self, measurements):
        self.calls.append(("update", len(measurements)))
        self.last = measurements
        for signature, distance in zip(measurements.signatures, measurements.ranges, strict=True):
            self.map.setdefault(int(signature), float(distance))

    def estimate(self):
        ids = np.array(sorted(self.map), dtype=np.int64)
        particles = weights = None
        if self.particle_count:
            particles = np.arange(self.particle_count * 3, dtype=float).reshape(-1, 3)
            weights = np.full(self.particle_count, 1.0 / self.particle_count)
        return SlamEstimate(
            pose=np.array([self.x, 0.0, 0.0]),
            pose_cov=np.eye(3),
            landmark_ids=ids,
            landmarks=np.array([[self.map[i], 0.0] for i in ids]).reshape(-1, 2),
            landmark_covs=np.broadcast_to(np.eye(2), (ids.size, 2, 2)),
            particles=particles,
            weights=weights,
        )

    def _diagnostics(self):
        k = len(self.last)
        return UpdateDiagnostics(np.full(k, 2.0), np.zeros(k, bool), np.ones(k, bool), True, 7.0)


def test_drive_follows_the_contract_reset_update_then_predict_update():
    estimator = ScriptedEstimator()
    estimates = list(drive(estimator, stream(4), seed=11))
    assert len(estimates) == 4
    assert estimator.calls == [
        ("reset", 11),
        ("update", 0),
        ("predict", 0.01),
        ("update", 0),
        ("predict", 0.02),
        ("update", 1),
        ("predict", 0.03),
        ("update", 1),
    ]
    assert estimates[-1].pose[0] == pytest.approx(0.06)


def test_history_holds_growing_landmark_ids_with_nan_before_first_sight():
    history = collect(ScriptedEstimator(), stream(8), seed=0)
    assert len(history) == 8
    np.testing.assert_array_equal(history.landmark_ids, [1, 4])
    assert history.poses.shape == (8, 3) and history.pose_covs.shape == (8, 3, 3)
    assert history.landmarks.shape == (8, 2, 2) and history.landmark_covs.shape == (8, 2, 2, 2)
    assert np.isnan(history.landmarks[:5, 0]).all() and np.isnan(history.landmarks[:2, 1]).all()
    assert history.landmarks[5, 0, 0] == 6.0 and history.landmarks[7, 1, 0] == 3.0
    assert history.runtime.shape == (8,) and (history.runtime >= 0).all()
    assert history.particles is None and history.diagnostics is None
    assert history.diagnostic_series() == {}


def test_history_subsamples_particles_and_keeps_diagnostics():
    history = collect(ScriptedEstimator(particles=1000, diagnose=True), stream(6), max_particles=10)
    assert history.particles.shape == (6, 10, 3) and history.weights.shape == (6, 10)
    assert history.particles[0, 0, 0] == 0.0 and history.particles[0, -1, 0] == 2997.0
    series = history.diagnostic_series()
    np.testing.assert_array_equal(series["new_landmarks"], [0, 0, 1, 1, 1, 2])
    assert series["resampled"].all() and (series["n_eff"] == 7.0).all()
    np.testing.assert_array_equal(np.isnan(series["nis_mean"]), [1, 1, 0, 0, 0, 0])


def test_history_recorder_validates_its_option():
    with pytest.raises(ExperimentError, match="max_particles"):
        HistoryRecorder(max_particles=-1)
