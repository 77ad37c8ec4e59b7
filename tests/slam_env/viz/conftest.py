"""Fixtures of the viewer tests: the synthetic episode, the fake estimator's run over it with
its evaluation, and that run logged to a file and read back (made once for the package)."""

from __future__ import annotations

from pathlib import Path

import pytest

from slam_env.dataset import Dataset
from slam_env.evaluation import Evaluation, GroundTruth, History, evaluate
from slam_env.viz.recorded import log_runs
from tests.slam_env.viz.viz_helpers import (
    offset_history,
    read_rrd,
    save_recording,
    synthetic_dataset,
)


@pytest.fixture(scope="package")
def dataset() -> Dataset:
    return synthetic_dataset()


@pytest.fixture(scope="package")
def history(dataset) -> History:
    return offset_history(dataset)


@pytest.fixture(scope="package")
def evaluation(dataset, history) -> Evaluation:
    """The fake run scored as the experiments score it (default options)."""
    return evaluate(history, GroundTruth.from_dataset(dataset))


@pytest.fixture(scope="package")
def recording_file(tmp_path_factory, dataset, history, evaluation) -> Path:
    path = tmp_path_factory.mktemp("viz") / "run.rrd"
    return save_recording(
        path,
        lambda rec: log_runs(
            dataset, {"fake": history}, evaluations={"fake": evaluation}, recording=rec
        ),
    )


@pytest.fixture(scope="package")
def recorded(recording_file):
    return read_rrd(recording_file)
