"""``isam2``: landmark SLAM by incremental smoothing and mapping (iSAM2, Kaess et al. 2012) on
GTSAM: at every update the exact MAP of the data so far up to its relinearisation, the causal
optimum the filters are held against.

The graph is ``smoother``'s (``estimators.factor_graph``): x_0 fixed, odometry factors with
the filters' motion noise, one bearing-range factor per landmark and step with Q (5.4) at the
predicted range. iSAM2 adds factors to a Bayes tree and re-eliminates only the part they touch.
Here every landmark is linked to almost every pose, so each landmark update changes the whole
trajectory's back-substitution (O(T) per solve); the steps are therefore gathered into solves of
``update_every`` = B steps (default 20). Between solves ``estimate()`` is the last solve's pose
composed with the odometry since (3.15, 3.16); at a solve it is iSAM2's estimate of the current
pose and map with their marginal covariances.

A measurement's sigma_r is evaluated once, when its factor is added, at the range predicted by
the current estimate (for a landmark's first sighting, at the measured range); ``smoother``
re-evaluates it at its solution until it settles, which is where the two differ most.

Data association: ``known`` trusts the signatures; ``gated`` tests each measurement against the
current estimate before it enters the graph, d^2 = nu^T S^-1 nu with
S = H_x Sigma_x H_x^T + H_m Sigma_m H_m^T + Q from the marginals (the pose-landmark correlation
left out), and rejects it beyond the chi-square gate; a landmark started from a misidentified
detection (its last ``replace_after`` measurements all failed the gate, and it failed more
often than it passed) loses its factors and starts again from the current measurement, as in
the filters. Unidentified detections (signature -1) are not used.
"""

from __future__ import annotations

import math

import gtsam  # the optional extra slam-env[gtsam]: only the factor-graph estimators import it
import numpy as np

from estimators import validation
from estimators.association import count_acceptance, count_rejection, start_tally
from estimators.base import Measurements, SlamEstimate, SmoothedEstimate, UpdateDiagnostics
from estimators.config import Isam2Parameters, LandmarkLabels
from estimators.errors import EstimatorError
from estimators.factor_graph import (
    MIN_RANGE,
    PoseBelief,
    bearing_sigma,
    landmark_key,
    measurement_factor,
    motion_factor,
    new_landmark,
    origin_factor,
    pose_array,
    pose_key,
    predicted,
    range_sigmas,
    squared_distances,
    symmetric,
)
from estimators.registry import register

RELINEARIZE_THRESHOLD = 0.01
"""[m, rad] iSAM2 relinearises a variable whose estimate has moved this far from its
linearisation point (checked every :data:`RELINEARIZE_SKIP` solves)."""
RELINEARIZE_SKIP = 1
PARTIAL_CHECK = False
FACTORIZATION = "QR"
"""iSAM2 eliminates by QR, not its default Cholesky: a robot standing still for seconds (MRCLAM)
chains odometry factors at the sigma floor, and Cholesky on the squared system found them
indeterminate (dataset 6, robots 1 and 4); QR costs about 15% more on gutmann."""
REWEIGHT_WINDOW = 100
REWEIGHT_TOLERANCE = 3e-3
CORRECTION_TOLERANCE = 1e-2
MAX_CORRECTIONS = 2
YOUNG_LANDMARK = 10


class _Landmark:
    """A landmark's variable: its key, current mean (2,) and marginal covariance (2, 2), its
    association tally (``estimators.association``) and its factors in the graph."""

    def __init__(self, key: int, mean: np.ndarray, cov: np.ndarray) -> None:
        self.key = key
        self.mean = mean
        self.cov = cov
        self.tally = np.zeros(3, dtype=np.int64)
        start_tally(self.tally)
        self.factors: list[_Factor] = []
        self.in_graph = 0  # of its factors, those in iSAM2's graph


