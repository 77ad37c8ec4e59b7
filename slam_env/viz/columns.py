"""Sending whole series to Rerun: the time index of T rows on the shared timelines, Arrow
plumbing for line strips, and the helpers every entity sends its columns through
(``rr.send_columns``, one call per entity), plus the static style logs."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np
import pyarrow as pa
import rerun as rr

from slam_env.viz.style import ESTIMATE_ORDER, THIN_LINE

Recording = rr.RecordingStream | None
"""Where to log; None is Rerun's current recording."""

STEP = "step"
"""The sequence timeline: the pair's index in its episode (0 = the reset pair)."""
SIM_TIME = "sim_time"
"""The duration timeline: simulated time [s]."""

StyledArchetype = type[rr.LineStrips2D] | type[rr.Arrows2D] | type[rr.Points2D]
"""The archetypes whose style is logged statically (:func:`log_style`)."""

_STRIP_TYPE = rr.components.LineStrip2DBatch(np.zeros((1, 2, 2))).as_arrow_array().type


@dataclasses.dataclass(frozen=True)
class TimeIndex:
    """The time columns of T rows: steps (T,) int64, times (T,) [s] or None if unknown."""

    steps: np.ndarray
    times: np.ndarray | None

    @classmethod
    def of(cls, steps: np.ndarray, times: np.ndarray | None) -> TimeIndex:
        """Times with a non-finite entry are dropped (only the ``step`` timeline is used)."""
        steps = np.asarray(steps, dtype=np.int64)
        if times is not None:
            times = np.asarray(times, dtype=np.float64)
            if not np.isfinite(times).all():
                times = None
        return cls(steps, times)

    def columns(self, rows: np.ndarray | None = None) -> list[rr.TimeColumn]:
        """The time columns of ``rows`` (indices, default all)."""
        steps = self.steps if rows is None else self.steps[rows]
        columns = [rr.TimeColumn(STEP, sequence=steps)]
        if self.times is not None:
            times = self.times if rows is None else self.times[rows]
            columns.append(rr.TimeColumn(SIM_TIME, duration=times))
        return columns

    def __len__(self) -> int:
        return int(self.steps.shape[0])


def send(
    recording: Recording,
    path: str,
    index: TimeIndex,
    columns: Iterable[rr.ComponentColumn],
    rows: np.ndarray | None = None,
) -> None:
    """``columns`` at the ``rows`` of ``index`` (default all) as one ``rr.send_columns``."""
    rr.send_columns(
        path, indexes=index.columns(rows), columns=columns, recording=recording, strict=True
    )


def strip_array(strips: np.ndarray) -> pa.Array:
    """(N, P, 2) strips of P points as Rerun's arrow type, built in one go (Rerun's own
    conversion walks the strips in Python)."""
    count, points = strips.shape[:2]
    values = pa.array(np.ascontiguousarray(strips, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(values, type=_STRIP_TYPE.value_type)
    offsets = pa.array(np.arange(count + 1, dtype=np.int32) * points)
    return pa.ListArray.from_arrays(offsets, inner, type=_STRIP_TYPE)


def send_strips(
    recording: Recording,
    path: str,
    index: TimeIndex,
    strips: np.ndarray,
    lengths: np.ndarray | None = None,
    *,
    colors: np.ndarray | None = None,
) -> None:
    """One row per index entry; row t holds ``lengths[t]`` strips (one each if None) taken in
    order from ``strips`` (N, P, 2); ``colors`` (N, 3 or 4) per strip, else the entity's
    static style."""
    lengths = np.ones(len(index), dtype=np.int64) if lengths is None else lengths
    columns = rr.LineStrips2D.columns(strips=strip_array(strips), colors=colors)
    send(recording, path, index, columns.partition(lengths))


def send_series(recording: Recording, path: str, index: TimeIndex, values: np.ndarray) -> None:
    """A scalar time series (T,); non-finite values (no truth at that step) are left out."""
    values = np.asarray(values, dtype=np.float64)
    rows = np.flatnonzero(np.isfinite(values))
    if rows.size:
        send(recording, path, index, rr.Scalars.columns(scalars=values[rows]), rows)


def send_events(
    recording: Recording,
    path: str,
    index: TimeIndex,
    rows: Sequence[int] | np.ndarray,
    texts: Sequence[str],
    level: str,
) -> None:
    """Text log entries ``texts`` at ``rows`` of ``index``, all of one level."""
    if len(rows):
        rows = np.asarray(rows, dtype=np.intp)
        columns = rr.TextLog.columns(text=list(texts), level=[level] * len(texts))
        send(recording, path, index, columns, rows)


def log_style(
    recording: Recording,
    path: str,
    archetype: StyledArchetype,
    **fields: object,
) -> None:
    """Components that never change (colour, radius, draw order), logged once as static."""
    rr.log(path, archetype.from_fields(**fields), static=True, recording=recording)


def log_line_style(
    recording: Recording,
    path: str,
    color: Sequence[int],
    radius: float = THIN_LINE,
    draw_order: float = ESTIMATE_ORDER,
) -> None:
    """A line entity's colour, width and draw order (see :mod:`slam_env.viz.style`)."""
    log_style(
        recording, path, rr.LineStrips2D, colors=[color], radii=[radius], draw_order=draw_order
    )
