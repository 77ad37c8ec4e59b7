"""Declarative scenario files (TOML) and their validated loader.

``scenarios.load("gutmann")`` (a shipped name or a path to a TOML file) returns a frozen, typed
:class:`Scenario`; ``scenarios.loads(text)`` does the same for TOML text (datasets embed a
scenario's ``text`` and rebuild it from that); ``scenarios.names()`` lists the shipped names;
``scenarios.resolve(scenario, overrides)`` accepts what every entry point taking a scenario does.
Every key is documented in ``docs/scenarios.md``. Invalid input raises :class:`ScenarioError`
naming the file, the dotted key and what was expected.
"""

from scenarios.errors import ScenarioError
from scenarios.loader import dumps, load, loads, names, resolve
from scenarios.schema import (
    Field,
    Gait,
    Head,
    LoopRoute,
    Occluder,
    Odometry,
    Physics,
    Pilot,
    Pole,
    Robot,
    Scenario,
    Sensor,
    WaypointRoute,
)

__all__ = [
    "Field",
    "Gait",
    "Head",
    "LoopRoute",
    "Occluder",
    "Odometry",
    "Physics",
    "Pilot",
    "Pole",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Sensor",
    "WaypointRoute",
    "dumps",
    "load",
    "loads",
    "names",
    "resolve",
]
