"""Declarative scenario files (TOML) and their validated loader.

The simulator issue fills this package in; see ``scenarios.load`` and ``scenarios.names``.
"""


class ScenarioError(ValueError):
    """Root of every error raised by ``scenarios``: the message names the file, the key and
    what was expected."""
