"""Top-down pictures of the field as numpy rasters (no pygame): the carpet and its boundary,
the marked points, the poles in their band colours (outer ring the top band, inner disc the
bottom band; uncoloured landmarks light grey), the robot with an arrow along its heading, the
camera's field of view and the rays of the step's detections (from the pose of each detection to
its measured range and bearing), coloured by class as the Rerun viewer draws them
(``slam_env.rays``: correct, misidentified, unidentified, unverified, clutter).

Image rows run from the field's +y edge down to its -y edge, columns from -x to +x, at
:data:`SCALE` pixels per metre, less for a field so large that its picture would exceed
:data:`MAX_IMAGE_SIDE` pixels (:func:`pixels_per_metre`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from slam_env.field import COLOR_RGB, FieldGeometry
from slam_env.rays import ray_palette

#: Pixels per metre.
SCALE = 160.0
#: The longest side of a picture [px]: a larger field is drawn at fewer pixels per metre.
MAX_IMAGE_SIDE = 1600
#: Border around the field [m].
MARGIN = 0.15

BACKGROUND = (40, 40, 40)
CARPET = (30, 110, 60)
LINE = (255, 255, 255)
MARKED_POINT = (255, 255, 255)
LANDMARK = (225, 225, 225)
"""An uncoloured landmark (no colour bands)."""
ROBOT = (255, 140, 0)
HEADING = (20, 20, 20)
"""The heading arrow: dark, on the orange body and the green carpet alike."""
HEADING_LENGTH = 0.8
"""Length of the heading arrow as a fraction of the body's length [1], from its centre."""
HEADING_WIDTH = 3
"""Width of the heading arrow's shaft [px]."""
FIELD_OF_VIEW = (255, 255, 150)
OCCLUDER = (120, 120, 220)
RAY_COLORS = ray_palette()
"""(5, 3) the rays' colours, by ``slam_env.rays.ray_codes``."""


def pixels_per_metre(geometry: FieldGeometry) -> float:
    """The picture's scale: :data:`SCALE`, or less so that no side exceeds
    :data:`MAX_IMAGE_SIDE` pixels."""
    longest = 2.0 * (max(geometry.half_length, geometry.half_width) + MARGIN)
    return min(SCALE, MAX_IMAGE_SIDE / longest)


def _to_pixels(geometry: FieldGeometry, x: float, y: float) -> tuple[float, float]:
    """(row, column) of the field point (x, y), as floats."""
    scale = pixels_per_metre(geometry)
    return (
        (geometry.half_width + MARGIN - y) * scale,
        (x + geometry.half_length + MARGIN) * scale,
    )


def to_pixel(geometry: FieldGeometry, x: float, y: float) -> tuple[int, int]:
    """The (row, column) of the pixel that contains the field point (x, y) [m]."""
    row, column = _to_pixels(geometry, x, y)
    return math.floor(row), math.floor(column)


def image_shape(geometry: FieldGeometry) -> tuple[int, int, int]:
    scale = pixels_per_metre(geometry)
    height = math.ceil((2 * (geometry.half_width + MARGIN)) * scale)
    width = math.ceil((2 * (geometry.half_length + MARGIN)) * scale)
    return height, width, 3


def _disc(image: np.ndarray, center: tuple[float, float], radius: float, color) -> None:
    row, column = center
    top, bottom = max(int(row - radius), 0), min(int(row + radius) + 2, image.shape[0])
    left, right = max(int(column - radius), 0), min(int(column + radius) + 2, image.shape[1])
    if top >= bottom or left >= right:
        return
    rows = np.arange(top, bottom)[:, None] + 0.5
    columns = np.arange(left, right)[None, :] + 0.5
    inside = (rows - row) ** 2 + (columns - column) ** 2 <= radius**2
    image[top:bottom, left:right][inside] = color


def _polygon(image: np.ndarray, corners: list[tuple[float, float]], color) -> None:
    """Fill a convex polygon given by (row, column) corners in either winding."""
    rows_c = [corner[0] for corner in corners]
    columns_c = [corner[1] for corner in corners]
    top, bottom = max(int(min(rows_c)), 0), min(int(max(rows_c)) + 2, image.shape[0])
    left, right = max(int(min(columns_c)), 0), min(int(max(columns_c)) + 2, image.shape[1])
    if top >= bottom or left >= right:
        return
    rows = np.arange(top, bottom)[:, None] + 0.5
    columns = np.arange(left, right)[None, :] + 0.5
    signs = []
    for (r0, c0), (r1, c1) in zip(corners, corners[1:] + corners[:1], strict=True):
        signs.append((r1 - r0) * (columns - c0) - (c1 - c0) * (rows - r0))
    stacked = np.stack(signs)
    inside = np.all(stacked >= 0, axis=0) | np.all(stacked <= 0, axis=0)
    image[top:bottom, left:right][inside] = color


def _line(
    image: np.ndarray,
    start: tuple[float, float],
    end: tuple[float, float],
    color,
    width: int = 1,
) -> None:
    """A line of ``width`` pixels (odd) between two (row, column) points."""
    length = math.hypot(end[0] - start[0], end[1] - start[1])
    count = max(int(length * 1.5) + 2, 2)
    offsets = np.arange(width) - width // 2
    rows = np.floor(np.linspace(start[0], end[0], count))[:, None, None] + offsets[:, None]
    columns = np.floor(np.linspace(start[1], end[1], count))[:, None, None] + offsets
    rows, columns = np.broadcast_arrays(rows, columns)
    rows, columns = rows.astype(int).ravel(), columns.astype(int).ravel()
    keep = (rows >= 0) & (rows < image.shape[0]) & (columns >= 0) & (columns < image.shape[1])
    image[rows[keep], columns[keep]] = color


