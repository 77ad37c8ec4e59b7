"""The package face: every public name of the former ``slam_env/viz.py`` module still resolves
from ``slam_env.viz``, each from its own module, and none is imported before it is used."""

from __future__ import annotations

import subprocess
import sys

import pytest

from slam_env import viz
from tests.slam_env.viz.viz_helpers import REPO

FORMER_MODULE_NAMES = (
    "APPLICATION_ID",
    "DEAD_RECKONING_COLOR",
    "ESTIMATOR_COLORS",
    "FIELD_COLOR",
    "POLE_COLORS",
    "RAY_COLORS",
    "SIGMA_SCALE",
    "SIM_TIME",
    "STEP",
    "TRUTH_COLOR",
    "FieldLayout",
    "RerunLogger",
    "add_rerun_args",
    "covariance_ellipses",
    "dataset_layout",
    "default_blueprint",
    "entity_name",
    "estimator_color",
    "file_recording",
    "fov_cones",
    "log_comparison",
    "log_dataset",
    "log_field",
    "log_history",
    "log_runs",
    "ray_classes",
    "rerun_requested",
    "rerun_session",
    "robot_outlines",
    "send_default_blueprint",
)


@pytest.mark.parametrize("name", FORMER_MODULE_NAMES)
def test_every_former_public_name_resolves_from_its_module(name):
    value = getattr(viz, name)
    assert name in viz.__all__ and name in dir(viz)
    home = viz._HOME[name]
    assert getattr(sys.modules[f"slam_env.viz.{home}"], name) is value


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'log_everything'"):
        viz.log_everything  # noqa: B018


def test_the_face_imports_nothing_until_asked():
    code = (
        "import sys\n"
        "import slam_env.viz\n"
        "assert not [m for m in sys.modules if m.startswith('slam_env.viz.')], 'eager'\n"
        "slam_env.viz.rerun_requested\n"
        "assert 'rerun' not in sys.modules\n"
        "slam_env.viz.log_runs\n"
        "assert 'rerun' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)
