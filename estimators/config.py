"""Validated, typed configuration shared by the built-in estimators.

The estimators take plain keyword parameters, named after the thesis' tables (see
``docs/estimators.md``), declared once here in groups that the estimators inherit:
:class:`MotionParameters` (every estimator), :class:`MapParameters` (adds the measurement noise
and data association: ``ekf``, ``fastslam1``, ``fastslam2``), :class:`EkfParameters` (adds the
linearisation: ``ekf``), :class:`ParticleParameters`
(adds the particle set: ``fastslam1``, ``fastslam2``), :class:`GraphParameters` (the map
parameters of the factor-graph estimators, ``smoother``) and :class:`Isam2Parameters` (adds
the update schedule: ``isam2``). They are keyword-only dataclasses, so an
estimator's constructor signature (which ``estimators.parameters`` reports) is the union of its
groups' fields with their defaults, and each group validates its fields once, on construction,
into the compiled forms the kernels use: :class:`MotionConfig`, :class:`MeasurementConfig`,
:class:`AssociationConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimators import validation
from estimators._ekf_kernels import JACOBIAN_MODES
from estimators.association import (
    LABELLING_MODES,
    MODE_CODES,
    Association,
    chi_square_threshold,
)
from estimators.errors import ParameterError
from estimators.models import (
    NOISE_READINGS,
    measurement_coefficients,
    move_forward_coefficients,
    odometry_coefficients,
)
from estimators.resampling import SCHEMES

MOTION_MODELS = ("odometry", "move_forward")


@dataclass(frozen=True)
class MotionConfig:
    """The motion model g and its noise.

    Attributes:
        model: ``"odometry"`` (compose the measured odometry) or ``"move_forward"`` (thesis
            4.3.1: a constant step ``step_length`` along the heading, odometry ignored).
        step_length: d of the move-forward model [m].
        coefficients: (8,) odometry noise coefficients (``models.odometry_variances_kernel``)
            or (3,) variances of R (5.2) for ``move_forward``.
    """

    model: str
    step_length: float
    coefficients: np.ndarray

    def for_step(self, extra_variance: np.ndarray | None) -> np.ndarray:
        """The coefficients of one step whose odometry carries ``extra_variance`` (3,)
        (dx, dy, dtheta) [m^2, m^2, rad^2] beyond the model (validated, or None: the model's
        own). The motion noise is isotropic in (dx, dy), so the larger of the two is added to
        both: M + diag(max(v_x, v_y), max(v_x, v_y), v_theta)."""
        if extra_variance is None:
            return self.coefficients
        translation, heading = max(extra_variance[0], extra_variance[1]), extra_variance[2]
        coefficients = self.coefficients.copy()
        if self.model == "odometry":
            coefficients[6] += translation
            coefficients[7] += heading
        else:
            coefficients += (translation, translation, heading)
        return coefficients

    @classmethod
    def build(cls, parameters: MotionParameters) -> MotionConfig:
        """Validated from an estimator's :class:`MotionParameters`."""
        model = validation.choice("motion_model", parameters.motion_model, MOTION_MODELS)
        reading = validation.choice("noise_reading", parameters.noise_reading, NOISE_READINGS)
        step = validation.non_negative("step_length", parameters.step_length)
        motion = validation.non_negative("motion_noise", parameters.motion_noise)
        turn = validation.non_negative("turn_noise", parameters.turn_noise)
        drift = validation.non_negative("drift_noise", parameters.drift_noise)
        heading = validation.non_negative("heading_noise", parameters.heading_noise)
        if model == "odometry":
            coefficients = odometry_coefficients(motion, turn, drift, reading)
        else:
            coefficients = move_forward_coefficients(motion, heading, reading)
        return cls(model, step, coefficients)


