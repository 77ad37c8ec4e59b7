"""The driving loop between a stream of ``(observation, info)`` pairs and an estimator.

The loop is the contract of the estimator protocol: ``reset(seed=seed)``; for the reset pair
only ``update``; for every later pair ``predict(odometry)`` then ``update``; ``estimate()`` after
each pair (one :func:`estimators.step` per pair). It is the innermost loop of every experiment,
so it does nothing else. :func:`collect` records a run as a
:class:`~slam_env.evaluation.History`; :func:`warm_up` keeps one-time compilation out of the
first run's runtime.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import numpy as np

import estimators
from estimators import Estimator, Measurements, SlamEstimate
from slam_env.evaluation import History, HistoryRecorder

Pair = tuple[Mapping[str, Any], Mapping[str, Any]]
"""One ``(observation, info)`` pair of the env's contract (or of ``Dataset.steps()``)."""

StepInput = tuple[np.ndarray, Measurements, np.ndarray | None]
"""What an estimator is given for one pair: the odometry (3,), the valid detections and the
odometry's extra variance (3,) where the observation has one (``estimators.step``)."""

WARM_UP_STEPS = 50


def drive(
    estimator: Estimator, steps: Iterable[Pair] | Replay, *, seed: int | None = None
) -> Iterator[SlamEstimate]:
    """Run ``estimator`` over ``steps`` and yield its estimate after each pair.

    Args:
        estimator: any object with ``reset``, ``predict``, ``update`` and ``estimate``.
        steps: ``(observation, info)`` pairs, the reset pair first (``Dataset.steps()``, or
            pairs collected from a live env; only the observation is used), or a
            :class:`Replay` of them.
        seed: passed to ``estimator.reset(seed=...)``.

    Yields:
        ``estimator.estimate()`` after each pair: ``len(steps)`` estimates.
    """
    for estimate, _seconds in _timed_drive(estimator, steps, seed=seed):
        yield estimate


def collect(
    estimator: Estimator,
    steps: Iterable[Pair] | Replay,
    *,
    seed: int | None = None,
    max_particles: int = 0,
) -> History:
    """Drive ``estimator`` over ``steps`` (see :func:`drive`) and record every estimate, the
    seconds each pair took and the estimator's ``diagnostics()`` where it has them; an
    estimator with the optional ``smoothed()`` is asked for it once, at the end, and the
    history keeps it (with the seconds it took).

    Args:
        max_particles: keep at most this many particles per step (evenly strided over the
            particle index); 0 keeps none. M can be 10,000, so keep this to a few hundred.
    """
    recorder = HistoryRecorder(max_particles=max_particles)
    diagnose = estimators.diagnostics_of(estimator)
    for estimate, seconds in _timed_drive(estimator, steps, seed=seed):
        recorder.append(estimate, seconds, diagnose() if diagnose else None)
    smooth = estimators.smoothed_of(estimator)
    if smooth is None:
        return recorder.finish()
    start = time.perf_counter()
    smoothed = smooth()
    return recorder.finish(smoothed, time.perf_counter() - start)


class Replay:
    """The estimator inputs of a stream of pairs, prepared once: per pair the odometry (3,) and
    the :class:`~estimators.Measurements` of its valid detections. Replaying one recording
    through many estimators then converts each observation only once."""

    def __init__(self, steps: Iterable[Pair]) -> None:
        self.inputs: list[StepInput] = [_input(observation) for observation, _info in steps]

    def __len__(self) -> int:
        return len(self.inputs)

    def head(self, count: int) -> Replay:
        """The first ``count`` pairs."""
        head = Replay(())
        head.inputs = self.inputs[:count]
        return head


def _input(observation: Mapping[str, Any]) -> StepInput:
    return (
        np.asarray(observation["odometry"]),
        Measurements.from_observation(observation),
        estimators.odometry_extra_variance(observation),
    )


def _inputs(steps: Iterable[Pair] | Replay) -> Iterator[StepInput]:
    if isinstance(steps, Replay):
        yield from steps.inputs
        return
    for observation, _info in steps:
        yield _input(observation)


def _timed_drive(
    estimator: Estimator, steps: Iterable[Pair] | Replay, *, seed: int | None
) -> Iterator[tuple[SlamEstimate, float]]:
    """:func:`drive`, also yielding the seconds the estimator spent on each pair (predict,
    update and estimate; reset is not counted)."""
    clock = time.perf_counter
    estimator.reset(seed=seed)
    for index, (odometry, measurements, extra_variance) in enumerate(_inputs(steps)):
        start = clock()
        estimate = estimators.step(
            estimator, odometry if index else None, measurements, extra_variance
        )
        yield estimate, clock() - start


_warmed: set[object] = set()


def warm_up(kind: object, build: Callable[[], Estimator], replay: Replay) -> None:
    """Run an estimator kind once, untimed, over the first pairs the first time this process
    meets it, so that one-time costs (numba loading or compiling its kernels) are not charged
    to the first run's runtime.

    Args:
        kind: what identifies the estimator's code (its registered name or factory).
        build: makes a fresh estimator of that kind.
        replay: the run's prepared inputs; the first :data:`WARM_UP_STEPS` are used.
    """
    if kind in _warmed:
        return
    _warmed.add(kind)
    for _estimate in drive(build(), replay.head(WARM_UP_STEPS), seed=0):
        pass
