"""The sensing error models against their settings, measured independently of the simulator's
code: each detection's true range and bearing are computed here from the true pose and the
landmark's position. The scenarios are ``thesis_synthetic`` variants, whose one camera frame a
step is taken at the step's end, so the frame's pose is ``info["pose"]`` and its pan the
observation's ``head_pan``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import scenarios
from scenarios.error_models import Outliers
from scenarios.worlds import scattered_landmarks
from slam_env.sensing_errors import OutlierDraws
from slam_env.sensors import NoiseSource
from tests.slam_env.sim_episodes import scenario_episode

#: Landmarks of the fall-off test: marks that neither collide nor occlude, so that every one
#: in view is a candidate.
MARKS = 40


def _wrap(angles: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * angles))


def _scenario(overrides: dict) -> scenarios.Scenario:
    return scenarios.load("thesis_synthetic").with_overrides(
        {"sensor.max_detections": 32, **overrides}
    )


def _detections(scenario: scenarios.Scenario, steps: dict) -> dict[str, np.ndarray]:
    """Every valid detection with its true range and bearing, computed here."""
    valid = steps["obs/valid"].astype(bool)
    positions = {pole.id: pole.position for pole in scenario.field.all_landmarks}
    truth = steps["info/true_signature"][valid]
    poses = steps["info/detection_pose"][valid]
    real = truth >= 0
    targets = np.array([positions[t] if t >= 0 else (np.nan, np.nan) for t in truth])
    delta = targets - poses[:, :2]
    return {
        "truth": truth,
        "real": real,
        "step": np.nonzero(valid)[0],
        "range": steps["obs/range"][valid],
        "bearing": steps["obs/bearing"][valid],
        "signature": steps["obs/signature"][valid],
        "pan": steps["info/detection_pan"][valid],
        "true_range": np.hypot(delta[:, 0], delta[:, 1]),
        "true_bearing": _wrap(np.arctan2(delta[:, 1], delta[:, 0]) - poses[:, 2]),
        "slots": valid,
    }


def test_range_bias_is_fixed_per_landmark_and_drawn_from_its_distribution():
    mean, std = 0.03, 0.08
    bias = {"mean": mean, "std": std, "ids": [4], "values": [-0.2]}
    scenario = _scenario(
        {
            "sensor.range_bias": bias,
            "sensor.range_std_fraction": 0.01,
            "sensor.detection_probability": 1.0,
        }
    )
    drawn = []
    for seed in range(8):
        steps = scenario_episode(scenario, seed, 2000)
        found = _detections(scenario, steps)
        per_slot = steps["info/detection_range_bias"][found["slots"]]
        for landmark in scenario.pole_ids:
            mine = found["truth"] == landmark
            if mine.sum() < 20:
                continue
            values = np.unique(per_slot[mine])
            assert len(values) == 1  # one bias per landmark and episode
            error = found["range"][mine] - found["true_range"][mine]
            spread = 0.01 * found["true_range"][mine]
            assert abs(error.mean() - values[0]) < 5 * spread.mean() / math.sqrt(mine.sum())
            if landmark == 4:
                assert values[0] == -0.2
            else:
                drawn.append(values[0])
    drawn = np.array(drawn)
    assert len(drawn) >= 30
    assert abs(drawn.mean() - mean) < 5 * std / math.sqrt(len(drawn))
    assert stats.kstest((drawn - mean) / std, "norm").pvalue > 1e-4


@pytest.mark.parametrize("distribution", ["student_t", "gaussian"])
def test_outliers_have_their_rate_and_distribution(distribution):
    rate, dof, range_scale, bearing_scale = 0.4, 3.0, 0.2, 20.0
    inlier_fraction, inlier_bearing = 0.02, 1.0
    scenario = _scenario(
        {
            "sensor.outliers": {
                "rate": rate,
                "distribution": distribution,
                "dof": dof,
                "range_std_fraction": range_scale,
                "bearing_std_deg": bearing_scale,
            },
            "sensor.range_std_fraction": inlier_fraction,
            "sensor.bearing_std_deg": inlier_bearing,
            "sensor.detection_probability": 1.0,
        }
    )
    steps = scenario_episode(scenario, 1)
    found = _detections(scenario, steps)
    flagged = steps["info/detection_outlier"][found["slots"]].astype(bool)
    count = len(flagged)
    range_z = found["range"] / found["true_range"] - 1.0
    bearing_error = _wrap(found["bearing"] - found["true_bearing"])
    # The rate, from the flags and from the data alone: no inlier errs beyond 6 of its
    # standard deviations in bearing; an outlier does with probability P(|T| > 6 b / B).
    assert abs(flagged.mean() - rate) < 5 * math.sqrt(rate * (1 - rate) / count)
    law = stats.t(dof) if distribution == "student_t" else stats.norm()
    threshold = 6 * inlier_bearing / bearing_scale
    beyond = np.abs(bearing_error) > math.radians(6 * inlier_bearing)
    assert not beyond[~flagged].any()
    estimated = beyond.mean() / (2 * law.sf(threshold))
    assert estimated == pytest.approx(rate, abs=5 * math.sqrt(rate / count) / law.sf(threshold))
    # Each component's law: inliers N(0, 1), outliers the configured one, in their scales.
    assert stats.kstest(range_z[~flagged] / inlier_fraction, "norm").pvalue > 1e-4
    assert (
        stats.kstest(bearing_error[~flagged] / math.radians(inlier_bearing), "norm").pvalue > 1e-4
    )
    outlier_bearing = bearing_error[flagged] / math.radians(bearing_scale)
    # A bearing beyond pi wraps: compare where the scaled law keeps it within (-pi, pi].
    inside = np.abs(outlier_bearing) < 0.5 * math.pi / math.radians(bearing_scale)
    truncated = law.cdf(0.5 * math.pi / math.radians(bearing_scale))
    assert inside.mean() == pytest.approx(2 * truncated - 1, abs=5 / math.sqrt(flagged.sum()))
    # The tails, where laws of other degrees of freedom differ most: beyond 3 scales.
    tail = np.mean(np.abs(outlier_bearing) > 3.0)
    expected_tail = 2 * law.sf(3.0)
    assert abs(tail - expected_tail) < 4 * math.sqrt(expected_tail / flagged.sum())
    outlier_range = range_z[flagged] / range_scale
    unclipped = outlier_range > -1.0 / range_scale  # a range below 0 is reported as 0
    assert (
        stats.kstest(
            outlier_range[unclipped],
            lambda z: (law.cdf(z) - law.cdf(-1 / range_scale)) / law.sf(-1 / range_scale),
        ).pvalue
        > 1e-4
    )


def test_clutter_has_its_rate_and_is_uniform_in_view_and_range():
    rate, min_range, identified = 0.6, 0.3, 0.7
    scenario = _scenario(
        {
            "sensor.clutter": {
                "rate": rate,
                "min_range": min_range,
                "identified_fraction": identified,
            },
            "sensor.detection_probability": 0.0,
        }
    )
    steps = scenario_episode(scenario, 2)
    found = _detections(scenario, steps)
    assert np.all(found["truth"] == -2)
    frames = len(steps["obs/valid"])  # one frame a step and one at the reset
    per_frame = steps["obs/valid"].sum(axis=1)
    assert abs(per_frame.mean() - rate) < 5 * math.sqrt(rate / frames)
    assert np.mean(per_frame == 0) == pytest.approx(
        math.exp(-rate), abs=5 * 0.5 / math.sqrt(frames)
    )
    assert per_frame.var() == pytest.approx(rate, rel=0.15)  # Poisson: variance = mean
    sensor = scenario.sensor
    offsets = _wrap(found["bearing"] - found["pan"])
    assert np.all(np.abs(offsets) <= sensor.fov / 2 + 1e-12)
    # ... and fill it: the extremes of n uniform draws lie within about (fov / n) of its edges.
    assert np.abs(offsets).max() > sensor.fov / 2 * (1 - 20 / len(offsets))
    assert found["range"].min() < min_range + 20 * (sensor.max_range - min_range) / len(offsets)
    assert stats.kstest(offsets, stats.uniform(-sensor.fov / 2, sensor.fov).cdf).pvalue > 1e-4
    ranges = stats.uniform(min_range, sensor.max_range - min_range)
    assert stats.kstest(found["range"], ranges.cdf).pvalue > 1e-4
    labelled = found["signature"] >= 0
    count = len(labelled)
    share = identified * (1 - identified) / count
    assert abs(labelled.mean() - identified) < 5 * math.sqrt(share)
    ids = np.array(scenario.pole_ids)
    assert np.isin(found["signature"][labelled], ids).all()
    counts = np.array([(found["signature"] == landmark).sum() for landmark in ids])
    assert stats.chisquare(counts).pvalue > 1e-4


@pytest.mark.parametrize(
    "falloff",
    [
        {"shape": "logistic", "midpoint": 1.2, "width": 0.2},
        {"shape": "linear", "start": 0.6, "end": 2.0},
    ],
)
def test_detection_probability_falls_with_range_as_set(falloff):
    base = scattered_landmarks(
        scenarios.load("thesis_synthetic"), MARKS, clearance=0.3, solid=False
    )
    probability = 0.9
    scenario = base.with_overrides(
        {
            "sensor.detection_falloff": falloff,
            "sensor.detection_probability": probability,
            "sensor.max_detections": 32,
        }
    )
    steps = scenario_episode(scenario, 3)
    # Candidates, computed here: each step's landmarks in the field of view and range of its
    # frame (at the step's end: the true pose and the head pan then).
    positions = np.array([pole.position for pole in scenario.field.all_landmarks])
    ids = np.array(scenario.pole_ids)
    poses, pans = steps["info/pose"], steps["obs/head_pan"][:, 0]
    delta = positions[None, :, :] - poses[:, None, :2]
    distance = np.hypot(delta[..., 0], delta[..., 1])
    bearing = _wrap(np.arctan2(delta[..., 1], delta[..., 0]) - poses[:, None, 2] - pans[:, None])
    sensor = scenario.sensor
    candidate = (np.abs(bearing) < sensor.fov / 2 - 1e-9) & (distance < sensor.max_range - 1e-9)
    truth = steps["info/true_signature"]
    detected = (truth[:, :, None] == ids[None, None, :]).any(axis=1)
    assert not (detected & ~candidate).any()
    ranges, seen = distance[candidate], detected[candidate]
    if falloff["shape"] == "logistic":
        factors = 1.0 / (1.0 + np.exp((ranges - falloff["midpoint"]) / falloff["width"]))
    else:
        span = falloff["end"] - falloff["start"]
        factors = np.clip((falloff["end"] - ranges) / span, 0.0, 1.0)
    edges = np.linspace(0.0, sensor.max_range, 19)
    bins = np.digitize(ranges, edges)
    checked = 0
    for index in np.unique(bins):
        chosen = bins == index
        if chosen.sum() < 30:
            continue
        centre = np.mean(ranges[chosen])
        expected = probability * factors[chosen].mean()
        error = 5 * math.sqrt(max(expected * (1 - expected), 0.01) / chosen.sum())
        assert abs(seen[chosen].mean() - expected) < error, centre
        checked += 1
    assert checked >= 8


@pytest.mark.parametrize("dof", [1.0, 3.0])
def test_outlier_draws_follow_the_student_t_law(dof):
    draws = OutlierDraws(Outliers(rate=1.0, dof=dof, range_std_fraction=1.0, bearing_std_deg=1.0))
    noise = NoiseSource(np.random.default_rng(11))
    values = np.array([draws.errors(noise) for _ in range(50_000)])
    for component in values.T:
        assert stats.kstest(component, stats.t(dof).cdf).pvalue > 1e-4
    # Other degrees of freedom are told apart at this size.
    assert stats.kstest(values[:, 0], stats.t(2 * dof).cdf).pvalue < 1e-4


def test_correlated_bearing_is_shared_by_a_frame_and_gauss_markov_in_time():
    """The error of each detection's bearing (computed here from the true pose) is the shared
    error of the info plus white noise of the set spread; the shared error is one value per
    frame, stationary with the set spread, and from frame to frame an AR(1) with coefficient
    exp(-dt / tau); the mean product of two detections' errors in one frame (the data alone)
    is its variance."""
    tau, std_deg, white_deg = 1.5, 2.0, 0.5
    scenario = _scenario(
        {
            "sensor.correlated_bearing": {"correlation_time": tau, "std_deg": std_deg},
            "sensor.bearing_std_deg": white_deg,
            "sensor.detection_probability": 1.0,
        }
    )
    steps = scenario_episode(scenario, 2)
    found = _detections(scenario, steps)
    shared = steps["info/detection_bearing_drift"][found["slots"]]
    error = _wrap(found["bearing"] - found["true_bearing"])
    white = (error - shared) / math.radians(white_deg)
    assert stats.kstest(white, "norm").pvalue > 1e-4
    step = found["step"]
    first = np.flatnonzero(np.diff(step, prepend=-1) > 0)
    per_step = np.full(len(steps["obs/valid"]), np.nan)
    per_step[step[first]] = shared[first]
    np.testing.assert_array_equal(shared, per_step[step])  # one value per frame
    # The data alone: products of the errors of a frame's first two detections.
    second = first[(first + 1 < len(step)) & (np.roll(step, -1)[first] == step[first])]
    product = np.mean(error[second] * error[second + 1])
    std = math.radians(std_deg)
    decay = math.exp(-scenario.dt / tau)
    frames = int(np.isfinite(per_step).sum())
    independent = frames * (1 - decay) / (1 + decay)  # effective samples of an AR(1)
    assert product == pytest.approx(std**2, rel=6 / math.sqrt(independent))
    assert np.nanstd(per_step) == pytest.approx(std, rel=5 / math.sqrt(2 * independent))
    # Consecutive frames (one a step): d_(k+1) = a d_k + sqrt(1 - a^2) std w.
    now, later = per_step[:-1], per_step[1:]
    both = np.isfinite(now) & np.isfinite(later)
    coefficient = np.sum(now[both] * later[both]) / np.sum(now[both] ** 2)
    assert coefficient == pytest.approx(decay, abs=5 * math.sqrt((1 - decay**2) / both.sum()))
    innovation = (later[both] - decay * now[both]) / (math.sqrt(1 - decay**2) * std)
    assert stats.kstest(innovation, "norm").pvalue > 1e-4