@dataclass(frozen=True)
class MeasurementConfig:
    """The measurement noise Q (5.4): ``coefficients`` (4,) of
    ``models.measurement_variances_kernel``, with the range noise and the range bias noise
    added in quadrature (as variances: ``noise_reading = "std"``: sigma_r^2 = (range_noise^2 +
    range_bias_noise^2) r^2 + min_range_noise^2); ``white_coefficients`` the same without the
    range bias noise: the noise of a re-observation of a landmark, whose own bias its estimate
    already carries (``jcbb``'s joint compatibility)."""

    coefficients: np.ndarray
    white_coefficients: np.ndarray

    @classmethod
    def build(cls, parameters: MapParameters) -> MeasurementConfig:
        """Validated from an estimator's :class:`MapParameters`."""
        reading = validation.choice("noise_reading", parameters.noise_reading, NOISE_READINGS)
        range_noise = validation.non_negative("range_noise", parameters.range_noise)
        bias = validation.non_negative("range_bias_noise", parameters.range_bias_noise)
        combined = math.hypot(range_noise, bias) if reading == "std" else range_noise + bias
        bearing = validation.positive("bearing_noise", parameters.bearing_noise)
        floor = validation.positive("min_range_noise", parameters.min_range_noise)
        return cls(
            measurement_coefficients(combined, bearing, floor, reading),
            measurement_coefficients(range_noise, bearing, floor, reading),
        )


def _new_landmark_probability(parameters: MapParameters, name: str, gate: float) -> float:
    """The probability parameter ``name`` of ``parameters``, validated: at least the gate's."""
    value = validation.probability(name, getattr(parameters, name))
    if value < gate:
        raise ParameterError(f"{name}: expected at least gate_probability ({gate}), got {value}")
    return value


@dataclass(frozen=True)
class AssociationConfig:
    """Data association (``estimators.association``).

    Attributes:
        mode: ``"known"``, ``"gated"``, ``"unknown"`` or ``"jcbb"``; ``code`` its kernel
            integer.
        gate: chi-square threshold on d^2 of the validation gate (from ``gate_probability``).
        new_threshold: d^2 beyond which a measurement is far from a landmark, so that
            ``unknown`` and ``jcbb`` association may start a new one (from
            ``new_landmark_probability``, under ``jcbb`` ``jcbb_new_landmark_probability``); at
            least ``gate``.
        replace_after: ``gated``: consecutive gate failures after which a landmark that failed
            more often than it passed is re-initialised (0: never).
        ambiguity: ``jcbb``: the margin of joint d^2 by which a pairing must beat every
            alternative (``ambiguity_margin``).
        repeated: ``jcbb``: whether a step may hold several detections of one landmark
            (``repeated_detections``).
        probability: ``gate_probability`` itself, for ``jcbb``'s joint gates.
    """

    mode: str
    code: int
    gate: float
    new_threshold: float
    replace_after: int
    ambiguity: float
    repeated: bool
    probability: float

    @property
    def rule(self) -> Association:
        """The rule as the compiled steps take it."""
        return Association(
            self.code,
            self.gate,
            self.new_threshold,
            self.replace_after,
            self.ambiguity,
            self.repeated,
        )

    @classmethod
    def build(cls, parameters: MapParameters) -> AssociationConfig:
        """Validated from an estimator's :class:`MapParameters`."""
        mode = validation.choice("association", parameters.association, tuple(MODE_CODES))
        gate = validation.probability("gate_probability", parameters.gate_probability)
        new = _new_landmark_probability(parameters, "new_landmark_probability", gate)
        jcbb_new = _new_landmark_probability(parameters, "jcbb_new_landmark_probability", gate)
        return cls(
            mode,
            MODE_CODES[mode],
            chi_square_threshold(gate),
            chi_square_threshold(jcbb_new if mode == "jcbb" else new),
            validation.non_negative_int("replace_after", parameters.replace_after),
            validation.non_negative("ambiguity_margin", parameters.ambiguity_margin),
            validation.boolean("repeated_detections", parameters.repeated_detections),
            gate,
        )


INITIAL_LANDMARK_CAPACITY = 8
"""Landmark slots an estimator allocates on reset; its buffers double when a step needs more."""
CAPACITY_PER_LANDMARK = 4
"""Slots a map may end with per landmark of the data, for memory estimates: landmarks
re-initialised after misidentifications, and under ``unknown`` association spurious ones, take
slots of their own (gutmann's six poles end in 32 slots)."""


def expected_capacity(landmarks: int) -> int:
    """The landmark capacity C that a run over data with ``landmarks`` landmarks is expected
    to reach (doubling from INITIAL_LANDMARK_CAPACITY to CAPACITY_PER_LANDMARK slots per
    landmark), for the estimators' ``memory_estimate``."""
    capacity = INITIAL_LANDMARK_CAPACITY
    while capacity < CAPACITY_PER_LANDMARK * landmarks:
        capacity *= 2
    return capacity


