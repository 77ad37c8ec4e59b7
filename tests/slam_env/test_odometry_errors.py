"""The odometry error models against their settings, measured independently of the simulator's
code: the true motion of each step is computed here from consecutive true poses
(``info["pose"]``), and the reported odometry compared with it. The routes never bump, so the
true motion is the executed gait motion (to 3e-8 m; docs/simulator.md), and the white slip
noise is off where a model is measured alone."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import estimators
import scenarios
from estimators import Measurements
from scenarios.error_models import MOTION_KINDS
from slam_env.env import make_env
from slam_env.odometry_errors import ModelledOdometer, make_odometer
from slam_env.sensors import Odometer
from tests.slam_env.motion_reference import compose
from tests.slam_env.sim_episodes import scenario_episode

WITHOUT_SLIP = {
    "odometry.translation_std_fraction": 0.0,
    "odometry.rotation_std_fraction": 0.0,
    "odometry.rotation_std_per_meter": 0.0,
    "sensor.detection_probability": 0.0,
}


def _true_motion(poses: np.ndarray) -> np.ndarray:
    """(T - 1, 3) each step's true (dx, dy, dtheta) in the frame of its start pose."""
    start, end = poses[:-1], poses[1:]
    delta = end[:, :2] - start[:, :2]
    cos, sin = np.cos(start[:, 2]), np.sin(start[:, 2])
    turned = np.angle(np.exp(1j * (end[:, 2] - start[:, 2])))
    return np.stack(
        [cos * delta[:, 0] + sin * delta[:, 1], -sin * delta[:, 0] + cos * delta[:, 1], turned],
        axis=1,
    )


def _run(base: str, overrides: dict, seed: int = 0, steps: int | None = None) -> dict:
    scenario = scenarios.load(base).with_overrides({**WITHOUT_SLIP, **overrides})
    return scenario_episode(scenario, seed, steps)


def test_shipped_scenarios_have_the_plain_odometer_unless_calibrated():
    for name in scenarios.names():
        scenario = scenarios.load(name)
        modelled = scenario.odometry.scale is not None  # mrclam: calibrated error models
        expected = ModelledOdometer if modelled else Odometer
        assert type(make_odometer(scenario)) is expected
        assert type(make_odometer(scenario.without_error_models())) is Odometer


SCALE = {
    "odometry.scale": {
        "stopped": [1.0, 1.0, 1.0],
        "driving": [1.08, 0.9, 1.15],
        "turning": [0.95, 1.0, 1.32],
        "stop_speed": 0.002,
        "stop_turn_rate": 0.01,
        "turn_rate": 0.1,
    }
}


def test_scale_per_motion_kind_matches_the_setting():
    steps = _run("gutmann", SCALE, steps=2500)
    truth = _true_motion(steps["info/pose"])
    reported = steps["obs/odometry"][1:]
    dt = scenarios.load("gutmann").dt
    speed = np.hypot(truth[:, 0], truth[:, 1]) / dt
    rate = np.abs(truth[:, 2]) / dt
    stopped = (speed <= 0.002) & (rate <= 0.01)
    turning = ~stopped & (rate >= 0.1)
    kinds = np.where(stopped, 0, np.where(turning, 2, 1))
    # Away from the thresholds the kind is unambiguous: the info names the same one.
    clear = (np.abs(rate - 0.1) > 1e-4) & (np.abs(speed - 0.002) > 1e-5)
    clear &= np.abs(rate - 0.01) > 1e-4
    np.testing.assert_array_equal(steps["info/odometry_motion_kind"][1:][clear], kinds[clear])
    for code, kind in enumerate(MOTION_KINDS):
        chosen = clear & (kinds == code)
        assert chosen.sum() > 50, kind  # the route stops, drives and turns
        scale = np.array(SCALE["odometry.scale"][kind])
        np.testing.assert_allclose(reported[chosen], scale * truth[chosen], rtol=0, atol=1e-7)
        # The scale read off the data (least squares per component, where it moves).
        for component in range(3):
            moved = truth[chosen, component]
            if np.abs(moved).max() > 1e-4:
                fitted = (reported[chosen, component] @ moved) / (moved @ moved)
                assert fitted == pytest.approx(scale[component], abs=1e-4), (kind, component)


