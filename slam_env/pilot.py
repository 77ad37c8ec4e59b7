"""Scripted drivers ("the joystick operator"): ``autopilot(env)`` returns a callable
``info -> action`` that walks the scenario's route from the true pose in ``info``.

* ``[pilot.waypoints]`` (:class:`WaypointPilot`, the ``gutmann`` figure-eight): like a person
  with a joystick, it turns toward the next marked point (on the spot when the heading error is
  large), walks at cruise speed, slows down within ``approach_radius``, stands for ``pause``
  seconds when the env reports the point reached (``info["marker"]``), then heads for the next
  point of the route, looping forever. Commands change smoothly (bounded accelerations).
* ``[pilot.loop]`` (:class:`LoopPilot`, ``thesis_synthetic``): a rounded-rectangle loop walked
  at constant speed, exactly ``steps_per_round`` steps a round: each step it commands the
  motion that takes the robot from its true pose to the loop's next reference pose.

Pilots have no randomness of their own; a pilot restarts its route when it sees ``time == 0``
(a reset). :func:`drive` runs a whole autopilot episode and returns its statistics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from scenarios import Scenario
from scenarios.schema import LoopRoute
from slam_env.episode import EpisodeStatistics, Policy, statistics
from slam_env.se2 import clip_symmetric, wrap_angle

#: The components of a pilot's (forward, sideways, turn) command a differential base takes.
UNICYCLE_ACTION = [0, 2]
#: The slowest the waypoint pilot approaches a point, as a fraction of its cruise speed (so that
#: it arrives instead of creeping).
SLOWEST_APPROACH = 0.2


def autopilot(env: gym.Env) -> Policy:
    """The scripted pilot of ``env``'s scenario (``env`` may be wrapped): actions (forward,
    sideways, turn), or (forward, turn) for a differential-drive robot, which has no
    sideways motion (the pilots command none to it)."""
    scenario: Scenario = env.unwrapped.scenario
    pilot = WaypointPilot(scenario) if scenario.pilot.waypoints is not None else LoopPilot(scenario)
    if scenario.robot.kind == "differential":
        return lambda info: pilot(info)[UNICYCLE_ACTION]
    return pilot


class WaypointPilot:
    """See the module docstring. Calls: ``pilot(info) -> (3,) action``."""

    def __init__(self, scenario: Scenario) -> None:
        route = scenario.pilot.waypoints
        self._route = route
        self._points = scenario.field.marked_points
        self._dt = scenario.dt
        self._restart()

    def _restart(self) -> None:
        self._leg = 0
        self._standing = 0.0
        self._forward = 0.0
        self._turn = 0.0

    @property
    def target(self) -> int:
        """The index (into ``field.marked_points``) of the point it is heading for."""
        return self._route.route[self._leg % len(self._route.route)]

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        if info["time"] == 0.0:
            self._restart()
        route = self._route
        if int(info["marker"]) == self.target and self._standing <= 0.0:
            self._standing = route.pause
            self._leg += 1
        if self._standing > 0.0:
            self._standing -= self._dt
            forward_goal = turn_goal = 0.0
        else:
            x, y, theta = info["pose"].tolist()
            target_x, target_y = self._points[self.target]
            distance = math.hypot(target_x - x, target_y - y)
            error = wrap_angle(math.atan2(target_y - y, target_x - x) - theta)
            turn_goal = clip_symmetric(route.turn_gain * error, route.max_turn_rate)
            if abs(error) > route.turn_in_place:
                forward_goal = 0.0
            else:
                slow = max(min(distance / route.approach_radius, 1.0), SLOWEST_APPROACH)
                forward_goal = route.cruise_speed * slow * math.cos(error)
        self._forward += clip_symmetric(forward_goal - self._forward, route.acceleration * self._dt)
        self._turn += clip_symmetric(turn_goal - self._turn, route.turn_acceleration * self._dt)
        return np.array((self._forward, 0.0, self._turn))


def loop_pose(loop: LoopRoute, distance: float) -> tuple[float, float, float]:
    """The pose (x, y, heading) at arc length ``distance`` [m] along ``loop`` from its start
    (the middle of its lower side, walking counter-clockwise; mirrored in y if clockwise)."""
    a = loop.half_length - loop.corner_radius
    b = loop.half_width - loop.corner_radius
    r = loop.corner_radius
    quarter = 0.5 * math.pi * r
    # Pieces: (length, start point, start heading, curvature), counter-clockwise from (0, -hw).
    pieces = (
        (a, (0.0, -loop.half_width), 0.0, 0.0),
        (quarter, (a, -loop.half_width), 0.0, 1.0 / r),
        (2 * b, (loop.half_length, -b), 0.5 * math.pi, 0.0),
        (quarter, (loop.half_length, b), 0.5 * math.pi, 1.0 / r),
        (2 * a, (a, loop.half_width), math.pi, 0.0),
        (quarter, (-a, loop.half_width), math.pi, 1.0 / r),
        (2 * b, (-loop.half_length, b), 1.5 * math.pi, 0.0),
        (quarter, (-loop.half_length, -b), 1.5 * math.pi, 1.0 / r),
        (a, (-a, -loop.half_width), 0.0, 0.0),
    )
    distance %= loop_length(loop)
    for piece in pieces[:-1]:
        if distance <= piece[0]:
            break
        distance -= piece[0]
    else:
        piece = pieces[-1]
    _, (x0, y0), heading, curvature = piece
    if curvature == 0.0:
        x, y, theta = x0 + distance * math.cos(heading), y0 + distance * math.sin(heading), heading
    else:
        turned = distance * curvature
        x = x0 + (math.sin(heading + turned) - math.sin(heading)) / curvature
        y = y0 - (math.cos(heading + turned) - math.cos(heading)) / curvature
        theta = heading + turned
    cx, cy = loop.center
    if loop.clockwise:
        return cx + x, cy - y, wrap_angle(-theta)
    return cx + x, cy + y, wrap_angle(theta)


def loop_length(loop: LoopRoute) -> float:
    """The length of one round of ``loop`` [m] (``LoopRoute.length``)."""
    return loop.length


class LoopPilot:
    """See the module docstring. Calls: ``pilot(info) -> (3,) action``."""

    def __init__(self, scenario: Scenario) -> None:
        loop = scenario.pilot.loop
        self._dt = scenario.dt
        self._steps = loop.steps_per_round
        spacing = loop_length(loop) / loop.steps_per_round
        self._reference = [loop_pose(loop, k * spacing) for k in range(loop.steps_per_round)]
        self._limits = scenario.action_limits

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        step = round(info["time"] / self._dt)
        target_x, target_y, target_theta = self._reference[(step + 1) % self._steps]
        x, y, theta = info["pose"].tolist()
        dtheta = wrap_angle(target_theta - theta)
        # The world turns a command into the field frame at the mid-step heading.
        heading = theta + 0.5 * dtheta
        dx, dy = target_x - x, target_y - y
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        forward = (cos_h * dx + sin_h * dy) / self._dt
        sideways = (-sin_h * dx + cos_h * dy) / self._dt
        turn = dtheta / self._dt
        max_forward, max_sideways, max_turn = self._limits
        if not (
            -max_forward <= forward <= max_forward
            and -max_sideways <= sideways <= max_sideways
            and -max_turn <= turn <= max_turn
        ):
            forward, sideways = (
                clip_symmetric(forward, max_forward),
                clip_symmetric(sideways, max_sideways),
            )
            turn = clip_symmetric(turn, max_turn)
        return np.array((forward, sideways, turn))


def drive(
    scenario: str | Scenario = "gutmann",
    seed: int = 0,
    *,
    overrides: Mapping[str, Any] | None = None,
    max_steps: int | None = None,
) -> EpisodeStatistics:
    """Run one episode of ``scenario`` with the autopilot until the time limit (or
    ``max_steps``) and count what it produced: the documented name of
    ``slam_env.episode.statistics(scenario, seed, autopilot)``."""
    return statistics(scenario, seed, autopilot, overrides=overrides, max_steps=max_steps)


class CommandPilot:
    """Replays recorded commands: step k (k = 1, 2, ...) of an episode gets the command
    recorded for it (row k of ``commands``; row 0, the reset pair's, is not an action),
    restarting at ``info["time"] == 0``. Calls: ``pilot(info) -> (A,) action``; after the
    last row it raises ``IndexError``, so a replay runs exactly as many steps as were recorded.

    The body walks a command one physics substep late (the first substep of a step still walks
    the previous step's command, docs/simulator.md), so a step of ``substeps`` substeps walks
    ``(c_(k-1) + (substeps - 1) c_k) / substeps`` on average. The pilot therefore sends the
    commands ``c_k`` for which that is the recorded ``u_k``: ``c_k = (substeps u_k - c_(k-1)) /
    (substeps - 1)`` from ``c_0 = 0`` (the robot at rest), a recursion whose ringing after a
    change of command decays by ``1 / (substeps - 1)`` a step (so it needs ``substeps >= 3``);
    with one substep the lag is the whole step and the pilot sends the next step's command;
    with two it sends the mean of this step's and the next, which leaves a transient of a
    quarter of a step's change of command times the step length."""

    def __init__(self, commands: np.ndarray, substeps: int = 1) -> None:
        recorded = np.asarray(commands, dtype=np.float64)
        sent = np.zeros_like(recorded)
        following = np.concatenate((recorded[2:], recorded[-1:]))
        if substeps <= 2:
            lead = 1.0 / substeps
            sent[1:] = (1.0 - lead) * recorded[1:] + lead * following
        else:
            previous = np.zeros(recorded.shape[1])
            for step in range(1, recorded.shape[0]):
                previous = (substeps * recorded[step] - previous) / (substeps - 1)
                sent[step] = previous
        sent[0] = recorded[0]
        self._commands = sent
        self._step = 0

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        if info["time"] == 0.0:
            self._step = 0
        self._step += 1
        return self._commands[self._step].copy()