def integer_parameter(params: Mapping[str, Any], name: str, default: int) -> int | None:
    """``params[name]`` (or ``default``) if it is an integer >= 1, else None (left to the
    estimator's own validation to refuse)."""
    value = params.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        return None
    return int(value)


class LandmarkLabels:
    """The map slot of each signature under ``known`` and ``gated`` association.

    Slots are assigned in order of first sight; ``ids[slot]`` is the signature of that slot.
    Under ``unknown`` and ``jcbb`` association signatures are ignored and slots are the labels.
    """

    def __init__(self, mode: str) -> None:
        self.by_signature = mode not in LABELLING_MODES
        self._slot_of: dict[int, int] = {}
        self.ids: list[int] = []

    def targets(self, signatures: np.ndarray) -> np.ndarray:
        """(k,) int64 slot per measurement (-1: to be associated by maximum likelihood); a
        signature seen for the first time gets the next free slot."""
        if not self.by_signature:
            return np.full(signatures.shape[0], -1, dtype=np.int64)
        targets = []
        for signature in signatures.tolist():
            slot = self._slot_of.get(signature, -1)
            if slot < 0 <= signature:
                slot = self._slot_of[signature] = len(self.ids)
                self.ids.append(signature)
            targets.append(slot)
        return np.array(targets, dtype=np.int64)


# ---------------------------------------------------------------------------------------------
# the estimators' keyword parameters


@dataclass(kw_only=True, eq=False)
class MotionParameters:
    """The motion model and its noise: the parameters of every built-in estimator.

    Attributes:
        motion_model: ``"odometry"`` (default) or ``"move_forward"`` (thesis 4.3.1).
        motion_noise: translational motion noise: for ``odometry`` sigma as a fraction of the
            distance moved, for ``move_forward`` sigma_x = sigma_y per step [m].
        turn_noise: ``odometry``: sigma_theta as a fraction of the angle turned.
        drift_noise: ``odometry``: sigma_theta per metre moved [rad/m].
        heading_noise: ``move_forward``: sigma_theta per step [rad].
        step_length: ``move_forward``: the constant step d [m].
        noise_reading: ``"std"`` (default) or ``"variance"``: whether the noise values (these
            and :class:`MapParameters`') are standard deviations or variances
            (``estimators.models``).

    Construction validates them into ``motion_config``, a :class:`MotionConfig`.
    """

    motion_model: str = "odometry"
    motion_noise: float = 0.1
    turn_noise: float = 0.1
    drift_noise: float = 0.1
    heading_noise: float = 0.05
    step_length: float = 0.01
    noise_reading: str = "std"

    def __post_init__(self) -> None:
        self.motion_config = MotionConfig.build(self)


@dataclass(kw_only=True, eq=False)
class MapParameters(MotionParameters):
    """:class:`MotionParameters` plus the measurement noise and data association of the
    mapping estimators (``ekf``, ``fastslam1``, ``fastslam2``).

    Attributes:
        association: ``"known"``, ``"gated"`` (default), ``"unknown"`` or ``"jcbb"`` (EKF-SLAM
            only) (``estimators.association``).
        range_noise: sigma_r as a fraction of the range (sigma_r = range_noise * r, r the
            predicted range in updates and gates, the measured one when a landmark starts).
        range_bias_noise: the spread of the range errors a landmark's measurements share
            (a bias of its own, slow drifts), as a fraction of the range; added to
            ``range_noise`` in quadrature, so that repeated measurements of a landmark do not
            count as independent where they are not (0: they are; ``slam-env calibrate``
            measures it).
        bearing_noise: sigma_phi [rad].
        min_range_noise: sigma [m] added in quadrature to sigma_r, so that Q stays positive
            definite at range 0.
        gate_probability: probability mass of the chi-square validation gate (2 dof).
        new_landmark_probability: ``unknown`` association: a measurement whose d^2 to every
            landmark exceeds this chi-square quantile starts a new landmark.
        jcbb_new_landmark_probability: ``jcbb`` association: the same quantile for its
            new-landmark test (``docs/estimators.md``, "jcbb"); the MRCLAM importer's tables
            set their own, from a grid on MRCLAM dataset 6 (``examples/jcbb_grid.py``).
        replace_after: ``gated`` association: re-initialise a landmark after this many
            consecutive gate failures if it failed more often than it passed (it was started
            from a misidentified detection); 0 never does.
        ambiguity_margin: ``jcbb`` association: a pairing is used only if every other jointly
            compatible hypothesis with as many pairings that treats its measurement differently
            has a joint d^2 larger by more than this (0: always used).
        repeated_detections: ``jcbb`` association: whether one step may hold several
            detections of one landmark (several camera frames per step, as the AIBO's head
            sweep gives); without, every two detections of a step are of distinct landmarks.

    Construction adds ``measurement_config`` (:class:`MeasurementConfig`) and
    ``association_config`` (:class:`AssociationConfig`).
    """

    association: str = "gated"
    range_noise: float = 0.15
    range_bias_noise: float = 0.0
    bearing_noise: float = 0.05
    min_range_noise: float = 0.01
    gate_probability: float = 0.99
    new_landmark_probability: float = 0.99999
    jcbb_new_landmark_probability: float = 0.99999
    replace_after: int = 3
    ambiguity_margin: float = 1.0
    repeated_detections: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self.measurement_config = MeasurementConfig.build(self)
        self.association_config = AssociationConfig.build(self)


