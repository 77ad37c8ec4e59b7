"""Logs with known errors for the calibration tests: a robot driving a known path, its
odometry and truth made from one another by the noise model under test, and detections of
landmarks with known range and bearing errors."""

from __future__ import annotations

import numpy as np

from slam_env.dataset import Dataset
from slam_env.se2 import integrate_odometry, wrap_angles

DT = 0.1
FIELD_OF_VIEW = 0.6
"""[rad] half the camera's view, as MRCLAM's."""


def commanded_motion(steps: int, seed: int = 0) -> np.ndarray:
    """(steps + 1, 3) odometry of a robot that alternates stretches of driving straight
    (0.07 m/s), turning (0.06 m/s at 0.4 rad/s either way) and standing still, row 0 zero."""
    rng = np.random.default_rng(seed)
    motion = np.zeros((steps + 1, 3))
    k = 1
    while k <= steps:
        length = int(rng.integers(5, 40))
        kind = rng.choice(3, p=[0.5, 0.4, 0.1])
        if kind == 0:
            step = (0.07 * DT, 0.0, 0.0)
        elif kind == 1:
            step = (0.06 * DT, 0.0, rng.choice([-1.0, 1.0]) * 0.4 * DT)
        else:
            step = (0.0, 0.0, 0.0)
        motion[k : k + length] = step
        k += length
    return motion


def model_noise(
    odometry: np.ndarray, motion: float, turn: float, drift: float, seed: int
) -> np.ndarray:
    """(T, 3) errors of the estimators' odometry model (std reading) for ``odometry``."""
    rng = np.random.default_rng(seed)
    distance = np.hypot(odometry[:, 0], odometry[:, 1])
    heading = turn * np.abs(odometry[:, 2]) + drift * distance
    noise = rng.standard_normal(odometry.shape) * np.stack(
        (motion * distance, motion * distance, heading), axis=1
    )
    noise[0] = 0.0
    return noise


def log(
    odometry: np.ndarray,
    truth: np.ndarray,
    *,
    kind: str = "mrclam",
    landmarks: np.ndarray | None = None,
    detections: dict[str, np.ndarray] | None = None,
    observations: dict[str, np.ndarray] | None = None,
    extras: dict[str, np.ndarray] | None = None,
    source: dict | None = None,
) -> Dataset:
    """A dataset of ``odometry`` (T, 3) and true poses ``truth`` (T, 3), with ``detections``
    (``range``, ``bearing``, ``signature``, ``valid`` of shape (T, K)) of ``landmarks``
    (n, 2) at ids 0..n-1 where given, else none."""
    steps = odometry.shape[0]
    landmarks = np.zeros((1, 2)) if landmarks is None else landmarks
    if detections is None:
        detections = {
            "range": np.zeros((steps, 1)),
            "bearing": np.zeros((steps, 1)),
            "signature": np.full((steps, 1), -1, dtype=np.int64),
            "valid": np.zeros((steps, 1), dtype=np.int8),
        }
    slots = detections["valid"].shape[1]
    actions = np.zeros((steps, 3))
    actions[0] = np.nan
    return Dataset.from_episode(
        kind=kind,
        name=f"{kind} log",
        observations={
            "odometry": odometry,
            **(observations or {}),
            **detections,
            "head_pan": np.zeros((steps, 1)),
        },
        infos={
            "pose": truth,
            "time": np.arange(steps) * DT,
            "marker": np.full(steps, -1, dtype=np.int64),
            "true_signature": detections["signature"].copy(),
            "detection_pose": np.zeros((steps, slots, 3)),
        },
        actions=actions,
        landmark_ids=np.arange(landmarks.shape[0], dtype=np.int64),
        landmark_positions=landmarks,
        dt=DT,
        ground_truth={"pose": "dense", "heading": True, "landmarks": True},
        seed=0 if kind == "simulated" else None,
        source=source or {},
        extras=extras or {},
    )


def noisy_log(steps: int, motion: float, turn: float, drift: float, seed: int = 0) -> Dataset:
    """A real-looking log: clean commanded odometry, a truth that followed it with the model's
    noise."""
    odometry = commanded_motion(steps, seed)
    noise = model_noise(odometry, motion, turn, drift, seed + 1)
    truth = integrate_odometry(np.zeros(3), odometry + noise)
    return log(odometry, truth)


def sightings(
    truth: np.ndarray,
    landmarks: np.ndarray,
    rng: np.random.Generator,
    *,
    range_noise: float,
    bearing_noise: float,
    bias: np.ndarray | None = None,
    curve: tuple[float, float] = (0.0, 0.0),
    every: int = 2,
) -> dict[str, np.ndarray]:
    """Detections of the nearest landmark in the camera's view (|bearing| < ``FIELD_OF_VIEW``)
    every ``every`` steps, with relative range error
    ``bias[landmark] + offset + curvature phi^2 + N(0, range_noise^2)`` and bearing error
    N(0, bearing_noise^2)."""
    steps = truth.shape[0]
    detections = {
        "range": np.zeros((steps, 1)),
        "bearing": np.zeros((steps, 1)),
        "signature": np.full((steps, 1), -1, dtype=np.int64),
        "valid": np.zeros((steps, 1), dtype=np.int8),
    }
    bias = np.zeros(landmarks.shape[0]) if bias is None else bias
    for k in range(0, steps, every):
        delta = landmarks - truth[k, :2]
        bearings = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - truth[k, 2])
        distance = np.where(np.abs(bearings) < FIELD_OF_VIEW, np.hypot(*delta.T), np.inf)
        i = int(np.argmin(distance))
        if not np.isfinite(distance[i]):
            continue
        phi = float(bearings[i])
        relative = bias[i] + curve[0] + curve[1] * phi**2 + range_noise * rng.standard_normal()
        detections["range"][k, 0] = distance[i] * (1.0 + relative)
        detections["bearing"][k, 0] = float(
            wrap_angles(phi + bearing_noise * rng.standard_normal())
        )
        detections["signature"][k, 0] = i
        detections["valid"][k, 0] = 1
    return detections
