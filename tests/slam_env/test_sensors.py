"""Sensors: every simulated detection checked against an independent computation from the
true pose and the poles; noise, misidentification and odometry statistics."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import scenarios
import slam_env
from slam_env.sensors import (
    CommandedHead,
    HeadSchedule,
    NoiseSource,
    Odometer,
    gait_step_motion,
    twist_motion,
)
from tests.slam_env.motion_reference import compose
from tests.slam_env.sim_episodes import episode, scenario_episode


def _wrap(angles: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * angles))


def _poles(scenario) -> dict[int, tuple[tuple[float, float], float, int]]:
    return {
        pole.id: (pole.position, pole.radius, pole.twin) for pole in scenario.field.all_landmarks
    }


def white_episode(name: str) -> tuple[scenarios.Scenario, dict[str, np.ndarray]]:
    """Scenario ``name`` with its error models off (the white models these tests check; the
    error models have tests of their own) and its autopilot episode, the actions as body
    twists (forward, sideways, turn) also for a differential-drive robot."""
    scenario = scenarios.load(name).without_error_models()
    steps = dict(scenario_episode(scenario))
    if steps["action"].shape[1] == 2:
        steps["action"] = np.insert(steps["action"], 1, 0.0, axis=1)
    return scenario, steps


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
    # The AIBO's head swing plus half the field of view: the camera covers about -120..120
    # deg; a wheeled base's camera is fixed.
    coverage = math.degrees(np.abs(pans).max() + scenario.sensor.fov / 2)
    if scenario.robot.kind == "legged":
        assert 115.0 <= coverage <= 120.0
    else:
        assert np.abs(pans).max() == 0.0


def _arc(actions: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """(N, 3) the SE(2) motion (dx, dy, dtheta) in the start frame of each body twist
    (forward, sideways, turn) of ``actions`` (N, 3) held for ``durations`` (N,) [s]:
    the circular arc in closed form (a straight line without turn; 1 - cos written as
    2 sin^2(angle / 2), which does not cancel at small angles)."""
    forward, sideways, turn = actions.T
    angle = turn * durations
    turning = np.abs(turn) > 1e-12
    safe = np.where(turning, turn, 1.0)
    sin, one_minus_cos = np.sin(angle), 2.0 * np.sin(0.5 * angle) ** 2
    dx = np.where(turning, (forward * sin - sideways * one_minus_cos) / safe, forward * durations)
    dy = np.where(turning, (forward * one_minus_cos + sideways * sin) / safe, sideways * durations)
    return np.stack([dx, dy, angle], axis=1)


def _detections(steps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every valid detection of an episode with what the test needs to recompute it: the
    poles' truth, the frame pose and pan, the end-of-step true pose, the action of its step
    (zero at the reset) and the time from its camera frame to the end of its step."""
    valid = steps["obs/valid"].astype(bool)
    step_of = np.nonzero(valid)[0]
    actions = np.vstack([np.zeros((1, 3)), steps["action"]])
    remaining = steps["info/time"][:, None] - steps["info/detection_time"]
    return {
        "truth": steps["info/true_signature"][valid],
        "frame_pose": steps["info/detection_pose"][valid],
        "pan": steps["info/detection_pan"][valid],
        "end_pose": steps["info/pose"][step_of],
        "action": actions[step_of],
        "remaining": remaining[valid],
        "range": steps["obs/range"][valid],
        "bearing": steps["obs/bearing"][valid],
        "signature": steps["obs/signature"][valid],
    }


def _geometry(poles, truth, poses) -> tuple[np.ndarray, np.ndarray]:
    """True range (N,) and body-frame bearing (N,) of poles ``truth`` (N,) from ``poses``."""
    positions = np.array([poles[t][0] for t in truth])
    delta = positions - poses[:, :2]
    return np.hypot(delta[:, 0], delta[:, 1]), _wrap(
        np.arctan2(delta[:, 1], delta[:, 0]) - poses[:, 2]
    )


def _assert_standard_normal(z: np.ndarray, what: str) -> None:
    count = len(z)
    assert abs(z.mean()) < 5 / math.sqrt(count), what
    assert abs(z.std() - 1.0) < 5 / math.sqrt(2 * count), what
    assert np.abs(z).max() < 7.0, what


