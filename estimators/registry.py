"""The estimator registry: built-in estimators register themselves by name, third-party
packages through the entry-point group ``slam_env.estimators`` (the entry point names a
factory, usually the estimator class, called with the estimator's keyword parameters).
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
from typing import Any

from estimators.errors import ParameterError, PluginError, UnknownEstimatorError

ENTRY_POINT_GROUP = "slam_env.estimators"

Factory = Callable[..., Any]

_factories: dict[str, Factory] = {}
_plugins_loaded = False
_broken: dict[str, str] = {}  # plug-in name -> why it failed to load


def register(name: str, factory: Factory | None = None):
    """Register ``factory`` (a class or callable returning an estimator) under ``name``.

    Usable as ``register("mine", MyEstimator)`` or as a class decorator ``@register("mine")``.
    Registering a name twice with a different factory raises ``ParameterError``.
    """

    def add(factory: Factory) -> Factory:
        known = _factories.get(name)
        if known is not None and known is not factory:
            raise ParameterError(f"estimator name {name!r} is already registered to {known!r}")
        _factories[name] = factory
        return factory

    return add if factory is None else add(factory)


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for entry_point in entry_points(group=ENTRY_POINT_GROUP):
        if entry_point.name in _factories:
            continue
        try:
            _factories[entry_point.name] = entry_point.load()
        except Exception as error:  # a broken plug-in must not take the others down
            _broken[entry_point.name] = (
                f"estimator plug-in {entry_point.name!r} ({entry_point.value}) of the "
                f"{ENTRY_POINT_GROUP!r} entry points failed to load: "
                f"{type(error).__name__}: {error}"
            )
            warnings.warn(_broken[entry_point.name], stacklevel=3)


def names() -> list[str]:
    """The registered estimator names, built-in and plug-ins, sorted."""
    _load_plugins()
    return sorted(_factories)


def factory(name: str) -> Factory:
    """The factory registered under ``name``."""
    _load_plugins()
    if name in _broken:
        raise PluginError(_broken[name])
    try:
        return _factories[name]
    except KeyError:
        raise UnknownEstimatorError(
            f"unknown estimator {name!r}; registered: {', '.join(sorted(_factories))}"
        ) from None


def parameters(name: str) -> dict[str, Any]:
    """The keyword parameters of estimator ``name`` and their defaults
    (``inspect.Parameter.empty`` for a parameter without a default)."""
    signature = inspect.signature(factory(name))
    return {
        parameter.name: parameter.default
        for parameter in signature.parameters.values()
        if parameter.kind in (parameter.KEYWORD_ONLY, parameter.POSITIONAL_OR_KEYWORD)
    }


def memory_estimate(build: Factory, params: Mapping[str, Any], landmarks: int) -> int | None:
    """Peak bytes the estimator ``build(**params)`` is expected to hold on data with
    ``landmarks`` landmarks, from its sizes alone, before anything is allocated: the factory's
    own ``memory_estimate(params, landmarks)`` where it has one (the built-ins have; a plug-in
    may), else None (unknown)."""
    estimate = getattr(build, "memory_estimate", None)
    return None if not callable(estimate) else estimate(params, landmarks)


def make(name: str, **params: Any):
    """Build the estimator registered under ``name`` with keyword ``params``.

    Raises ``UnknownEstimatorError`` for an unknown name and ``ParameterError`` naming the
    parameter for a keyword the estimator does not take.
    """
    build = factory(name)
    accepted = parameters(name)
    takes_any = any(p.kind is p.VAR_KEYWORD for p in inspect.signature(build).parameters.values())
    unknown = sorted(set(params) - set(accepted))
    if unknown and not takes_any:
        raise ParameterError(
            f"estimator {name!r} has no parameter {', '.join(map(repr, unknown))}; "
            f"its parameters are: {', '.join(sorted(accepted))}"
        )
    return build(**params)
