"""The estimator registry: built-in estimators register themselves by name, third-party
packages through the entry-point group ``slam_env.estimators`` (the entry point names a
factory, usually the estimator class, called with the estimator's keyword parameters).

A built-in that needs an optional dependency (``isam2`` and ``smoother`` need GTSAM, the
``gtsam`` extra) is registered lazily (:func:`register_lazy`): its name is listed at once, its
module is imported the first time the name is used, and where the dependency is missing that
use raises a one-line :class:`~estimators.errors.MissingDependencyError` naming the extra.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import warnings
from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
from typing import Any

from estimators.errors import (
    MissingDependencyError,
    ParameterError,
    PluginError,
    UnknownEstimatorError,
)

ENTRY_POINT_GROUP = "slam_env.estimators"

Factory = Callable[..., Any]

_factories: dict[str, Factory] = {}
_plugins_loaded = False
_broken: dict[str, str] = {}  # plug-in name -> why it failed to load
_lazy: dict[str, tuple[str, str]] = {}  # name -> (module that registers it, its pip extra)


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


def register_lazy(name: str, module: str, extra: str) -> None:
    """List ``name`` now and import ``module`` (which registers it) the first time the name is
    used; ``extra`` is the pip extra of ``slam-env`` that provides the module's dependencies."""
    _lazy[name] = (module, extra)


def _load_lazy(name: str) -> None:
    module, extra = _lazy[name]
    try:
        importlib.import_module(module)
    except ImportError as error:
        raise MissingDependencyError(
            f"estimator {name!r} needs the optional extra {extra!r}: "
            f"pip install 'slam-env[{extra}]' ({error})"
        ) from None


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for entry_point in entry_points(group=ENTRY_POINT_GROUP):
        if entry_point.name in _factories or entry_point.name in _lazy:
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
    """The registered estimator names, built-in (those needing an optional extra included) and
    plug-ins, sorted."""
    _load_plugins()
    return sorted(set(_factories) | set(_lazy))


def factory(name: str) -> Factory:
    """The factory registered under ``name``."""
    _load_plugins()
    if name in _broken:
        raise PluginError(_broken[name])
    if name in _lazy and name not in _factories:
        _load_lazy(name)
    try:
        return _factories[name]
    except KeyError:
        raise UnknownEstimatorError(
            f"unknown estimator {name!r}; registered: {', '.join(names())}"
        ) from None


def _signature(build: Factory) -> tuple[dict[str, Any], bool]:
    """(the keyword parameters of ``build`` and their defaults, whether it takes any keyword
    through ``**kwargs``)."""
    signature = inspect.signature(build).parameters.values()
    named = {
        parameter.name: parameter.default
        for parameter in signature
        if parameter.kind in (parameter.KEYWORD_ONLY, parameter.POSITIONAL_OR_KEYWORD)
    }
    return named, any(parameter.kind is parameter.VAR_KEYWORD for parameter in signature)


def _factory_of(estimator: str | Factory) -> Factory:
    return factory(estimator) if isinstance(estimator, str) else estimator


def parameters(estimator: str | Factory) -> dict[str, Any]:
    """The keyword parameters of ``estimator`` (a registered name, or a factory such as a
    user's class) and their defaults (``inspect.Parameter.empty`` for a parameter without a
    default)."""
    named, _takes_any = _signature(_factory_of(estimator))
    return named


def takes_parameter(estimator: str | Factory, parameter: str) -> bool:
    """Whether ``estimator`` (a registered name or a factory) takes the keyword ``parameter``:
    one of its parameters, or any keyword for a factory taking ``**kwargs``."""
    named, takes_any = _signature(_factory_of(estimator))
    return takes_any or parameter in named


def parameter_class(estimator: str | Factory) -> type | None:
    """The dataclass whose constructor the estimator class inherits (a built-in's parameter
    group of ``estimators.config``), or None for any other factory (a function, a class with
    its own constructor).

    Constructing that dataclass validates the estimator's parameter values in its
    ``__post_init__`` without running the estimator's own, which allocates its state (for
    FastSLAM the whole particle set): the values are checked without building the estimator.
    """
    build = _factory_of(estimator)
    if not isinstance(build, type):
        return None
    owner = next(cls for cls in build.__mro__ if "__init__" in vars(cls))
    if owner is build or not dataclasses.is_dataclass(owner):
        return None
    return owner


def check_parameters(
    estimator: str | Factory,
    params: Mapping[str, Any],
    *,
    name: str | None = None,
    values: bool = True,
) -> None:
    """The one check of an estimator's keyword parameters, before it is built.

    Args:
        estimator: a registered name, or a factory (a user's class or callable).
        params: the keyword parameters it is to be built with.
        name: how the messages call it (default: ``estimator`` if a name, else the factory's
            ``__name__``).
        values: also check the values, where that needs no estimator: for an estimator with a
            :func:`parameter_class` (the built-ins), by constructing that class from
            ``params``; any other factory's values are checked by building it.

    Raises:
        UnknownEstimatorError, PluginError: ``estimator`` names no loadable estimator.
        ParameterError: a parameter the estimator does not take (each is named, with the
            parameters it does take), or, with ``values``, the parameter class's message about
            a refused value.
    """
    build = _factory_of(estimator)
    if name is None:
        name = estimator if isinstance(estimator, str) else getattr(build, "__name__", repr(build))
    named, takes_any = _signature(build)
    unknown = sorted(set(params) - set(named))
    if unknown and not takes_any:
        raise ParameterError(
            f"estimator {name!r} has no parameter {', '.join(map(repr, unknown))}; "
            f"its parameters are: {', '.join(sorted(named))}"
        )
    group = parameter_class(build) if values else None
    if group is not None:
        group(**params)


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
    parameter for a keyword the estimator does not take (:func:`check_parameters`) or a value
    it refuses (its own validation, on construction).
    """
    build = factory(name)
    check_parameters(build, params, name=name, values=False)
    return build(**params)