def _turn_correlation(z: np.ndarray, detections: dict[str, np.ndarray]) -> float:
    """Correlation of ``z`` with the angle the robot turns between frame and step end."""
    return float(np.corrcoef(z, detections["action"][:, 2] * detections["remaining"])[0, 1])


@pytest.mark.parametrize("name", scenarios.names())
def test_every_detection_agrees_with_an_independent_computation(name):
    scenario, steps = white_episode(name)
    assert scenario.sensor.motion_compensation
    found = _detections(steps)
    count = len(found["range"])
    assert count > 0
    poses, pans, truth = found["frame_pose"], found["pan"], found["truth"]
    poles = _poles(scenario)
    solid = {pole.id: pole.solid for pole in scenario.field.all_landmarks}
    true_range, true_bearing = _geometry(poles, truth, poses)

    # Inside the head's field of view at that frame, within range.
    assert np.all(np.abs(_wrap(true_bearing - pans)) <= scenario.sensor.fov / 2 + 1e-9)
    assert np.all(true_range <= scenario.sensor.max_range + 1e-12)
    assert np.all(true_range >= scenario.sensor.min_range - 1e-12)
    assert np.all(np.abs(pans) <= scenario.head.pan_amplitude + 1e-12)
    # Not occluded: no other pole's circle crosses the line of sight (no occluders here).
    for pose, target in zip(poses[:3000], truth[:3000], strict=True):
        for other, (center, radius, _) in poles.items():
            if other != target and solid[other]:
                assert not _segment_hits_circle(pose[:2], poles[target][0], center, radius)
    # Frames lie inside their step, on the camera's frame grid.
    assert np.all((found["remaining"] >= -1e-9) & (found["remaining"] < scenario.dt - 1e-9))
    frame_interval = scenario.substeps_per_frame * scenario.substep
    frame_numbers = steps["info/time"][np.nonzero(steps["obs/valid"])[0]] - found["remaining"]
    frame_numbers = frame_numbers / frame_interval
    np.testing.assert_allclose(frame_numbers, np.round(frame_numbers), atol=1e-6)
    if name == "thesis_synthetic":
        np.testing.assert_allclose(found["remaining"], 0.0, atol=1e-12)  # frames at step ends

    # Motion compensation: the commanded motion from the frame to the step end, computed here
    # from the action, undone on the report gives back the measurement made in the frame ...
    motion = _arc(found["action"], found["remaining"])
    cos, sin = np.cos(motion[:, 2]), np.sin(motion[:, 2])
    end_x = found["range"] * np.cos(found["bearing"])
    end_y = found["range"] * np.sin(found["bearing"])
    frame_x = motion[:, 0] + cos * end_x - sin * end_y
    frame_y = motion[:, 1] + sin * end_x + cos * end_y
    frame_range = np.hypot(frame_x, frame_y)
    frame_bearing = np.arctan2(frame_y, frame_x)
    # ... whose errors against the frame's geometry are the configured noise, ~ N(0, 1).
    range_z = (frame_range - true_range) / (scenario.sensor.range_std_fraction * true_range)
    bearing_z = _wrap(frame_bearing - true_bearing) / scenario.sensor.bearing_std
    _assert_standard_normal(range_z, "range error in the frame")
    _assert_standard_normal(bearing_z, "bearing error in the frame")
    assert np.all((found["bearing"] > -math.pi) & (found["bearing"] <= math.pi))

    # Against the TRUE end-of-step pose (what the estimators assume) the errors are the
    # configured noise too, with no bias from the robot's turning: the route never bumps, so
    # the true motion is the commanded one.
    end_range, end_bearing = _geometry(poles, truth, found["end_pose"])
    end_bearing_z = _wrap(found["bearing"] - end_bearing) / scenario.sensor.bearing_std
    end_range_z = (found["range"] - end_range) / (scenario.sensor.range_std_fraction * end_range)
    _assert_standard_normal(end_bearing_z, "bearing error at the step end")
    _assert_standard_normal(end_range_z, "range error at the step end")
    if name == "gutmann":
        assert np.abs(found["action"][:, 2] * found["remaining"]).max() > 0.1  # it turns
        assert abs(_turn_correlation(end_bearing_z, found)) < 5 / math.sqrt(count)

    # Labels: the true id, or exactly the mirror twin, at the configured rate.
    signatures = found["signature"]
    wrong = signatures != truth
    twins = np.array([poles[t][2] for t in truth])
    assert np.all(signatures[wrong] == twins[wrong])
    rate = scenario.sensor.misidentification_rate
    assert abs(wrong.mean() - rate) <= 5 * math.sqrt(rate * (1 - rate) / count) + 1e-12
    # Slots fill from the front; empty ones follow the documented convention.
    assert np.all(np.diff(steps["obs/valid"], axis=1) <= 0)
    empty = ~steps["obs/valid"].astype(bool)
    assert np.all(steps["obs/range"][empty] == 0) and np.all(steps["obs/bearing"][empty] == 0)
    assert np.all(steps["obs/signature"][empty] == -1)
    assert np.all(steps["info/true_signature"][empty] == -1)
    assert np.all(steps["info/detection_pose"][empty] == 0)
    assert np.all(steps["info/detection_pan"][empty] == 0)
    assert np.all(steps["info/detection_time"][empty] == 0)


