"""Datasets: a documented, versioned file format for whole episodes, recording from the
simulator, replay as the env's ``(observation, info)`` stream, and importers of real logs
(UTIAS MRCLAM, the Gutmann AIBO log). The format is described in docs/dataset.md."""

from slam_env.dataset.format import FORMAT_NAME, FORMAT_VERSION, Dataset, load
from slam_env.dataset.gutmann_log import import_gutmann
from slam_env.dataset.mrclam import import_mrclam
from slam_env.dataset.recording import record

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "Dataset",
    "import_gutmann",
    "import_mrclam",
    "load",
    "record",
]
