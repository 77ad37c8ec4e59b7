"""Datasets: a documented, versioned file format for whole episodes, recording from the
simulator, replay as the env's ``(observation, info)`` stream, and importers of real logs
(UTIAS MRCLAM, the Gutmann AIBO log). The format is described in docs/dataset.md.

Inside: ``format`` (:class:`Dataset`, :func:`load`), ``schema`` (the rules and their
validation), ``archive`` (the bytes on disk), ``recording`` (:func:`record`) and
``importers`` (one module per log format, and what they share)."""

from slam_env.dataset.format import Dataset, load
from slam_env.dataset.importers.gutmann import import_gutmann
from slam_env.dataset.importers.mrclam import import_mrclam
from slam_env.dataset.recording import record
from slam_env.dataset.schema import FORMAT_NAME, FORMAT_VERSION

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "Dataset",
    "import_gutmann",
    "import_mrclam",
    "load",
    "record",
]
