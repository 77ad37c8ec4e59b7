"""``slam_env.active.compare`` on short episodes: errors from ``slam_env.evaluation``, pairing
with the sweep, recordings, Minari export (skipped without the extra)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slam_env.active import compare as active_compare
from slam_env.active.compare import EpisodeResult, compare, run_episode
from slam_env.errors import ExperimentError
from slam_env.evaluation import GroundTruth, HistoryRecorder, evaluate


def test_an_episodes_errors_are_the_evaluation_of_its_history():
    result, recording = run_episode("thesis_synthetic", "greedy", 3, max_steps=60, record=True)
    assert result.steps == 60 and len(recording.actions) == 60
    assert len(recording.observations) == 61
    # the same episode again, recorded by hand from the env's infos
    import gymnasium as gym

    import slam_env
    from slam_env.active import controllers

    env = gym.make(
        slam_env.ACTIVE_ENV_ID,
        scenario="thesis_synthetic",
        overrides={"max_episode_steps": 60},
        control="head",
        observation="raw",
    )
    controller = controllers.make("greedy")
    observation, info = env.reset(seed=3)
    controller.reset(env.unwrapped, 3)
    recorder, poses, errors = HistoryRecorder(), [info["pose"]], [info["position_error"]]
    recorder.append(env.unwrapped.estimate)
    variances = [np.trace(env.unwrapped.estimate.pose_cov[:2, :2])]
    for action in recording.actions:
        np.testing.assert_array_equal(controller(observation, info), action)
        observation, _, _, _, info = env.step(action)
        recorder.append(env.unwrapped.estimate)
        poses.append(info["pose"])
        errors.append(info["position_error"])
        variances.append(np.trace(env.unwrapped.estimate.pose_cov[:2, :2]))
    geometry = env.unwrapped.world.geometry
    evaluation = evaluate(
        recorder.finish(), GroundTruth(np.array(poses), geometry.pole_ids, geometry.pole_positions)
    )
    np.testing.assert_allclose(evaluation.position_error, errors, rtol=1e-12)
    assert result.robot_error_mean == pytest.approx(evaluation.robot_error)
    assert result.landmark_error_final == pytest.approx(evaluation.summary()["landmark_error_mean"])
    # the estimator's own figures: sqrt(tr P_xy) per step, sqrt(tr Sigma_i) per final landmark
    assert result.position_sd_mean == pytest.approx(np.mean(np.sqrt(variances)))
    covs = env.unwrapped.estimate.landmark_covs
    assert covs.shape[0] > 0
    expected = np.mean([math.sqrt(cov[0, 0] + cov[1, 1]) for cov in covs])
    assert result.landmark_sd_final == pytest.approx(expected)


def test_rows_pair_each_controller_with_the_sweep_seed_by_seed():
    comparison = compare("thesis_synthetic", ["fixed", "sweep"], range(2), max_steps=40)
    assert comparison.baseline == "sweep"
    fixed, sweep = comparison.rows
    ratios = [
        f.robot_error_mean / s.robot_error_mean
        for f, s in zip(fixed.episodes, sweep.episodes, strict=True)
    ]
    assert fixed.robot_error_ratio == pytest.approx(np.mean(ratios))
    assert fixed.seeds_better == sum(r < 1 for r in ratios)
    assert sweep.robot_error_ratio == 1.0 and sweep.seeds_better == 0
    document = comparison.as_dict()
    assert [row["controller"] for row in document["results"]] == ["fixed", "sweep"]
    assert document["results"][0]["robot_error_mean"] == pytest.approx(
        np.mean([e.robot_error_mean for e in fixed.episodes])
    )
    assert "fixed" in comparison.table() and "sweep" in comparison.table()


def test_bad_comparisons_raise_before_any_episode():
    with pytest.raises(ExperimentError, match="twice"):
        compare("thesis_synthetic", ["sweep", "sweep"], range(1))
    with pytest.raises(ExperimentError, match="at least one"):
        compare("thesis_synthetic", [], range(1))


def test_the_mean_ratio_skips_seeds_without_a_figure():
    values = np.array([1.0, np.nan, 3.0])
    baseline = np.array([2.0, 1.0, 3.0])
    assert active_compare._mean_ratio(values, baseline) == pytest.approx(0.75)
    assert math.isnan(active_compare._mean_ratio(np.array([np.nan]), np.array([1.0])))
    assert EpisodeResult("x", 0, 1, *[0.0] * 9).as_dict()["controller"] == "x"


def test_episodes_export_to_minari(tmp_path, monkeypatch):
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    from slam_env.active import minari_export

    comparison = compare("thesis_synthetic", ["random"], range(2), max_steps=30, record=True)
    dataset_id = minari_export.dataset_id("aibo", "thesis_synthetic", "random")
    assert dataset_id == "aibo/thesis_synthetic-random-v0"
    dataset = minari_export.export(
        comparison.recordings["random"], dataset_id, algorithm_name="random"
    )
    assert dataset.total_episodes == 2 and dataset.total_steps == 60
    episode = next(dataset.iterate_episodes())
    recording = comparison.recordings["random"][0]
    np.testing.assert_array_equal(episode.actions, np.stack(recording.actions))
    np.testing.assert_allclose(episode.rewards, recording.rewards)
    assert episode.observations["valid"].shape[0] == 31
