"""The pymunk world: walls and poles stop the robot, bumps change the true motion, occluders
block the line of sight."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest

import scenarios
from slam_env.physics import World

SYNTHETIC = scenarios.load("thesis_synthetic")
GUTMANN = scenarios.load("gutmann")


def _walk(world: World, scenario, command, seconds: float) -> list[tuple[float, float, float]]:
    world.command(*command)
    poses = []
    for _ in range(round(seconds / scenario.substep)):
        world.advance(scenario.substep)
        poses.append(world.pose())
    return poses


@pytest.mark.parametrize("scenario", [GUTMANN, SYNTHETIC], ids=["gutmann", "thesis_synthetic"])
@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 180.0, -90.0, 30.0, 150.0])
def test_robot_cannot_leave_the_field(scenario, heading_deg):
    scenario = scenario.with_overrides(
        {"robot.start_position": [0.3, 0.2], "robot.start_heading_deg": heading_deg}
    )
    world = World(scenario)
    half_length, half_width = scenario.field.length / 2, scenario.field.width / 2
    gait = scenario.gait
    # Contacts are found once shapes overlap: a corner can sink in by one substep's motion.
    reach = 0.5 * math.hypot(scenario.robot.length, scenario.robot.width)
    slack = (gait.max_forward + gait.max_sideways + gait.max_turn * reach) * scenario.substep
    for command in ((gait.max_forward, 0.0, 0.0), (gait.max_forward, gait.max_sideways, 0.3)):
        for x, y, _ in _walk(world, scenario, command, 25.0):
            assert abs(x) < half_length and abs(y) < half_width
        for cx, cy in world.robot_corners():
            assert abs(cx) <= half_length + slack and abs(cy) <= half_width + slack


@pytest.mark.parametrize("scenario", [GUTMANN, SYNTHETIC], ids=["gutmann", "thesis_synthetic"])
def test_robot_cannot_pass_through_a_pole(scenario):
    # Pole 2 moved from the wall into the field, straight ahead of the robot: only the pole
    # can stop it there, and with the pole elsewhere it walks on to the wall.
    pole_y = -0.4
    start = {"robot.start_position": [0.0, 0.3], "robot.start_heading_deg": -90.0}
    stop_y = pole_y + scenario.field.poles[2].radius + scenario.robot.length / 2
    walk = (scenario.gait.max_forward, 0.0, 0.0)

    blocked = scenario.with_overrides({**start, "field.poles.2.position": [0.0, pole_y]})
    pole = blocked.field.poles[2]
    poses = _walk(World(blocked), blocked, walk, 15.0)
    closest = min(math.dist((x, y), pole.position) for x, y, _ in poses)
    # The box's front face stops at the pole's surface (less a substep of penetration).
    assert closest >= pole.radius + blocked.robot.length / 2 - 0.01
    x, y, _ = poses[-1]
    assert y == pytest.approx(stop_y, abs=0.01) and x == pytest.approx(0.0, abs=0.01)

    elsewhere = scenario.with_overrides({**start, "field.poles.2.position": [1.0, 0.6]})
    x, y, _ = _walk(World(elsewhere), elsewhere, walk, 15.0)[-1]
    assert y < stop_y - 0.5, "without the pole in the way the robot walks past where it stood"
    assert y == pytest.approx(-elsewhere.field.width / 2 + elsewhere.robot.length / 2, abs=0.01)


def test_bump_changes_the_true_motion_but_not_the_command():
    scenario = GUTMANN.with_overrides(
        {"robot.start_position": [1.0, 0.0], "robot.start_heading_deg": 0.0}
    )
    world = World(scenario)
    poses = _walk(world, scenario, (0.2, 0.0, 0.0), 5.0)
    travelled = poses[-1][0] - 1.0
    assert travelled < 0.5 * 0.2 * 5.0, "the wall at x = 1.5 stops the 1 m commanded walk"
    assert poses[-1][0] == pytest.approx(1.5 - scenario.robot.length / 2, abs=0.01)


def test_free_walk_follows_the_commanded_arc():
    world = World(GUTMANN)
    forward, turn = 0.05, 0.2
    # The joints reach a new command's velocity at the end of one substep (inertia); from
    # then on the body walks the commanded arc.
    x0, y0, theta0 = _walk(world, GUTMANN, (forward, 0.0, turn), GUTMANN.substep)[-1]
    assert (x0, y0, theta0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    x, y, theta = _walk(world, GUTMANN, (forward, 0.0, turn), GUTMANN.dt)[-1]
    radius, angle = forward / turn, turn * GUTMANN.dt
    assert theta == pytest.approx(angle, abs=1e-9)
    assert x == pytest.approx(radius * math.sin(angle), abs=1e-5)
    assert y == pytest.approx(radius * (1 - math.cos(angle)), abs=1e-5)


def test_line_of_sight_is_blocked_by_occluders_and_poles():
    clear = World(GUTMANN)
    assert clear.line_of_sight(0.0, 0.0, 5)
    # From (-1.4, -0.95) the line to pole 4 at (1.5, -1) grazes pole 2 at (0, -1).
    assert not clear.line_of_sight(-1.4, -0.95, 4)
    with_ball = World(
        GUTMANN.with_overrides(
            {
                "occluders": [
                    {
                        "kind": "ball",
                        "position": [0.75, 0.5],
                        "heading_deg": 0.0,
                        "speed": 0.0,
                        "mass": 0.05,
                        "radius": 0.05,
                    }
                ]
            }
        )
    )
    assert not with_ball.line_of_sight(0.0, 0.0, 5)
    assert with_ball.line_of_sight(0.0, 0.0, 4)


def test_occluders_bounce_around_inside_the_field():
    scenario = GUTMANN.with_overrides(
        {
            "occluders": [
                {
                    "kind": "ball",
                    "position": [0.8, 0.3],
                    "heading_deg": 20.0,
                    "speed": 0.5,
                    "mass": 0.05,
                },
                {
                    "kind": "robot",
                    "position": [-0.8, -0.5],
                    "heading_deg": 100.0,
                    "speed": 0.2,
                    "mass": 1.5,
                },
            ]
        }
    )
    world = World(scenario)
    start = [outline for _, outline in world.occluder_outlines()]
    _walk(world, scenario, (0.0, 0.0, 0.0), 30.0)
    (ball_kind, (bx, by, _)), (robot_kind, corners) = world.occluder_outlines()
    assert (ball_kind, robot_kind) == ("ball", "robot")
    assert (bx, by) != start[0][:2]
    assert abs(bx) < 1.5 and abs(by) < 1.0
    for cx, cy in corners:
        assert abs(cx) <= 1.51 and abs(cy) <= 1.01


def test_raw_chipmunk_calls_agree_with_pymunks_public_api():
    """World's hot paths call Chipmunk through pymunk's cffi binding; the public API must give
    bit-identical motion, poses and line-of-sight answers."""
    scenario = GUTMANN.with_overrides(
        {"robot.start_position": [1.2, 0.6], "robot.start_heading_deg": 20.0}
    )
    fast, public = World(scenario), World(scenario)
    command = (0.2, 0.05, 0.4)  # into the corner: contacts
    fast.command(*command)
    public.command(*command)
    h = scenario.substep
    for _ in range(300):
        fast.advance(h)
        # World.command's mid-substep heading: the body's turn rate plus half the command's
        turning = public._robot.angular_velocity + 0.5 * command[2]
        heading = public._robot.angle + turning * h
        c, s = math.cos(heading), math.sin(heading)
        public._control.velocity = (
            c * command[0] - s * command[1],
            s * command[0] + c * command[1],
        )
        public._control.angular_velocity = command[2]
        public._space.step(h)
        position = public._robot.position
        assert fast.pose() == (position.x, position.y, public._robot.angle)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform((-1.4, -0.9), (1.4, 0.9), (300, 2)):
        for index, pole in enumerate(scenario.field.poles):
            hit = public._space.segment_query_first(
                (x, y), pole.position, 0.0, public._query_filter
            )
            expected = hit is not None and hit.shape is public._pole_shapes[index]
            assert fast.line_of_sight(x, y, index) == expected


def test_the_space_is_emptied_on_reset_on_close_and_when_the_world_is_collected():
    """Freeing a space that still holds bodies can crash pymunk (issue #209): every space a
    world drops is empty first."""
    world = World(GUTMANN)
    first = world._space
    assert first.bodies and first.shapes and first.constraints
    world.reset()
    assert not (first.bodies or first.shapes or first.constraints)
    second = world._space
    world.close()
    assert world.closed and not (second.bodies or second.shapes or second.constraints)
    world.reset()
    assert not world.closed
    third = world._space
    del world
    gc.collect()
    assert not (third.bodies or third.shapes or third.constraints)


def test_a_differential_drive_base_does_not_move_sideways():
    legged = World(SYNTHETIC)
    differential = World(SYNTHETIC.with_overrides({"robot.kind": "differential"}))
    for world in (legged, differential):
        _walk(world, SYNTHETIC, (0.0, SYNTHETIC.gait.max_sideways, 0.0), 1.0)
    start_y = SYNTHETIC.robot.start_position[1]
    assert legged.pose()[1] - start_y > 0.05
    assert differential.pose() == pytest.approx((*SYNTHETIC.robot.start_position, 0.0), abs=1e-12)
