"""Parameters files: ``[estimators.<name>]`` tables in the scenario files' format, which
``slam-env calibrate`` writes and the experiments and importers read (``--params-file``).

This is engineer h12b's reader (branch h12b, which adds the parameter layers of ``run``,
``compare`` and ``sweep`` around it), taken over as it stands so that there is one reader.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import scenarios
from scenarios.kinds import Context, EstimatorTables
from slam_env import files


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