@dataclass(kw_only=True, eq=False)
class EkfParameters(MapParameters):
    """:class:`MapParameters` plus EKF-SLAM's linearisation.

    Attributes:
        jacobians: where G and H are taken: ``"current"`` (default: the standard EKF, at the
            current estimate), ``"first_estimates"`` (FEJ-EKF, Huang, Mourikis and Roumeliotis
            2008) or ``"constrained"`` (the current estimate's H changed least to keep the map
            frame's rotation unobservable; ``docs/estimators.md``, "Jacobians and the
            unobservable directions").

    Construction adds ``jacobian_mode``, the rule's kernel code (``_ekf_kernels.Jacobians``).
    """

    jacobians: str = "current"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.jacobian_mode = JACOBIAN_MODES[
            validation.choice("jacobians", self.jacobians, tuple(JACOBIAN_MODES))
        ]


@dataclass(kw_only=True, eq=False)
class ParticleParameters(MapParameters):
    """:class:`MapParameters` plus the particle set of ``fastslam1`` and ``fastslam2``.

    Attributes:
        n_particles: M.
        resample_threshold: N_min as a fraction of M: resample when N_eff < N_min (5.5, 5.6);
            0 never resamples, 1 resamples whenever the weights are not all equal.
        resampling: ``"stratified"`` (default, as the thesis), ``"systematic"``,
            ``"multinomial"`` or ``"residual"`` (``estimators.resampling``).
    """

    n_particles: int = 100
    resample_threshold: float = 0.5
    resampling: str = "stratified"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.association_config.mode == "jcbb":
            raise ParameterError(
                "association: 'jcbb' is EKF-SLAM's (joint compatibility over one Gaussian's "
                "correlated state); FastSLAM associates per particle: use 'unknown' "
                "(per-particle maximum likelihood, every particle its own hypothesis)"
            )
        self.n_particles = validation.positive_int("n_particles", self.n_particles)
        self.resample_threshold = validation.fraction("resample_threshold", self.resample_threshold)
        self.resampling = validation.choice("resampling", self.resampling, tuple(SCHEMES))


@dataclass(kw_only=True, eq=False)
class GraphParameters(MapParameters):
    """:class:`MapParameters` of the factor-graph estimators (``isam2``, ``smoother``): the same
    motion and measurement noise as the filters; ``association`` ``known`` or ``gated`` (a
    factor graph has no per-particle or per-step hypothesis to associate ``unknown`` or
    ``jcbb`` landmarks with, so both are refused). ``new_landmark_probability`` has no effect."""

    def __post_init__(self) -> None:
        super().__post_init__()
        mode = self.association_config.mode
        if mode in LABELLING_MODES:
            raise ParameterError(
                "association: expected 'known' or 'gated' for a factor-graph estimator "
                f"({mode!r} needs a per-hypothesis data association, which the graph does not "
                f"have), got {mode!r}"
            )


@dataclass(kw_only=True, eq=False)
class Isam2Parameters(GraphParameters):
    """:class:`GraphParameters` plus ``isam2``'s schedule.

    Attributes:
        update_every: B, the steps gathered into one incremental solve; between solves the
            estimate is the last solve composed with the odometry since (1: a solve per step;
            the default 20 keeps a whole gutmann run within 30 times EKF-SLAM's time, see
            ``docs/estimators.md``).
    """

    update_every: int = 20

    def __post_init__(self) -> None:
        super().__post_init__()
        self.update_every = validation.positive_int("update_every", self.update_every)
