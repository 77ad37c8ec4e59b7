"""The camera of many landmarks and of the sensing error models: bit-identical to the plain
camera without models, a 1,000-landmark field through the env, a dataset, an estimator and the
picture, landmarks that are no bodies, and the shipped scenarios' streams unchanged."""

from __future__ import annotations

import hashlib
import math

import gymnasium as gym
import numpy as np
import pytest

import estimators
import scenarios
import slam_env
from scenarios.noise import matched_noise
from scenarios.worlds import landmark_field, scattered_landmarks
from slam_env import render
from slam_env.dataset import record
from slam_env.landmark_camera import VECTORISED_LANDMARKS, LandmarkCamera, make_camera
from slam_env.physics import World
from slam_env.sensors import Camera
from tests.slam_env.sim_episodes import episode, scenario_episode

#: Digests of the first 600 steps of seed 3 of each shipped scenario (every observation, info
#: and action array), taken from the datasets ``slam-env generate`` wrote before the error
#: models and landmark worlds existed (``mrclam``: when it was added, again when its gap steps
#: gained ``odometry_extra_variance``, every other array unchanged, when its gaps came to
#: hold the command, and when its odometry gained the heading bias per metre): the shipped
#: scenarios keep their bytes.
SHIPPED_DIGESTS = {
    "gutmann": "206b5e0eab10b7cc7000cb3211a08c3ed8f57969ae2545e1cad8f5dd1740c883",
    "thesis_synthetic": "33784dd6d6d02e8ffed5532e79503c89881ebba4bac9a50f70e2886e3e51f2cb",
    "mrclam": "cbc406e46feea4eb8db78016af5ea5afd60648dc44f0a3924db8fb81b25d24ca",
}
DIGEST_STEPS = 600
LANDMARKS = 1000


