"""``slam-env bench estimators``: the estimators' speed on the thesis' synthetic dataset.

For each built-in estimator on a ``thesis_synthetic`` recording (4,000 motion steps, about
1,350 observations) with the scenario's tuned (thesis 5.2) parameters and M = 100:

* seconds per 4,000 steps of the driving loop (``predict``, ``update`` and ``estimate`` at
  every step; the ``Measurements`` are built beforehand, as a replayed dataset would);
* microseconds per particle-observation update: the time spent in the ``update`` calls that
  had measurements, divided by M times the number of observations (per observation for
  EKF-SLAM, which has no particles);
* microseconds per step in ``estimate`` (targets: <= 5 for EKF-SLAM, <= 10 for the particle
  filters).

Before them, the cost around the estimators: ``Measurements.from_observation`` per step of
the recording (target <= 3 us), and the README's loop as written (``env.step`` of
``gymnasium.make``, the autopilot, ``from_observation`` and EKF-SLAM's ``predict``, ``update``
and ``estimate`` at every step) in steps per second on one core (target >= 15,000).

Then FastSLAM 2.0 at M = 10,000 (on all of numba's threads, and on one), EKF-SLAM's
milliseconds per step with the dataset's 6 landmarks, and its growth with the map size on
synthetic landmark rings up to 200 landmarks (two observations per step: O(N^2) per update),
and the exponent of its growth from 100 to 200 landmarks.

Then the cost of ``jcbb`` association: EKF-SLAM with ``gated`` and with ``jcbb`` on a
``gutmann`` recording (8,333 steps of 0.42 s, each holding several detections of the poles
the head swept over: the branch and bound's worst case among the shipped scenarios), with the
scenario's tuned parameters: milliseconds per step of the driving loop and per update that had
measurements, and jcbb's ratio to gated per step (target <= 5).

Last, the factor-graph estimators (with GTSAM installed) on a whole ``gutmann`` recording
(8,333 motion steps, about 48,500 observations) with the generating noise and ``gated``
association, as ratios to EKF-SLAM's time on the same recording in the same run: ``isam2``
(the whole run, and its cost per step around 1,000, 4,000 and 8,333 steps, which grows with
the trajectory) and ``smoother`` (recording the run, then one ``smoothed()``).
Every figure is the best of several repetitions (one with ``--quick``, which also shortens
the runs).
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import gymnasium as gym
import numba
import numpy as np

import estimators
import scenarios
from estimators import Measurements
from scenarios.noise import matched_noise
from slam_env._about import ENV_ID
from slam_env.bench import Figure
from slam_env.dataset import Dataset, record
from slam_env.pilot import autopilot

SCENARIO = "thesis_synthetic"
JCBB_SCENARIO = "gutmann"
JCBB_QUICK_STEPS = 1500
SEED = 0
NAMES = ("dead_reckoning", "ekf", "fastslam1", "fastslam2")
LARGE_M = 10_000
MAP_SIZES = (6, 12, 25, 50, 100, 200)  # the exponent below uses the last two
GRAPH_SCENARIO = "gutmann"
GRAPH_MARKS = (1000, 4000, 8333)  # isam2's cost per step is printed around these steps
GRAPH_WINDOW = 500  # ... as the mean over this many steps up to the mark
ISAM2_TARGET = 30.0  # times EKF-SLAM's time on the same run
SMOOTHER_TARGET = 20.0
ESTIMATE_TARGET_US = {"ekf": 5, "fastslam1": 10, "fastslam2": 10}
README_STEPS = 3000  # of the 4,000 of an episode


class Timing(NamedTuple):
    """Seconds of one driving loop: all of it, inside updates that had measurements, inside
    ``estimate``."""

    total: float
    updates: float
    estimates: float


def run(quick: bool) -> Iterator[Figure]:
    repeats = 1 if quick else 3
    recording = record(SCENARIO, SEED)
    odometry, measurements = _stream(recording)
    observations = sum(len(m) for m in measurements)
    steps = len(measurements) - 1
    yield Figure(
        f"estimators/from_observation/{SCENARIO}/us_per_step (target <= 3)",
        _from_observation_seconds(recording, repeats + 2) * 1e6,
        "us",
    )
    yield Figure(
        f"estimators/readme_loop/{SCENARIO}/steps_per_s (target >= 15000)",
        _readme_loop_rate(500 if quick else README_STEPS, repeats + 2),
        "steps/s",
    )
    tuned = scenarios.load(SCENARIO).estimators
    for name in NAMES:
        params = {**tuned.get(name, {})}
        if "n_particles" in estimators.parameters(name):
            params["n_particles"] = 100
        timing = _best(estimators.make(name, **params), odometry, measurements, repeats)
        prefix = f"estimators/{name}/{SCENARIO}"
        yield Figure(f"{prefix}/s_per_4000_steps", timing.total * 4000 / steps, "s")
        if name == "ekf":
            per = timing.updates / observations
            yield Figure(f"{prefix}/update_us_per_observation", per * 1e6, "us")
            yield Figure(f"{prefix}/ms_per_step (target <= 0.1)", timing.total / steps * 1e3, "ms")
        elif name != "dead_reckoning":
            per = timing.updates / (params["n_particles"] * observations)
            target = " (target <= 1)" if name == "fastslam2" else ""
            yield Figure(f"{prefix}/update_us_per_particle_observation{target}", per * 1e6, "us")
        if name in ESTIMATE_TARGET_US:
            m = f" M={params['n_particles']}" if "n_particles" in params else ""
            yield Figure(
                f"{prefix}/estimate_us_per_step{m} (target <= {ESTIMATE_TARGET_US[name]})",
                timing.estimates / len(measurements) * 1e6,
                "us",
            )
    large = {**tuned.get("fastslam2", {}), "n_particles": LARGE_M}
    short = slice(0, 401 if quick else len(measurements))
    for threads in sorted({numba.get_num_threads(), 1}, reverse=True):
        with _numba_threads(threads):
            timing = _best(
                estimators.make("fastslam2", **large),
                odometry[short],
                measurements[short],
                repeats,
            )
        n_obs = sum(len(m) for m in measurements[short])
        prefix = f"estimators/fastslam2/{SCENARIO}/M={LARGE_M}/threads={threads}"
        yield Figure(f"{prefix}/s_per_4000_steps", timing.total * 4000 / (short.stop - 1), "s")
        per = timing.updates / (LARGE_M * n_obs)
        target = " (target <= 0.2)" if threads > 1 else ""
        yield Figure(f"{prefix}/update_us_per_particle_observation{target}", per * 1e6, "us")
    yield from _ekf_growth(quick, repeats)
    yield from _jcbb_cost(quick, repeats)
    yield from _factor_graphs(quick, repeats)


def _stream(recording: Dataset) -> tuple[np.ndarray, list[Measurements]]:
    """The recorded dataset as odometry (T, 3) and T Measurements."""
    observations = recording.observations
    measurements = [
        Measurements.from_observation({key: observations[key][t] for key in observations})
        for t in range(len(recording))
    ]
    return np.asarray(observations["odometry"], dtype=np.float64), measurements


def _from_observation_seconds(recording: Dataset, repeats: int) -> float:
    """Best seconds per call of ``Measurements.from_observation`` over the recording's
    observations (the env's dicts of (K,) arrays)."""
    rows = [
        {key: np.array(values[t]) for key, values in recording.observations.items()}
        for t in range(len(recording))
    ]
    convert = Measurements.from_observation
    best = math.inf
    with _no_gc():
        for _ in range(repeats):
            start = time.perf_counter()
            for row in rows:
                convert(row)
            best = min(best, time.perf_counter() - start)
    return best / len(rows)


def _readme_loop_rate(steps: int, repeats: int) -> float:
    """Steps per second of the README's loop: the env through ``gymnasium.make`` driven by the
    autopilot, each step's measurements into EKF-SLAM (gated association), its estimate
    taken at every step; the best of ``repeats`` (after a warm-up), garbage collection on as
    in a user's script."""
    env = gym.make(ENV_ID, scenario=SCENARIO)
    pilot = autopilot(env)
    ekf = estimators.make("ekf", association="gated")
    best = math.inf
    for length in [50] + [steps] * repeats:
        observation, info = env.reset(seed=SEED)
        ekf.reset(seed=SEED)
        ekf.update(Measurements.from_observation(observation))
        start = time.perf_counter()
        for _ in range(length):
            observation, _, _, _, info = env.step(pilot(info))
            ekf.predict(observation["odometry"])
            ekf.update(Measurements.from_observation(observation))
            ekf.estimate()
        best = min(best, (time.perf_counter() - start) / length)
    env.close()
    return 1.0 / best


def _drive(estimator, odometry: np.ndarray, measurements: list[Measurements]) -> Timing:
    """One timed run of the driving loop over the stream."""
    clock = time.perf_counter
    estimator.reset(seed=SEED)
    in_updates = in_estimates = 0.0
    start = clock()
    for t, step in enumerate(measurements):
        if t:
            estimator.predict(odometry[t])
        before = clock()
        estimator.update(step)
        after = clock()
        if len(step):
            in_updates += after - before
        estimator.estimate()
        in_estimates += clock() - after
    return Timing(clock() - start, in_updates, in_estimates)


def _best(estimator, odometry, measurements, repeats: int) -> Timing:
    """Best (smallest) loop, update and estimate times over ``repeats`` runs, after a warm-up
    run that loads the compiled kernels; garbage collection paused while timing."""
    _drive(estimator, odometry[:50], measurements[:50])
    with _no_gc():
        timings = [_drive(estimator, odometry, measurements) for _ in range(repeats)]
    return Timing(*(min(values) for values in zip(*timings, strict=True)))


def _ekf_growth(quick: bool, repeats: int) -> Iterator[Figure]:
    """EKF-SLAM milliseconds per step (predict, an update with two observations, estimate)
    with N landmarks on a ring of radius 3 m around a robot walking a small circle."""
    steps = 40 if quick else 200
    times = {}
    for n in MAP_SIZES:
        angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
        ring = 3.0 * np.column_stack((np.cos(angles), np.sin(angles)))
        u = np.array([0.01, 0.0, 0.01])
        poses = [np.zeros(3)]
        for _ in range(steps):
            poses.append(estimators.models.odometry_motion(poses[-1], u))
        sets = [_observe(poses[0], ring, np.arange(n))]
        for t in range(1, steps + 1):
            sets.append(_observe(poses[t], ring, np.array([(2 * t) % n, (2 * t + 1) % n])))
        odometry = np.tile(u, (steps + 1, 1))
        ekf = estimators.make("ekf", range_noise=0.1, bearing_noise=0.05)
        _drive_only(ekf, odometry[:5], sets[:5])  # warm-up: buffers, compiled code
        seconds = min(_drive_only(ekf, odometry, sets) for _ in range(repeats))
        times[n] = seconds / steps
        yield Figure(f"estimators/ekf/landmarks={n}/ms_per_step", times[n] * 1e3, "ms")
    # the per-step cost is a*N^2 (update) + b*N (prediction, estimate) + c: the local exponent
    # of the last doubling approaches 2 as the quadratic term takes over
    exponent = math.log(times[200] / times[100]) / math.log(2.0)
    yield Figure("estimators/ekf/growth_exponent_100_to_200_landmarks", exponent, "")


def _jcbb_cost(quick: bool, repeats: int) -> Iterator[Figure]:
    """EKF-SLAM with ``gated`` and ``jcbb`` association on a gutmann recording: ms per step
    and per update with measurements, and the ratio of jcbb's step to gated's."""
    scenario = scenarios.load(JCBB_SCENARIO)
    if quick:
        scenario = scenario.with_overrides({"max_episode_steps": JCBB_QUICK_STEPS})
    odometry, measurements = _stream(record(scenario, SEED))
    steps = len(measurements) - 1
    updates = sum(1 for m in measurements if len(m))
    tuned = scenario.estimators["ekf"]
    per_step = {}
    for association in ("gated", "jcbb"):
        ekf = estimators.make("ekf", **{**tuned, "association": association})
        timing = _best(ekf, odometry, measurements, repeats)
        per_step[association] = timing.total / steps
        prefix = f"estimators/ekf/{JCBB_SCENARIO}/{association}"
        yield Figure(f"{prefix}/ms_per_step", per_step[association] * 1e3, "ms")
        yield Figure(f"{prefix}/ms_per_update", timing.updates / updates * 1e3, "ms")
    yield Figure(
        f"estimators/ekf/{JCBB_SCENARIO}/jcbb_over_gated_per_step (target <= 5)",
        per_step["jcbb"] / per_step["gated"],
        "x",
    )


def _observe(pose: np.ndarray, ring: np.ndarray, index: np.ndarray) -> Measurements:
    z = np.array([estimators.models.measurement(pose, ring[i]) for i in index])
    return Measurements(z[:, 0], z[:, 1], index)


def _drive_only(ekf, odometry, sets) -> float:
    """Seconds of the loop after the first (initialising) update."""
    ekf.reset()
    ekf.update(sets[0])
    with _no_gc():
        start = time.perf_counter()
        for t in range(1, len(sets)):
            ekf.predict(odometry[t])
            ekf.update(sets[t])
            ekf.estimate()
        return time.perf_counter() - start


def _factor_graphs(quick: bool, repeats: int) -> Iterator[Figure]:
    """isam2 and smoother on a gutmann recording against EKF-SLAM on the same one."""
    scenario = scenarios.load(GRAPH_SCENARIO)
    params = {**matched_noise(scenario), "association": "gated"}
    try:
        estimators.make("isam2", **params)
    except estimators.MissingDependencyError as error:
        print(f"note: factor-graph figures left out: {error}")
        return
    if quick:
        scenario = scenario.with_overrides({"max_episode_steps": 1000})
    odometry, measurements = _stream(record(scenario, SEED))
    steps = len(measurements) - 1
    prefix = f"estimators/{{}}/{GRAPH_SCENARIO}/{steps}_steps"
    ekf = _best(estimators.make("ekf", **params), odometry, measurements, repeats).total
    yield Figure(f"{prefix.format('ekf')}/s_per_run", ekf, "s")
    graph_repeats = 1 if quick else 2
    isam2 = math.inf
    for _ in range(graph_repeats):
        per_step = _per_step_seconds(estimators.make("isam2", **params), odometry, measurements)
        if per_step.sum() < isam2:
            isam2, best_steps = float(per_step.sum()), per_step
    yield Figure(f"{prefix.format('isam2')}/s_per_run", isam2, "s")
    yield Figure(
        f"{prefix.format('isam2')}/times_ekf (target <= {ISAM2_TARGET:g})", isam2 / ekf, "x"
    )
    cumulative = np.concatenate(([0.0], np.cumsum(best_steps)))
    for mark in GRAPH_MARKS:
        if mark <= steps:
            window = cumulative[mark] - cumulative[mark - GRAPH_WINDOW]
            yield Figure(
                f"{prefix.format('isam2')}/ms_per_step_at_{mark}", window / GRAPH_WINDOW * 1e3, "ms"
            )
    smoother = solve = math.inf
    for _ in range(graph_repeats):
        estimator = estimators.make("smoother", **params)
        per_step = _per_step_seconds(estimator, odometry, measurements)
        start = time.perf_counter()
        estimator.smoothed()
        seconds = time.perf_counter() - start
        if per_step.sum() + seconds < smoother:
            smoother, solve = float(per_step.sum()) + seconds, seconds
    yield Figure(f"{prefix.format('smoother')}/s_per_run_with_smoothed", smoother, "s")
    yield Figure(f"{prefix.format('smoother')}/smoothed_solve_s", solve, "s")
    yield Figure(
        f"{prefix.format('smoother')}/times_ekf (target <= {SMOOTHER_TARGET:g})",
        smoother / ekf,
        "x",
    )


def _per_step_seconds(estimator, odometry: np.ndarray, measurements: list[Measurements]):
    """(T,) seconds of each step of the driving loop (predict, update, estimate)."""
    clock = time.perf_counter
    estimator.reset(seed=SEED)
    seconds = np.empty(len(measurements))
    with _no_gc():
        for t, step in enumerate(measurements):
            start = clock()
            if t:
                estimator.predict(odometry[t])
            estimator.update(step)
            estimator.estimate()
            seconds[t] = clock() - start
    return seconds


@contextmanager
def _no_gc() -> Iterator[None]:
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


@contextmanager
def _numba_threads(threads: int) -> Iterator[None]:
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        yield
    finally:
        numba.set_num_threads(previous)