def test_without_motion_compensation_detections_are_relative_to_their_frame():
    """The uncompensated form (for studying the effect): the report is the measurement made
    in the frame, so against the end-of-step pose its bearing error follows the turn."""
    scenario = scenarios.load("gutmann")
    overrides = {"sensor.motion_compensation": False}
    plain = _detections(episode("gutmann", max_steps=1500, overrides=tuple(overrides.items())))
    compensated = _detections(episode("gutmann", max_steps=1500))
    poles = _poles(scenario)
    true_range, true_bearing = _geometry(poles, plain["truth"], plain["frame_pose"])
    range_z = (plain["range"] - true_range) / (scenario.sensor.range_std_fraction * true_range)
    _assert_standard_normal(range_z, "range error in the frame")
    _assert_standard_normal(
        _wrap(plain["bearing"] - true_bearing) / scenario.sensor.bearing_std,
        "bearing error in the frame",
    )
    # The same draws: compensation changes the reported values, nothing else.
    for key in ("truth", "frame_pose", "remaining", "signature"):
        np.testing.assert_array_equal(plain[key], compensated[key])
    _, end_bearing = _geometry(poles, plain["truth"], plain["end_pose"])
    end_z = _wrap(plain["bearing"] - end_bearing) / scenario.sensor.bearing_std
    assert end_z.std() > 1.05  # the unmodelled error the compensation removes
    assert _turn_correlation(end_z, plain) > 0.3
    # Moving the frame's measurement by the commanded motion to the step end (computed here)
    # gives exactly the compensated report.
    motion = _arc(plain["action"], plain["remaining"])
    cos, sin = np.cos(motion[:, 2]), np.sin(motion[:, 2])
    seen_x = plain["range"] * np.cos(plain["bearing"]) - motion[:, 0]
    seen_y = plain["range"] * np.sin(plain["bearing"]) - motion[:, 1]
    np.testing.assert_allclose(np.hypot(seen_x, seen_y), compensated["range"], atol=1e-9)
    end_bearing = np.arctan2(-sin * seen_x + cos * seen_y, cos * seen_x + sin * seen_y)
    np.testing.assert_allclose(_wrap(end_bearing - compensated["bearing"]), 0.0, atol=1e-9)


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
def test_odometry_is_the_executed_gait_motion_with_the_configured_slip_noise(name):
    scenario, steps = white_episode(name)
    actions = steps["action"]
    previous = np.vstack([np.zeros((1, 3)), actions[:-1]])
    lag = np.full(len(actions), scenario.substep)
    # The gait walks the previous command for one physics substep (the body's lag), then
    # the step's own command.
    executed = compose(_arc(previous, lag), _arc(actions, scenario.dt - lag))
    odometer = Odometer(scenario)
    by_odometer = [
        odometer.executed(tuple(p), tuple(a)) for p, a in zip(previous, actions, strict=True)
    ]
    np.testing.assert_allclose(by_odometer, executed, rtol=0, atol=1e-12)
    measured = steps["obs/odometry"][1:]
    np.testing.assert_array_equal(steps["obs/odometry"][0], np.zeros(3))
    distance = np.hypot(executed[:, 0], executed[:, 1])
    moving = distance > 1e-4
    noise = scenario.odometry
    z_x = (measured[moving, 0] - executed[moving, 0]) / (
        noise.translation_std_fraction * distance[moving]
    )
    rotation_std = noise.rotation_std_fraction * np.abs(executed[:, 2])
    rotation_std += noise.rotation_std_per_meter * distance
    z_theta = (measured[moving, 2] - executed[moving, 2]) / rotation_std[moving]
    for z in (z_x, z_theta):
        assert abs(z.mean()) < 5 / math.sqrt(len(z))
        assert abs(z.std() - 1) < 5 / math.sqrt(2 * len(z))
    # The truth walks exactly that motion where nothing is in the way (the route never bumps):
    # the physics and the odometry agree on the gait, only the slip noise differs.
    poses = steps["info/pose"]
    first, last = poses[:-1], poses[1:]
    cos_t, sin_t = np.cos(first[:, 2]), np.sin(first[:, 2])
    dx, dy = last[:, 0] - first[:, 0], last[:, 1] - first[:, 1]
    true_step = np.stack([cos_t * dx + sin_t * dy, -sin_t * dx + cos_t * dy], axis=1)
    np.testing.assert_allclose(true_step, executed[:, :2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(_wrap(last[:, 2] - first[:, 2] - executed[:, 2]), 0.0, atol=1e-9)
    # ... whereas the command alone, without the lag, misses it where commands change.
    commanded = _arc(actions, np.full(len(actions), scenario.dt))
    assert np.abs(true_step - commanded[:, :2]).max() > 100 * 1e-6


def test_twist_motion_and_gait_step_motion_in_closed_form():
    rng = np.random.default_rng(4)
    twists = rng.uniform(-1, 1, (200, 3)) * [0.2, 0.1, 1.0]
    twists[::7, 2] = 0.0
    durations = rng.uniform(0.0, 0.5, 200)
    expected = _arc(twists, durations)
    got = np.array(
        [twist_motion(*t, d) for t, d in zip(twists.tolist(), durations.tolist(), strict=True)]
    )
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-14)
    previous = np.roll(twists, 1, axis=0)
    lag = np.full(200, 0.02)
    expected = compose(_arc(previous, lag), _arc(twists, durations + 0.02 - lag))
    got = [
        gait_step_motion(tuple(p), tuple(t), d + 0.02, 0.02)
        for p, t, d in zip(previous.tolist(), twists.tolist(), durations.tolist(), strict=True)
    ]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-14)


