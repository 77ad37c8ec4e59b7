"""What the MRCLAM logs say, as measured against Vicon: how the logged velocity commands
become the robots' motion (:class:`CommandModel`: a lag, and the gaps in the records) and how
the camera's range depends on where in the image a landmark is (:class:`RangeBias`).

Both were fitted by ``slam-env calibrate`` on MRCLAM dataset 6, all five robots pooled, from
files imported with :data:`RAW_COMMANDS` and no range correction (``slam-env import mrclam
--raw``); docs/calibration.md has the commands and the figures. They are properties of the
robots and their cameras, not of a robot or a file: a leave-one-robot-out check moves them by
a few per cent (docs/calibration.md).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from scenarios.error_models import gap_extra_variance
from slam_env.dataset.importers.kinematics import integrate_commands
from slam_env.errors import DatasetError
from slam_env.files import read_input


def _check_numbers(values: dict[str, object], *, low: float) -> None:
    """Every value a finite number >= ``low``, or a DatasetError naming it."""
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DatasetError(f"{name}: expected a number, got {value!r}")
        if not (math.isfinite(value) and value >= low):
            bound = "" if math.isinf(low) else f" >= {low:g}"
            raise DatasetError(f"{name}: expected a finite number{bound}, got {value!r}")


@dataclass(frozen=True)
class CommandModel:
    """How the robot moves under its logged commands (v [m/s], omega [rad/s], held until the
    next record).

    Attributes:
        delay: [s] the motion follows the log by this much (the robot's response; the camera
            and Vicon agree with each other to 0.05 s, the commands lead both).
        turning_rate: [rad/s] a command turning faster than this is a turn (the robots drive
            straight or turn: |omega| below 0.05 or about 0.4 rad/s).
        driving_gain: the forward speed over the commanded one while driving.
        turning_gain: the same while turning; turn_gain: the turn rate over the commanded one
            while turning.
        gap_interval: [s] a record interval longer than this is a gap in the log (the regular
            interval is 0.01-0.03 s).
        gap_scale: the fraction of the held command's motion the robot covers across a gap
            (after the gains).
        gap_distance_noise: standard deviation of that fraction for the distance.
        gap_turn_noise: standard deviation of that fraction for the turn.
    """

    delay: float = 0.0
    turning_rate: float = 0.1
    driving_gain: float = 1.0
    turning_gain: float = 1.0
    turn_gain: float = 1.0
    gap_interval: float = 0.1
    gap_scale: float = 1.0
    gap_distance_noise: float = 0.0
    gap_turn_noise: float = 0.0

    def __post_init__(self) -> None:
        _check_numbers(asdict(self), low=0.0)
        for name in ("gap_interval", "turning_rate"):
            if not getattr(self, name) > 0:
                raise DatasetError(f"{name}: expected a number > 0, got {getattr(self, name)!r}")

    def describe(self) -> dict[str, float]:
        """The model as the dataset's ``source.commands`` records it."""
        return asdict(self)


RAW_COMMANDS = CommandModel()
"""The commands as logged: no lag, each held until the next record however late it comes (the
gaps are still found and recorded, ``gap_scale`` 1)."""

CALIBRATED_COMMANDS = CommandModel(
    delay=0.24,
    turning_rate=0.1,
    driving_gain=1.059,
    turning_gain=0.679,
    turn_gain=0.965,
    gap_interval=0.1,
    gap_scale=0.889,
    gap_distance_noise=0.366,
    gap_turn_noise=0.173,
)
"""The importer's default: round 2 of ``slam-env calibrate`` on dataset 6 (docs/calibration.md;
round 3, on files imported with it, finds every residual within its noise)."""


@dataclass(frozen=True)
class CommandMotion:
    """The commands integrated to the step times.

    Attributes:
        poses: (T, 3) the pose at each step time in the frame of the first (theta unwrapped).
        travelled: (T,) the path length integral of v [m].
        gap: (T, 3) per step, the held command's forward distance [m] and turn [rad] inside
            gaps (before ``gap_scale``), and the seconds of gap; row 0 zero.
        extra_variance: (T, 3) the gaps' extra odometry variance (dx, dy, dtheta) per step
            [m^2, m^2, rad^2]: ``scenarios.error_models.gap_extra_variance`` of the held
            distance and turn with ``gap_distance_noise`` and ``gap_turn_noise`` (the
            simulator's gap model reports its gap steps' by the same function).
    """

    poses: np.ndarray
    travelled: np.ndarray
    gap: np.ndarray
    extra_variance: np.ndarray


