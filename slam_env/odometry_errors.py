"""The odometry's optional error models (``[odometry.scale]``, ``[odometry.correlated]``,
``[odometry.heading_bias]``, ``[odometry.gaps]``; docs/simulator.md, "Error models") and
:func:`make_odometer`, which gives a scenario the plain :class:`~slam_env.sensors.Odometer` or
the :class:`ModelledOdometer` that applies them.

One step's reading, with every model on: the executed gait motion ``m`` (the plain odometer's),
scaled per component by its motion kind's scale, plus the slip noise of ``m``, plus the
Gauss-Markov velocity error times ``dt``, plus the run's heading bias per metre times the
distance of ``m``, clipped to the bounds; then a gap may replace it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scenarios import Scenario
from scenarios.error_models import (
    MOTION_KINDS,
    CorrelatedOdometryNoise,
    OdometryGaps,
    OdometryHeadingBias,
    OdometryScale,
    gap_extra_variance,
)
from slam_env.sensors import (
    BOUND_SIGMAS,
    NoiseSource,
    Odometer,
    gait_step_motion,
    twist_motion,
)

#: The info keys of the odometry error models' ground truth (each only where its model is on).
TRUTH_KEYS = (
    "odometry_motion_kind",
    "odometry_correlated",
    "odometry_heading_bias",
    "odometry_gap",
    "odometry_ungapped",
    "odometry_gap_fraction",
)

Motion = tuple[float, float, float]
"""(dx [m], dy [m], dtheta [rad]) in the frame of the step's start pose."""

_STOPPED, _DRIVING, _TURNING = (
    MOTION_KINDS.index(kind) for kind in ("stopped", "driving", "turning")
)
_NO_EXTRA_VARIANCE = np.zeros(3)


def make_odometer(scenario: Scenario) -> Odometer:
    """The odometer of ``scenario``: the plain :class:`~slam_env.sensors.Odometer` without
    odometry error models (the shipped scenarios), else a :class:`ModelledOdometer`."""
    odometry = scenario.odometry
    models = (odometry.scale, odometry.correlated, odometry.heading_bias, odometry.gaps)
    if all(model is None for model in models):
        return Odometer(scenario)
    return ModelledOdometer(scenario)


def _plus(motion: Motion, error: Motion) -> Motion:
    return motion[0] + error[0], motion[1] + error[1], motion[2] + error[2]


class MotionKindScale:
    """The systematic scale of a step's odometry by the kind of its executed motion
    (``scenarios.error_models.OdometryScale``): code 0 stopped, 1 driving, 2 turning
    (:data:`~scenarios.error_models.MOTION_KINDS`)."""

    def __init__(self, model: OdometryScale, dt: float) -> None:
        self._stop_distance = model.stop_speed * dt
        self._stop_turn = model.stop_turn_rate * dt
        self._turn = model.turn_rate * dt
        self._scales = [model.scale_of(kind) for kind in MOTION_KINDS]

    def kind(self, motion: Motion) -> int:
        """The code of the motion kind of the executed ``motion``."""
        dx, dy, dtheta = motion
        turned = abs(dtheta)
        if math.hypot(dx, dy) <= self._stop_distance and turned <= self._stop_turn:
            return _STOPPED
        return _TURNING if turned >= self._turn else _DRIVING

    def scaled(self, motion: Motion, kind: int) -> Motion:
        scale_x, scale_y, scale_theta = self._scales[kind]
        dx, dy, dtheta = motion
        return scale_x * dx, scale_y * dy, scale_theta * dtheta

    @property
    def largest(self) -> tuple[float, float]:
        """The largest |scale| of a translation component and of the rotation."""
        return (
            max(max(abs(sx), abs(sy)) for sx, sy, _ in self._scales),
            max(abs(st) for _, _, st in self._scales),
        )


