"""The schema tables of the simulator's optional error models, the error phenomena real robots
show beyond white noise: ``[odometry.scale]``, ``[odometry.correlated]``,
``[odometry.heading_bias]``, ``[odometry.gaps]``,
``[sensor.range_bias]``, ``[sensor.outliers]``, ``[sensor.clutter]`` and
``[sensor.detection_falloff]``. A table left out turns its model off (the shipped scenarios
have none); each key is a plain number or a short array, so that a calibration from a real
log can write it. ``docs/simulator.md`` describes every model, ``docs/scenarios.md`` every key.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from scenarios.kinds import (
    Array,
    Context,
    Integer,
    OptionalValue,
    Real,
    Text,
    join,
    option,
)

#: The motion kinds of a step, in the order of their codes (``info["odometry_motion_kind"]``).
MOTION_KINDS = ("stopped", "driving", "turning")
#: What the odometry reports during a gap: nothing (zero motion), its last reading again, or
#: (``command``) the held command's motion, the robot executing that command meanwhile.
GAP_MODES = ("lost", "held", "command")
OUTLIER_DISTRIBUTIONS = ("student_t", "gaussian")
FALLOFF_SHAPES = ("logistic", "linear")
#: The largest mean number of false detections per frame (each is a Python-level detection, and
#: the Poisson draw inverts exp(-rate), which must not underflow).
MAX_CLUTTER_RATE = 100.0

#: The error models' tables, as ``Scenario.without_error_models`` names them.
ERROR_MODEL_TABLES = (
    "odometry.scale",
    "odometry.correlated",
    "odometry.heading_bias",
    "odometry.gaps",
    "sensor.range_bias",
    "sensor.correlated_bearing",
    "sensor.outliers",
    "sensor.clutter",
    "sensor.detection_falloff",
)

_POSITIVE = Real(0.0, low_open=True)
_NON_NEGATIVE = Real(0.0)
_PROBABILITY = Real(0.0, 1.0)
_SCALES = Array(Real(), length=3)
_UNIT_SCALE = (1.0, 1.0, 1.0)

_frozen = dataclasses.dataclass(frozen=True, kw_only=True)


@_frozen
class OdometryScale:
    """Systematic scale errors per motion kind: the odometry reports ``scale * executed`` per
    component (dx, dy, dtheta) with the scale of the step's kind. A step's kind comes from its
    executed gait motion: ``stopped`` when its speed is at most ``stop_speed`` and its turn
    rate at most ``stop_turn_rate``, else ``turning`` when its turn rate is at least
    ``turn_rate``, else ``driving``."""

    stopped: tuple[float, float, float] = option(
        _SCALES, _UNIT_SCALE, doc="(dx, dy, dtheta) scale of a stopped step (its creep)"
    )
    driving: tuple[float, float, float] = option(
        _SCALES, _UNIT_SCALE, doc="(dx, dy, dtheta) scale of a driving step"
    )
    turning: tuple[float, float, float] = option(
        _SCALES, _UNIT_SCALE, doc="(dx, dy, dtheta) scale of a turning step"
    )
    stop_speed: float = option(
        _NON_NEGATIVE, 0.001, doc="speed at or below which a step may be stopped [m/s]"
    )
    stop_turn_rate: float = option(
        _NON_NEGATIVE, 0.001, doc="turn rate at or below which a step may be stopped [rad/s]"
    )
    turn_rate: float = option(
        _POSITIVE, 0.05, doc="turn rate at or above which a moving step is turning [rad/s]"
    )

    def scale_of(self, kind: str) -> tuple[float, float, float]:
        """The (dx, dy, dtheta) scale of motion kind ``kind`` (one of :data:`MOTION_KINDS`)."""
        return getattr(self, kind)


@_frozen
class CorrelatedOdometryNoise:
    """Time-correlated odometry noise: a first-order Gauss-Markov velocity error per component
    (forward, sideways, turn), stationary with standard deviation ``std`` and correlation time
    ``correlation_time``, exactly discretised at the step length: ``e_k = a e_(k-1) +
    sqrt(1 - a^2) std w_k``, ``a = exp(-dt / correlation_time)``, ``w_k ~ N(0, 1)``; the
    odometry reports ``executed + e_k dt``."""

    correlation_time: float = option(_POSITIVE, doc="correlation time tau of the process [s]")
    std: tuple[float, float, float] = option(
        Array(_NON_NEGATIVE, length=3),
        doc="stationary standard deviation of the velocity error (forward [m/s], sideways "
        "[m/s], turn [rad/s])",
    )


@_frozen
class OdometryHeadingBias:
    """A heading error per metre driven, constant over a run: a differential drive whose wheels
    differ curves at a constant rate per metre against its odometry (on MRCLAM 6 the odometry
    turns 0.02-0.06 rad per metre more than the robot, docs/transfer.md). Drawn once per
    episode, ``b ~ N(per_meter_mean, per_meter_std^2)`` clipped to the odometer's bounds
    (``slam_env.sensors.BOUND_SIGMAS`` standard deviations); the odometry reports ``dtheta +
    b d``, ``d`` [m] the step's executed translation."""

    per_meter_mean: float = option(
        Real(), 0.0, doc="mean over runs of the heading error per metre driven [rad/m]"
    )
    per_meter_std: float = option(
        _NON_NEGATIVE, 0.0, doc="standard deviation over runs of that constant [rad/m]"
    )