def test_gauss_markov_noise_has_its_correlation_time_and_std():
    tau, std = 1.0, (0.02, 0.01, 0.05)
    model = {"odometry.correlated": {"correlation_time": tau, "std": list(std)}}
    dt = scenarios.load("thesis_synthetic").dt
    errors = []
    for seed in range(4):
        steps = _run("thesis_synthetic", model, seed=seed)
        residual = steps["obs/odometry"][1:] - _true_motion(steps["info/pose"])
        np.testing.assert_allclose(
            residual, steps["info/odometry_correlated"][1:], rtol=0, atol=1e-7
        )
        errors.append(residual / dt)  # the velocity error e_k
    for component in range(3):
        lag0 = np.mean([np.mean(e[:, component] ** 2) for e in errors])
        lag1 = np.mean([np.mean(e[1:, component] * e[:-1, component]) for e in errors])
        fitted_tau = -dt / math.log(lag1 / lag0)
        samples = sum(len(e) for e in errors)
        decay = math.exp(-dt / tau)
        # Standard errors of an AR(1) fit: the lag-1 coefficient, then the stationary std over
        # the effective number of independent samples.
        tau_error = dt / (decay * math.log(decay) ** 2) * math.sqrt((1 - decay**2) / samples)
        assert abs(fitted_tau - tau) < 5 * tau_error, component
        effective = samples * (1 - decay) / (1 + decay)
        assert math.sqrt(lag0) == pytest.approx(std[component], rel=5 / math.sqrt(2 * effective))


def test_heading_bias_is_one_constant_per_run_drawn_from_its_setting():
    mean, std = 0.05, 0.02
    model = {"odometry.heading_bias": {"per_meter_mean": mean, "per_meter_std": std}}
    constants = []
    for seed in range(12):
        steps = _run("thesis_synthetic", model, seed=seed, steps=300)
        truth = _true_motion(steps["info/pose"])
        residual = steps["obs/odometry"][1:] - truth
        np.testing.assert_allclose(residual[:, :2], 0.0, rtol=0, atol=1e-7)
        np.testing.assert_allclose(
            residual[:, 2], steps["info/odometry_heading_bias"][1:], rtol=0, atol=1e-7
        )
        distance = np.hypot(truth[:, 0], truth[:, 1])
        moving = distance > 1e-3
        per_meter = residual[moving, 2] / distance[moving]
        # one constant over the run: every moving step's heading error per metre is the same
        np.testing.assert_allclose(per_meter, per_meter[0], rtol=0, atol=1e-4)
        constants.append(per_meter[0])
    constants = np.array(constants)
    assert len(set(constants.round(6))) == len(constants)  # drawn anew per run
    assert constants.mean() == pytest.approx(mean, abs=4 * std / math.sqrt(len(constants)))
    assert constants.std(ddof=1) == pytest.approx(std, rel=0.6)


def test_heading_bias_without_spread_is_the_mean_on_every_run():
    model = {"odometry.heading_bias": {"per_meter_mean": -0.03}}
    for seed in range(2):
        steps = _run("thesis_synthetic", model, seed=seed, steps=200)
        truth = _true_motion(steps["info/pose"])
        distance = np.hypot(truth[:, 0], truth[:, 1])
        np.testing.assert_allclose(
            steps["info/odometry_heading_bias"][1:], -0.03 * distance, rtol=0, atol=1e-7
        )


