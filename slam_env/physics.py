"""The physical world in pymunk (the only module that imports it): the field boundary as static
segments, the solid landmarks (poles) as static circles, the robot as a box driven through a
kinematic control body (pymunk's top-down pattern: a PivotJoint and a GearJoint with
``max_bias = 0`` match the body's velocity to the gait command with bounded force and torque,
so walls and poles really stop it) and optional occluders that bounce around and block the
camera's line of sight. A legged robot (the AIBO) walks forward, sideways and turns; a
differential-drive base rolls forward and turns (unicycle kinematics: its wheels do not roll
sideways, so the control body never moves it sideways). Landmarks that are not solid are no
bodies: nothing bumps into them and they hide nothing.
"""

from __future__ import annotations

import math
import weakref

import pymunk
from pymunk._chipmunk import ffi, lib

from scenarios import Scenario

#: Collision category of the AIBO's shape; line-of-sight queries leave it out.
_ROBOT_CATEGORY = 0b1
_OBSTACLE_ELASTICITY = 1.0
_OBSTACLE_FRICTION = 1.0

# The hot paths (a step at 20,000 steps/s has 50 us) call Chipmunk through pymunk's own cffi
# binding: pymunk's Python wrappers cost more than the C calls they wrap (Space.step's deferred
# add/remove bookkeeping and attribute writes through a Python __setattr__, a Vec2d per position
# read, a SegmentQueryInfo per query). pymunk is pinned (7.4.0), and
# tests/slam_env/test_physics.py checks these calls against pymunk's public API.


