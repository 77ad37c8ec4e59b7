"""``slam-env bench rerun``: what logging a whole ``compare`` run to Rerun costs.

The run: ``ekf``, ``fastslam1`` and ``fastslam2`` with the scenario's parameters over one
recorded seed of ``thesis_synthetic`` (4,000 steps), evaluated, in this process (``compare
--seeds 1 --workers 1``). The dataset is recorded beforehand, so the run's time is the
estimators' and the evaluation's only, which makes the ratio below a strict one. Logging it,
as ``compare --save FILE.rrd`` does: the extra time the run takes to keep its histories (up to
200 particles per step), plus :func:`slam_env.viz.recorded.log_comparison` into an ``.rrd``
file until it is flushed. Each figure is the best of a few repeats, since the machine may be shared.
Target: logging at most half the run's own time. ``--quick`` uses 500 steps.

Then the live wrapper (:class:`slam_env.viz.RerunLogger`): 1,000 steps of ``gutmann`` driven
by the autopilot with ``ekf`` and ``fastslam2`` (M = 100, ``max_particles=200``) logged into an
``.rrd`` file, against the same loop unwrapped (the estimators stepped on the same
measurements by hand): the extra milliseconds per step (target <= 0.6) and the file's size
(target <= 8 MB). ``--quick`` uses 200 steps.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym

import estimators
import scenarios
from slam_env._about import ENV_ID
from slam_env.bench import Figure
from slam_env.dataset import Dataset, record
from slam_env.experiments import Comparison, RunOptions, monte_carlo
from slam_env.pilot import autopilot
from slam_env.viz.live import RerunLogger
from slam_env.viz.recorded import log_comparison
from slam_env.viz.session import file_recording

SCENARIO = "thesis_synthetic"
ESTIMATORS = ("ekf", "fastslam1", "fastslam2")
REPEATS = 3
LIVE_SCENARIO = "gutmann"
LIVE_ESTIMATORS = ("ekf", "fastslam2")
LIVE_PARTICLES = 100
LIVE_MAX_PARTICLES = 200


def _compare(dataset: Dataset, options: RunOptions, *, histories: bool) -> tuple[float, Comparison]:
    start = time.perf_counter()
    comparison = monte_carlo(
        dataset,
        list(ESTIMATORS),
        [0],
        options=options,
        workers=1,
        histories=histories,
        progress=False,
    )
    return time.perf_counter() - start, comparison


def _log(comparison: Comparison, path: Path) -> float:
    with file_recording(path) as recording:
        start = time.perf_counter()
        log_comparison(comparison, recording=recording)
        recording.flush()
        return time.perf_counter() - start


def _live_estimators() -> dict[str, estimators.Estimator]:
    tuned = scenarios.load(LIVE_SCENARIO).estimators
    built = {}
    for name in LIVE_ESTIMATORS:
        params = dict(tuned.get(name, {}))
        if "n_particles" in estimators.parameters(name):
            params["n_particles"] = LIVE_PARTICLES
        built[name] = estimators.make(name, **params)
    return built


def _live_loop(steps: int, path: Path | None) -> float:
    """Seconds of ``steps`` autopilot steps with the live estimators: logged by the wrapper
    into ``path`` (until the file is flushed), or, without ``path``, stepped by hand."""
    env = gym.make(ENV_ID, scenario=LIVE_SCENARIO)
    pilot = autopilot(env)
    stepped = _live_estimators()
    with contextlib.ExitStack() as stack:
        if path is not None:
            recording = stack.enter_context(file_recording(path))
            env = RerunLogger(
                env, recording=recording, estimators=stepped, max_particles=LIVE_MAX_PARTICLES
            )
        start = time.perf_counter()
        observation, info = env.reset(seed=0)
        if path is None:
            for estimator in stepped.values():
                estimator.reset(seed=0)
            _step_all(stepped, None, observation)
        for _ in range(steps):
            observation, _, _, _, info = env.step(pilot(info))
            if path is None:
                _step_all(stepped, observation["odometry"], observation)
        env.close()
        if path is not None:
            recording.flush()
        return time.perf_counter() - start


def _step_all(stepped: dict[str, estimators.Estimator], odometry, observation) -> None:
    measurements = estimators.Measurements.from_observation(observation)
    for estimator in stepped.values():
        estimators.step(estimator, odometry, measurements)


def _live_figures(quick: bool) -> Iterator[Figure]:
    steps = 200 if quick else 1000
    label = (
        f"rerun live {'+'.join(LIVE_ESTIMATORS)} (M={LIVE_PARTICLES}, "
        f"max_particles={LIVE_MAX_PARTICLES}), {LIVE_SCENARIO}, {steps} steps:"
    )
    _live_loop(20, None)  # imports, numba caches
    bare = min(_live_loop(steps, None) for _ in range(REPEATS))
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "live.rrd"
        logged = min(_live_loop(steps, path) for _ in range(REPEATS))
        size = path.stat().st_size
    yield Figure(f"{label} the loop unwrapped", bare / steps * 1e3, "ms/step")
    overhead = max(0.0, logged - bare) / steps * 1e3
    yield Figure(f"{label} logging overhead (target <= 0.6)", overhead, "ms/step")
    yield Figure(f"{label} recording size (target <= 8)", size / 1e6, "MB")


def run(quick: bool = False) -> Iterator[Figure]:
    options = RunOptions(max_steps=500 if quick else None)
    dataset = record(SCENARIO, 0)
    steps = len(dataset) - 1 if options.max_steps is None else options.max_steps
    label = f"rerun {len(ESTIMATORS)}-estimator compare, {steps} steps:"
    _compare(dataset, RunOptions(max_steps=20), histories=True)  # imports, numba caches
    run_s = min(_compare(dataset, options, histories=False)[0] for _ in range(REPEATS))
    yield Figure(f"{label} the run", run_s, "s")
    keeping = []
    for _ in range(REPEATS):
        seconds, comparison = _compare(dataset, options, histories=True)
        keeping.append(seconds)
    keep_s = max(0.0, min(keeping) - run_s)
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "compare.rrd"
        log_s = min(_log(comparison, path) for _ in range(REPEATS))
        size = path.stat().st_size
    yield Figure(f"{label} keeping histories", keep_s, "s")
    yield Figure(f"{label} logging to .rrd", log_s, "s")
    yield Figure(f"{label} logging / run (target <= 0.5)", (keep_s + log_s) / run_s, "x")
    yield Figure(f"{label} recording size", size / 1e6, "MB")
    yield from _live_figures(quick)