@_frozen
class OdometryGaps:
    """Gaps in the odometry records: gaps start as a Poisson process of ``rate`` per second
    of recorded steps (a recorded step is followed by one with probability ``1 - exp(-rate
    dt)``) and last a whole number of steps, geometric with mean ``mean_length`` or drawn from
    ``length_weights`` (weights of the lengths 1, 2, ...). During a gap the odometry reports
    zero motion (``lost``), its last reading before the gap (``held``), or, as a real log's gap
    arises (``command``; the MRCLAM importer's gap model), the motion of the last recorded
    step's command held across the gap times ``recorded_scale`` while the robot executes that
    held command with its forward and sideways speed times a fraction drawn once per gap,
    normal with mean ``covered_scale`` and standard deviation ``distance_noise``, and its turn
    rate times one of standard deviation ``turn_noise``. Each gap step reports its extra
    odometry uncertainty, :func:`gap_extra_variance` with ``distance_noise`` and
    ``turn_noise`` of the last recorded reading's distance and turn (``lost``, ``held``) or of
    the held command's distance and turn over the step (``command``, as the importer reports
    a real gap's steps); the default noises 1: nothing is known of the motion across a gap but
    the size of what is held."""

    rate: float = option(_NON_NEGATIVE, doc="gaps starting per second of recorded steps [1/s]")
    mode: str = option(
        Text(GAP_MODES),
        doc='"lost" (zero motion), "held" (last reading) or "command" (held command)',
    )
    mean_length: float | None = option(
        OptionalValue(Real(1.0)), None, doc="mean of a geometric gap length [steps]"
    )
    length_weights: tuple[float, ...] | None = option(
        OptionalValue(Array(_NON_NEGATIVE, min_items=1)),
        None,
        doc="weights of the gap lengths 1, 2, ... steps (normalised)",
    )
    distance_noise: float = option(
        _NON_NEGATIVE,
        1.0,
        doc="standard deviation of the motion across a gap step, as a fraction of the last "
        "recorded reading's distance (\"command\": of the held command's, the spread of the "
        "fraction the robot covers; reported as odometry_extra_variance)",
    )
    turn_noise: float = option(
        _NON_NEGATIVE,
        1.0,
        doc="the same for the turn, as a fraction of the last recorded reading's turn",
    )
    recorded_scale: float = option(
        _NON_NEGATIVE,
        1.0,
        doc='"command" mode: the fraction of the held command\'s motion the odometry reports '
        "(the importer's gap_scale)",
    )
    covered_scale: float = option(
        _NON_NEGATIVE,
        1.0,
        doc='"command" mode: the mean fraction of the held command the robot executes',
    )

    def check(self, key: str, context: Context) -> None:
        if (self.mean_length is None) == (self.length_weights is None):
            raise context.invalid(
                key, f"expected exactly one of {key}.mean_length and {key}.length_weights"
            )
        if self.length_weights is not None and not sum(self.length_weights) > 0.0:
            raise context.fail(
                join(key, "length_weights"), "weights with a positive sum", self.length_weights
            )


def gap_extra_variance(
    distance: np.ndarray | float,
    turn: np.ndarray | float,
    distance_noise: float,
    turn_noise: float,
) -> np.ndarray:
    """(..., 3) the extra odometry variance (dx, dy, dtheta) [m^2, m^2, rad^2] of steps across a
    gap in the odometry records, the ``odometry_extra_variance`` of their observations:
    ``(distance_noise * distance)^2`` on dx and on dy (the estimators' translation noise is
    isotropic) and ``(turn_noise * turn)^2`` on dtheta.

    Args:
        distance: (...) [m] the motion the odometry holds across the gap in each step (the
            held command's distance in a real log and in the simulator's ``command`` gaps,
            the last recorded reading's in its ``held`` and ``lost`` ones); turn: (...)
            [rad] its turn.
        distance_noise, turn_noise: the standard deviation of the true motion across the gap
            as a fraction of the held distance and turn.
    """
    translation = (distance_noise * np.asarray(distance, dtype=np.float64)) ** 2
    rotation = (turn_noise * np.asarray(turn, dtype=np.float64)) ** 2
    return np.stack((translation, translation, rotation), axis=-1)


@_frozen
class RangeBias:
    """A fixed range bias per landmark, added to every range measured of it: drawn once per
    episode from N(mean, std^2), except for the landmarks ``ids``, whose biases are
    ``values``."""

    mean: float = option(Real(), 0.0, doc="mean of the drawn biases [m]")
    std: float = option(_NON_NEGATIVE, 0.0, doc="standard deviation of the drawn biases [m]")
    ids: tuple[int, ...] = option(
        Array(Integer(0)), (), doc="landmarks whose bias is given rather than drawn"
    )
    values: tuple[float, ...] = option(Array(Real()), (), doc="their biases [m], as ids")

    def check(self, key: str, context: Context) -> None:
        if len(self.values) != len(self.ids):
            raise context.fail(
                join(key, "values"), f"{len(self.ids)} biases, one per id", list(self.values)
            )
        for index, landmark in enumerate(self.ids):
            if landmark in self.ids[:index]:
                raise context.fail(join(join(key, "ids"), index), "an id given once", landmark)