class GaussMarkovError:
    """A first-order Gauss-Markov velocity error per component (forward, sideways, turn),
    exactly discretised at the step length ``dt``: ``e_k = a e_(k-1) + sqrt(1 - a^2) std w_k``
    with ``a = exp(-dt / tau)``, started stationary (``e_0 ~ N(0, std^2)``) at the episode's
    start; one normal per component and step."""

    def __init__(self, model: CorrelatedOdometryNoise, dt: float) -> None:
        self._dt = dt
        self._decay = math.exp(-dt / model.correlation_time)
        self._drive = [math.sqrt(1.0 - self._decay**2) * std for std in model.std]
        self._std = model.std
        self.state = [0.0, 0.0, 0.0]

    def start(self, noise: NoiseSource) -> None:
        self.state = [std * noise.normal() for std in self._std]

    def advance(self, noise: NoiseSource) -> Motion:
        """The next state's error over one step: ``e_k dt`` (dx [m], dy [m], dtheta [rad])."""
        decay = self._decay
        self.state = [
            decay * error + drive * noise.normal()
            for error, drive in zip(self.state, self._drive, strict=True)
        ]
        forward, sideways, turn = self.state
        return forward * self._dt, sideways * self._dt, turn * self._dt


class HeadingBias:
    """The run's heading error per metre driven (``scenarios.error_models.OdometryHeadingBias``):
    one normal drawn at the episode's start, clipped to ``BOUND_SIGMAS`` standard deviations."""

    def __init__(self, model: OdometryHeadingBias) -> None:
        self._mean = model.per_meter_mean
        self._std = model.per_meter_std
        self.per_meter = self._mean
        """[rad/m] the current run's constant."""

    @property
    def largest(self) -> float:
        """[rad/m] the largest |constant| a run can draw."""
        return abs(self._mean) + BOUND_SIGMAS * self._std

    def start(self, noise: NoiseSource) -> None:
        spread = BOUND_SIGMAS * self._std
        self.per_meter = self._mean + min(max(self._std * noise.normal(), -spread), spread)

    def error(self, motion: Motion) -> Motion:
        """The heading error of a step of executed ``motion``: (0, 0, b d) [m, m, rad]."""
        return 0.0, 0.0, self.per_meter * math.hypot(motion[0], motion[1])


class GapProcess:
    """Gaps in the odometry records: after each recorded step a gap follows with probability
    ``1 - exp(-rate dt)`` (one uniform); its length is drawn then (one uniform), geometric
    with the given mean or from the length weights; during the gap the reading is zero
    (``lost``), the last reading before the gap (``held``), or (``command``) the held
    command's motion over the step times ``recorded_scale`` (what the MRCLAM importer records
    across a gap) while the robot executes the held command scaled by the gap's fractions
    (two normals drawn at its start: forward and sideways speed, turn rate;
    :meth:`executed_command`). Every gap lies between two recorded steps, so the gaps seen in
    the data have exactly the drawn lengths.

    :attr:`gap_variance` (3,) is the extra odometry variance of the current gap's steps,
    ``gap_extra_variance`` of the last recorded reading's distance and turn (``command``: of
    the held command's over a step), the formula the MRCLAM importer reports a real gap's
    steps by."""

    def __init__(self, model: OdometryGaps, dt: float) -> None:
        self._dt = dt
        self._start = -math.expm1(-model.rate * dt)
        self._held = model.mode == "held"
        self.holds_command = model.mode == "command"
        self._distance_noise = model.distance_noise
        self._turn_noise = model.turn_noise
        self._recorded_scale = model.recorded_scale
        self._covered_scale = model.covered_scale
        if model.mean_length is not None:
            self._continue = 1.0 - 1.0 / model.mean_length
            self._cumulative = None
        else:
            weights = np.asarray(model.length_weights, dtype=np.float64)
            self._cumulative = (np.cumsum(weights) / weights.sum()).tolist()
            self._continue = 0.0
        self.reset()

    def reset(self) -> None:
        self._remaining = 0
        self._last: Motion = (0.0, 0.0, 0.0)
        self._command: Motion = (0.0, 0.0, 0.0)
        self.fractions = (1.0, 1.0)
        """(distance, turn) the fractions of the held command the robot executes in the
        current ``command`` gap."""
        self.gap_variance = _NO_EXTRA_VARIANCE

    @property
    def in_gap(self) -> bool:
        """Whether the coming step lies in a gap."""
        return self._remaining > 0

    def executed_command(self, command: Motion) -> Motion:
        """The command the robot executes in the coming step when it was given ``command``:
        in a ``command`` gap the held one times the gap's fractions, else ``command``."""
        if not (self.holds_command and self._remaining > 0):
            return command
        forward, sideways, turn = self._command
        distance, turned = self.fractions
        return distance * forward, distance * sideways, turned * turn

    def recorded_motion(self) -> Motion:
        """``command`` mode: the odometry of a gap step, ``recorded_scale`` times the held
        command's motion over the step (the command constant, integrated exactly)."""
        scale = self._recorded_scale
        dx, dy, dtheta = twist_motion(*self._command, self._dt)
        return scale * dx, scale * dy, scale * dtheta

    def _length(self, noise: NoiseSource) -> int:
        draw = noise.uniform()
        if self._cumulative is not None:
            for length, total in enumerate(self._cumulative, start=1):
                if draw < total:
                    return length
            return len(self._cumulative)
        if self._continue == 0.0:
            return 1
        # Inversion of the geometric law P(L > k) = continue^k.
        return 1 + int(math.log1p(-draw) / math.log(self._continue))

    def apply(self, reading: Motion, command: Motion, noise: NoiseSource) -> tuple[Motion, bool]:
        """The reading reported for a step of ``command`` whose odometry measured ``reading``
        (``command`` mode: already the gap's on a gap step), and whether the step lies in a
        gap."""
        if self._remaining > 0:
            self._remaining -= 1
            if self.holds_command:
                return reading, True
            return (self._last if self._held else (0.0, 0.0, 0.0)), True
        self._last = reading
        self._command = command
        if noise.uniform() < self._start:
            self._remaining = self._length(noise)
            if self.holds_command:
                self.fractions = (
                    self._covered_scale + self._distance_noise * noise.normal(),
                    self._covered_scale + self._turn_noise * noise.normal(),
                )
                forward, sideways, turn = command
                # the importer's held distance: the path length of the held command
                distance, turned = math.hypot(forward, sideways) * self._dt, turn * self._dt
            else:
                dx, dy, turned = reading
                distance = math.hypot(dx, dy)
            self.gap_variance = gap_extra_variance(
                distance, turned, self._distance_noise, self._turn_noise
            )
        return reading, False