class World:
    """The pymunk space of one scenario. Poses are (x [m], y [m], theta [rad]) in the field
    frame; ``theta`` is not wrapped here.

    The space is emptied before it is dropped, on :meth:`reset`, on :meth:`close` and when the
    world itself is collected (a ``weakref.finalize``): freeing a Chipmunk space while the
    garbage collector finalises one of its bodies can crash the process (pymunk issue #209),
    whereas a space that holds nothing is always safe to free. After :meth:`close`, only
    :meth:`reset` may be called (it builds a new space).
    """

    def __init__(self, scenario: Scenario) -> None:
        self._scenario = scenario
        self._query_filter = pymunk.ShapeFilter(
            mask=pymunk.ShapeFilter.ALL_MASKS() ^ _ROBOT_CATEGORY
        )
        landmarks = scenario.field.all_landmarks
        self._pole_positions = [pole.position for pole in landmarks]
        # The point a line-of-sight query to a landmark that is no body runs to: its near side
        # is seen, so that a landmark on the boundary is not hidden by the wall it stands on.
        self._pole_radii = [pole.radius for pole in landmarks]
        self._walks_sideways = scenario.robot.kind == "legged"
        self.reset()

    def reset(self) -> None:
        """Rebuild the space with the robot and the occluders at their start poses (a fresh
        space, so that no cached contact state carries over between episodes)."""
        self._release_space()
        scenario = self._scenario
        space = pymunk.Space()
        space.collision_slop = 0.001
        half_length, half_width = scenario.field.length / 2, scenario.field.width / 2
        corners = [
            (-half_length, -half_width),
            (half_length, -half_width),
            (half_length, half_width),
            (-half_length, half_width),
        ]
        for start, end in zip(corners, corners[1:] + corners[:1], strict=True):
            space.add(self._obstacle(pymunk.Segment(space.static_body, start, end, 0.0)))
        self._pole_shapes: list[pymunk.Shape | None] = []
        for pole in scenario.field.all_landmarks:
            if not pole.solid:
                self._pole_shapes.append(None)
                continue
            shape = self._obstacle(pymunk.Circle(space.static_body, pole.radius, pole.position))
            space.add(shape)
            self._pole_shapes.append(shape)

        robot = scenario.robot
        size = (robot.length, robot.width)
        self._robot = pymunk.Body(robot.mass, pymunk.moment_for_box(robot.mass, size))
        self._robot.position = robot.start_position
        self._robot.angle = robot.start_heading
        shape = pymunk.Poly.create_box(self._robot, size, radius=0.0)
        shape.friction = robot.friction
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY)
        self._control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._control.position = robot.start_position
        pivot = pymunk.PivotJoint(self._control, self._robot, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = robot.max_force
        gear = pymunk.GearJoint(self._control, self._robot, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = robot.max_torque
        space.add(self._robot, shape, self._control, pivot, gear)

        self._occluders = []
        for occluder in scenario.occluders:
            if occluder.kind == "ball":
                moment = pymunk.moment_for_circle(occluder.mass, 0.0, occluder.radius)
            else:
                moment = pymunk.moment_for_box(occluder.mass, (occluder.length, occluder.width))
            body = pymunk.Body(occluder.mass, moment)
            body.position = occluder.position
            body.angle = occluder.heading
            body.velocity = (
                occluder.speed * math.cos(occluder.heading),
                occluder.speed * math.sin(occluder.heading),
            )
            if occluder.kind == "ball":
                occluder_shape = pymunk.Circle(body, occluder.radius)
            else:
                occluder_shape = pymunk.Poly.create_box(body, (occluder.length, occluder.width))
            occluder_shape.elasticity = _OBSTACLE_ELASTICITY
            occluder_shape.friction = 0.0
            space.add(body, occluder_shape)
            self._occluders.append(body)
        self._space = space
        self._emptied = weakref.finalize(self, _empty_space, space)
        self._cp_space = space._space
        self._cp_robot = self._robot._body
        self._cp_control = self._control._body
        self._cp_poles = [None if shape is None else shape._shape for shape in self._pole_shapes]
        self._query_info = ffi.new("cpSegmentQueryInfo *")
        self.command(0.0, 0.0, 0.0)

    def close(self) -> None:
        """Empty and drop the space now (see the class docstring)."""
        self._release_space()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` dropped the space (until the next :meth:`reset`)."""
        return self._space is None

    def _release_space(self) -> None:
        emptied = getattr(self, "_emptied", None)
        if emptied is not None:
            emptied()  # empties the space once; later calls do nothing
        self._space = self._cp_space = self._cp_robot = self._cp_control = None
        self._cp_poles = []

    @staticmethod
    def _obstacle(shape: pymunk.Shape) -> pymunk.Shape:
        shape.elasticity = _OBSTACLE_ELASTICITY
        shape.friction = _OBSTACLE_FRICTION
        return shape

    def command(self, forward: float, sideways: float, turn: float) -> None:
        """Set the gait command (body-frame velocities [m/s] and turn rate [rad/s]) that the
        following :meth:`advance` calls walk; a differential-drive base has no sideways
        motion and ignores ``sideways``."""
        self._forward, self._turn = forward, turn
        self._sideways = sideways if self._walks_sideways else 0.0
        lib.cpBodySetAngularVelocity(self._cp_control, turn)

    def advance(self, duration: float) -> None:
        """One physics substep of ``duration`` [s].

        pymunk moves bodies with the velocities the joints left at the end of the previous
        substep, so the velocity set now is walked during the next substep: the command is
        turned into the field frame at that substep's mid-heading (the heading after this
        substep's turn, at the body's present turn rate, plus half the commanded turn), which
        walks the gait's arc to second order. A changed command thus takes effect one substep
        later (the body's inertia); ``slam_env.sensors.gait_step_motion`` is the motion walked
        over a step."""
        robot = self._cp_robot
        turning = lib.cpBodyGetAngularVelocity(robot) + 0.5 * self._turn
        heading = lib.cpBodyGetAngle(robot) + turning * duration
        cos_heading, sin_heading = math.cos(heading), math.sin(heading)
        forward, sideways = self._forward, self._sideways
        lib.cpBodySetVelocity(
            self._cp_control,
            (
                cos_heading * forward - sin_heading * sideways,
                sin_heading * forward + cos_heading * sideways,
            ),
        )
        lib.cpSpaceStep(self._cp_space, duration)

    def pose(self) -> tuple[float, float, float]:
        """The robot's true pose (x, y, theta)."""
        position = lib.cpBodyGetPosition(self._cp_robot)
        return position.x, position.y, lib.cpBodyGetAngle(self._cp_robot)

    def line_of_sight(self, x: float, y: float, pole_index: int) -> bool:
        """Whether the straight line from (x, y) to the centre of landmark ``pole_index`` (in
        ``field.all_landmarks`` order) meets that landmark before any other solid landmark,
        wall or occluder; for a landmark that is no body, whether the line to its near side
        meets nothing."""
        shape = self._cp_poles[pole_index]
        end = self._pole_positions[pole_index]
        if shape is None:
            dx, dy = end[0] - x, end[1] - y
            distance = math.sqrt(dx * dx + dy * dy)
            if distance <= self._pole_radii[pole_index]:
                return True
            short = 1.0 - self._pole_radii[pole_index] / distance
            end = (x + short * dx, y + short * dy)
        hit = lib.cpSpaceSegmentQueryFirst(
            self._cp_space, (x, y), end, 0.0, self._query_filter, self._query_info
        )
        return hit == (ffi.NULL if shape is None else shape)

    def robot_corners(self) -> list[tuple[float, float]]:
        """The four corners of the robot's box in the field frame [m]."""
        return _box_corners(self._robot, self._scenario.robot.length, self._scenario.robot.width)

    def occluder_outlines(self) -> list[tuple[str, list[tuple[float, float]] | tuple]]:
        """Each occluder as ``("ball", (x, y, radius))`` or ``("robot", corners)``."""
        outlines = []
        for spec, body in zip(self._scenario.occluders, self._occluders, strict=True):
            if spec.kind == "ball":
                outlines.append(("ball", (body.position.x, body.position.y, spec.radius)))
            else:
                outlines.append(("robot", _box_corners(body, spec.length, spec.width)))
        return outlines


def _empty_space(space: pymunk.Space) -> None:
    """Remove everything from ``space`` (joints, then shapes, then bodies)."""
    space.remove(*space.constraints)
    space.remove(*space.shapes)
    space.remove(*space.bodies)


def _box_corners(body: pymunk.Body, length: float, width: float) -> list[tuple[float, float]]:
    x, y = body.position
    cos_a, sin_a = math.cos(body.angle), math.sin(body.angle)
    corners = []
    for u, v in ((0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)):
        bx, by = u * length, v * width
        corners.append((x + cos_a * bx - sin_a * by, y + sin_a * bx + cos_a * by))
    return corners
