"""Which estimator runs with which parameters: :class:`EstimatorSpec`, and the one resolution of
a configuration's parameters (:func:`resolve_parameters`), used by ``run``, ``monte_carlo``,
``sweep``, ``reproduce`` and the command line alike.

A run's parameters come in layers, lowest first:

1. the data's defaults (``source.estimator_defaults()``, :func:`data_defaults`): the
   scenario's ``[estimators.<name>]`` tables for simulated data, the importer's documented
   choice for a real log; an estimator without a table of its own (the factor graphs on a
   scenario, a plug-in) takes those of the EKF's table it takes: the data's noise model is
   the same whichever estimator reads it;
2. the noise profile (:data:`PROFILES`): ``thesis`` keeps the data's defaults; ``matched``
   replaces their noise parameters with the noise of the data's own generating sensor and
   odometry models (``scenarios.noise.matched_noise``), for simulated data only. The default
   is ``matched`` on simulated data and the data's defaults on any other (recorded as
   :data:`IMPORTER`);
3. a parameters file (:func:`read_parameters_file`): ``[estimators.<name>]`` tables, as in a
   scenario file (``slam-env calibrate`` writes this format);
4. the user's parameters: ``NAME = value`` goes to every listed estimator that takes ``NAME``
   (an error only if none does); ``EST.NAME = value`` to estimator ``EST`` alone, and wins
   over ``NAME = value``;
5. a configuration's own ``EstimatorSpec.params`` (a sweep's value, a Python caller's
   per-configuration values).

Estimators take noise-profile values only for the parameters they name (dead reckoning takes
the motion noise, not the range noise); the registry (``estimators.registry.takes_parameter``,
``check_parameters``) answers which estimator takes what.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import estimators
import scenarios
from scenarios.kinds import Context, EstimatorTables
from scenarios.noise import PROFILES, matched_noise
from slam_env import files
from slam_env.errors import ExperimentError, UnknownParameterError
from slam_env.experiments.sources import Source

IMPORTER = "importer"
"""The recorded noise profile of data that was not simulated: its own defaults (a real log's
importer's choice, or ``estimator_defaults()`` of a source of your own)."""

ParameterTables = Mapping[str, Mapping[str, Any]]
"""Per estimator name, parameter values (a scenario's or a parameters file's tables)."""


@dataclasses.dataclass(frozen=True)
class EstimatorSpec:
    """Which estimator to run with which parameters.

    Attributes:
        name: a registered estimator name (``estimators.names()``).
        params: parameter values on top of every other layer (see the module docstring).
        label: how results call it (default: ``name``).
        factory: instead of the registry, a picklable callable (for example a user's class
            defined at module level) called with the parameters; ``name`` then only labels it.
        noise: this configuration's noise profile (:data:`PROFILES`), or None for the one the
            run or batch asks for. After :func:`resolve_parameters`, the profile it got
            (``thesis``, ``matched`` or :data:`IMPORTER`).
    """

    name: str
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    label: str | None = None
    factory: Callable[..., Any] | None = None
    noise: str | None = None

    @property
    def title(self) -> str:
        return self.label or self.name

    @property
    def estimator(self) -> str | Callable[..., Any]:
        """What the registry checks: the factory, or the registered name."""
        return self.factory or self.name

    def accepted_parameters(self) -> dict[str, Any]:
        """The estimator's named keyword parameters and their defaults."""
        return estimators.parameters(self.estimator)

    def takes(self, parameter: str) -> bool:
        """Whether the estimator takes the keyword ``parameter`` (any, for ``**kwargs``)."""
        return estimators.registry.takes_parameter(self.estimator, parameter)

    def build(self, params: Mapping[str, Any]) -> Any:
        if self.factory is not None:
            return self.factory(**params)
        return estimators.make(self.name, **params)


def as_spec(estimator: str | EstimatorSpec, params: Mapping[str, Any] | None = None):
    if isinstance(estimator, EstimatorSpec):
        if params:
            return dataclasses.replace(estimator, params={**estimator.params, **params})
        return estimator
    if isinstance(estimator, str):
        return EstimatorSpec(estimator, dict(params or {}))
    raise ExperimentError(
        f"estimator: expected a registered name or an EstimatorSpec, got {estimator!r}"
    )


# ------------------------------------------------------------------------------ the layers


def read_parameters_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """The ``[estimators.<name>]`` tables of a parameters file (TOML), validated as a
    scenario's are: registered estimator names, parameters each one takes, scalar values it
    accepts. Nothing else may stand in the file.

    Raises:
        DatasetError: the file is missing or unreadable.
        ScenarioError: malformed TOML, a key other than ``estimators``, or a table the
            registry refuses; the message names the file and the dotted key.
    """
    path = Path(path)
    text = files.read_input(path, "parameters file")
    context = Context(str(path))
    try:
        document = tomllib.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise scenarios.ScenarioError(f"{path}: malformed TOML: {error}") from None
    extra = sorted(set(document) - {"estimators"})
    if extra:
        raise context.invalid(
            extra[0], "unknown key; a parameters file holds only [estimators.<name>] tables"
        )
    tables = EstimatorTables().parse(document.get("estimators", {}), "estimators", context)
    return {name: dict(table) for name, table in tables.items()}


def _split_key(key: str) -> tuple[str | None, str]:
    """``EST.NAME`` as ``(EST, NAME)``, ``NAME`` as ``(None, NAME)`` (parameter names hold no
    dot, estimator names may)."""
    estimator, _dot, parameter = key.rpartition(".")
    return (estimator or None), parameter


@dataclasses.dataclass(frozen=True)
class ParameterSettings:
    """The layers a batch adds on top of the data's defaults (the module docstring).

    Attributes:
        noise: ``thesis``, ``matched`` or None (``matched`` on simulated data, else the data's
            defaults).
        tables: a parameters file's tables (:func:`read_parameters_file`), per estimator name.
        params: the user's ``NAME`` and ``EST.NAME`` keys with their values.
    """

    noise: str | None = None
    tables: ParameterTables = dataclasses.field(default_factory=dict)
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.noise is not None and self.noise not in PROFILES:
            raise ExperimentError(
                f"noise: expected one of {', '.join(PROFILES)} (or None for the data's "
                f"default), got {self.noise!r}"
            )
        for key in self.params:
            estimator, parameter = _split_key(str(key))
            if not parameter.isidentifier() or (estimator is not None and not estimator):
                raise UnknownParameterError(f"parameter {key!r}: expected NAME or ESTIMATOR.NAME")

    @classmethod
    def of(
        cls,
        *,
        noise: str | None = None,
        params_file: str | Path | ParameterTables | None = None,
        params: Mapping[str, Any] | None = None,
    ) -> ParameterSettings:
        """The settings from what ``run``, ``monte_carlo`` and ``sweep`` take: ``params_file``
        a path (read here, before any work) or tables already read."""
        if isinstance(params_file, str | Path):
            tables = read_parameters_file(params_file)
        else:
            tables = dict(params_file or {})
        return cls(noise, tables, dict(params or {}))


def generating_scenario(source: Source) -> scenarios.Scenario | None:
    """The scenario whose models generated ``source``'s data, or None where the data was not
    simulated (a real log, or a source without ``kind`` and ``generating_scenario()``)."""
    find = getattr(source, "generating_scenario", None)
    return find() if callable(find) else None


def _profile_noise(
    source: Source, profile: str | None, label: str
) -> tuple[str, dict[str, Any] | None]:
    """(the recorded profile, the noise values it puts on the data's defaults or None)."""
    scenario = generating_scenario(source)
    if scenario is None:
        if profile == "matched":
            kind = getattr(source, "kind", None)
            what = f"a dataset of kind {kind!r}" if kind else "not simulated data"
            raise ExperimentError(
                f"{label}: noise profile 'matched' needs simulated data, and "
                f"{source.label!r} is {what}: its noise was not generated by a known model, "
                "so there is none to match; use its defaults (noise 'thesis', the importer's "
                "choice) or a parameters file fitted to it"
            )
        return IMPORTER, None
    if profile in (None, "matched"):
        return "matched", matched_noise(scenario)
    return "thesis", None


REFERENCE_TABLE = "ekf"
"""The table an estimator without one of its own on the data takes its parameters from."""


def data_defaults(defaults: ParameterTables, spec: EstimatorSpec) -> dict[str, Any]:
    """Layer 1 for ``spec``: its estimator's own table in the data's ``defaults``, else the
    parameters it takes of :data:`REFERENCE_TABLE`'s."""
    if spec.name in defaults:
        return dict(defaults[spec.name])
    reference = defaults.get(REFERENCE_TABLE, {})
    return {key: value for key, value in reference.items() if spec.takes(key)}


def resolve_parameters(
    specs: Sequence[EstimatorSpec], source: Source, settings: ParameterSettings
) -> list[tuple[EstimatorSpec, dict[str, Any]]]:
    """Each spec with its resolved parameters (the layers of the module docstring), its
    ``noise`` set to the profile it got and its ``params`` to the user's values it got (layers
    4 and 5: what messages name as this configuration's own).

    Raises:
        UnknownParameterError: a ``NAME`` no listed estimator takes, an ``EST.NAME`` whose
            ``EST`` is not listed or does not take ``NAME``, or a spec's own parameter its
            estimator does not take (each named, with the parameters they do take).
        ExperimentError: the ``matched`` profile on data that was not simulated.
    """
    defaults = source.estimator_defaults()
    targeted: dict[str, dict[str, Any]] = {}
    shared: dict[str, Any] = {}
    for key, value in settings.params.items():
        estimator, parameter = _split_key(str(key))
        if estimator is None:
            shared[parameter] = value
        else:
            targeted.setdefault(estimator, {})[parameter] = value
    _check_shared(specs, shared)
    listed = {name for spec in specs for name in (spec.name, spec.title)}
    unlisted = sorted(set(targeted) - listed)
    if unlisted:
        raise UnknownParameterError(
            f"parameter {unlisted[0]}.{next(iter(targeted[unlisted[0]]))}: estimator "
            f"{unlisted[0]!r} is not among those listed ({', '.join(sorted(listed))})"
        )
    resolved = []
    for spec in specs:
        profile, noise = _profile_noise(source, spec.noise or settings.noise, spec.title)
        own = {**targeted.get(spec.name, {}), **targeted.get(spec.title, {})}
        _check_taken(spec, own, "parameter " + spec.title + ".{}")
        _check_taken(spec, dict(spec.params), "parameter {}")
        yours = {key: value for key, value in shared.items() if spec.takes(key)}
        yours.update(own)
        yours.update(spec.params)
        params = data_defaults(defaults, spec)
        if noise is not None:
            named = spec.accepted_parameters()
            params.update({key: value for key, value in noise.items() if key in named})
        params.update(settings.tables.get(spec.name, {}))
        params.update(yours)
        resolved.append((dataclasses.replace(spec, params=yours, noise=profile), params))
    return resolved


def untaken_parameter(parameter: str, specs: Sequence[EstimatorSpec]) -> UnknownParameterError:
    """The error for a ``parameter`` that none of ``specs`` takes, listing what they take."""
    if len(specs) == 1:
        return UnknownParameterError(
            f"estimator {specs[0].title!r} has no parameter {parameter!r}; its parameters are: "
            f"{', '.join(sorted(specs[0].accepted_parameters()))}"
        )
    listing = "; ".join(
        f"{spec.title}: {', '.join(sorted(spec.accepted_parameters()))}" for spec in specs
    )
    return UnknownParameterError(
        f"parameter {parameter!r}: no estimator of {', '.join(spec.title for spec in specs)} "
        f"takes it; their parameters are: {listing}"
    )


def _check_shared(specs: Sequence[EstimatorSpec], shared: Mapping[str, Any]) -> None:
    for parameter in shared:
        if not any(spec.takes(parameter) for spec in specs):
            raise untaken_parameter(parameter, specs)


def _check_taken(spec: EstimatorSpec, params: Mapping[str, Any], where: str) -> None:
    try:
        estimators.registry.check_parameters(spec.estimator, params, name=spec.name, values=False)
    except estimators.ParameterError as error:
        unknown = sorted(key for key in params if not spec.takes(key))
        prefix = where.format(unknown[0]) + ": " if unknown else ""
        raise UnknownParameterError(prefix + str(error)) from None