class FieldPicture(NamedTuple):
    """The static part of the picture and the (H, W) mask of its pole pixels, which the
    dynamic overlays (field of view, rays) must not cover."""

    image: np.ndarray
    poles: np.ndarray


def field_picture(geometry: FieldGeometry) -> FieldPicture:
    """The static part of the picture: carpet, boundary, marked points and poles."""
    image = np.empty(image_shape(geometry), dtype=np.uint8)
    image[:] = BACKGROUND
    hl, hw = geometry.half_length, geometry.half_width
    corners = [_to_pixels(geometry, x, y) for x, y in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))]
    _polygon(image, corners, CARPET)
    for start, end in zip(corners, corners[1:] + corners[:1], strict=True):
        _line(image, start, end, LINE)
    arm = 0.03
    for x, y in geometry.marked_points.tolist():
        _line(
            image, _to_pixels(geometry, x - arm, y), _to_pixels(geometry, x + arm, y), MARKED_POINT
        )
        _line(
            image, _to_pixels(geometry, x, y - arm), _to_pixels(geometry, x, y + arm), MARKED_POINT
        )
    scale = pixels_per_metre(geometry)
    poles = np.zeros(image.shape[:2], dtype=np.uint8)
    for (x, y), radius, colors in zip(
        geometry.pole_positions.tolist(), geometry.pole_radii, geometry.pole_colors, strict=True
    ):
        center = _to_pixels(geometry, x, y)
        # At least one pixel across, so that the landmarks of a large field stay visible.
        reach = max(radius * scale, 1.0)
        top, bottom = (LANDMARK, LANDMARK) if colors is None else map(COLOR_RGB.get, colors)
        _disc(image, center, reach, top)
        _disc(image, center, 0.5 * reach, bottom)
        _disc(poles, center, reach, 1)
    return FieldPicture(image, poles.astype(bool))


def draw_state(
    background: FieldPicture,
    geometry: FieldGeometry,
    *,
    robot_corners: list[tuple[float, float]],
    pose: tuple[float, float, float],
    camera_axis: float,
    fov: float,
    max_range: float,
    rays: list[tuple[tuple[float, float], tuple[float, float]]],
    ray_classes: np.ndarray,
    occluders: list[tuple[str, object]],
    heading_length: float,
) -> np.ndarray:
    """``background`` (from :func:`field_picture`) with the dynamic state drawn on a copy:
    (H, W, 3) uint8.

    Args:
        robot_corners: the robot box's four corners in the field frame [m].
        pose: the robot's (x, y, theta).
        camera_axis: direction of the camera axis in the field frame [rad].
        fov: horizontal field of view [rad]; ``max_range`` [m] the length of its edges.
        rays: the detections as (camera position, where the measurement puts the pole),
            each (x, y) in the field frame [m].
        ray_classes: (len(rays),) each ray's class, as a code of ``slam_env.rays.ray_codes``
            (correct, misidentified, unidentified, unverified, clutter), which gives its colour.
        occluders: as ``slam_env.physics.World.occluder_outlines``.
        heading_length: length [m] of the heading arrow from the robot's centre.
    """
    image = background.image.copy()
    for kind, outline in occluders:
        if kind == "ball":
            x, y, radius = outline
            _disc(image, _to_pixels(geometry, x, y), radius * pixels_per_metre(geometry), OCCLUDER)
        else:
            _polygon(image, [_to_pixels(geometry, x, y) for x, y in outline], OCCLUDER)
    x, y, theta = pose
    origin = _to_pixels(geometry, x, y)
    for edge in (camera_axis - fov / 2, camera_axis + fov / 2):
        tip = (x + max_range * math.cos(edge), y + max_range * math.sin(edge))
        _line(image, origin, _to_pixels(geometry, *tip), FIELD_OF_VIEW)
    for (start, tip), code in zip(rays, np.asarray(ray_classes).tolist(), strict=True):
        _line(image, _to_pixels(geometry, *start), _to_pixels(geometry, *tip), RAY_COLORS[code])
    image[background.poles] = background.image[background.poles]
    _polygon(image, [_to_pixels(geometry, cx, cy) for cx, cy in robot_corners], ROBOT)
    _arrow(image, geometry, (x, y), theta, heading_length)
    return image


def _arrow(
    image: np.ndarray,
    geometry: FieldGeometry,
    origin: tuple[float, float],
    theta: float,
    length: float,
) -> None:
    """The heading: a shaft from ``origin`` [m] along ``theta`` and an arrowhead at its tip,
    reaching past the front of the body so that it shows on the carpet too."""
    x, y = origin
    c, s = math.cos(theta), math.sin(theta)
    tip = (x + length * c, y + length * s)
    head = 0.35 * length
    _line(image, _to_pixels(geometry, x, y), _to_pixels(geometry, *tip), HEADING, HEADING_WIDTH)
    base = (tip[0] - head * c, tip[1] - head * s)
    half = 0.5 * head
    corners = [
        _to_pixels(geometry, *tip),
        _to_pixels(geometry, base[0] - half * s, base[1] + half * c),
        _to_pixels(geometry, base[0] + half * s, base[1] - half * c),
    ]
    _polygon(image, corners, HEADING)
