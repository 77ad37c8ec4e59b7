"""Field geometry: the poles (ids, colours, positions, mirror twins) and the marked points and
when they count as reached. The angle convention (``wrap_angle``, ``wrap_angles``) lives in
:mod:`slam_env.se2` and is re-exported here.

Pole signatures of the shipped scenarios (field frame: origin at the centre, x along the long
side; colour codes as in the Gutmann log: 0 green, 1 magenta, 2 yellow, 3 blue):

| id | position [m] | bands (top, bottom) | codes | twin |
| --- | --- | --- | --- | --- |
| 0 | (-1.5, -1.0) | blue, magenta | 3:1 | 1 |
| 1 | (-1.5, +1.0) | magenta, blue | 1:3 | 0 |
| 2 | (0.0, -1.0) | green, magenta | 0:1 | 3 |
| 3 | (0.0, +1.0) | magenta, green | 1:0 | 2 |
| 4 | (+1.5, -1.0) | yellow, magenta | 2:1 | 5 |
| 5 | (+1.5, +1.0) | magenta, yellow | 1:2 | 4 |
"""

from __future__ import annotations

import math

import numpy as np

from scenarios import Scenario
from scenarios.schema import COLORS
from slam_env.se2 import wrap_angle, wrap_angles

__all__ = [
    "COLOR_CODES",
    "COLOR_RGB",
    "FieldGeometry",
    "MarkerTracker",
    "wrap_angle",
    "wrap_angles",
]

#: Gutmann log colour code of each band colour.
COLOR_CODES = {color: code for code, color in enumerate(COLORS)}

#: Display colour (RGB) of each band colour, in the rendered picture and the Rerun viewer alike;
#: pure enough to be found in a screenshot of the viewer.
COLOR_RGB = {
    "green": (0, 200, 60),
    "magenta": (255, 40, 200),
    "yellow": (255, 225, 0),
    "blue": (40, 170, 255),
}


class FieldGeometry:
    """The static field of a scenario as arrays, in the simulator's landmark order
    (``scenario.field.all_landmarks``: the poles, then the ``[field.landmarks]`` points).
    "Pole" names any landmark here.

    Attributes:
        half_length, half_width: half extents of the field [m].
        pole_ids: (n,) int64 signatures.
        pole_positions: (n, 2) centres [m].
        pole_radii: (n,) radii [m].
        pole_twins: (n,) int64 signature of each pole's mirror twin, -1 for none.
        pole_colors: n (top, bottom) colour names, None for an uncoloured landmark.
        pole_solid: (n,) bool whether each is a body (collides, occludes).
        marked_points: (m, 2) marked points [m].
    """

    def __init__(self, scenario: Scenario) -> None:
        field = scenario.field
        landmarks = field.all_landmarks
        self.half_length = field.length / 2.0
        self.half_width = field.width / 2.0
        self.pole_ids = np.array([pole.id for pole in landmarks], dtype=np.int64)
        self.pole_positions = np.array(
            [pole.position for pole in landmarks], dtype=np.float64
        ).reshape(-1, 2)
        self.pole_radii = np.array([pole.radius for pole in landmarks], dtype=np.float64)
        self.pole_twins = np.array([pole.twin for pole in landmarks], dtype=np.int64)
        self.pole_colors = tuple(pole.colors for pole in landmarks)
        self.pole_solid = np.array([pole.solid for pole in landmarks], dtype=bool)
        self.marked_points = np.array(field.marked_points, dtype=np.float64).reshape(-1, 2)
        self.marker_tolerance = field.marker_tolerance

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies inside the field shrunk by ``margin`` [m]."""
        return abs(x) <= self.half_length - margin and abs(y) <= self.half_width - margin


class MarkerTracker:
    """Which marked point the robot reaches, as the operator touching its head reports it.

    A point is reached when the robot's centre comes within ``marker_tolerance`` of it; it is
    reported once per visit: it counts again only after the robot has been farther than twice
    the tolerance away. Of several points reached at once the nearest is reported.
    """

    def __init__(self, geometry: FieldGeometry) -> None:
        self._points = [tuple(point) for point in geometry.marked_points.tolist()]
        self._reach_squared = geometry.marker_tolerance**2
        self._rearm_squared = (2.0 * geometry.marker_tolerance) ** 2
        # Far from every point (outside their bounding box grown by the re-arm distance) with
        # all points armed, nothing can change: the common case needs no loop.
        rearm = 2.0 * geometry.marker_tolerance
        points = geometry.marked_points
        self._near = (
            (
                points[:, 0].min() - rearm,
                points[:, 0].max() + rearm,
                points[:, 1].min() - rearm,
                points[:, 1].max() + rearm,
            )
            if len(points)
            else (math.inf, -math.inf, math.inf, -math.inf)
        )
        self.reset()

    def reset(self) -> None:
        self._armed = [True] * len(self._points)
        self._all_armed = True

    def update(self, x: float, y: float) -> int:
        """The index of the marked point reached at (x, y), or -1."""
        low_x, high_x, low_y, high_y = self._near
        if self._all_armed and not (low_x <= x <= high_x and low_y <= y <= high_y):
            return -1
        reached, nearest = -1, self._reach_squared
        armed = self._armed
        for index, (px, py) in enumerate(self._points):
            squared = (x - px) ** 2 + (y - py) ** 2
            if squared > self._rearm_squared:
                armed[index] = True
            elif squared <= nearest and armed[index]:
                reached, nearest = index, squared
        if reached >= 0:
            armed[reached] = False
        self._all_armed = all(armed)
        return reached