class ModelledOdometer(Odometer):
    """The :class:`~slam_env.sensors.Odometer` with the odometry error models that are on;
    their ground truth goes to the info (keys only for the models that are on):
    ``odometry_motion_kind`` (int: 0 stopped, 1 driving, 2 turning), ``odometry_correlated``
    (3,) the Gauss-Markov error added this step (``e_k dt``: dx [m], dy [m], dtheta [rad]),
    ``odometry_heading_bias`` (float) the heading error [rad] the run's bias per metre added
    this step (``b d``),
    ``odometry_gap`` (bool, the step's record is missing), ``odometry_ungapped`` (3,) the
    reading the gap replaced (the reported one outside gaps; ``command`` mode: the reading of
    the executed motion with the same noise) and, in ``command`` mode,
    ``odometry_gap_fraction`` (2,) the fractions of the held command's speed and turn rate the
    robot executed (1 outside gaps). With the gap model on, the observation carries each
    step's ``odometry_extra_variance`` (:meth:`extra_variance`).

    The bounds (:attr:`limits`) grow by the largest scale, by ``BOUND_SIGMAS`` stationary
    standard deviations of the Gauss-Markov error over a step and by the largest heading bias
    over the longest step; :attr:`extra_variance_limit` is the gap variance of a last reading
    at the bounds."""

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        odometry, dt = scenario.odometry, scenario.dt
        self._scale = None if odometry.scale is None else MotionKindScale(odometry.scale, dt)
        self._correlated = (
            None if odometry.correlated is None else GaussMarkovError(odometry.correlated, dt)
        )
        self._heading_bias = (
            None if odometry.heading_bias is None else HeadingBias(odometry.heading_bias)
        )
        self._gaps = None if odometry.gaps is None else GapProcess(odometry.gaps, dt)
        self._action_limits = tuple(scenario.action_limits)
        limit_xy, _, limit_theta = self.limits
        if self._scale is not None:
            translation_scale, rotation_scale = self._scale.largest
            limit_xy *= max(translation_scale, 1.0)
            limit_theta *= max(rotation_scale, 1.0)
        if self._correlated is not None:
            std_forward, std_sideways, std_turn = odometry.correlated.std
            limit_xy += BOUND_SIGMAS * max(std_forward, std_sideways) * dt
            limit_theta += BOUND_SIGMAS * std_turn * dt
        if self._heading_bias is not None:
            limit_theta += self._heading_bias.largest * math.hypot(limit_xy, limit_xy)
        self.limits = (limit_xy, limit_xy, min(limit_theta, math.pi))
        if odometry.gaps is not None:
            # the last reading lies within the bounds, and so does the variance it gives
            self.extra_variance_limit = gap_extra_variance(
                math.hypot(limit_xy, limit_xy),
                self.limits[2],
                odometry.gaps.distance_noise,
                odometry.gaps.turn_noise,
            )
        self._info: dict[str, Any] = {}
        self._extra_variance = _NO_EXTRA_VARIANCE

    def start_episode(self, noise: NoiseSource) -> None:
        """Start the Gauss-Markov process (stationary), draw the run's heading bias and leave
        any gap."""
        if self._correlated is not None:
            self._correlated.start(noise)
        if self._heading_bias is not None:
            self._heading_bias.start(noise)
        if self._gaps is not None:
            self._gaps.reset()
        self._info = {}
        self._extra_variance = _NO_EXTRA_VARIANCE

    def measure(
        self,
        previous: tuple[float, float, float],
        command: tuple[float, float, float],
        noise: NoiseSource,
    ) -> np.ndarray:
        """(3,) the reading of a step of ``command`` after ``previous``, the models applied
        (module docstring)."""
        executed = gait_step_motion(previous, command, self._dt, self._lag)
        info: dict[str, Any] = {}
        gaps = self._gaps
        # a command gap's odometry is the held command's motion, not the executed one
        recorded = (
            gaps.recorded_motion()
            if gaps is not None and gaps.holds_command and gaps.in_gap
            else None
        )
        nominal = executed if recorded is None else recorded
        reported, ungapped = nominal, executed
        if self._scale is not None:
            kind = self._scale.kind(executed)
            reported = self._scale.scaled(nominal, kind)
            ungapped = self._scale.scaled(executed, kind)
            info["odometry_motion_kind"] = kind
        slip = self.slip(executed, (0.0, 0.0, 0.0), noise)
        reported, ungapped = _plus(reported, slip), _plus(ungapped, slip)
        if self._correlated is not None:
            error = self._correlated.advance(noise)
            reported, ungapped = _plus(reported, error), _plus(ungapped, error)
            info["odometry_correlated"] = np.array(error)
        if self._heading_bias is not None:
            drift = self._heading_bias.error(executed)
            reported, ungapped = _plus(reported, drift), _plus(ungapped, drift)
            info["odometry_heading_bias"] = drift[2]
        reading = self.clip(reported)
        if gaps is not None:
            info["odometry_ungapped"] = np.array(
                reading if recorded is None else self.clip(ungapped)
            )
            reading, in_gap = gaps.apply(reading, command, noise)
            info["odometry_gap"] = in_gap
            if gaps.holds_command:
                info["odometry_gap_fraction"] = np.array(gaps.fractions if in_gap else (1.0, 1.0))
            self._extra_variance = gaps.gap_variance if in_gap else _NO_EXTRA_VARIANCE
        self._info = info
        return np.array(reading)

    def executed_command(self, command: tuple[float, float, float]) -> tuple[float, float, float]:
        """The command the robot executes in the coming step when given ``command``: in a gap
        of the ``command`` mode the held command times the gap's fractions (clipped to the
        gait's limits), else ``command``."""
        if self._gaps is None:
            return command
        executed = self._gaps.executed_command(command)
        if executed is command:
            return command
        return tuple(
            min(max(value, -limit), limit)
            for value, limit in zip(executed, self._action_limits, strict=True)
        )

    def extra_variance(self) -> np.ndarray | None:
        """(3,) the last step's extra odometry variance (dx, dy, dtheta) [m^2, m^2, rad^2]: the
        gap's on a gap step, zero on the others; None without the gap model."""
        return None if self._gaps is None else self._extra_variance.copy()

    def extra_info(self) -> dict[str, Any]:
        """The models' ground truth of the last step (the class docstring); at the reset,
        the keys with the values of a step without motion, so that every pair has them."""
        if self._info:
            return self._info
        info: dict[str, Any] = {}
        if self._scale is not None:
            info["odometry_motion_kind"] = _STOPPED
        if self._correlated is not None:
            info["odometry_correlated"] = np.zeros(3)
        if self._heading_bias is not None:
            info["odometry_heading_bias"] = 0.0
        if self._gaps is not None:
            info["odometry_ungapped"] = np.zeros(3)
            info["odometry_gap"] = False
            if self._gaps.holds_command:
                info["odometry_gap_fraction"] = np.ones(2)
        return info
