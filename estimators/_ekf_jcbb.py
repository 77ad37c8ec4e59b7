"""Joint compatibility branch and bound (JCBB, Neira & Tardos 2001) for EKF-SLAM, compiled.

A step's k measurements z_1..z_k are associated together: a hypothesis pairs some of them with
distinct mapped landmarks (mutual exclusion) and leaves the others unpaired. It is *jointly
compatible* when the stacked innovation nu_H = (nu_1, .., nu_p) of its p pairings, with the
covariance S_H = H_H Sigma H_H^T + Q_H of the stacked five-column Jacobians, passes
D_H^2 = nu_H^T S_H^-1 nu_H <= chi^2_{2p}(gate_probability). Individual compatibility (each
pairing alone inside the chi-square gate, 2 dof) prunes the candidates; the branch and bound
searches, measurement by measurement (fewest candidates first), for the jointly compatible
hypothesis with the most pairings and, among those, the smallest D_H^2. A branch is cut when
its pairings plus the measurements still to come that have candidates cannot reach the best
count. D_H^2 grows incrementally: S_H's Cholesky factor gains two rows per pairing (a forward
substitution with the cross-covariances H_a Sigma H_b^T and the Cholesky factor of the 2x2
Schur complement), so a node costs O(p^2), never a refactorisation.

Two safeguards of this package on top (``docs/estimators.md``, "jcbb"):

* **ambiguity**: a pairing of the best hypothesis is used only if every other jointly
  compatible hypothesis with as many pairings that treats that measurement differently has a
  D_H^2 larger by more than ``ambiguity_margin`` (a likelihood ratio of
  exp(ambiguity_margin / 2)); on landmarks standing closer together than the sensor resolves,
  the measurement is rejected instead of updating a neighbour;
* **new landmarks**: an unpaired measurement starts a landmark only if, for every landmark, its
  d^2 exceeds the new-landmark threshold (as ``unknown``), or that landmark is paired with
  another measurement of the step whose point is distinct from this one's (mutual exclusion:
  two detections of one step, farther apart than the measurement noise allows for one point,
  are two landmarks). So a landmark next to a mapped one is started when both are seen
  together, and never from a lone detection near a mapped landmark (no duplicate of a pole).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from estimators._ekf_kernels import (
    CURRENT,
    _initialise_landmark,
    _innovation,
    _jacobians,
    _update_landmark,
)
from estimators._linalg import inverse_2x2, quadratic_form
from estimators.association import (
    NEW_LANDMARK,
    REJECTED,
    UPDATE,
    count_acceptance,
    start_tally,
)
from estimators.models import (
    inverse_range_bearing_kernel,
    measurement_variances_kernel,
    new_landmark_covariance_kernel,
)

MAX_NODES = 20_000
"""Branches the search expands in one step at most; past it the best hypothesis found so far
is used (a safeguard for steps with many measurements among many close landmarks: the search
is exponential in the worst case; on MRCLAM 6 and a gutmann recording it expands at most
146 in a step, 5 to 10 on average)."""


@njit(cache=True, inline="always")
def _cross_covariance(Sigma, landmark_a, H_a, landmark_b, H_b):
    """H_a Sigma H_b^T (2x2, as (c00, c01, c10, c11)) of the five-column Jacobians
    H = [H_x, 0, H_m, 0] (4.7, 4.8 corrected) of two measurements of landmarks a and b, with
    H_m = H_a, H_b (``LandmarkJacobian``)."""
    a11, a12, a21, a22 = H_a
    b11, b12, b21, b22 = H_b
    offset_a = 3 + 2 * landmark_a
    offset_b = 3 + 2 * landmark_b
    index_a = (0, 1, 2, offset_a, offset_a + 1)
    index_b = (0, 1, 2, offset_b, offset_b + 1)
    rows_a = ((-a11, -a12, 0.0, a11, a12), (-a21, -a22, -1.0, a21, a22))
    rows_b = ((-b11, -b12, 0.0, b11, b12), (-b21, -b22, -1.0, b21, b22))
    c00 = c01 = c10 = c11 = 0.0
    for q in range(5):
        t0 = 0.0
        t1 = 0.0
        for s in range(5):
            sigma = Sigma[index_a[q], index_b[s]]
            t0 += sigma * rows_b[0][s]
            t1 += sigma * rows_b[1][s]
        c00 += rows_a[0][q] * t0
        c01 += rows_a[0][q] * t1
        c10 += rows_a[1][q] * t0
        c11 += rows_a[1][q] * t1
    return c00, c01, c10, c11


@njit(cache=True)
def _compatibility(mu, Sigma, n, ranges, bearings, coefficients, gate):
    """Individual compatibility of the k measurements with the n landmarks.

    Returns d2 (k, n) (inf where a landmark lies on the robot), nu (k, n, 2), H_m (k, n, 4),
    S (k, n, 3) (s00, s01, s11), and per measurement its candidates (k, n) int64, the
    landmarks with d2 <= gate by increasing d2, and their count (k,)."""
    k = ranges.shape[0]
    d2 = np.full((k, n), np.inf)
    nu = np.zeros((k, n, 2))
    H = np.zeros((k, n, 4))
    S = np.ones((k, n, 3))
    candidates = np.empty((k, n), dtype=np.int64)
    counts = np.zeros(k, dtype=np.int64)
    for j in range(k):
        for i in range(n):
            innovation = _innovation(mu, Sigma, i, ranges[j], bearings[j], coefficients)
            measurement = innovation.measurement
            if not measurement.valid:
                continue
            d2[j, i] = quadratic_form(
                inverse_2x2(innovation.S), measurement.nu_r, measurement.nu_phi
            )
            nu[j, i, 0] = measurement.nu_r
            nu[j, i, 1] = measurement.nu_phi
            for e in range(4):
                H[j, i, e] = measurement.H[e]
            S[j, i, 0], S[j, i, 1], S[j, i, 2] = innovation.S
        order = np.argsort(d2[j], kind="mergesort")
        for i in order:
            if d2[j, i] > gate:
                break
            candidates[j, counts[j]] = i
            counts[j] += 1
    return d2, nu, H, S, candidates, counts


@njit(cache=True)
def _extend(Sigma, nu, H, S, pair_j, pair_i, p, j, i, L, w, X):
    """D_H^2 of the hypothesis of ``p`` pairings (pair_j, pair_i), whose Cholesky factor L and
    whitened innovation w fill their leading 2p rows, extended by pairing (j, i).

    Writes the candidate rows 2p, 2p + 1 of L and w (kept only if the caller keeps the pairing)
    and returns the increase of D^2, or inf where the Schur complement is not positive
    definite. X: (2k, 2) scratch for L^-1 B, B the cross-covariances with the new pairing."""
    size = 2 * p
    H_new = (H[j, i, 0], H[j, i, 1], H[j, i, 2], H[j, i, 3])
    for a in range(p):
        ja = pair_j[a]
        ia = pair_i[a]
        H_a = (H[ja, ia, 0], H[ja, ia, 1], H[ja, ia, 2], H[ja, ia, 3])
        c00, c01, c10, c11 = _cross_covariance(Sigma, ia, H_a, i, H_new)
        X[2 * a, 0] = c00
        X[2 * a, 1] = c01
        X[2 * a + 1, 0] = c10
        X[2 * a + 1, 1] = c11
    # forward substitution L X = B, in place
    for row in range(size):
        x0 = X[row, 0]
        x1 = X[row, 1]
        for q in range(row):
            x0 -= L[row, q] * X[q, 0]
            x1 -= L[row, q] * X[q, 1]
        X[row, 0] = x0 / L[row, row]
        X[row, 1] = x1 / L[row, row]
    d00, d01, d11 = S[j, i, 0], S[j, i, 1], S[j, i, 2]
    v0, v1 = nu[j, i, 0], nu[j, i, 1]
    for q in range(size):
        d00 -= X[q, 0] * X[q, 0]
        d01 -= X[q, 0] * X[q, 1]
        d11 -= X[q, 1] * X[q, 1]
        v0 -= X[q, 0] * w[q]
        v1 -= X[q, 1] * w[q]
    if not d00 > 0.0:
        return np.inf
    l00 = math.sqrt(d00)
    l10 = d01 / l00
    rest = d11 - l10 * l10
    if not rest > 0.0:
        return np.inf
    l11 = math.sqrt(rest)
    for q in range(size):
        L[size, q] = X[q, 0]
        L[size + 1, q] = X[q, 1]
    L[size, size] = l00
    L[size, size + 1] = 0.0
    L[size + 1, size] = l10
    L[size + 1, size + 1] = l11
    w0 = v0 / l00
    w1 = (v1 - l10 * w0) / l11
    w[size] = w0
    w[size + 1] = w1
    return w0 * w0 + w1 * w1


@njit(cache=True, inline="always")
def _excluded(pair_j, pair_i, p, j, i, distinct):
    """Whether landmark i, taken by one of the hypothesis's p pairings, cannot also take
    measurement j (they are distinct)."""
    for a in range(p):
        if pair_i[a] == i and distinct[pair_j[a], j]:
            return True
    return False


@njit(cache=True)
def _search(Sigma, nu, H, S, candidates, counts, n, joint_gates, distinct, margin_needed):
    """The branch and bound over the hypotheses (module docstring). ``distinct`` (k, k): which
    measurements cannot be of one landmark (mutual exclusion; a landmark takes several
    measurements of a step only where they are not distinct). A branch that can at best tie
    the most pairings found is also cut once its D^2 exceeds the best's by more than
    ``margin_needed``: it can neither win nor make a pairing ambiguous.

    Returns (slot (k,) int64: the landmark paired with each measurement in the best
    hypothesis, -1 unpaired; margin (k,): for a paired measurement, the smallest excess of
    D_H^2 over the best's among the hypotheses with as many pairings that treat it differently,
    inf if there is none; nodes expanded)."""
    k = counts.shape[0]
    order = np.argsort(counts, kind="mergesort")
    # measurements from each level on that could still be paired: the bound
    pairable = np.zeros(k + 1, dtype=np.int64)
    for level in range(k - 1, -1, -1):
        pairable[level] = pairable[level + 1] + (1 if counts[order[level]] > 0 else 0)
    width = 1
    for j in range(k):
        width = max(width, counts[j] + 1)
    L = np.zeros((2 * k, 2 * k))
    w = np.zeros(2 * k)
    X = np.zeros((2 * k, 2))
    D2 = np.zeros(k + 1)  # D_H^2 of the hypothesis's leading p pairings
    pair_j = np.empty(k, dtype=np.int64)
    pair_i = np.empty(k, dtype=np.int64)
    position = np.zeros(k + 1, dtype=np.int64)  # next candidate to try at each level
    pushed = np.zeros(k + 1, dtype=np.bool_)
    chosen = np.empty(k, dtype=np.int64)  # candidate position per measurement, counts[j] = none
    best_chosen = np.full(k, -1, dtype=np.int64)
    best_p = -1
    best_D2 = np.inf
    # smallest D^2 of the hypotheses with best_p pairings, per measurement and choice
    alternatives = np.full((k, width), np.inf)
    p = 0
    level = 0
    nodes = 0
    while level >= 0:
        if level == k:
            if p > best_p:
                best_p = p
                best_D2 = np.inf
                alternatives[:, :] = np.inf
            if p == best_p:
                for j in range(k):
                    alternatives[j, chosen[j]] = min(alternatives[j, chosen[j]], D2[p])
                if D2[p] < best_D2:
                    best_D2 = D2[p]
                    best_chosen[:] = chosen
        else:
            j = order[level]
            descended = False
            at_best = p + pairable[level] <= best_p  # this branch can at most tie
            if at_best and D2[p] > best_D2 + margin_needed:
                position[level] = counts[j] + 1
            while position[level] < counts[j] and nodes < MAX_NODES:
                c = position[level]
                position[level] += 1
                i = candidates[j, c]
                if _excluded(pair_j, pair_i, p, j, i, distinct):
                    continue
                nodes += 1
                increase = _extend(Sigma, nu, H, S, pair_j, pair_i, p, j, i, L, w, X)
                if D2[p] + increase <= joint_gates[p + 1]:
                    D2[p + 1] = D2[p] + increase
                    pair_j[p] = j
                    pair_i[p] = i
                    p += 1
                    chosen[j] = c
                    pushed[level] = True
                    level += 1
                    position[level] = 0
                    descended = True
                    break
            if descended:
                continue
            if position[level] == counts[j]:  # then the branch leaving z_j unpaired
                position[level] = counts[j] + 1
                if p + pairable[level + 1] >= best_p and nodes < MAX_NODES:
                    nodes += 1
                    chosen[j] = counts[j]
                    pushed[level] = False
                    level += 1
                    position[level] = 0
                    continue
        # this level is done: back to its parent, undoing the parent's pairing
        level -= 1
        if level >= 0 and pushed[level]:
            p -= 1
            pushed[level] = False
    slot = np.full(k, -1, dtype=np.int64)
    margin = np.full(k, np.inf)
    for j in range(k):
        c = best_chosen[j]
        if 0 <= c < counts[j]:
            slot[j] = candidates[j, c]
            for other in range(counts[j] + 1):
                if other != c:
                    margin[j] = min(margin[j], alternatives[j, other] - best_D2)
    return slot, margin, nodes


@njit(cache=True, inline="always")
def _point(mu, r, phi, coefficients):
    """The point (m_x, m_y) seen at z = (r, phi) from the pose mu[:3] and its covariance from
    the measurement noise alone, J_z Q J_z^T (S00, S01, S11)."""
    m_x, m_y, c, s = inverse_range_bearing_kernel(mu[0], mu[1], mu[2], r, phi)
    var_r, var_phi = measurement_variances_kernel(r, coefficients)
    return m_x, m_y, new_landmark_covariance_kernel(r, c, s, var_r, var_phi)


@njit(cache=True)
def _distinct(mu, ranges, bearings, coefficients, gate, repeated):
    """(k, k) bool: which measurements of the step are of distinct landmarks. Without
    ``repeated`` detections every two are (a landmark gives one detection per step); with
    them, two are where their points are farther apart than their noise allows for one point:
    the Mahalanobis distance of the difference under both measurements' noise (J_z Q J_z^T
    each; the pose is common to both) exceeds the gate."""
    k = ranges.shape[0]
    distinct = np.ones((k, k), dtype=np.bool_)
    for a in range(k):
        distinct[a, a] = False
    if not repeated:
        return distinct
    for a in range(k):
        ax, ay, (a00, a01, a11) = _point(mu, ranges[a], bearings[a], coefficients)
        for b in range(a + 1, k):
            bx, by, (b00, b01, b11) = _point(mu, ranges[b], bearings[b], coefficients)
            s00, s01, s11 = a00 + b00, a01 + b01, a11 + b11
            dx, dy = ax - bx, ay - by
            d2 = (s11 * dx * dx - 2.0 * s01 * dx * dy + s00 * dy * dy) / (s00 * s11 - s01 * s01)
            distinct[a, b] = distinct[b, a] = d2 > gate
    return distinct


@njit(cache=True)
def _refresh_distances(mu, Sigma, n, r, phi, coefficients, d2):
    """d2 (n,) of z = (r, phi) to every landmark, recomputed from the current state."""
    for i in range(n):
        innovation = _innovation(mu, Sigma, i, r, phi, coefficients)
        if innovation.measurement.valid:
            nu = innovation.measurement
            d2[i] = quadratic_form(inverse_2x2(innovation.S), nu.nu_r, nu.nu_phi)


@njit(cache=True, inline="always")
def _is_new(j, d2, paired, distinct, new_threshold):
    """Whether unpaired measurement j starts a landmark: every landmark within the new-landmark
    threshold of it is taken by another measurement of the step, distinct from j."""
    for i in range(d2.shape[1]):
        if d2[j, i] <= new_threshold:
            taken = False
            for other in range(paired.shape[0]):
                if paired[other] == i:
                    if not distinct[j, other]:
                        return False
                    taken = True
            if not taken:
                return False
    return True


@njit(cache=True)
def _associate(mu, Sigma, n, ranges, bearings, coefficients, association, joint_gates):
    """The best hypothesis for the k measurements against the n landmarks: (paired (k,) int64,
    margin (k,), as :func:`_search`; d2 (k, n); distinct (k, k))."""
    d2, nu, H, S, candidates, counts = _compatibility(
        mu, Sigma, n, ranges, bearings, coefficients, association.gate
    )
    distinct = _distinct(mu, ranges, bearings, coefficients, association.gate, association.repeated)
    paired, margin, _ = _search(
        Sigma, nu, H, S, candidates, counts, n, joint_gates, distinct, association.ambiguity
    )
    return paired, margin, d2, distinct


@njit(cache=True)
def associate(mu, Sigma, n_landmarks, observations, coefficients, association, joint_gates):
    """JCBB's best hypothesis for ``observations`` against the state, changing nothing:
    (paired (k,) int64: the landmark paired with each measurement, -1 none; margin (k,): its
    ambiguity margin, inf where no alternative comes close)."""
    paired, margin, _, _ = _associate(
        mu,
        Sigma,
        n_landmarks,
        observations.ranges,
        observations.bearings,
        coefficients,
        association,
        joint_gates,
    )
    return paired, margin


@njit(cache=True)
def update(
    mu,
    Sigma,
    n_landmarks,
    tally,
    observations,
    coefficients,
    association_coefficients,
    association,
    joint_gates,
    outcomes,
    jacobian_mode=CURRENT,
    point=None,
):
    """EKF-SLAM's update (``_ekf_kernels.update``) with ``jcbb`` association: the step's
    measurements associated jointly (module docstring), then sequential EKF updates (3.17-3.19,
    Joseph form) with the pairings in measurement order, then the new landmarks.

    Args:
        mu, Sigma, n_landmarks, tally, coefficients, outcomes, jacobian_mode, point: as
            ``_ekf_kernels.update`` (association judges by the current estimate's Jacobians)
            (capacity for n_landmarks + k landmarks); ``observations.targets`` is ignored.
        association_coefficients: (4,) of the Q that association uses (joint compatibility,
            new landmarks, distinct detections): ``MeasurementConfig.white_coefficients``, the
            noise of a re-observation (a landmark's range bias is in its estimate already).
        association: the rule (``association.Association``): ``gate`` (individual
            compatibility), ``new_threshold``, ``ambiguity``, ``repeated``.
        joint_gates: (k + 1,) chi^2_{2p}(gate_probability) for p = 0..k pairings.

    Returns the number of landmarks after the update.
    """
    jacobians = _jacobians(mu, jacobian_mode, point)
    ranges, bearings = observations.ranges, observations.bearings
    action, nis, slots = outcomes.action, outcomes.nis, outcomes.slots
    k = ranges.shape[0]
    n = n_landmarks
    paired, margin, d2, distinct = _associate(
        mu, Sigma, n, ranges, bearings, association_coefficients, association, joint_gates
    )
    for j in range(k):
        nis[j] = np.nan
        slots[j] = -1
        action[j] = REJECTED
        if paired[j] >= 0 and margin[j] > association.ambiguity:
            action[j] = UPDATE
            slots[j] = paired[j]
    P = np.empty((mu.shape[0], 2))
    K = np.empty((mu.shape[0], 2))
    updated = False
    for j in range(k):
        if action[j] == UPDATE:
            landmark = slots[j]
            d2_now = _update_landmark(
                mu,
                jacobians,
                Sigma,
                3 + 2 * n,
                landmark,
                ranges[j],
                bearings[j],
                coefficients,
                P,
                K,
            )
            updated = True
            if np.isfinite(d2_now):
                count_acceptance(tally[landmark])
                nis[j] = d2_now
            else:
                action[j] = REJECTED
                slots[j] = -1
    for j in range(k):
        if paired[j] >= 0:
            continue
        if updated:  # "far" is judged from the pose this step's pairings corrected
            _refresh_distances(
                mu, Sigma, n, ranges[j], bearings[j], association_coefficients, d2[j]
            )
        if _is_new(j, d2, paired, distinct, association.new_threshold):
            action[j] = NEW_LANDMARK
            for other in range(j):  # one landmark from repeated detections of a new one
                if action[other] == NEW_LANDMARK and not distinct[j, other]:
                    action[j] = REJECTED
                    break
    for j in range(k):
        if action[j] == NEW_LANDMARK:
            var_r, var_phi = measurement_variances_kernel(ranges[j], coefficients)
            _initialise_landmark(
                mu, jacobians, Sigma, 5 + 2 * n, 3 + 2 * n, ranges[j], bearings[j], var_r, var_phi
            )
            start_tally(tally[n])
            slots[j] = n
            n += 1
    return n