class CommandIntegrator:
    """The commands of one log under a :class:`CommandModel`, integrated to any times.

    Args:
        times: (N,) record times [s] from the first record; v, omega: (N,) the commands.
    """

    def __init__(
        self, times: np.ndarray, v: np.ndarray, omega: np.ndarray, model: CommandModel
    ) -> None:
        self.model = model
        intervals = np.diff(times, append=times[-1])
        self._in_gap = intervals > model.gap_interval
        self.gap_intervals = intervals[self._in_gap]
        """(G,) the durations [s] of the gaps in the records."""
        turning = np.abs(omega) > model.turning_rate
        v = v * np.where(turning, model.turning_gain, model.driving_gain)
        omega = omega * np.where(turning, model.turn_gain, 1.0)
        scale = np.where(self._in_gap, model.gap_scale, 1.0)
        # motion starts ``delay`` after the first record: hold a zero command until then
        self._times = np.concatenate(([0.0], times + model.delay))
        self._v = np.concatenate(([0.0], v * scale))
        self._omega = np.concatenate(([0.0], omega * scale))
        self._held = (np.concatenate(([0.0], v)), np.concatenate(([0.0], omega)))
        self._gap = np.concatenate(([0.0], self._in_gap.astype(np.float64)))

    def poses(self, query: np.ndarray) -> np.ndarray:
        """(Q, 3) poses at ``query`` times [s from the first record], theta unwrapped."""
        return self._integrate(self._v, self._omega, query)[0]

    def motion(self, step_times: np.ndarray) -> CommandMotion:
        """The poses at ``step_times`` (T,) and what the gaps contributed per step."""
        poses, travelled = self._integrate(self._v, self._omega, step_times)
        in_gap = self._gap.astype(bool)
        held_v, held_omega = (np.where(in_gap, held, 0.0) for held in self._held)
        gap_poses, gap_distance = self._integrate(held_v, held_omega, step_times)
        _, gap_seconds = self._integrate(self._gap, np.zeros_like(self._gap), step_times)
        gap = np.zeros((step_times.shape[0], 3))
        gap[1:, 0] = np.diff(gap_distance)
        gap[1:, 1] = np.diff(gap_poses[:, 2])
        gap[1:, 2] = np.diff(gap_seconds)
        extra = gap_extra_variance(
            gap[:, 0], gap[:, 1], self.model.gap_distance_noise, self.model.gap_turn_noise
        )
        return CommandMotion(poses, travelled, gap, extra)

    def _integrate(
        self, v: np.ndarray, omega: np.ndarray, query: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        return integrate_commands(self._times, v, omega, np.clip(query, 0.0, self._times[-1]))


@dataclass(frozen=True)
class RangeBias:
    """The camera's relative range error as a function of the bearing phi [rad] in the image:
    (r_measured - r) / r = offset + curvature phi^2 (the range comes from the landmark's
    apparent size, which the lens makes larger at the centre of the image than at its edges).

    Attributes:
        offset: the relative error straight ahead.
        curvature: its change per rad^2 of bearing.
        bearing_limit: [rad] the largest |phi| the curve was fitted at (the camera's half
            field of view); beyond it, the curve's value there.
    """

    offset: float = 0.0
    curvature: float = 0.0
    bearing_limit: float = 0.6

    def __post_init__(self) -> None:
        _check_numbers(asdict(self), low=-math.inf)
        if not self.bearing_limit > 0:
            raise DatasetError(f"bearing_limit: expected radians > 0, got {self.bearing_limit!r}")
        if not 1.0 + self.offset + self.curvature * self.bearing_limit**2 > 0 < 1.0 + self.offset:
            raise DatasetError(
                f"range bias {self.offset:+g} {self.curvature:+g} phi^2 up to |phi| = "
                f"{self.bearing_limit:g} rad: a relative error of -100% or less"
            )

    def relative_error(self, bearings: np.ndarray) -> np.ndarray:
        """(N,) the modelled (r_measured - r) / r at ``bearings`` (N,) [rad]."""
        phi = np.minimum(np.abs(np.asarray(bearings)), self.bearing_limit)
        return self.offset + self.curvature * phi**2

    def correct(self, ranges: np.ndarray, bearings: np.ndarray) -> np.ndarray:
        """(N,) ``ranges`` (N,) [m] with the modelled error taken out."""
        return np.asarray(ranges) / (1.0 + self.relative_error(bearings))

    def describe(self) -> dict[str, float]:
        return asdict(self)


NO_RANGE_BIAS = RangeBias()
CALIBRATED_RANGE_BIAS = RangeBias(offset=0.0339, curvature=-0.461, bearing_limit=0.61)
"""The importer's default: round 2 of ``slam-env calibrate`` on dataset 6 (docs/calibration.md)."""


def read_importer_model(path: str | os.PathLike[str]) -> dict[str, CommandModel | RangeBias]:
    """``{"commands": CommandModel, "range_bias": RangeBias}`` from the ``importer_model`` of a
    ``slam-env calibrate --json`` file (the keyword arguments of ``import_mrclam``).

    Raises:
        DatasetError: the file is unreadable, not JSON, or holds no valid importer model.
    """
    path = Path(path)
    try:
        document = json.loads(read_input(path, "calibration file").decode("utf-8"))
        model = document["importer_model"]
        return {
            "commands": CommandModel(**model["commands"]),
            "range_bias": RangeBias(**model["range_bias"]),
        }
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise DatasetError(
            f"{path}: expected a slam-env calibrate --json file with an importer_model "
            f"(commands and range_bias of MRCLAM datasets): {error!r}"
        ) from None
