"""Scenarios of many landmarks, made from a shipped one: :func:`scattered_landmarks` replaces a
scenario's poles by point landmarks placed at random away from the robot's route, and
:func:`landmark_field` is the large field of ``slam-env bench sim`` and the tests (a
``thesis_synthetic`` loop on a 30 m square field among 1,000 landmarks).
"""

from __future__ import annotations

import numpy as np

from scenarios.errors import ScenarioError
from scenarios.schema import Pilot, Scenario

#: The large field of :func:`landmark_field`: side [m], the loop's half extent and corner
#: radius [m], steps per round (0.19 m/s, within the gait's 0.2 m/s) and detection slots.
FIELD_SIDE = 30.0
LOOP_HALF_EXTENT = 12.0
LOOP_CORNER_RADIUS = 3.0
LOOP_STEPS = 10_000
FIELD_DETECTION_SLOTS = 64


def _loop_distance(pilot: Pilot, points: np.ndarray) -> np.ndarray:
    """(n,) distance [m] of ``points`` (n, 2) from the path of the pilot's loop (infinite
    without one)."""
    if pilot.loop is not None:
        loop = pilot.loop
        # The loop is the set of points at corner_radius from its inner rectangle.
        inner = np.array(
            (loop.half_length - loop.corner_radius, loop.half_width - loop.corner_radius)
        )
        offset = np.abs(points - np.asarray(loop.center)) - inner
        outside = np.hypot(*np.maximum(offset, 0.0).T)
        signed = outside + np.minimum(offset.max(axis=1), 0.0)
        return np.abs(signed - loop.corner_radius)
    return np.full(len(points), np.inf)


def _leg_distance(points: np.ndarray, legs: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """(n,) distance of ``points`` (n, 2) from the nearest of the segments ``legs``."""
    nearest = np.full(len(points), np.inf)
    for begin, end in legs:
        direction = end - begin
        length = float(direction @ direction)
        along = np.zeros(len(points))
        if length > 0.0:
            along = np.clip((points - begin) @ direction / length, 0.0, 1.0)
        closest = begin + along[:, None] * direction
        nearest = np.minimum(nearest, np.hypot(*(points - closest).T))
    return nearest


def scattered_landmarks(
    scenario: Scenario,
    count: int,
    *,
    seed: int = 0,
    clearance: float = 0.5,
    radius: float = 0.05,
    solid: bool = True,
) -> Scenario:
    """``scenario`` with its poles replaced by ``count`` point landmarks (``[field.landmarks]``,
    ids 0 .. count - 1) placed uniformly at random (``numpy.random.default_rng(seed)``) in the
    field, at least ``radius`` inside its edges and ``clearance`` [m] from the robot's start
    and from its pilot's route (the loop's path, or the legs through the waypoints), so that
    the robot walking its route does not bump into them."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ScenarioError(f"count: expected an integer >= 1, got {count!r}")
    field = scenario.field
    half = np.array((field.length / 2 - radius, field.width / 2 - radius))
    start = np.asarray(scenario.robot.start_position)
    legs = []
    if scenario.pilot.waypoints is not None:
        marked = np.asarray(field.marked_points)
        stops = [start, *(marked[index] for index in scenario.pilot.waypoints.route)]
        legs = list(zip(stops, stops[1:] + stops[1:2], strict=True))
    generator = np.random.default_rng(seed)
    kept = np.empty((0, 2))
    for _ in range(100):
        points = generator.uniform(-half, half, size=(4 * count, 2))
        reach = np.minimum(
            _loop_distance(scenario.pilot, points),
            _leg_distance(points, legs),
        )
        reach = np.minimum(reach, np.hypot(*(points - start).T))
        kept = np.concatenate((kept, points[reach >= clearance]))
        if len(kept) >= count:
            break
    else:
        raise ScenarioError(
            f"{scenario.source}: cannot place {count} landmarks {clearance:g} m clear of the "
            "robot's route"
        )
    positions = kept[:count]
    return scenario.with_overrides(
        {
            "field.poles": [],
            "field.landmarks": {
                "ids": list(range(count)),
                "positions": positions.tolist(),
                "radius": radius,
                "solid": solid,
            },
        }
    )


def landmark_field(base: Scenario, count: int = 1000, *, seed: int = 0) -> Scenario:
    """``base`` (``thesis_synthetic`` for the bench and the tests) moved to a
    :data:`FIELD_SIDE` m square field, its loop grown to half extents of
    :data:`LOOP_HALF_EXTENT` m (walked in :data:`LOOP_STEPS` steps a round), with ``count``
    scattered landmarks (:func:`scattered_landmarks`) and :data:`FIELD_DETECTION_SLOTS`
    detection slots."""
    if base.pilot.loop is None:
        raise ScenarioError(f"{base.source}: landmark_field needs a scenario with [pilot.loop]")
    grown = base.with_overrides(
        {
            "name": f"{base.name}_{count}_landmarks",
            "field.length": FIELD_SIDE,
            "field.width": FIELD_SIDE,
            "pilot.loop.half_length": LOOP_HALF_EXTENT,
            "pilot.loop.half_width": LOOP_HALF_EXTENT,
            "pilot.loop.corner_radius": LOOP_CORNER_RADIUS,
            "pilot.loop.steps_per_round": LOOP_STEPS,
            "pilot.loop.center": [0.0, 0.0],
            "robot.start_position": [0.0, -LOOP_HALF_EXTENT],
            "robot.start_heading_deg": 0.0,
            "sensor.max_detections": FIELD_DETECTION_SLOTS,
        }
    )
    return scattered_landmarks(grown, count, seed=seed)