@pytest.mark.parametrize("mode", ["lost", "held"])
def test_gaps_have_their_rate_length_and_mode(mode):
    rate, mean_length = 0.5, 4.0
    model = {"odometry.gaps": {"rate": rate, "mode": mode, "mean_length": mean_length}}
    dt = scenarios.load("thesis_synthetic").dt
    starts = lengths = chances = 0
    all_lengths = []
    for seed in range(3):
        steps = _run("thesis_synthetic", model, seed=seed)
        truth = _true_motion(steps["info/pose"])
        reported = steps["obs/odometry"][1:]
        # The truth of what the odometer measured is kept: without slip, the true motion.
        np.testing.assert_allclose(steps["info/odometry_ungapped"][1:], truth, atol=1e-7)
        missing = steps["info/odometry_gap"][1:].astype(bool)
        # Recorded steps report the true motion; a gap's steps zero (lost) or the last
        # recorded reading (held), which the data shows where the motion changed.
        np.testing.assert_allclose(reported[~missing], truth[~missing], rtol=0, atol=1e-7)
        last_recorded = np.maximum.accumulate(np.where(~missing, np.arange(len(missing)), 0))
        expected = 0.0 if mode == "lost" else reported[last_recorded[missing]]
        np.testing.assert_array_equal(
            reported[missing], np.broadcast_to(expected, (missing.sum(), 3))
        )
        if mode == "lost":
            moved = np.abs(truth).max(axis=1) > 1e-9
            assert np.all(moved)  # the loop never stops, so every lost step shows in the data
        edges = np.diff(np.concatenate([[0], missing.astype(int), [0]]))
        begins, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        complete = ends < len(missing)  # a gap cut off by the episode's end has no length
        all_lengths.extend((ends - begins)[complete].tolist())
        starts += len(begins)
        # Every recorded step drew whether a gap follows it.
        chances += int((~missing).sum())
        # Gaps lie between recorded steps.
        assert not missing[0] and np.all(np.diff(begins) > 1)
    lengths = np.array(all_lengths)
    start = 1 - math.exp(-rate * dt)
    assert abs(starts / chances - start) < 5 * math.sqrt(start * (1 - start) / chances)
    # A geometric length law with mean L: its standard deviation is sqrt(L (L - 1)).
    spread = math.sqrt(mean_length * (mean_length - 1) / len(lengths))
    assert abs(lengths.mean() - mean_length) < 5 * spread
    continuing = 1 - 1 / mean_length
    assert abs(np.mean(lengths == 1) - (1 - continuing)) < 5 * math.sqrt(0.25 / len(lengths))


def test_gap_lengths_follow_their_weights():
    weights = np.array([1.0, 0.0, 3.0, 1.0])
    table = {"rate": 2.0, "mode": "lost", "length_weights": weights.tolist()}
    steps = _run("thesis_synthetic", {"odometry.gaps": table}, seed=5)
    missing = steps["info/odometry_gap"][1:].astype(int)
    edges = np.diff(np.concatenate([[0], missing, [0]]))
    begins, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    lengths = (ends - begins)[ends < len(missing)]
    counts = np.bincount(lengths, minlength=5)[1:]
    expected = len(lengths) * weights / weights.sum()
    assert len(lengths) > 200 and counts[1] == 0
    # Pearson's chi-square over the three possible lengths (2 degrees of freedom): p > 1e-4.
    chosen = weights > 0
    chi_square = np.sum((counts[chosen] - expected[chosen]) ** 2 / expected[chosen])
    assert chi_square < 18.4


def test_error_models_widen_the_odometry_bounds():
    base = scenarios.load("thesis_synthetic")
    plain = make_odometer(base)
    modelled = make_odometer(
        base.with_overrides(
            {
                "odometry.scale": {"turning": [1.0, 1.0, 2.0]},
                "odometry.correlated": {"correlation_time": 2.0, "std": [0.01, 0.01, 0.02]},
            }
        )
    )
    assert modelled.limits[0] > plain.limits[0] and modelled.limits[2] > 2 * plain.limits[2]


GAP_NOISE = {"distance_noise": 0.4, "turn_noise": 0.25}