class _Factor:
    """The measurements of landmark ``slot`` at one step and their factor: the detections
    (``ranges``, ``bearings``, k floats each), which of them the factor holds (``accepted``,
    k bools, and their ``count``), its sigma_r, and its ``index`` in iSAM2's graph (-1 while it
    holds none or is pending). A step sees a landmark a few times at most, so these are Python
    lists: cheaper than numpy arrays of one to three elements."""

    def __init__(
        self, step: int, slot: int, ranges: list[float], bearings: list[float], accepted: list[bool]
    ) -> None:
        self.step, self.slot = step, slot
        self.ranges, self.bearings = ranges, bearings
        self.accept(accepted)
        self.sigma_r = math.nan
        self.index = -1
        self.alive = True  # False once its landmark restarted

    def accept(self, accepted: list[bool]) -> None:
        """The factor holds the measurements where ``accepted`` (k,) is True."""
        self.accepted = accepted
        self.count = sum(accepted)

    def mean(self) -> tuple[int, float, float]:
        """(n, mean range [m], mean bearing [rad]) of the accepted measurements (bearings
        averaged as deviations from the first, so that a group straddling +-pi averages
        right)."""
        ranges, bearings = self.ranges, self.bearings
        if self.count < len(ranges):
            ranges = [r for r, ok in zip(ranges, self.accepted, strict=True) if ok]
            bearings = [phi for phi, ok in zip(bearings, self.accepted, strict=True) if ok]
        reference = bearings[0]
        deviation = sum((phi - reference + math.pi) % (2.0 * math.pi) - math.pi for phi in bearings)
        return len(ranges), sum(ranges) / len(ranges), reference + deviation / len(ranges)