@_frozen
class CorrelatedBearing:
    """A bearing error shared by every landmark detection of a camera frame and correlated in
    time (the real cameras' heading against the truth wanders: on MRCLAM two landmarks seen in
    one frame have bearing errors correlated by 0.7-0.9): a first-order Gauss-Markov process,
    stationary with standard deviation ``std_deg`` and correlation time ``correlation_time``,
    advanced at each frame by the time since the last (exactly discretised: ``e = a e' +
    sqrt(1 - a^2) std w``, ``a = exp(-elapsed / correlation_time)``, one normal per frame,
    started stationary) and added to each landmark detection's bearing of the frame."""

    correlation_time: float = option(_POSITIVE, doc="correlation time tau of the process [s]")
    std_deg: float = option(
        _NON_NEGATIVE, doc="stationary standard deviation of the shared bearing error [deg]"
    )

    @property
    def std(self) -> float:
        return math.radians(self.std_deg)


@_frozen
class Outliers:
    """Heavy-tailed outliers: with probability ``rate`` a detection's range and bearing errors
    come from the outlier distribution instead of the sensor's Gaussian noise: Student-t with
    ``dof`` degrees of freedom (``student_t``) or Gaussian (``gaussian``, a wide mixture
    component), scaled by ``range_std_fraction`` times the true range and by
    ``bearing_std_deg``."""

    rate: float = option(_PROBABILITY, doc="probability that a detection is an outlier")
    distribution: str = option(
        Text(OUTLIER_DISTRIBUTIONS), "student_t", doc='"student_t" or "gaussian"'
    )
    dof: float = option(_POSITIVE, 3.0, doc="degrees of freedom nu of the Student-t")
    range_std_fraction: float = option(
        _NON_NEGATIVE, doc="scale of the outlier range error as a fraction of the true range"
    )
    bearing_std_deg: float = option(_NON_NEGATIVE, doc="scale of the outlier bearing error [deg]")

    @property
    def bearing_std(self) -> float:
        return math.radians(self.bearing_std_deg)


@_frozen
class Clutter:
    """False detections: per camera frame a Poisson number with mean ``rate``, each at a
    bearing uniform in the field of view and a range uniform in [``min_range``,
    ``sensor.max_range``]; with probability ``identified_fraction`` it reports a landmark id
    drawn uniformly from the field's, else -1; its ``true_signature`` is -2."""

    rate: float = option(Real(0.0, MAX_CLUTTER_RATE), doc="mean false detections per camera frame")
    min_range: float = option(_NON_NEGATIVE, 0.0, doc="shortest range of a false detection [m]")
    identified_fraction: float = option(
        _PROBABILITY, 1.0, doc="probability that a false detection reports a landmark id"
    )


@_frozen
class DetectionFalloff:
    """Detection probability falling with range: ``sensor.detection_probability`` times
    ``1 / (1 + exp((r - midpoint) / width))`` (``logistic``) or times 1 up to ``start``,
    falling linearly to 0 at ``end`` (``linear``)."""

    shape: str = option(Text(FALLOFF_SHAPES), doc='"logistic" or "linear"')
    midpoint: float | None = option(
        OptionalValue(_NON_NEGATIVE), None, doc="logistic: range of half the probability [m]"
    )
    width: float | None = option(
        OptionalValue(_POSITIVE), None, doc="logistic: range scale of the fall [m]"
    )
    start: float | None = option(
        OptionalValue(_NON_NEGATIVE), None, doc="linear: range where the fall starts [m]"
    )
    end: float | None = option(
        OptionalValue(_POSITIVE), None, doc="linear: range where the probability reaches 0 [m]"
    )

    def check(self, key: str, context: Context) -> None:
        logistic, linear = ("midpoint", "width"), ("start", "end")
        needed, unused = (logistic, linear) if self.shape == "logistic" else (linear, logistic)
        for name in needed:
            if getattr(self, name) is None:
                raise context.fail(join(key, name), f"a number (shape {self.shape!r})")
        for name in unused:
            if getattr(self, name) is not None:
                raise context.invalid(
                    join(key, name),
                    f"unknown key for shape {self.shape!r}; it takes {', '.join(needed)}",
                )
        if self.shape == "linear" and not self.start < self.end:
            raise context.fail(join(key, "end"), f"a range > start = {self.start:g}", self.end)

    def factor(self, distance: float) -> float:
        """The factor of the detection probability at range ``distance`` [m]."""
        if self.shape == "logistic":
            exponent = (distance - self.midpoint) / self.width
            return 0.0 if exponent > 700.0 else 1.0 / (1.0 + math.exp(exponent))
        if distance <= self.start:
            return 1.0
        return max(0.0, (self.end - distance) / (self.end - self.start))