@pytest.mark.parametrize("mode", ["lost", "held"])
def test_gap_steps_report_the_documented_extra_variance(mode):
    """On a gap step, ``odometry_extra_variance`` is (distance_noise d)^2 on dx and dy and
    (turn_noise dtheta)^2 on dtheta of the last recorded reading (d its translation's length),
    computed here from the info's gap truth; zero on every other step."""
    table = {"rate": 1.0, "mode": mode, "mean_length": 3.0, **GAP_NOISE}
    steps = _run("thesis_synthetic", {"odometry.gaps": table}, seed=2, steps=1500)
    missing = steps["info/odometry_gap"].astype(bool)
    ungapped = steps["info/odometry_ungapped"]
    last_recorded = np.maximum.accumulate(np.where(~missing, np.arange(len(missing)), 0))
    held = ungapped[last_recorded]
    distance = np.hypot(held[:, 0], held[:, 1])
    expected = np.stack(
        [
            (GAP_NOISE["distance_noise"] * distance) ** 2,
            (GAP_NOISE["distance_noise"] * distance) ** 2,
            (GAP_NOISE["turn_noise"] * held[:, 2]) ** 2,
        ],
        axis=1,
    )
    expected[~missing] = 0.0
    reported = steps["obs/odometry_extra_variance"]
    assert missing.sum() > 100 and np.all(reported[missing, 0] > 0)
    np.testing.assert_allclose(reported, expected, rtol=1e-12, atol=0)


def test_only_the_gap_model_adds_the_extra_variance_to_the_observation():
    base = scenarios.load("thesis_synthetic")
    gapped = base.with_overrides({"odometry.gaps": {"rate": 1.0, "mode": "held", "mean_length": 2}})
    key = estimators.ODOMETRY_EXTRA_VARIANCE
    assert key not in make_env(base).observation_space.spaces
    assert key not in make_env(base.with_overrides(SCALE)).observation_space.spaces
    space = make_env(gapped).observation_space.spaces[key]
    assert space.shape == (3,) and space.low.min() == 0.0 and np.isfinite(space.high).all()


def _observation(steps: dict, index: int) -> dict:
    return {key[4:]: value[index] for key, value in steps.items() if key.startswith("obs/")}


TAKING_EXTRA = [
    name
    for name in estimators.names()
    if "extra_variance" in inspect.signature(estimators.registry.factory(name).predict).parameters
]


@pytest.mark.parametrize("name", TAKING_EXTRA)
def test_estimators_widen_their_pose_covariance_on_simulated_gap_steps(name):
    """Two runs of an estimator over the same simulated steps, one told the first gap step's
    extra variance and one not: the step's pose covariance (its predict alone: no
    detections) is wider by about the extra variance."""
    table = {"rate": 2.0, "mode": "held", "mean_length": 2.0, "distance_noise": 1.0}
    steps = _run("thesis_synthetic", {"odometry.gaps": table}, seed=4, steps=200)
    gap = int(np.flatnonzero(steps["info/odometry_gap"])[0])
    particles = {"n_particles": 2000} if "n_particles" in estimators.parameters(name) else {}
    told, untold = (estimators.make(name, **particles) for _ in range(2))
    for estimator in (told, untold):
        estimator.reset(seed=1)
    for index in range(gap):
        observation = _observation(steps, index)
        measurements = Measurements.from_observation(observation)
        odometry = observation["odometry"] if index else None
        for estimator in (told, untold):
            estimators.step(estimator, odometry, measurements)
    odometry = steps["obs/odometry"][gap]
    extra = steps["obs/odometry_extra_variance"][gap]
    widened = estimators.step(told, odometry, Measurements.empty(), extra).pose_cov
    plain = estimators.step(untold, odometry, Measurements.empty()).pose_cov
    added = np.trace(widened[:2, :2]) - np.trace(plain[:2, :2])
    assert extra[0] > 0 and added == pytest.approx(2 * extra[0], rel=0.3)