@pytest.mark.parametrize("speed", [3.011, 1.0])
def test_commanded_head_slews_at_its_speed_within_the_limits(speed):
    scenario = scenarios.load("gutmann").with_overrides(
        {"head.mode": "commanded", "head.pan_speed": speed, "head.start_pan_deg": 10.0}
    )
    head = CommandedHead(scenario)
    limit = math.radians(89.6)
    assert head.pan(0.0) == pytest.approx(math.radians(10.0))
    rng = np.random.default_rng(3)
    times, pans, now = [0.0], [head.pan(0.0)], 0.0
    for _ in range(200):
        target = float(rng.uniform(-limit, limit))
        head.point(target, now)
        assert head.target == target
        for _ in range(int(rng.integers(1, 30))):
            now += 0.02
            times.append(now)
            pans.append(head.pan(now))
        # at full speed until the target, then held there
        step = abs(pans[-1] - pans[-2])
        assert pans[-1] == target or step == pytest.approx(0.02 * speed)
    pans, times = np.array(pans), np.array(times)
    assert np.abs(pans).max() <= limit
    assert np.abs(np.diff(pans) / np.diff(times)).max() <= speed * (1 + 1e-9)
    head.point(0.5, now)
    assert head.pan(now + 10.0) == 0.5
    head.reset()
    assert head.pan(0.0) == pytest.approx(math.radians(10.0)) and head.target == head.pan(0.0)


def test_head_mode_is_validated():
    gutmann = scenarios.load("gutmann")
    assert gutmann.head.mode == "sweep" and gutmann.head.pan_speed == 3.011
    with pytest.raises(scenarios.ScenarioError, match=r"head\.mode"):
        gutmann.with_overrides({"head.mode": "wiggle"})
    with pytest.raises(scenarios.ScenarioError, match=r"head\.pan_speed"):
        gutmann.with_overrides({"head.pan_speed": 3.5})
    with pytest.raises(scenarios.ScenarioError, match=r"head\.start_pan_deg"):
        gutmann.with_overrides({"head.start_pan_deg": 95.0})
