"""Finished work, logged as whole columns (``rr.send_columns``): a dataset
(:func:`log_dataset`), an estimator's run over it with the evaluation it was scored with
(:func:`log_history`, :func:`log_runs`), and what a comparison kept (:func:`log_comparison`).

These functions log what they are given and never evaluate: the errors drawn are the
caller's :class:`~slam_env.evaluation.Evaluation`, the one the printed numbers came from, and
its transform puts the estimates onto the field, so that drawing and error plots agree.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Protocol

import numpy as np

from slam_env.dataset import Dataset
from slam_env.errors import VizError
from slam_env.evaluation import Evaluation, History
from slam_env.se2 import integrate_odometry, inverse_of_pose
from slam_env.viz import entities, geometry
from slam_env.viz.blueprint import error_ranges, send_default_blueprint
from slam_env.viz.columns import Recording, TimeIndex
from slam_env.viz.entities import entity_name
from slam_env.viz.layout import FieldLayout, dataset_layout


class ComparedRuns(Protocol):
    """What :func:`log_comparison` needs of a comparison (such as
    ``slam_env.experiments.montecarlo.Comparison`` made with ``histories=True``)."""

    @property
    def dataset(self) -> Dataset | None:
        """The data the kept histories ran on (the first seed's)."""

    @property
    def histories(self) -> Mapping[str, History]:
        """Per configuration label, one kept run."""

    @property
    def evaluations(self) -> Mapping[str, Evaluation]:
        """Per configuration label, the evaluation of that run."""


@dataclasses.dataclass(frozen=True)
class _Episode:
    """The first T pairs of a dataset, as arrays (the part a run covered)."""

    observations: Mapping[str, np.ndarray]
    infos: Mapping[str, np.ndarray]
    layout: FieldLayout
    index: TimeIndex
    detections_at_step_end: bool

    @classmethod
    def of(cls, dataset: Dataset, steps: int | None = None) -> _Episode:
        steps = len(dataset) if steps is None else steps
        if not 0 < steps <= len(dataset):
            raise VizError(
                f"steps: expected 1 to {len(dataset)} (the dataset's length), got {steps}"
            )
        infos = {key: np.asarray(value)[:steps] for key, value in dataset.infos.items()}
        return cls(
            observations={key: np.asarray(v)[:steps] for key, v in dataset.observations.items()},
            infos=infos,
            layout=dataset_layout(dataset),
            index=TimeIndex.of(np.arange(steps), infos["time"]),
            detections_at_step_end=dataset.detections_at_step_end,
        )

    def measured_signatures(self) -> list[np.ndarray]:
        """Per step, the signatures of the valid slots in slot order: the order of
        ``Measurements.from_observation`` and so of an estimator's diagnostics."""
        valid = np.asarray(self.observations["valid"]).astype(bool)
        signatures = np.asarray(self.observations["signature"])
        return [row[mask] for row, mask in zip(signatures, valid, strict=True)]


def log_dataset(
    dataset: Dataset,
    *,
    steps: int | None = None,
    recording: Recording = None,
    send_blueprint: bool = False,
) -> None:
    """Log a whole dataset: the static field, the true pose, head and camera cone, the
    observation rays, the dead-reckoning path and the marked points reached.

    Args:
        dataset: the data.
        steps: log only its first ``steps`` pairs (default: all).
        recording: where to log; None is Rerun's current recording.
        send_blueprint: also send the default blueprint
            (:func:`~slam_env.viz.blueprint.send_default_blueprint`).
    """
    episode = _Episode.of(dataset, steps)
    if send_blueprint:
        send_default_blueprint(dataset, recording=recording)
    _log_episode(recording, episode)


def log_history(
    name: str,
    dataset: Dataset,
    history: History,
    *,
    evaluation: Evaluation,
    recording: Recording = None,
) -> None:
    """Log one estimator's run over ``dataset``: pose, covariance ellipse, trail, particles,
    landmarks with ellipses (field frame), errors and NEES (time series), events.

    Args:
        name: the estimator's name or label (``field/estimators/<name>``, ...; see
            :func:`~slam_env.viz.entities.entity_name`).
        dataset: the data it ran on; a history of T rows covers its first T pairs.
        history: the run (map frame).
        evaluation: the run's evaluation against the dataset's truth, as the caller scored it
            (``slam_env.evaluation.evaluate``); its series are drawn and its transform puts the
            estimates onto the field.
        recording: where to log; None is Rerun's current recording.
    """
    episode = _history_episode(name, dataset, history)
    _log_nees_band(recording, episode.index)
    _log_history(recording, entity_name(name), episode, history, evaluation)


def log_runs(
    dataset: Dataset,
    histories: Mapping[str, History],
    *,
    evaluations: Mapping[str, Evaluation],
    recording: Recording = None,
    send_blueprint: bool = False,
) -> None:
    """Several estimators' runs over the same data: the dataset (as far as the runs went) and
    every history, named by its key, drawn with the evaluation of the same key (see
    :func:`log_history`); with ``send_blueprint``, the default blueprint for them."""
    if not histories:
        raise VizError("histories: expected at least one run to log")
    lengths = {len(history) for history in histories.values()}
    if len(lengths) != 1:
        raise VizError(f"histories: expected runs of one length, got lengths {sorted(lengths)}")
    missing = [name for name in histories if name not in evaluations]
    if missing:
        raise VizError(f"evaluations: expected one per history, missing {missing}")
    episodes = {name: _history_episode(name, dataset, h) for name, h in histories.items()}
    if send_blueprint:
        send_default_blueprint(
            dataset,
            list(histories),
            y_ranges=error_ranges(
                {
                    "position": [e.position_error for e in evaluations.values()],
                    "heading": [e.heading_error for e in evaluations.values()],
                    "landmarks": [e.landmark_error_per_step for e in evaluations.values()],
                }
            ),
            recording=recording,
        )
    first = next(iter(episodes.values()))
    _log_episode(recording, first)
    _log_nees_band(recording, first.index)
    for name, history in histories.items():
        _log_history(recording, entity_name(name), episodes[name], history, evaluations[name])


def log_comparison(comparison: ComparedRuns, *, recording: Recording = None) -> None:
    """Log what ``slam_env.experiments.montecarlo.monte_carlo(..., histories=True)`` kept: the
    first seed's dataset and every configuration's history, drawn with the evaluation its run
    was scored with, with the default blueprint for them."""
    if comparison.dataset is None or not comparison.histories:
        raise VizError("comparison: expected one made with histories=True (nothing to log)")
    log_runs(
        comparison.dataset,
        comparison.histories,
        evaluations=comparison.evaluations,
        recording=recording,
        send_blueprint=True,
    )


def _history_episode(name: str, dataset: Dataset, history: History) -> _Episode:
    if not 0 < len(history) <= len(dataset):
        raise VizError(
            f"history of {name!r}: expected 1 to {len(dataset)} steps (the dataset's length), "
            f"got {len(history)}"
        )
    return _Episode.of(dataset, len(history))


def _log_episode(recording: Recording, episode: _Episode) -> None:
    layout, index = episode.layout, episode.index
    observations, infos = episode.observations, episode.infos
    entities.log_field(layout, recording=recording)
    entities.log_truth_styles(recording)
    entities.log_ray_style(recording)
    entities.log_dead_reckoning_styles(recording)
    poses = np.asarray(infos["pose"], dtype=np.float64)
    head_pan = observations["head_pan"][:, 0]
    entities.send_truth(recording, index, layout, poses, geometry.previous(poses), head_pan)
    entities.send_rays(
        recording, index, observations, infos, at_step_end=episode.detections_at_step_end
    )
    reckoned = integrate_odometry(_start_pose(poses), observations["odometry"])
    entities.send_dead_reckoning(recording, index, reckoned, geometry.previous(reckoned))
    entities.send_markers(recording, index, infos["marker"], layout)


def _log_nees_band(recording: Recording, index: TimeIndex) -> None:
    entities.log_nees_band_styles(recording)
    entities.send_nees_band(recording, index, np.array([0, len(index) - 1]))


def _log_history(
    recording: Recording,
    name: str,
    episode: _Episode,
    history: History,
    evaluation: Evaluation,
) -> None:
    if len(evaluation.position_error) != len(history):
        raise VizError(
            f"evaluation of {name!r}: expected one of {len(history)} steps (the history's "
            f"length), got {len(evaluation.position_error)}"
        )
    index = episode.index
    estimates = geometry.to_field(inverse_of_pose(evaluation.transform), history)
    entities.send_estimates(recording, index, name, estimates, geometry.previous(estimates.poses))
    entities.log_estimator_styles(recording, name)
    entities.send_errors(
        recording,
        index,
        name,
        evaluation.position_error,
        evaluation.heading_error,
        evaluation.landmark_error_per_step,
        evaluation.nees,
    )
    entities.send_estimator_events(
        recording, index, name, history.diagnostics, episode.measured_signatures()
    )


def _start_pose(poses: np.ndarray) -> np.ndarray:
    """Where dead reckoning starts: the true first pose, or the field origin if unknown."""
    first = np.asarray(poses[0], dtype=np.float64)
    return first if np.isfinite(first).all() else np.zeros(3)
