"""The ``reproduce`` entry point's argument checks (the full report: test_experiments_cli)."""

import pytest

from slam_env.errors import ExperimentError
from slam_env.experiments.reproduce import reproduce


@pytest.mark.parametrize("seeds", [0, -2, True, 2.0])
def test_an_invalid_seed_count_fails_before_any_work(tmp_path, seeds):
    output = tmp_path / "report"
    with pytest.raises(ExperimentError, match="--seeds: expected an integer >= 1"):
        reproduce(output, seeds=seeds, quick=True, workers=1)
    assert not output.exists()
