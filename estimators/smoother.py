"""``smoother``: the batch maximum a posteriori estimate of landmark SLAM on GTSAM, every pose
given all the data: the smoothed optimum the other estimators are held against (offline use).

During a run it only records: ``predict`` adds the odometry factor, ``update`` the
measurements, and ``estimate()`` stays cheap, the last solve composed with the odometry since
(before any solve: dead reckoning, landmarks where their first sighting puts them). The batch
is solved when :meth:`Smoother.smoothed` is asked for (the experiments ask once, at the end of
a run):

1. Start: the poses of the last solve and dead reckoning after it; each new landmark at the
   median of the positions its measurements put it at (robust to misidentified detections).
2. If most of the trajectory is dead-reckoned, a looser problem first: odometry sigmas floored
   at :data:`LOOSE_MOTION_FLOOR`, measurement errors in a Huber loss. From dead reckoning,
   Levenberg-Marquardt stalls on the stiff factors of the real problem (steps without motion);
   the looser one brings it into the basin.
3. Fixed point: before every Levenberg-Marquardt iteration, the measurement factors get Q at
   the predicted ranges of the current solution and, under ``gated`` association, lose the
   measurements whose d^2 = nu^T Q^-1 nu at the solution fails the chi-square gate (only the
   factors whose sigma_r moved by more than :data:`SIGMA_TOLERANCE` or whose measurements
   changed are rebuilt); it stops when the weights have settled (:data:`SETTLED_SIGMA_CHANGE`)
   and an iteration lowered the error by less than :data:`RELATIVE_TOLERANCE`. Re-weighting
   between iterations rather than between solves reaches the same fixed point in a few
   iterations more than one solve takes.
4. Marginal covariances of every pose and landmark, the ones ``gtsam.Marginals`` gives, from
   the information matrix's structure in one pass (``factor_graph.marginal_covariances``);
   asking ``gtsam.Marginals`` pose by pose cost as much as the whole fixed point.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import gtsam  # the optional extra slam-env[gtsam]: only the factor-graph estimators import it
import numpy as np

from estimators import validation
from estimators.base import Measurements, SlamEstimate, SmoothedEstimate, UpdateDiagnostics
from estimators.config import GraphParameters, LandmarkLabels
from estimators.errors import EstimatorError
from estimators.factor_graph import (
    MIN_RANGE,
    MeasurementLog,
    PoseBelief,
    bearing_sigma,
    landmark_key,
    marginal_covariances,
    mean_measurements,
    measurement_factor,
    motion_factor,
    new_landmark,
    origin_factor,
    pose_key,
    predicted,
    projections,
    range_sigmas,
    squared_distances,
    symmetric,
)
from estimators.registry import register

LOOSE_MOTION_FLOOR = 0.01
"""[m, rad] the odometry sigma floor of the looser first problem."""
SIGMA_TOLERANCE = 1e-6
"""A measurement factor is rebuilt when its sigma_r at the predicted range has moved by more
than this fraction since it was built."""
SETTLED_SIGMA_CHANGE = 1e-4
"""The weights have settled when no sigma_r moves by more than this fraction and the gate keeps
the same measurements (a change that small moves the solution by well under a micrometre)."""
LOOSE_RELATIVE_TOLERANCE = 1e-3
"""The looser problem is solved until an iteration lowers the error by less than this
fraction."""
RELATIVE_TOLERANCE = 1e-10
"""The fixed point is reached when, the weights settled, an iteration lowered the error by less
than this fraction."""
MAX_ITERATIONS = 100
"""Levenberg-Marquardt iterations at most, in the looser problem and in the fixed point."""


@register("smoother")
class Smoother(GraphParameters):
    """Batch MAP landmark SLAM (a factor graph solved by Levenberg-Marquardt, GTSAM).

    The graph of ``estimators.factor_graph``: x_0 fixed at the origin, an odometry factor per
    step with the motion noise of the filters (R = V M V^T, sigmas floored for steps without
    motion), one bearing-range factor per landmark and step with Q (5.4) at the predicted
    range. ``smoothed()`` solves it (see the module docstring) and returns the whole
    trajectory with marginal covariances; ``estimate()`` is the last solve composed with the
    odometry since (3.15, 3.16), cheap at every step.

    Keyword parameters: those of :class:`~estimators.config.GraphParameters` (the filters'
    motion and measurement noise; ``association`` ``known`` or ``gated``, the gate applied to
    the residuals at the solution). Unidentified detections (signature -1) are not used.
    Deterministic: the seed is accepted for the protocol's sake.
    """

    def __post_init__(self) -> None:
        super().__post_init__()
        self._coefficients = self.measurement_config.coefficients
        self._gated = self.association_config.mode == "gated"
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Back to x_0 at the origin with no measurements."""
        self._labels = LandmarkLabels(self.association_config.mode)
        self._step = 0
        self._belief = PoseBelief(self)
        self._odometry: list[np.ndarray] = [np.zeros(3)]
        self._extra: list[np.ndarray | None] = [None]  # each step's extra odometry variance
        # the graph's odometry factors and the guess of every variable (solve, then odometry)
        # are brought up to date when a solve needs them: a step only records
        self._motion = gtsam.NonlinearFactorGraph()
        self._motion.add(origin_factor())
        self._values = gtsam.Values()
        self._values.insert(pose_key(0), gtsam.Pose2(0.0, 0.0, 0.0))
        self._guesses: list[np.ndarray] = []  # x_t of the steps since, composed from the last solve
        self._in_graph = 0  # the last step whose odometry factor and guess are in the graph
        self._map: SlamEstimate | None = None  # estimate()'s map, until a landmark changes
        self._log = MeasurementLog()
        self._sighted: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # slot: first sighting
        self._solved_steps = 0
        self._solved_landmarks: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._used = _GroupFactors()
        self._smoothed: SmoothedEstimate | None = None
        self._diagnostics = UpdateDiagnostics.empty()

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        """Adds the odometry factor of the step; the pose estimate composes it (3.15, 3.16);
        ``extra_variance`` (3,) or None widens its noise (``ODOMETRY_EXTRA_VARIANCE``)."""
        extra = validation.extra_variance(extra_variance)
        u = validation.odometry(odometry)
        self._step += 1
        self._odometry.append(u)
        self._extra.append(extra)
        self._belief.predict(u, extra)
        self._guesses.append(self._belief.pose.copy())
        self._smoothed = None

    def update(self, measurements: Measurements) -> None:
        """Records the step's detections of identified landmarks (known or gated: the gate
        acts at the solution); a landmark's first sighting places it for ``estimate()``."""
        measurements = validation.measurements(measurements)
        k = len(measurements)
        slots = self._labels.targets(measurements.signatures)
        used = (slots >= 0) & (measurements.ranges >= MIN_RANGE)
        new = np.zeros(k, dtype=bool)
        for index in np.flatnonzero(used):
            slot = int(slots[index])
            if slot not in self._sighted:
                new[index] = True
                self._map = None
                self._sighted[slot] = new_landmark(
                    self._belief.pose,
                    self._belief.cov,
                    measurements.ranges[index],
                    measurements.bearings[index],
                    self._coefficients,
                )
        self._log.add(
            self._step, slots[used], measurements.ranges[used], measurements.bearings[used]
        )
        self._diagnostics = UpdateDiagnostics(np.full(k, np.nan), np.zeros(k, dtype=bool), new)
        self._smoothed = None

    def estimate(self) -> SlamEstimate:
        """The last solve composed with the odometry since: pose (3,), pose_cov (3, 3); each
        landmark as solved, or where its first sighting put it."""
        if self._map is None:
            ids, landmarks, covs = [], [], []
            for slot, identity in enumerate(self._labels.ids):
                if slot not in self._sighted:
                    continue  # labelled, but only ever seen too close to use
                position, cov = self._solved_landmarks.get(slot) or self._sighted[slot]
                ids.append(identity)
                landmarks.append(position)
                covs.append(cov)
            self._map = SlamEstimate(
                pose=np.zeros(3),
                pose_cov=np.zeros((3, 3)),
                landmark_ids=np.array(ids, dtype=np.int64),
                landmarks=np.array(landmarks).reshape(-1, 2),
                landmark_covs=np.array(covs).reshape(-1, 2, 2),
            )
        return SlamEstimate(
            pose=self._belief.pose.copy(),
            pose_cov=self._belief.cov.copy(),
            landmark_ids=self._map.landmark_ids.copy(),
            landmarks=self._map.landmarks.copy(),
            landmark_covs=self._map.landmark_covs.copy(),
        )

    def diagnostics(self) -> UpdateDiagnostics:
        """The last update: landmarks started (first sightings); no NIS and no gate decisions,
        which happen at the solution."""
        return self._diagnostics

    def smoothed(self) -> SmoothedEstimate:
        """The batch MAP of all the data so far (solved now unless nothing changed since the
        last call): poses (T, 3) with marginal covariances (T, 3, 3), the map with its
        marginals. Later ``estimate()`` calls compose from it."""
        if self._smoothed is None:
            self._solve()
        return self._smoothed

    # ------------------------------------------------------------------------- the solve

    def _solve(self) -> None:
        steps = self._step + 1
        log = self._log
        self._extend_graph()
        self._initialise_landmarks()
        if self._solved_steps < steps / 2:
            self._values = self._optimise(self._loose_graph(), self._values)
        ordering = None
        for _iteration in range(MAX_ITERATIONS):
            change = self._reweight()
            graph = self._graph()
            if ordering is None or change.structure:
                ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(graph)
            optimizer = _one_iteration(graph, self._values, ordering)
            before = optimizer.error()
            _iterate(optimizer)
            self._values = optimizer.values()
            settled = not change.members and change.largest <= SETTLED_SIGMA_CHANGE
            if settled and before - optimizer.error() <= RELATIVE_TOLERANCE * before:
                break
        mapped = np.unique(log.group_slots[self._used.members > 0]).tolist()
        pose_covs, landmark_covs = self._marginals(graph, steps, mapped)
        poses = gtsam.utilities.extractPose2(self._values)
        self._solved_landmarks = {
            slot: (np.asarray(self._values.atPoint2(landmark_key(slot)), dtype=np.float64), cov)
            for slot, cov in zip(mapped, landmark_covs, strict=True)
        }
        self._solved_steps = steps
        self._map = None
        self._belief.set(poses[-1], pose_covs[-1])
        order = sorted(self._solved_landmarks)
        self._smoothed = SmoothedEstimate(
            poses=poses,
            pose_covs=pose_covs,
            landmark_ids=np.array([self._labels.ids[slot] for slot in order], dtype=np.int64),
            landmarks=np.array([self._solved_landmarks[s][0] for s in order]).reshape(-1, 2),
            landmark_covs=np.array([self._solved_landmarks[s][1] for s in order]).reshape(-1, 2, 2),
        )

    def _extend_graph(self) -> None:
        """The odometry factors and pose guesses of the steps recorded since the last solve
        (each factor built once)."""
        steps = range(self._in_graph + 1, self._step + 1)
        for step, guess in zip(steps, self._guesses, strict=True):
            self._motion.add(
                motion_factor(self.motion_config, step, self._odometry[step], self._extra[step])
            )
            self._values.insert(pose_key(step), gtsam.Pose2(*guess))
        self._in_graph = self._step
        self._guesses = []

    def _initialise_landmarks(self) -> None:
        """Each landmark not yet in the guess at the median of the positions its measurements
        put it at, seen from the guessed poses."""
        log = self._log
        missing = [
            slot
            for slot in range(len(self._labels.ids))
            if not self._values.exists(landmark_key(slot))
        ]
        if not missing:
            return
        poses = gtsam.utilities.extractPose2(self._values)
        points = projections(poses[log.steps], log.ranges, log.bearings)
        for slot in missing:
            mine = points[log.slots == slot]
            if mine.shape[0]:
                self._values.insert(landmark_key(slot), np.median(mine, axis=0))

    def _loose_graph(self) -> gtsam.NonlinearFactorGraph:
        """The looser first problem: odometry sigmas floored at :data:`LOOSE_MOTION_FLOOR`,
        every measurement in a Huber loss with Q at the predicted range of the guess."""
        graph = gtsam.NonlinearFactorGraph()
        graph.add(origin_factor())
        for step in range(1, self._step + 1):
            graph.add(
                motion_factor(
                    self.motion_config,
                    step,
                    self._odometry[step],
                    self._extra[step],
                    LOOSE_MOTION_FLOOR,
                )
            )
        log = self._log
        everything = np.ones(log.size, dtype=bool)
        factors, _change = self._group_factors(everything, robust=True)
        for factor in factors.values():
            graph.add(factor)
        return graph

    def _reweight(self) -> Reweighting:
        """Re-evaluate Q at the predicted ranges of the current guess and the gate at its
        residuals; rebuild the factors that changed."""
        log = self._log
        poses = gtsam.utilities.extractPose2(self._values)
        r_hat, nu_r, nu_phi = predicted(
            poses[log.steps], self._landmark_array()[log.slots], log.ranges, log.bearings
        )
        accepted = np.ones(log.size, dtype=bool)
        if self._gated:
            d2 = squared_distances(nu_r, nu_phi, r_hat, self._coefficients)
            accepted = d2 <= self.association_config.gate
        factors, change = self._group_factors(accepted, r_hat=r_hat, only_changed=True)
        self._used.factors.update(factors)
        if change.structure:
            self._sync_landmark_values()
        return change

    def _group_factors(
        self,
        accepted: np.ndarray,
        *,
        r_hat: np.ndarray | None = None,
        robust: bool = False,
        only_changed: bool = False,
    ) -> tuple[dict[int, gtsam.NonlinearFactor | None], Reweighting]:
        """One factor per group from its ``accepted`` measurements (n,) bool: their mean,
        sigma / sqrt(members) with sigma_r at the predicted range (of the guess where
        ``r_hat`` is None). With ``only_changed``, only the groups whose members, mean or
        sigma_r changed since their factor was built (None where a group lost every member),
        and what changed."""
        log = self._log
        count = log.groups
        if r_hat is None:
            poses = gtsam.utilities.extractPose2(self._values)
            r_hat, _, _ = predicted(
                poses[log.steps], self._landmark_array()[log.slots], log.ranges, log.bearings
            )
        group_r_hat = np.zeros(count)
        group_r_hat[log.group] = r_hat
        members, mean_range, mean_bearing = mean_measurements(
            log.group[accepted], log.ranges[accepted], log.bearings[accepted], count
        )
        scale = 1.0 / np.sqrt(np.maximum(members, 1))
        sigma_r = range_sigmas(group_r_hat, self._coefficients) * scale
        sigma_phi = bearing_sigma(self._coefficients) * scale
        if only_changed:
            change = self._used.compare(members, mean_range, mean_bearing, sigma_r)
            todo = change.groups
        else:
            todo = np.flatnonzero(members > 0)
            change = Reweighting(todo, True, True, math.inf)
        steps, slots = log.group_steps, log.group_slots
        built = {}
        for group in todo.tolist():
            if members[group] == 0:
                built[group] = None
                continue
            built[group] = measurement_factor(
                int(steps[group]),
                landmark_key(int(slots[group])),
                mean_bearing[group],
                mean_range[group],
                sigma_phi[group],
                sigma_r[group],
                robust,
            )
        if only_changed:
            self._used.record(todo, members, mean_range, mean_bearing, sigma_r)
        return built, change

    def _landmark_array(self) -> np.ndarray:
        """(slots, 2) the guessed landmark positions, NaN for a landmark without a guess."""
        landmarks = np.full((len(self._labels.ids), 2), np.nan)
        for slot in range(landmarks.shape[0]):
            if self._values.exists(landmark_key(slot)):
                landmarks[slot] = self._values.atPoint2(landmark_key(slot))
        return landmarks

    def _sync_landmark_values(self) -> None:
        """A landmark that lost every measurement to the gate leaves the guess (a variable
        without a factor has no solution); one that regained some comes back."""
        log = self._log
        kept = set(np.unique(log.group_slots[self._used.members > 0]).tolist())
        for slot in self._sighted:
            key = landmark_key(slot)
            if slot not in kept and self._values.exists(key):
                self._values.erase(key)
            elif slot in kept and not self._values.exists(key):
                self._values.insert(key, self._sighted[slot][0])

    def _graph(self) -> gtsam.NonlinearFactorGraph:
        graph = gtsam.NonlinearFactorGraph()
        graph.push_back(self._motion)
        for factor in self._used.factors.values():
            if factor is not None:
                graph.add(factor)
        return graph

    def _optimise(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> gtsam.Values:
        """Levenberg-Marquardt to convergence (:data:`LOOSE_RELATIVE_TOLERANCE`)."""
        parameters = gtsam.LevenbergMarquardtParams()
        parameters.setMaxIterations(MAX_ITERATIONS)
        parameters.setRelativeErrorTol(LOOSE_RELATIVE_TOLERANCE)
        parameters.setAbsoluteErrorTol(0.0)
        try:
            return gtsam.LevenbergMarquardtOptimizer(graph, values, parameters).optimize()
        except RuntimeError as error:
            raise EstimatorError(f"smoother: the factor graph has no solution: {error}") from None

    def _marginals(
        self, graph: gtsam.NonlinearFactorGraph, steps: int, mapped: list[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The marginal covariances of the poses (steps, 3, 3) and of the landmarks of slots
        ``mapped`` (k, 2, 2) at the solution (``factor_graph.marginal_covariances``)."""
        graph.remove(0)  # x_0's constraint: it is fixed, its columns are left out
        try:
            pose_covs, landmark_covs = marginal_covariances(
                graph, self._values, steps, [landmark_key(slot) for slot in mapped]
            )
        except (np.linalg.LinAlgError, RuntimeError) as error:
            raise EstimatorError(
                f"smoother: the marginal covariances could not be computed: {error}"
            ) from None
        return symmetric(pose_covs), symmetric(landmark_covs)


class Reweighting(NamedTuple):
    """What a re-weighting changed.

    Attributes:
        groups: the groups whose factor is rebuilt.
        members: whether the gate changed any group's measurements.
        structure: whether a group gained its first or lost its last measurement (the graph's
            structure changed).
        largest: the largest relative change of sigma_r of a group whose measurements stayed.
    """

    groups: np.ndarray
    members: bool
    structure: bool
    largest: float


def _one_iteration(
    graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, ordering: gtsam.Ordering
) -> gtsam.LevenbergMarquardtOptimizer:
    """A Levenberg-Marquardt optimizer for one iteration at a time, with the elimination
    ordering given (computing COLAMD's anew costs as much as a fifth of an iteration)."""
    parameters = gtsam.LevenbergMarquardtParams()
    parameters.setMaxIterations(1)
    parameters.setOrdering(ordering)
    return gtsam.LevenbergMarquardtOptimizer(graph, values, parameters)


def _iterate(optimizer: gtsam.LevenbergMarquardtOptimizer) -> None:
    try:
        optimizer.iterate()
    except RuntimeError as error:
        raise EstimatorError(f"smoother: the factor graph has no solution: {error}") from None


class _GroupFactors:
    """The measurement factor of each group as built last: its members, mean z and sigma_r,
    so that a re-weighting rebuilds only what changed."""

    def __init__(self) -> None:
        self.factors: dict[int, gtsam.NonlinearFactor | None] = {}
        self.members = np.zeros(0, dtype=np.int64)
        self._state = np.zeros((0, 3))  # mean range, mean bearing, sigma_r

    def compare(self, members, mean_range, mean_bearing, sigma_r) -> Reweighting:
        """What changed since the factors were built, per group (count,) arrays."""
        count = members.size
        if self.members.size < count:
            grown = count - self.members.size
            self.members = np.concatenate((self.members, np.zeros(grown, dtype=np.int64)))
            self._state = np.concatenate((self._state, np.full((grown, 3), np.nan)))
        old = self._state
        with np.errstate(invalid="ignore"):
            moved = np.abs(sigma_r / old[:, 2] - 1.0)
        new_members = (members != self.members) | (
            (members > 0) & ((mean_range != old[:, 0]) | (mean_bearing != old[:, 1]))
        )
        live = (members > 0) & ~new_members
        largest = float(moved[live].max()) if live.any() else 0.0
        rebuild = new_members | (live & ~(moved <= SIGMA_TOLERANCE))
        structure = bool(np.any((members > 0) != (self.members > 0)))
        return Reweighting(np.flatnonzero(rebuild), bool(new_members.any()), structure, largest)

    def record(self, groups, members, mean_range, mean_bearing, sigma_r) -> None:
        self.members[groups] = members[groups]
        self._state[groups] = np.column_stack(
            (mean_range[groups], mean_bearing[groups], sigma_r[groups])
        )
