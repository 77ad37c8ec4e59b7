"""Column plumbing: the time index and the Arrow strips built in one go."""

from __future__ import annotations

import numpy as np
import rerun as rr

from slam_env.viz.columns import SIM_TIME, STEP, TimeIndex, strip_array


def test_strips_built_in_one_go_equal_rerun_own_conversion():
    strips = np.random.default_rng(2).normal(size=(4, 5, 2))
    ours = strip_array(strips)
    theirs = rr.components.LineStrip2DBatch(strips).as_arrow_array()
    assert ours.type == theirs.type
    assert ours.to_pylist() == theirs.to_pylist()


def test_a_time_index_drops_unknown_times_and_selects_rows():
    index = TimeIndex.of(np.arange(3), np.array([0.0, np.nan, 0.2]))
    assert index.times is None and len(index) == 3
    assert [column.timeline_name() for column in index.columns()] == [STEP]
    timed = TimeIndex.of(np.arange(3), np.array([0.0, 0.1, 0.2]))
    step, _sim_time = timed.columns(np.array([2]))
    assert (step.timeline_name(), _sim_time.timeline_name()) == (STEP, SIM_TIME)
    assert step.as_arrow_array().to_pylist() == [2]
