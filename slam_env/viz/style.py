"""How the viewer draws: colours, line widths, sizes, draw orders and the observation rays'
class names. Every colour reads on the viewer's dark and light themes alike.

Widths and radii follow Rerun's convention: a negative value is in screen points, a positive one
in scene units (metres). Of two overlapping entities the one with the higher draw order is drawn
on top.
"""

from __future__ import annotations

import zlib

from slam_env.errors import VizError
from slam_env.field import COLOR_RGB
from slam_env.rays import RAY_CLASSES as RAY_CLASSES  # the rays' classes, shared with render
from slam_env.rays import RAY_COLORS as RAY_COLORS

Color = tuple[int, int, int]
"""8-bit RGB."""

# ------------------------------------------------------------------------------ colours

POLE_COLORS: dict[str, Color] = {
    **COLOR_RGB,
    "pink": COLOR_RGB["magenta"],
    **dict.fromkeys(("skyblue", "sky-blue", "sky_blue", "cyan"), COLOR_RGB["blue"]),
}
"""Display colours of the poles' band names (``slam_env.field.COLOR_RGB``, and common other
names of those colours for layouts made by hand)."""

ESTIMATOR_COLORS: dict[str, Color] = {
    "ekf": (255, 140, 0),
    "fastslam1": (220, 50, 90),
    "fastslam2": (150, 100, 255),
    "dead_reckoning": (100, 100, 100),
}
"""The built-in estimators' colours."""

OTHER_ESTIMATOR_COLORS: tuple[Color, ...] = (
    (0, 170, 120),
    (190, 120, 60),
    (130, 130, 0),
    (255, 110, 150),
)
"""Colours of other estimators, chosen by a hash of the name."""

TRUTH_COLOR: Color = (0, 150, 170)
DEAD_RECKONING_COLOR: Color = (165, 165, 165)
"""A light grey, so that the drifting loops of the dead reckoning recede behind the truth and
the estimates (Rerun draws lines opaque: an alpha channel would only darken them)."""
FIELD_COLOR: Color = (185, 185, 185)
FOV_COLOR: Color = (110, 185, 195)
"""The camera cone: a light shade of the truth's teal (opaque: Rerun draws lines opaque)."""
NEES_BAND_COLOR: Color = (40, 120, 220)
"""Blue: no estimator is drawn in it, so the band reads among the curves."""
PARTICLE_ALPHA = 150
"""Opacity of particles (of 255), so that dense clouds show their density."""

# ------------------------------------------------------------------------------ sizes [m]

SIGMA_SCALE = 2.0
"""Covariance ellipses are drawn at Mahalanobis distance 2 (2 sigma along each principal axis)."""
ELLIPSE_POINTS = 25
CONE_ARC_POINTS = 9
HEAD_ARROW = 0.25
"""Length of the head-direction and pose arrows [m]."""
PARTICLE_RADIUS = (0.006, 0.03)
"""Radius of the lightest and heaviest particle of a step [m]."""
POLE_TOP_SCALE = 0.55
"""The top band's disc radius as a fraction of the pole's (the bottom band shows around it)."""

# ------------------------------------------------------------------------------ widths [points]

THIN_LINE = -1.0
LINE = -1.5
POSE_ARROW = -2.0
POINT = -4.0
SERIES_WIDTH = 1.5
NEES_BAND_WIDTH = 2.0

# ------------------------------------------------------------------------------ draw orders

FIELD_ORDER = 5.0
FOV_ORDER = 10.0
DEAD_RECKONING_ORDER = 20.0
ESTIMATE_ORDER = 30.0
TRUTH_ORDER = 35.0
"""Above the estimates and the dead reckoning."""
POLE_ORDER = 40.0
POLE_TOP_ORDER = 41.0


def estimator_color(name: str) -> Color:
    """The colour an estimator is drawn in, the same in every recording."""
    if name in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[name]
    return OTHER_ESTIMATOR_COLORS[zlib.crc32(name.encode()) % len(OTHER_ESTIMATOR_COLORS)]


def pole_color(name: str) -> Color:
    """The display colour of a band name (a key of :data:`POLE_COLORS`, any case, spaces
    ignored); raises :class:`~slam_env.errors.VizError` for an unknown one."""
    key = name.strip().lower().replace(" ", "")
    if key not in POLE_COLORS:
        raise VizError(f"pole colour {name!r}: expected one of {sorted(POLE_COLORS)}")
    return POLE_COLORS[key]
