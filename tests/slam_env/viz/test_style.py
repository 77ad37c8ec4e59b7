"""The viewer's style: pole band colours by name, estimator colours."""

from __future__ import annotations

import pytest

from slam_env.errors import VizError
from slam_env.viz import style


def test_pole_band_names_are_read_leniently_and_unknown_ones_refused():
    assert style.pole_color(" Sky Blue ") == style.POLE_COLORS["blue"]
    assert style.pole_color("pink") == style.POLE_COLORS["magenta"]
    with pytest.raises(VizError, match="mauve"):
        style.pole_color("mauve")


def test_every_estimator_keeps_its_colour():
    assert style.estimator_color("ekf") == style.ESTIMATOR_COLORS["ekf"]
    assert style.estimator_color("my_filter") == style.estimator_color("my_filter")
    assert style.estimator_color("my_filter") in style.OTHER_ESTIMATOR_COLORS
    assert set(style.RAY_COLORS) == set(style.RAY_CLASSES)