def _twist(command: np.ndarray, duration: float) -> np.ndarray:
    """(N, 3) the exact motion of constant commands (N, 3) (forward, sideways [m/s], turn
    [rad/s]) over ``duration`` [s], in the start frame."""
    forward, sideways, turn = command.T
    angle = turn * duration
    safe = np.where(angle == 0.0, 1.0, angle)
    along = np.where(angle == 0.0, 1.0, np.sin(safe) / safe) * duration
    across = np.where(angle == 0.0, 0.0, (1.0 - np.cos(safe)) / safe) * duration
    return np.stack(
        [along * forward - across * sideways, across * forward + along * sideways, angle], axis=1
    )


COMMAND_GAPS = {
    "rate": 1.5,
    "mode": "command",
    "mean_length": 3.0,
    "recorded_scale": 0.9,
    "covered_scale": 0.8,
    "distance_noise": 0.3,
    "turn_noise": 0.2,
}


def test_command_gaps_record_the_held_command_while_the_robot_executes_it_scaled():
    """``command`` gaps as a real log's arise: a gap step's odometry is ``recorded_scale``
    times the motion of the last recorded step's command held for the step, the robot's true
    motion (from the poses) is that command times the gap's fractions (after the body's lag
    of one substep), the fractions are normal with mean ``covered_scale`` and the noises'
    spreads, and the extra variance is the importer's, of the held command's path and turn;
    all computed here from the info's truth and the commands given."""
    scenario = scenarios.load("thesis_synthetic")
    dt, lag = scenario.dt, scenario.substep
    fractions = []
    for seed in range(2):
        steps = _run("thesis_synthetic", {"odometry.gaps": COMMAND_GAPS}, seed=seed, steps=2500)
        missing = steps["info/odometry_gap"][1:].astype(bool)
        actions = steps["action"].astype(np.float64)
        last_recorded = np.maximum.accumulate(np.where(~missing, np.arange(len(missing)), 0))
        held = actions[last_recorded[missing]]
        reported = steps["obs/odometry"][1:]
        truth = _true_motion(steps["info/pose"])
        # pymunk's solver leaves up to 2e-6 m where the command jumps (a gap's start and end)
        np.testing.assert_allclose(reported[~missing], truth[~missing], atol=1e-5)
        np.testing.assert_allclose(
            reported[missing],
            COMMAND_GAPS["recorded_scale"] * _twist(held, dt),
            rtol=1e-6,
            atol=1e-9,
        )
        fraction = steps["info/odometry_gap_fraction"][1:]
        assert np.all(fraction[~missing] == 1.0)
        executed = actions.copy()
        # the robot executes the scaled held command within the gait's limits
        limits = np.array(scenario.action_limits)
        executed[missing] = np.clip(held * fraction[missing][:, [0, 0, 1]], -limits, limits)
        previous = np.vstack([np.zeros(3), executed[:-1]])
        expected = compose(_twist(previous, lag), _twist(executed, dt - lag))
        np.testing.assert_allclose(truth, expected, atol=1e-5)
        distance = np.hypot(held[:, 0], held[:, 1]) * dt
        variance = np.zeros_like(reported)
        variance[missing] = np.stack(
            [
                (COMMAND_GAPS["distance_noise"] * distance) ** 2,
                (COMMAND_GAPS["distance_noise"] * distance) ** 2,
                (COMMAND_GAPS["turn_noise"] * held[:, 2] * dt) ** 2,
            ],
            axis=1,
        )
        np.testing.assert_allclose(steps["obs/odometry_extra_variance"][1:], variance, rtol=1e-6)
        starts = np.flatnonzero(missing & ~np.concatenate([[False], missing[:-1]]))
        fractions.append(fraction[starts])
    fractions = np.concatenate(fractions)
    count = len(fractions)
    assert count > 300
    for column, noise in enumerate((COMMAND_GAPS["distance_noise"], COMMAND_GAPS["turn_noise"])):
        assert abs(
            fractions[:, column].mean() - COMMAND_GAPS["covered_scale"]
        ) < 5 * noise / math.sqrt(count)
        assert fractions[:, column].std() == pytest.approx(noise, rel=5 / math.sqrt(2 * count))
