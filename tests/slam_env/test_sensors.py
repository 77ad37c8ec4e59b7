"""Sensors: every simulated detection checked against an independent computation from the
true pose and the poles; noise, misidentification and odometry statistics."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from sim_episodes import episode

import scenarios
import slam_env
from slam_env.sensors import HeadSchedule, NoiseSource, Odometer


def _wrap(angles: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * angles))


def _poles(scenario) -> dict[int, tuple[tuple[float, float], float, int]]:
    return {pole.id: (pole.position, pole.radius, pole.twin) for pole in scenario.field.poles}


def _segment_hits_circle(start, end, center, radius) -> bool:
    start, end, center = np.asarray(start), np.asarray(end), np.asarray(center)
    direction = end - start
    t = np.clip(np.dot(center - start, direction) / np.dot(direction, direction), 0.0, 1.0)
    return float(np.linalg.norm(start + t * direction - center)) <= radius


def test_noise_source_is_a_deterministic_function_of_the_generator():
    first = NoiseSource(np.random.default_rng(7), block=5)
    second = NoiseSource(np.random.default_rng(7), block=5)
    draws = [(first.normal(), first.uniform()) for _ in range(23)]
    assert draws == [(second.normal(), second.uniform()) for _ in range(23)]
    uniforms = np.array([u for _, u in draws])
    assert np.all((uniforms >= 0) & (uniforms < 1))


@pytest.mark.parametrize("name", scenarios.names())
def test_head_schedule_stays_within_the_ers210_limits(name):
    scenario = scenarios.load(name)
    head = HeadSchedule(scenario)
    times = np.linspace(0.0, 3 * scenario.head.pan_period, 20001)
    pans = np.array([head.pan(t) for t in times])
    assert np.abs(pans).max() <= math.radians(89.6) + 1e-12
    assert np.abs(np.diff(pans) / np.diff(times)).max() <= 3.011
    # Head swing plus half the field of view: the camera covers about -120..120 deg.
    coverage = math.degrees(np.abs(pans).max() + scenario.sensor.fov / 2)
    assert 115.0 <= coverage <= 120.0


@pytest.mark.parametrize("name", scenarios.names())
def test_every_detection_agrees_with_an_independent_computation(name):
    scenario = scenarios.load(name)
    steps = episode(name)
    valid = steps["obs/valid"].astype(bool)
    assert valid.any()
    poses = steps["info/detection_pose"][valid]
    pans = steps["info/detection_pan"][valid]
    truth = steps["info/true_signature"][valid]
    ranges, bearings = steps["obs/range"][valid], steps["obs/bearing"][valid]
    signatures = steps["obs/signature"][valid]
    poles = _poles(scenario)
    positions = np.array([poles[t][0] for t in truth])
    delta = positions - poses[:, :2]
    true_range = np.hypot(delta[:, 0], delta[:, 1])
    true_bearing = _wrap(np.arctan2(delta[:, 1], delta[:, 0]) - poses[:, 2])

    # Inside the head's field of view at that frame, within range.
    assert np.all(np.abs(_wrap(true_bearing - pans)) <= scenario.sensor.fov / 2 + 1e-9)
    assert np.all(true_range <= scenario.sensor.max_range + 1e-12)
    assert np.all(np.abs(pans) <= scenario.head.pan_amplitude + 1e-12)
    # Not occluded: no other pole's circle crosses the line of sight (no occluders here).
    for pose, target in zip(poses[:3000], truth[:3000], strict=True):
        for other, (center, radius, _) in poles.items():
            if other != target:
                assert not _segment_hits_circle(pose[:2], poles[target][0], center, radius)
    # Noise consistent with the configuration: normalised errors ~ N(0, 1).
    count = len(ranges)
    range_z = (ranges - true_range) / (scenario.sensor.range_std_fraction * true_range)
    bearing_z = _wrap(bearings - true_bearing) / scenario.sensor.bearing_std
    for z in (range_z, bearing_z):
        assert abs(z.mean()) < 5 / math.sqrt(count)
        assert abs(z.std() - 1.0) < 5 / math.sqrt(2 * count)
        assert np.abs(z).max() < 7.0
    assert np.all((bearings > -math.pi) & (bearings <= math.pi))
    # Labels: the true id, or exactly the mirror twin, at the configured rate.
    wrong = signatures != truth
    twins = np.array([poles[t][2] for t in truth])
    assert np.all(signatures[wrong] == twins[wrong])
    rate = scenario.sensor.misidentification_rate
    assert abs(wrong.mean() - rate) <= 5 * math.sqrt(rate * (1 - rate) / count) + 1e-12
    # Slots fill from the front; empty ones follow the documented convention.
    assert np.all(np.diff(steps["obs/valid"], axis=1) <= 0)
    empty = ~valid
    assert np.all(steps["obs/range"][empty] == 0) and np.all(steps["obs/bearing"][empty] == 0)
    assert np.all(steps["obs/signature"][empty] == -1)
    assert np.all(steps["info/true_signature"][empty] == -1)
    assert np.all(steps["info/detection_pose"][empty] == 0)


def _steady_view(overrides: dict, steps: int, seed: int = 3):
    """Detections of a robot standing still, head fixed straight ahead."""
    env = gym.make(slam_env.ENV_ID, scenario="gutmann", overrides=overrides)
    observation, _ = env.reset(seed=seed)
    collected = [observation]
    for _ in range(steps):
        observation, *_ = env.step(np.zeros(3))
        collected.append(observation)
    env.close()
    return {key: np.stack([obs[key] for obs in collected]) for key in collected[0]}


def test_pole_right_in_front_is_measured_with_the_configured_noise():
    # The robot at (-0.5, 0) faces pole 5 at (1.5, 1): distance sqrt(5), nothing in between.
    distance = math.hypot(2.0, 1.0)
    heading = math.degrees(math.atan2(1.0, 2.0))
    fraction, bearing_std_deg = 0.15, 2.0
    observed = _steady_view(
        {
            "robot.start_position": [-0.5, 0.0],
            "robot.start_heading_deg": heading,
            "head.pan_amplitude_deg": 0.0,
            "sensor.fov_deg": 20.0,
            "sensor.detection_probability": 1.0,
            "sensor.misidentification_rate": 0.0,
            "sensor.range_std_fraction": fraction,
            "sensor.bearing_std_deg": bearing_std_deg,
        },
        steps=400,
    )
    valid = observed["valid"].astype(bool)
    assert np.all(observed["signature"][valid] == 5)
    ranges, bearings = observed["range"][valid], observed["bearing"][valid]
    count = len(ranges)
    assert count >= 400 * 10, "every frame of every step sees it"
    sigma_r, sigma_b = fraction * distance, math.radians(bearing_std_deg)
    assert abs(ranges.mean() - distance) < 5 * sigma_r / math.sqrt(count)
    assert abs(ranges.std() / sigma_r - 1) < 5 / math.sqrt(2 * count)
    assert abs(bearings.mean()) < 5 * sigma_b / math.sqrt(count)
    assert abs(bearings.std() / sigma_b - 1) < 5 / math.sqrt(2 * count)


def test_unidentified_detections_and_detection_probability():
    observed = _steady_view(
        {
            "robot.start_position": [-0.5, 0.0],
            "robot.start_heading_deg": math.degrees(math.atan2(1.0, 2.0)),
            "head.pan_amplitude_deg": 0.0,
            "sensor.fov_deg": 20.0,
            "sensor.detection_probability": 0.5,
            "sensor.misidentification_rate": 0.2,
            "sensor.unidentified_rate": 0.3,
        },
        steps=300,
    )
    frames = 300 * 21 // 2 + 1
    valid = observed["valid"].astype(bool)
    count = int(valid.sum())
    assert abs(count / frames - 0.5) < 5 * math.sqrt(0.25 / frames)
    signatures = observed["signature"][valid]
    for value, rate in ((5, 0.5), (4, 0.2), (-1, 0.3)):
        share = float(np.mean(signatures == value))
        assert abs(share - rate) < 5 * math.sqrt(rate * (1 - rate) / count)


@pytest.mark.parametrize("name", scenarios.names())
def test_odometry_is_the_command_with_the_configured_slip_noise(name):
    scenario = scenarios.load(name)
    steps = episode(name)
    odometer = Odometer(scenario)
    commanded = np.array([odometer.commanded(*action) for action in steps["action"].tolist()])
    measured = steps["obs/odometry"][1:]
    np.testing.assert_array_equal(steps["obs/odometry"][0], np.zeros(3))
    distance = np.hypot(commanded[:, 0], commanded[:, 1])
    moving = distance > 1e-4
    noise = scenario.odometry
    z_x = (measured[moving, 0] - commanded[moving, 0]) / (
        noise.translation_std_fraction * distance[moving]
    )
    rotation_std = noise.rotation_std_fraction * np.abs(commanded[:, 2])
    rotation_std += noise.rotation_std_per_meter * distance
    z_theta = (measured[moving, 2] - commanded[moving, 2]) / rotation_std[moving]
    for z in (z_x, z_theta):
        assert abs(z.mean()) < 5 / math.sqrt(len(z))
        assert abs(z.std() - 1) < 5 / math.sqrt(2 * len(z))
    # Truth follows the command closely (no bumps on the route): the commanded motion
    # composed over an episode stays near the true path.
    poses = steps["info/pose"]
    first, last = poses[:-1], poses[1:]
    cos_t, sin_t = np.cos(first[:, 2]), np.sin(first[:, 2])
    dx, dy = last[:, 0] - first[:, 0], last[:, 1] - first[:, 1]
    true_step = np.stack([cos_t * dx + sin_t * dy, -sin_t * dx + cos_t * dy], axis=1)
    assert np.abs(true_step - commanded[:, :2]).mean() < 0.1 * distance.mean() + 1e-4