@register("isam2")
class Isam2(Isam2Parameters):
    """iSAM2 landmark SLAM (GTSAM's ``ISAM2``), solved every ``update_every`` steps.

    Keyword parameters: those of :class:`~estimators.config.Isam2Parameters`: the filters'
    motion and measurement noise, ``association`` ``known`` or ``gated`` (see the module
    docstring), ``replace_after``, and ``update_every`` = B, the steps per incremental solve.
    ``smoothed()`` returns iSAM2's estimate of the whole trajectory given all the data so far,
    with the landmarks' marginals (pose marginals are left out: ``smoother`` computes them).
    Deterministic: the seed is accepted for the protocol's sake.
    """

    def __post_init__(self) -> None:
        super().__post_init__()
        self._coefficients = self.measurement_config.coefficients
        self._bearing_sigma = bearing_sigma(self._coefficients)
        self._gated = self.association_config.mode == "gated"
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Back to x_0 at the origin with an empty graph."""
        parameters = gtsam.ISAM2Params()
        parameters.setRelinearizeThreshold(RELINEARIZE_THRESHOLD)
        parameters.relinearizeSkip = RELINEARIZE_SKIP
        parameters.enablePartialRelinearizationCheck = PARTIAL_CHECK
        parameters.setFactorization(FACTORIZATION)
        self._isam = gtsam.ISAM2(parameters)
        self._labels = LandmarkLabels(self.association_config.mode)
        self._landmarks: dict[int, _Landmark] = {}  # by slot
        self._map: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # estimate()'s
        self._next_landmark = 0
        self._step = 0
        self._belief = PoseBelief(self)
        # what the next solve adds: factors with the landmark slot they belong to (-1: none),
        # new variables' initial values, indices of factors to remove
        self._pending: list[tuple[gtsam.NonlinearFactor, _Factor | None]] = [
            (origin_factor(exact=False), None)
        ]
        self._values: dict[int, gtsam.Pose2 | np.ndarray] = {pose_key(0): gtsam.Pose2()}
        self._removed: list[int] = []
        self._recent: list[_Factor] = []  # the measurement factors of the re-weighting window
        self._solved_step = -1
        self._pending_steps = 0
        self._diagnostics = UpdateDiagnostics.empty()

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        """Adds the odometry factor; the pose estimate composes it (3.15, 3.16);
        ``extra_variance`` (3,) or None widens its noise (``ODOMETRY_EXTRA_VARIANCE``)."""
        extra = validation.extra_variance(extra_variance)
        u = validation.odometry(odometry)
        self._step += 1
        self._pending.append((motion_factor(self.motion_config, self._step, u, extra), None))
        self._belief.predict(u, extra)
        self._values[pose_key(self._step)] = gtsam.Pose2(*self._belief.pose.tolist())

    def update(self, measurements: Measurements) -> None:
        """Associates the step's detections (gated against the current estimate), adds one
        factor per landmark seen, and solves when B steps have gathered."""
        measurements = validation.measurements(measurements)
        k = len(measurements)
        # A step holds a handful of detections: Python lists and scalar math cost less here
        # than numpy calls on arrays of two or three elements (about 1 us each).
        slots = self._labels.targets(measurements.signatures).tolist()
        ranges, bearings = measurements.ranges.tolist(), measurements.bearings.tolist()
        nis, rejected, new = [math.nan] * k, [False] * k, [False] * k
        members_of: dict[int, list[int]] = {}
        for index, slot in enumerate(slots):
            if slot >= 0 and ranges[index] >= MIN_RANGE:
                members_of.setdefault(slot, []).append(index)
        for slot in sorted(members_of):  # the factors enter the graph in slot order
            members, accepted = self._associate(
                slot, members_of[slot], ranges, bearings, nis, rejected, new
            )
            record = _Factor(
                self._step,
                slot,
                [ranges[index] for index in members],
                [bearings[index] for index in members],
                accepted,
            )
            self._landmarks[slot].factors.append(record)
            if record.count:
                record.sigma_r = self._range_sigma(record, self._belief.pose)
                self._pending.append((self._factor(record), record))
            else:  # the gate at the solution may take it later
                self._recent.append(record)
        self._diagnostics = UpdateDiagnostics(
            np.array(nis, dtype=np.float64),
            np.array(rejected, dtype=bool),
            np.array(new, dtype=bool),
        )
        self._pending_steps += 1
        if self._pending_steps >= self.update_every:
            self._solve()

    def estimate(self) -> SlamEstimate:
        """pose (3,) and pose_cov (3, 3): iSAM2's at the last solve composed with the odometry
        since; each landmark's mean (2,) and marginal (2, 2) of the last solve (or, started
        since, where its first measurement put it)."""
        if self._map is None:  # the map changes at a solve or when a landmark starts
            slots = sorted(self._landmarks)
            self._map = (
                np.array([self._labels.ids[slot] for slot in slots], dtype=np.int64),
                np.array([self._landmarks[s].mean for s in slots]).reshape(-1, 2),
                np.array([self._landmarks[s].cov for s in slots]).reshape(-1, 2, 2),
            )
        ids, landmarks, covs = self._map
        return SlamEstimate(
            pose=self._belief.pose.copy(),
            pose_cov=self._belief.cov.copy(),
            landmark_ids=ids.copy(),
            landmarks=landmarks.copy(),
            landmark_covs=covs.copy(),
        )

    def diagnostics(self) -> UpdateDiagnostics:
        """The last update's gate: NIS d^2 of each measurement tested against a landmark,
        rejections, landmarks started (or restarted)."""
        return self._diagnostics

    def smoothed(self) -> SmoothedEstimate:
        """iSAM2's estimate of every pose (T, 3) given all the data so far (what is pending is
        solved first), pose covariances None, the map with its marginals."""
        if self._pending or self._removed or self._values:
            self._solve()
        values = self._isam.calculateBestEstimate()
        slots = sorted(self._landmarks)
        return SmoothedEstimate(
            poses=gtsam.utilities.extractPose2(values),
            pose_covs=None,
            landmark_ids=np.array([self._labels.ids[slot] for slot in slots], dtype=np.int64),
            landmarks=np.array(
                [values.atPoint2(self._landmarks[s].key) for s in slots], dtype=np.float64
            ).reshape(-1, 2),
            landmark_covs=np.array([self._landmarks[s].cov for s in slots]).reshape(-1, 2, 2),
        )

    # ------------------------------------------------------------------------- internals

    def _associate(
        self,
        slot: int,
        members: list[int],
        ranges: list[float],
        bearings: list[float],
        nis: list[float],
        rejected: list[bool],
        new: list[bool],
    ) -> tuple[list[int], list[bool]]:
        """The step's measurements ``members`` (indices into ``ranges``, ``bearings``) of
        landmark ``slot`` and which of them pass the gate against the current estimate,
        filling in their diagnostics (``nis``, ``rejected``, ``new``, one entry per
        measurement of the step); starts (or, after misidentification, restarts) the
        landmark."""
        landmark = self._landmarks.get(slot)
        if landmark is None:
            first = members[0]
            self._start(slot, ranges[first], bearings[first])
            new[first] = True
            return members, [True] * len(members)
        if not self._gated:
            return members, [True] * len(members)
        d2 = self._squared_distances(
            landmark, [ranges[index] for index in members], [bearings[index] for index in members]
        )
        gate = self.association_config.gate
        passed = [distance <= gate for distance in d2]
        for index, distance in zip(members, d2, strict=True):
            nis[index] = distance
        for index, ok in zip(members, passed, strict=True):
            if ok:
                count_acceptance(landmark.tally)
            elif count_rejection(landmark.tally, self.replace_after):
                self._restart(slot, ranges[index], bearings[index])
                new[index] = True
                for member in members:
                    nis[member] = math.nan
                return [index], [True]
        for index, ok in zip(members, passed, strict=True):
            rejected[index] = not ok
        return members, passed

    def _squared_distances(
        self, landmark: _Landmark, ranges: list[float], bearings: list[float]
    ) -> list[float]:
        """d^2 = nu^T S^-1 nu of each measurement of ``landmark`` from the current pose, with
        S = H_x Sigma_x H_x^T + H_m Sigma_m H_m^T + Q (4.7, 4.8; in scalars, as this runs for
        every landmark seen at every step)."""
        x, y, theta = self._belief.pose.tolist()
        m_x, m_y = landmark.mean.tolist()
        delta_x, delta_y = m_x - x, m_y - y
        q = max(delta_x * delta_x + delta_y * delta_y, MIN_RANGE * MIN_RANGE)
        r_hat = math.sqrt(q)
        # H_m = [[h11, h12], [h21, h22]] (4.7), H_x = -[[h11, h12, 0], [h21, h22, 1]] (4.8)
        h11, h12, h21, h22 = delta_x / r_hat, delta_y / r_hat, -delta_y / q, delta_x / q
        (p00, p01, p02), (_, p11, p12), (_, _, p22) = self._belief.cov.tolist()
        (c00, c01), (_, c11) = landmark.cov.tolist()
        p00c, p01c, p11c = p00 + c00, p01 + c01, p11 + c11  # the shared position blocks
        S = [
            [h11 * h11 * p00c + 2.0 * h11 * h12 * p01c + h12 * h12 * p11c, 0.0],
            [0.0, h21 * h21 * p00c + 2.0 * h21 * h22 * p01c + h22 * h22 * p11c],
        ]
        S[0][1] = S[1][0] = (
            h11 * h21 * p00c
            + (h11 * h22 + h12 * h21) * p01c
            + h12 * h22 * p11c
            + h11 * p02
            + h12 * p12
        )
        S[1][1] += 2.0 * h21 * p02 + 2.0 * h22 * p12 + p22
        S[0][0] += float(range_sigmas(r_hat, self._coefficients)) ** 2  # a float: faster math
        S[1][1] += self._coefficients[3]
        determinant = S[0][0] * S[1][1] - S[0][1] * S[1][0]
        phi_hat = math.atan2(delta_y, delta_x) - theta
        d2 = []
        for r, phi in zip(ranges, bearings, strict=True):
            nu_r = r - r_hat
            nu_phi = (phi - phi_hat + math.pi) % (2.0 * math.pi) - math.pi
            d2.append(
                (S[1][1] * nu_r * nu_r - 2.0 * S[0][1] * nu_r * nu_phi + S[0][0] * nu_phi * nu_phi)
                / determinant
            )
        return d2

    def _start(self, slot: int, distance: float, bearing: float) -> None:
        mean, cov = new_landmark(
            self._belief.pose, self._belief.cov, distance, bearing, self._coefficients
        )
        key = landmark_key(self._next_landmark)
        self._next_landmark += 1
        self._landmarks[slot] = _Landmark(key, mean, cov)
        self._map = None
        self._values[key] = mean

    def _restart(self, slot: int, distance: float, bearing: float) -> None:
        """Drop the landmark's factors (iSAM2 removes a variable left without factors) and
        start it anew from this measurement, under a new key."""
        old = self._landmarks[slot]
        for factor in old.factors:
            factor.alive = False
            if factor.index >= 0:
                self._removed.append(factor.index)
        self._pending = [
            entry for entry in self._pending if entry[1] is None or entry[1].slot != slot
        ]
        self._values.pop(old.key, None)
        self._start(slot, distance, bearing)

    def _range_sigma(self, record: _Factor, pose: np.ndarray) -> float:
        """sigma_r / sqrt(n) of ``record``'s factor at the range predicted from ``pose`` (3,)."""
        m_x, m_y = self._landmarks[record.slot].mean.tolist()
        x, y, _theta = pose.tolist()
        r_hat = math.hypot(m_x - x, m_y - y)
        return float(range_sigmas(r_hat, self._coefficients)) / math.sqrt(record.count)

    def _factor(self, record: _Factor) -> gtsam.NonlinearFactor:
        """The factor of ``record``'s accepted measurements: their mean, sigma / sqrt(n)."""
        count, distance, bearing = record.mean()
        return measurement_factor(
            record.step,
            self._landmarks[record.slot].key,
            bearing,
            distance,
            self._bearing_sigma / math.sqrt(count),
            record.sigma_r,
        )

    def _solve(self) -> None:
        """One incremental solve: what is pending, with the recent factors re-weighted at the
        current estimate; then the estimate and its marginals from the result."""
        entries, removed = self._reweighted(REWEIGHT_TOLERANCE)
        batch = self._solved_step + 1  # the first step this solve adds
        self._update(self._pending + entries, self._values, self._removed + removed)
        self._pending, self._values, self._removed = [], {}, []
        self._pending_steps = 0
        self._refresh()
        for _round in range(MAX_CORRECTIONS):
            entries, removed = self._reweighted(CORRECTION_TOLERANCE, regate=False, since=batch)
            if not entries:
                break
            self._update(entries, {}, removed)
            self._refresh()

    def _update(
        self,
        entries: list[tuple[gtsam.NonlinearFactor, _Factor | None]],
        values: dict[int, gtsam.Pose2 | np.ndarray],
        removed: list[int],
    ) -> None:
        graph = gtsam.NonlinearFactorGraph()
        for factor, _record in entries:
            graph.add(factor)
        initial = gtsam.Values()
        for key, value in values.items():
            initial.insert(key, value)
        try:
            result = self._isam.update(graph, initial, removed)
        except RuntimeError as error:
            raise EstimatorError(f"isam2: the incremental solve failed: {error}") from None
        self._solved_step = self._step
        for (_factor, record), index in zip(entries, result.getNewFactorsIndices(), strict=True):
            if record is not None:
                record.index = index
                self._landmarks[record.slot].in_graph += 1
                self._recent.append(record)

    def _reweighted(
        self, tolerance: float, *, regate: bool = True, since: int = 0
    ) -> tuple[list[tuple[gtsam.NonlinearFactor, _Factor]], list[int]]:
        """The factors of the last :data:`REWEIGHT_WINDOW` steps re-evaluated at the current
        estimate: under ``gated`` association each measurement kept if its residual passes the
        gate, d^2 = nu^T Q^-1 nu, and sigma_r at the predicted range. Returns the factors to
        add for those whose measurements changed or whose sigma_r moved by more than
        ``tolerance`` (relative), and the indices of the factors they replace. Without
        ``regate`` the measurements stay as they are; only the factors from step ``since`` on,
        and those of young landmarks (at most :data:`YOUNG_LANDMARK` factors), are looked
        at."""
        window_start = self._step - REWEIGHT_WINDOW
        recent, others = [], []  # looked at now; kept for a later solve
        # per record looked at: the row of its pose (each step's read once from iSAM2), its
        # landmark's slot, its sigma_r; per measurement z and whether the factor holds it (one
        # pass over the window: it holds some hundred records and is read at every solve)
        rows: dict[int, int] = {}
        positions, pose_rows, record_slots, sigmas = [], [], [], []
        ranges, bearings, before, sizes = [], [], [], []
        for record in self._recent:
            if not record.alive or record.step <= window_start:
                continue  # dropped: its landmark restarted, or it left the window for good
            young = self._landmarks[record.slot].in_graph <= YOUNG_LANDMARK
            # a factor whose pose is not solved yet waits for the solve that adds it
            if record.step > self._solved_step or (record.step < since and not young):
                others.append(record)
                continue
            recent.append(record)
            row = rows.get(record.step)
            if row is None:
                pose = self._isam.calculateEstimatePose2(pose_key(record.step))
                row = rows[record.step] = len(positions)
                positions.append((pose.x(), pose.y(), pose.theta()))
            pose_rows.append(row)
            record_slots.append(record.slot)
            sigmas.append(record.sigma_r)
            sizes.append(len(record.ranges))
            ranges += record.ranges
            bearings += record.bearings
            before += record.accepted
        if not recent:
            self._recent = others
            return [], []
        sizes = np.array(sizes)
        owner = np.repeat(np.arange(len(recent)), sizes)  # the record of each measurement
        means = np.zeros((len(self._labels.ids), 2))  # by slot
        for slot, landmark in self._landmarks.items():
            means[slot] = landmark.mean
        r_hat, nu_r, nu_phi = predicted(
            np.array(positions)[np.array(pose_rows)[owner]],
            means[np.array(record_slots)[owner]],
            np.array(ranges),
            np.array(bearings),
        )
        before = np.array(before, dtype=bool)
        accepted = before
        if self._gated and regate:
            d2 = squared_distances(nu_r, nu_phi, r_hat, self._coefficients)
            accepted = d2 <= self.association_config.gate
        count = np.bincount(owner, accepted, minlength=len(recent))
        changed = np.bincount(owner, accepted != before, minlength=len(recent)) > 0
        first_member = np.cumsum(sizes) - sizes
        with np.errstate(divide="ignore", invalid="ignore"):
            sigma = range_sigmas(r_hat[first_member], self._coefficients) / np.sqrt(count)
            moved = np.abs(sigma / np.array(sigmas) - 1.0) > tolerance
        redo = (changed | ((count > 0) & moved)).tolist()
        count, sigma, accepted = count.tolist(), sigma.tolist(), accepted.tolist()
        first_member, sizes = first_member.tolist(), sizes.tolist()
        entries, removed, kept = [], [], []
        for i, record in enumerate(recent):
            if not redo[i]:
                kept.append(record)
                continue
            landmark = self._landmarks[record.slot]
            if record.index >= 0 and landmark.in_graph == 1 and not count[i]:
                kept.append(record)  # a landmark keeps its last factor: it stays in the graph
                continue
            if record.index >= 0:
                removed.append(record.index)
                record.index = -1
                landmark.in_graph -= 1
            record.accept(accepted[first_member[i] : first_member[i] + sizes[i]])
            if count[i]:
                record.sigma_r = sigma[i]
                entries.append((self._factor(record), record))
            else:
                kept.append(record)  # no factor now; the gate may take it back
        self._recent = others + kept
        return entries, removed

    def _refresh(self) -> None:
        """The current pose and the landmarks, with their marginals, from iSAM2."""
        key = pose_key(self._step)
        self._map = None
        self._belief.set(
            pose_array(self._isam.calculateEstimatePose2(key)),
            self._isam.marginalCovariance(key),
        )
        for landmark in self._landmarks.values():
            landmark.mean = np.asarray(
                self._isam.calculateEstimatePoint2(landmark.key), dtype=np.float64
            )
            landmark.cov = symmetric(self._isam.marginalCovariance(landmark.key))
