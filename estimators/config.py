"""Validated, typed configuration shared by the built-in estimators: the motion model and its
noise, the measurement noise, and data association. The estimators take plain keyword
parameters (named after the thesis' tables, see ``docs/estimators.md``) and build these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators import validation
from estimators.association import ASSOCIATIONS, MODE_CODES, chi_square_threshold
from estimators.errors import ParameterError
from estimators.models import (
    NOISE_READINGS,
    measurement_coefficients,
    move_forward_coefficients,
    odometry_coefficients,
)

MOTION_MODELS = ("odometry", "move_forward")


@dataclass(frozen=True)
class MotionConfig:
    """The motion model g and its noise.

    Attributes:
        model: ``"odometry"`` (compose the measured odometry) or ``"move_forward"`` (thesis
            4.3.1: a constant step ``step_length`` along the heading, odometry ignored).
        step_length: d of the move-forward model [m].
        coefficients: (6,) odometry noise coefficients (``models.odometry_variances_kernel``)
            or (3,) variances of R (5.2) for ``move_forward``.
    """

    model: str
    step_length: float
    coefficients: np.ndarray

    @classmethod
    def build(
        cls,
        *,
        motion_model: str,
        step_length: float,
        motion_noise: float,
        turn_noise: float,
        drift_noise: float,
        heading_noise: float,
        noise_reading: str,
    ) -> MotionConfig:
        model = validation.choice("motion_model", motion_model, MOTION_MODELS)
        reading = validation.choice("noise_reading", noise_reading, NOISE_READINGS)
        step = validation.non_negative("step_length", step_length)
        motion = validation.non_negative("motion_noise", motion_noise)
        turn = validation.non_negative("turn_noise", turn_noise)
        drift = validation.non_negative("drift_noise", drift_noise)
        heading = validation.non_negative("heading_noise", heading_noise)
        if model == "odometry":
            coefficients = odometry_coefficients(motion, turn, drift, reading)
        else:
            coefficients = move_forward_coefficients(motion, heading, reading)
        return cls(model, step, coefficients)


@dataclass(frozen=True)
class MeasurementConfig:
    """The measurement noise Q (5.4): ``coefficients`` (4,) of
    ``models.measurement_variances_kernel``."""

    coefficients: np.ndarray

    @classmethod
    def build(
        cls,
        *,
        range_noise: float,
        bearing_noise: float,
        min_range_noise: float,
        noise_reading: str,
    ) -> MeasurementConfig:
        reading = validation.choice("noise_reading", noise_reading, NOISE_READINGS)
        return cls(
            measurement_coefficients(
                validation.non_negative("range_noise", range_noise),
                validation.positive("bearing_noise", bearing_noise),
                validation.positive("min_range_noise", min_range_noise),
                reading,
            )
        )


@dataclass(frozen=True)
class AssociationConfig:
    """Data association (``estimators.association``).

    Attributes:
        mode: ``"known"``, ``"gated"`` or ``"unknown"``; ``code`` its kernel integer.
        gate: chi-square threshold on d^2 of the validation gate (from ``gate_probability``).
        new_threshold: d^2 beyond which ``unknown`` association starts a new landmark (from
            ``new_landmark_probability``); at least ``gate``.
        replace_after: ``gated``: consecutive gate failures after which a landmark that failed
            more often than it passed is re-initialised (0: never).
    """

    mode: str
    code: int
    gate: float
    new_threshold: float
    replace_after: int

    @classmethod
    def build(
        cls,
        *,
        association: str,
        gate_probability: float,
        new_landmark_probability: float,
        replace_after: int,
    ) -> AssociationConfig:
        mode = validation.choice("association", association, ASSOCIATIONS)
        gate = validation.probability("gate_probability", gate_probability)
        new = validation.probability("new_landmark_probability", new_landmark_probability)
        if new < gate:
            raise ParameterError(
                f"new_landmark_probability: expected at least gate_probability ({gate}), got {new}"
            )
        return cls(
            mode,
            MODE_CODES[mode],
            chi_square_threshold(gate),
            chi_square_threshold(new),
            validation.non_negative_int("replace_after", replace_after),
        )


class LandmarkLabels:
    """The map slot of each signature under ``known`` and ``gated`` association.

    Slots are assigned in order of first sight; ``ids[slot]`` is the signature of that slot.
    Under ``unknown`` association signatures are ignored and slots are the labels.
    """

    def __init__(self, mode: str) -> None:
        self.by_signature = mode != "unknown"
        self._slot_of: dict[int, int] = {}
        self.ids: list[int] = []

    def targets(self, signatures: np.ndarray) -> np.ndarray:
        """(k,) int64 slot per measurement (-1: to be associated by maximum likelihood); a
        signature seen for the first time gets the next free slot."""
        targets = np.full(signatures.shape[0], -1, dtype=np.int64)
        if not self.by_signature:
            return targets
        for j, signature in enumerate(signatures.tolist()):
            if signature < 0:
                continue
            slot = self._slot_of.get(signature)
            if slot is None:
                slot = self._slot_of[signature] = len(self.ids)
                self.ids.append(signature)
            targets[j] = slot
        return targets
