"""Rerun logging of everything: the field, what the robot truly did, what it saw and what every
estimator believed, on the shared timelines ``step`` (sequence) and ``sim_time`` (duration).

The only package of the project that imports rerun. It watches from the side: it logs what it
is given (datasets, histories and the evaluations the caller scored them with) and never
drives an experiment or evaluates one. Its modules, bottom up:

- :mod:`~slam_env.viz.flags`: Rerun's command-line flags, without importing rerun;
- :mod:`~slam_env.viz.style`: colours, widths, draw orders, ray class names;
- :mod:`~slam_env.viz.geometry`: what is drawn, as numpy arrays (ellipses, outlines, rays);
- :mod:`~slam_env.viz.layout`: :class:`FieldLayout`, the field as drawn;
- :mod:`~slam_env.viz.columns`: the time index and ``rr.send_columns`` helpers;
- :mod:`~slam_env.viz.entities`: one function per kind of entity (the entity tree is there);
- :mod:`~slam_env.viz.blueprint`: the default layout of the viewer;
- :mod:`~slam_env.viz.recorded`: finished work (:func:`log_dataset`, :func:`log_history`,
  :func:`log_runs`, :func:`log_comparison`);
- :mod:`~slam_env.viz.session`: where a recording goes (:func:`rerun_session`,
  :func:`file_recording`);
- :mod:`~slam_env.viz.live`: :class:`RerunLogger`, a Gymnasium wrapper.

This package's namespace is a lazy face (PEP 562): ``slam_env.viz.log_runs`` imports its module
on first use, so that ``from slam_env.viz import flags`` (the command-line parser) imports no
rerun.
"""

from __future__ import annotations

import importlib

_SUBMODULES = (
    "blueprint",
    "columns",
    "entities",
    "flags",
    "geometry",
    "layout",
    "live",
    "recorded",
    "session",
    "style",
)

_EXPORTS = {
    "flags": ("add_rerun_args", "rerun_requested"),
    "style": (
        "DEAD_RECKONING_COLOR",
        "ESTIMATOR_COLORS",
        "FIELD_COLOR",
        "POLE_COLORS",
        "RAY_COLORS",
        "SIGMA_SCALE",
        "TRUTH_COLOR",
        "estimator_color",
    ),
    "geometry": ("covariance_ellipses", "fov_cones", "ray_classes", "robot_outlines"),
    "layout": ("FieldLayout", "dataset_layout"),
    "columns": ("SIM_TIME", "STEP"),
    "entities": ("entity_name", "log_field"),
    "blueprint": ("default_blueprint", "send_default_blueprint"),
    "recorded": ("log_comparison", "log_dataset", "log_history", "log_runs"),
    "session": ("APPLICATION_ID", "file_recording", "rerun_session"),
    "live": ("RerunLogger",),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> object:
    """A public name (or a submodule), imported from its module on first use (PEP 562)."""
    if name in _HOME:
        value = getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOME, *_SUBMODULES})
