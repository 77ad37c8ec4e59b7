"""JCBB association for EKF-SLAM (``estimators._ekf_jcbb``): the incremental joint Mahalanobis
distance against the dense formula, the branch and bound against an exhaustive search, a
clustered map where nearest neighbour picks the wrong landmarks and joint compatibility the
right ones, the ambiguity and new-landmark safeguards, FastSLAM's refusal."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import estimators
from estimators import _ekf_jcbb, _ekf_kernels, models
from estimators.association import (
    JCBB,
    NEW_LANDMARK,
    REJECTED,
    UNKNOWN,
    UPDATE,
    Association,
    Observations,
    Outcomes,
    chi_square_threshold,
    joint_gates,
)
from estimators.config import MapParameters
from estimators.errors import ParameterError

COEFFICIENTS = models.measurement_coefficients(0.01, 0.005, 0.01, "std")
GATE = chi_square_threshold(0.99)
NEW = chi_square_threshold(0.99999)
CAPACITY = 8  # landmarks


def clustered_state(pose_y_std: float = 0.2):
    """Three landmarks in a row 0.3 m apart, 2 m ahead of the estimated pose (0, 0, 0), with
    a pose uncertain sideways (sigma_y = ``pose_y_std``) and well-known landmarks."""
    mu = np.zeros(3 + 2 * CAPACITY)
    mu[3:9] = [2.0, -0.3, 2.0, 0.0, 2.0, 0.3]
    Sigma = np.zeros((mu.shape[0], mu.shape[0]))
    Sigma[:9, :9] = np.diag([1e-4, pose_y_std**2, 1e-6] + [1e-4] * 6)
    return mu, Sigma


def observe(pose, points):
    """Noise-free (ranges, bearings) of ``points`` (n, 2) seen from ``pose``."""
    z = np.array([models.measurement(np.asarray(pose, float), p) for p in np.asarray(points)])
    return z[:, 0].copy(), z[:, 1].copy()


def jcbb_update(mu, Sigma, n, ranges, bearings, *, ambiguity=4.0, repeated=False):
    k = len(ranges)
    outcomes = Outcomes.empty((k,))
    tally = np.zeros((CAPACITY, 3), dtype=np.int64)
    n = _ekf_jcbb.update(
        mu,
        Sigma,
        n,
        tally,
        Observations(ranges, bearings, np.full(k, -1)),
        COEFFICIENTS,
        COEFFICIENTS,
        Association(JCBB, GATE, NEW, 3, ambiguity, repeated),
        joint_gates(0.99, k),
        outcomes,
    )
    return n, outcomes


def test_nearest_neighbour_is_wrong_joint_compatibility_right():
    """The robot is really 0.3 m to the right of its estimate: each landmark's detection
    looks like its left neighbour's prediction. Nearest neighbour (``unknown``) pairs the
    detections of landmarks 0, 1 with landmarks 1, 2; only the hypothesis that pairs all three
    with their own landmarks is jointly compatible with all three detections."""
    truth = (0.0, -0.3, 0.0)
    mu, Sigma = clustered_state()
    ranges, bearings = observe(truth, mu[3:9].reshape(3, 2))
    outcomes = Outcomes.empty((3,))
    _ekf_kernels.update(
        mu.copy(),
        Sigma.copy(),
        3,
        np.zeros((CAPACITY, 3), dtype=np.int64),
        Observations(ranges, bearings, np.full(3, -1)),
        COEFFICIENTS,
        Association(UNKNOWN, GATE, NEW, 3),
        outcomes,
    )
    assert outcomes.slots[:2].tolist() == [1, 2]  # nearest neighbour: wrong
    n, outcomes = jcbb_update(mu, Sigma, 3, ranges, bearings)
    assert n == 3
    assert outcomes.action.tolist() == [UPDATE] * 3
    assert outcomes.slots.tolist() == [0, 1, 2]
    assert mu[1] == pytest.approx(-0.3, abs=0.01)  # the pose moved to the truth


def test_two_equally_good_hypotheses_are_rejected_as_ambiguous():
    """Detections of landmarks 0 and 1 only: shifted onto 1 and 2 they fit as well (better,
    with no pose error to explain), so no pairing is trusted and nothing starts."""
    mu, Sigma = clustered_state()
    ranges, bearings = observe((0.0, -0.3, 0.0), mu[3:7].reshape(2, 2))
    before = mu.copy()
    n, outcomes = jcbb_update(mu, Sigma, 3, ranges, bearings)
    assert n == 3 and outcomes.action.tolist() == [REJECTED, REJECTED]
    assert np.array_equal(mu, before)
    n, outcomes = jcbb_update(mu, Sigma, 3, ranges, bearings, ambiguity=0.0)
    assert outcomes.slots.tolist() == [1, 2]  # without the safeguard: the better fit


def dense_d2(mu, Sigma, n, ranges, bearings, pairs) -> float:
    """nu_H^T (H_H Sigma H_H^T + Q_H)^-1 nu_H with dense stacked matrices."""
    dim = 3 + 2 * n
    nu, rows, Q = [], [], []
    for j, i in pairs:
        m = mu[3 + 2 * i : 5 + 2 * i]
        z_hat = models.measurement(mu[:3], m)
        nu.append(models.wrap_angles(np.array([ranges[j], bearings[j]]) - z_hat))
        H_x, H_m = models.measurement_jacobians(mu[:3], m)
        H = np.zeros((2, dim))
        H[:, :3] = H_x
        H[:, 3 + 2 * i : 5 + 2 * i] = H_m
        rows.append(H)
        Q.append(models.measurement_noise(z_hat[0], COEFFICIENTS))
    v = np.concatenate(nu)
    H = np.vstack(rows)
    Q_H = np.zeros((2 * len(pairs),) * 2)
    for a, q in enumerate(Q):
        Q_H[2 * a : 2 * a + 2, 2 * a : 2 * a + 2] = q
    S = H @ Sigma[:dim, :dim] @ H.T + Q_H
    return float(v @ np.linalg.solve(S, v))


def random_map(seed: int, n: int = 4, k: int = 3):
    rng = np.random.default_rng(seed)
    mu = np.zeros(3 + 2 * CAPACITY)
    mu[:3] = [0.1, -0.2, 0.3]
    mu[3 : 3 + 2 * n] = rng.uniform(-2.0, 2.0, 2 * n)
    A = rng.normal(size=(3 + 2 * n, 3 + 2 * n)) * 0.05
    Sigma = np.zeros((mu.shape[0], mu.shape[0]))
    Sigma[: 3 + 2 * n, : 3 + 2 * n] = A @ A.T + 1e-3 * np.eye(3 + 2 * n)
    seen = rng.choice(n, size=k, replace=False)
    points = mu[3 : 3 + 2 * n].reshape(n, 2)[seen] + rng.normal(0.0, 0.08, (k, 2))
    ranges, bearings = observe(mu[:3] + rng.normal(0.0, 0.05, 3), points)
    return mu, Sigma, ranges, bearings


@pytest.mark.parametrize("seed", range(4))
def test_incremental_joint_distance_equals_dense(seed):
    n = 4
    mu, Sigma, ranges, bearings = random_map(seed, n)
    d2, nu, H, S, _, _ = _ekf_jcbb._compatibility(
        mu, Sigma, n, ranges, bearings, COEFFICIENTS, np.inf
    )
    pairs = [(0, 2), (1, 0), (2, 3)]
    k = len(ranges)
    L, w, X = np.zeros((2 * k, 2 * k)), np.zeros(2 * k), np.zeros((2 * k, 2))
    pair_j, pair_i = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
    total = 0.0
    for p, (j, i) in enumerate(pairs):
        total += _ekf_jcbb._extend(Sigma, nu, H, S, pair_j, pair_i, p, j, i, L, w, X)
        pair_j[p], pair_i[p] = j, i
        assert total == pytest.approx(dense_d2(mu, Sigma, n, ranges, bearings, pairs[: p + 1]))
    assert d2[0, 2] == pytest.approx(dense_d2(mu, Sigma, n, ranges, bearings, pairs[:1]))


def exhaustive(mu, Sigma, n, ranges, bearings):
    """The mutually exclusive, individually and jointly compatible hypothesis with the most
    pairings and the smallest D^2, by enumerating all of them."""
    k = len(ranges)
    gates = joint_gates(0.99, k)
    best = (-1, np.inf, None)
    for choice in itertools.product(range(-1, n), repeat=k):
        taken = [i for i in choice if i >= 0]
        if len(set(taken)) < len(taken):
            continue
        pairs = [(j, i) for j, i in enumerate(choice) if i >= 0]
        if any(dense_d2(mu, Sigma, n, ranges, bearings, [pair]) > GATE for pair in pairs):
            continue
        d2 = dense_d2(mu, Sigma, n, ranges, bearings, pairs) if pairs else 0.0
        if d2 > gates[len(pairs)]:
            continue
        if (len(pairs), -d2) > (best[0], -best[1]):
            best = (len(pairs), d2, choice)
    return list(best[2])


@pytest.mark.parametrize("seed", range(12))
def test_branch_and_bound_finds_the_exhaustive_optimum(seed):
    n = 4
    mu, Sigma, ranges, bearings = random_map(seed, n)
    association = Association(JCBB, GATE, NEW, 3, 0.0, False)
    paired, _ = _ekf_jcbb.associate(
        mu,
        Sigma,
        n,
        Observations(ranges, bearings, np.full(3, -1)),
        COEFFICIENTS,
        association,
        joint_gates(0.99, 3),
    )
    assert paired.tolist() == exhaustive(mu, Sigma, n, ranges, bearings)


def test_new_landmarks_only_far_from_the_map_or_beside_a_taken_one():
    """A lone detection of an unmapped pole 0.3 m beside a mapped one does not start a
    landmark (it could be the mapped one); seen together with the mapped pole it does; a
    detection far from every landmark does; repeated detections of one new pole start one."""
    mu, Sigma = clustered_state(pose_y_std=0.075)  # beside: d^2 about 15, past the gate
    n = 1  # only the first landmark, at (2, -0.3), is mapped
    beside = np.array([[2.0, -0.6]])
    ranges, bearings = observe((0.0, 0.0, 0.0), beside)
    n, outcomes = jcbb_update(mu, Sigma, n, ranges, bearings)
    assert n == 1 and outcomes.action.tolist() == [REJECTED]
    ranges, bearings = observe((0.0, 0.0, 0.0), [[2.0, -0.3], [2.0, -0.6]])
    n, outcomes = jcbb_update(mu, Sigma, n, ranges, bearings)
    assert outcomes.action.tolist() == [UPDATE, NEW_LANDMARK] and n == 2
    far = [[-1.0, 2.0], [-1.0, 2.0]]
    ranges, bearings = observe((0.0, 0.0, 0.0), far)
    n, outcomes = jcbb_update(mu, Sigma, n, ranges, bearings, repeated=True)
    assert outcomes.action.tolist() == [NEW_LANDMARK, REJECTED] and n == 3
    assert mu[7:9] == pytest.approx([-1.0, 2.0], abs=1e-3)


def test_repeated_detections_of_one_landmark_update_it_together():
    mu, Sigma = clustered_state(pose_y_std=0.05)
    ranges, bearings = observe((0.0, 0.0, 0.0), [[2.0, 0.0], [2.0, 0.0]])
    _, alone = jcbb_update(mu.copy(), Sigma.copy(), 3, ranges, bearings, repeated=False)
    assert sorted(alone.slots.tolist())[1] != 1  # one landmark takes one of them at most
    _, both = jcbb_update(mu, Sigma, 3, ranges, bearings, repeated=True)
    assert both.slots.tolist() == [1, 1] and both.action.tolist() == [UPDATE, UPDATE]


@pytest.mark.parametrize(
    "name", [n for n in estimators.names() if "association" in estimators.parameters(n)]
)
def test_only_ekf_takes_jcbb(name):
    """FastSLAM refuses it (per-particle ``unknown`` is its label-free mode), the factor
    graphs too (no per-hypothesis association)."""
    if name == "ekf":
        estimators.make(name, association="jcbb")
        return
    try:
        estimators.make(name)
    except estimators.MissingDependencyError:
        pytest.skip(f"{name} needs an optional dependency")
    with pytest.raises(ParameterError, match=r"association: .*'jcbb'"):
        estimators.make(name, association="jcbb")


def test_repeated_detections_is_a_boolean():
    with pytest.raises(ParameterError, match="repeated_detections: expected true or false"):
        estimators.make("ekf", association="jcbb", repeated_detections=1)


def test_jcbb_has_its_own_new_landmark_quantile():
    """``jcbb`` starts landmarks past ``jcbb_new_landmark_probability``'s quantile, ``unknown``
    past ``new_landmark_probability``'s; each is refused below the gate, by its name."""
    values = {"new_landmark_probability": 0.99999, "jcbb_new_landmark_probability": 0.999}
    jcbb = MapParameters(association="jcbb", **values).association_config
    unknown = MapParameters(association="unknown", **values).association_config
    assert jcbb.new_threshold == pytest.approx(13.8155, abs=1e-3)
    assert unknown.new_threshold == pytest.approx(23.0259, abs=1e-3)
    for name in values:
        with pytest.raises(ParameterError, match=name):
            MapParameters(association="jcbb", gate_probability=0.99, **{name: 0.9})
