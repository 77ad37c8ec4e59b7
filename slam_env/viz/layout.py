"""The field as the viewer draws it: :class:`FieldLayout`, made from a scenario or, for a real
log without one, from its true landmarks."""

from __future__ import annotations

import dataclasses

import numpy as np

from scenarios import Scenario
from slam_env.dataset import Dataset
from slam_env.field import FieldGeometry

DEFAULT_FIELD_OF_VIEW = float(np.deg2rad(57.6))
"""[rad] the ERS-210 camera's horizontal field of view (docs/field.md), where no scenario says."""
DEFAULT_REACH = 1.0
"""[m] drawn length of the camera cone where no range limit is known."""
DEFAULT_ROBOT_SIZE = (0.30, 0.15)
"""[m] body length and width where no scenario says (ERS-210)."""
UNKNOWN_POLE_RADIUS = 0.05
"""[m] drawn radius of a pole known only by its position."""


@dataclasses.dataclass(frozen=True)
class FieldLayout:
    """What the viewer needs to know about a field (lengths in m, angles in rad).

    Attributes:
        length, width: the field's extent along x and y [m], centred on the origin.
        pole_ids: (P,) int64 the poles' signatures.
        pole_positions: (P, 2) [m], NaN where unknown.
        pole_colors: (top, bottom) band names per pole (keys of
            :data:`~slam_env.viz.style.POLE_COLORS`), None for an uncoloured one; empty when
            none is coloured.
        pole_radius: (P,) [m].
        marked_points: (M, 2) the route's marked points [m].
        field_of_view: the camera's horizontal opening angle [rad].
        reach: the drawn length of the camera cone (the sensor's range, at most half the
            field's length so that the cone stays readable) [m].
        robot_size: the body's (length, width) [m].
    """

    length: float
    width: float
    pole_ids: np.ndarray
    pole_positions: np.ndarray
    pole_colors: tuple[tuple[str, str] | None, ...]
    pole_radius: np.ndarray
    marked_points: np.ndarray
    field_of_view: float = DEFAULT_FIELD_OF_VIEW
    reach: float = DEFAULT_REACH
    robot_size: tuple[float, float] = DEFAULT_ROBOT_SIZE

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> FieldLayout:
        field, geometry = scenario.field, FieldGeometry(scenario)
        return cls(
            length=float(field.length),
            width=float(field.width),
            pole_ids=geometry.pole_ids,
            pole_positions=geometry.pole_positions,
            pole_colors=geometry.pole_colors,
            pole_radius=geometry.pole_radii,
            marked_points=geometry.marked_points,
            field_of_view=float(scenario.sensor.fov),
            reach=float(min(scenario.sensor.max_range, 0.5 * field.length)),
            robot_size=(float(scenario.robot.length), float(scenario.robot.width)),
        )

    @classmethod
    def from_landmarks(cls, ids: np.ndarray, positions: np.ndarray) -> FieldLayout:
        """A field known only by its landmarks (a real log without scenario): the smallest
        rectangle centred on the origin that holds them all, uncoloured poles."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        known = positions[np.isfinite(positions).all(axis=1)]
        extent = 2.0 * np.abs(known).max(axis=0) if known.size else np.array([1.0, 1.0])
        return cls(
            length=float(extent[0]),
            width=float(extent[1]),
            pole_ids=np.asarray(ids, dtype=np.int64),
            pole_positions=positions,
            pole_colors=(),
            pole_radius=np.full(len(positions), UNKNOWN_POLE_RADIUS),
            marked_points=np.empty((0, 2)),
        )


def dataset_layout(dataset: Dataset) -> FieldLayout:
    """The field of a dataset: its scenario's, or one made from its true landmarks."""
    if dataset.scenario is not None:
        return FieldLayout.from_scenario(dataset.scenario)
    return FieldLayout.from_landmarks(dataset.landmark_ids, dataset.landmark_positions)


def as_layout(layout_or_scenario: FieldLayout | Scenario) -> FieldLayout:
    """A :class:`FieldLayout` as it is, a scenario's layout otherwise."""
    if isinstance(layout_or_scenario, FieldLayout):
        return layout_or_scenario
    return FieldLayout.from_scenario(layout_or_scenario)