def _digest(steps: dict[str, np.ndarray]) -> str:
    """The digest of an episode's arrays in the layout of a dataset: groups, keys in order."""
    digest = hashlib.sha256()
    for group, prefix in (("observations", "obs/"), ("infos", "info/")):
        for key in sorted(name[len(prefix) :] for name in steps if name.startswith(prefix)):
            digest.update(f"{group}/{key}".encode())
            digest.update(np.ascontiguousarray(steps[prefix + key]).tobytes())
    actions = np.vstack([np.full((1, steps["action"].shape[1]), np.nan), steps["action"]])
    digest.update(np.ascontiguousarray(actions).tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("name", scenarios.names())
def test_shipped_scenarios_keep_their_streams(name):
    assert _digest(episode(name, 3, DIGEST_STEPS)) == SHIPPED_DIGESTS[name]
    scenario = scenarios.load(name)
    world = World(scenario)
    camera = make_camera(scenario, slam_env.field.FieldGeometry(scenario), world)
    assert type(camera) is (LandmarkCamera if scenario.sensor.outliers else Camera)


def _stream(scenario: scenarios.Scenario, camera: str, steps: int) -> list[np.ndarray]:
    env = gym.make(slam_env.ENV_ID, scenario=scenario)
    inner = env.unwrapped
    if camera != "made":
        inner._camera = LandmarkCamera(
            inner.scenario, inner.geometry, inner._world, vectorised=camera == "vectorised"
        )
    pilot = slam_env.autopilot(env)
    observation, info = env.reset(seed=4)
    stream = []
    for _ in range(steps):
        observation, _, _, _, info = env.step(pilot(info))
        stream.append(
            np.concatenate(
                [observation[key].ravel().astype(np.float64) for key in sorted(observation)]
                + [info["detection_pose"].ravel(), info["true_signature"].astype(np.float64)]
            )
        )
    env.close()
    return stream


@pytest.mark.parametrize("name", scenarios.names())
def test_landmark_camera_without_models_is_the_plain_camera_bit_for_bit(name):
    scenario = scenarios.load(name)
    plain = _stream(scenario, "made", 800)
    for camera in ("vectorised", "one by one"):
        other = _stream(scenario, camera, 800)
        assert all(np.array_equal(a, b) for a, b in zip(plain, other, strict=True)), camera


def test_the_camera_is_chosen_by_landmarks_and_models():
    base = scenarios.load("thesis_synthetic")
    many = scattered_landmarks(base, VECTORISED_LANDMARKS + 1, clearance=0.2, radius=0.01)
    clutter = base.with_overrides({"sensor.clutter": {"rate": 0.1}})
    for scenario, expected in ((base, Camera), (many, LandmarkCamera), (clutter, LandmarkCamera)):
        camera = make_camera(scenario, slam_env.field.FieldGeometry(scenario), World(scenario))
        assert type(camera) is expected


@pytest.fixture(scope="module")
def large_field() -> scenarios.Scenario:
    return landmark_field(scenarios.load("thesis_synthetic"), LANDMARKS).with_overrides(
        {"max_episode_steps": 300}
    )


def test_a_thousand_landmarks_run_through_the_env(large_field):
    assert len(large_field.pole_ids) == LANDMARKS
    steps = scenario_episode(large_field, 0)
    valid = steps["obs/valid"].astype(bool)
    truth = steps["info/true_signature"][valid]
    assert valid.sum() > 200 and steps["info/dropped_detections"].sum() == 0
    # Every detection is of a landmark in view and range at its frame (the step's end).
    positions = np.array([pole.position for pole in large_field.field.all_landmarks])
    poses = steps["info/detection_pose"][valid]
    delta = positions[truth] - poses[:, :2]
    bearing = np.arctan2(delta[:, 1], delta[:, 0]) - poses[:, 2]
    offset = np.angle(np.exp(1j * (bearing - steps["info/detection_pan"][valid])))
    assert np.all(np.abs(offset) <= large_field.sensor.fov / 2 + 1e-9)
    assert np.all(np.hypot(*delta.T) <= large_field.sensor.max_range + 1e-9)
    # The route stays clear of the landmarks: the robot's box never touches one.
    reach = 0.5 * math.hypot(large_field.robot.length, large_field.robot.width)
    gaps = np.hypot(*(steps["info/pose"][:, None, :2] - positions[None]).transpose(2, 0, 1))
    assert gaps.min() > reach + large_field.field.landmarks.radius


def test_a_thousand_landmarks_make_a_dataset_an_estimate_and_a_picture(large_field, tmp_path):
    dataset = record(large_field, seed=1)
    dataset.save(tmp_path / "large.npz")
    dataset = slam_env.dataset.load(tmp_path / "large.npz")
    assert dataset.landmark_ids.shape == (LANDMARKS,)
    ekf = estimators.make("ekf", **matched_noise(large_field), association="known")
    ekf.reset(seed=0)
    odometry = None
    for observation, _info in dataset.steps():
        estimate = estimators.step(
            ekf, odometry, estimators.Measurements.from_observation(observation)
        )
        odometry = observation["odometry"]
    # The estimate is in the map frame, the start pose's (no turn at the start here).
    start = dataset.infos["pose"][0]
    assert start[2] == 0.0
    truth = dataset.infos["pose"][-1]
    assert math.dist(estimate.pose[:2] + start[:2], truth[:2]) < 0.2
    mapped = dict(zip(estimate.landmark_ids.tolist(), estimate.landmarks, strict=True))
    assert len(mapped) > 30
    errors = [math.dist(mapped[i] + start[:2], dataset.landmark_positions[i]) for i in mapped]
    assert np.median(errors) < 0.3

    env = gym.make(slam_env.ENV_ID, scenario=large_field, render_mode="rgb_array")
    pilot = slam_env.autopilot(env)
    _, info = env.reset(seed=1)
    for _ in range(5):
        _, _, _, _, info = env.step(pilot(info))
    frame = env.render()
    geometry = env.unwrapped.geometry
    assert max(frame.shape[:2]) <= render.MAX_IMAGE_SIDE
    landmark = np.all(frame == np.array(render.LANDMARK), axis=2)
    for x, y in geometry.pole_positions[::97].tolist():
        row, column = render.to_pixel(geometry, x, y)
        assert landmark[row - 1 : row + 2, column - 1 : column + 2].any()


def test_landmarks_that_are_no_bodies_neither_stop_the_robot_nor_hide_others():
    base = scenarios.load("thesis_synthetic")
    marks = base.with_overrides(
        {
            "field.poles": [],
            "field.landmarks": {
                "ids": [7, 8],
                "positions": [[0.5, 0.0], [1.0, 0.0]],
                "radius": 0.2,
                "solid": False,
            },
            "robot.start_position": [0.0, 0.0],
        }
    )
    world = World(marks)
    # Landmark 7 stands in the line of sight to 8: a mark hides nothing.
    assert world.line_of_sight(0.0, 0.0, 0) and world.line_of_sight(0.0, 0.0, 1)
    world.command(marks.gait.max_forward, 0.0, 0.0)
    for _ in range(round(6.0 / marks.substep)):
        world.advance(marks.substep)
    assert world.pose()[0] > 1.0  # it walked through both
    solid = marks.with_overrides({"field.landmarks.solid": True})
    assert not World(solid).line_of_sight(0.0, 0.0, 1)
    # A mark on the boundary is seen: the wall it stands on does not hide it.
    edge = marks.with_overrides({"field.landmarks.positions": [[1.5, 0.0], [0.5, 0.5]]})
    assert World(edge).line_of_sight(0.0, 0.0, 0)
