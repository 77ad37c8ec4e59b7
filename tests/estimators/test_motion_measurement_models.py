"""The motion and measurement models: values against independent formulas, every analytic
Jacobian against central finite differences, the noise readings."""

from __future__ import annotations

import math

import numpy as np
import pytest

import estimators
from estimators import models

_TAN_3PI_8 = math.tan(3 * math.pi / 8)

RNG = np.random.default_rng(20260101)
POSES = [np.array([x, y, t]) for x, y, t in RNG.uniform([-1.5, -1, -3], [1.5, 1, 3], (6, 3))]
LANDMARKS = [np.array(p) for p in RNG.uniform([-2, -2], [2, 2], (6, 2))]


def numeric_jacobian(function, point: np.ndarray, *, angular_last: bool = True) -> np.ndarray:
    """Central differences of ``function`` (vector -> vector) at ``point``; an angular last
    output (a heading, a bearing) is differenced wrapped."""
    step = 1e-6
    columns = []
    for i in range(point.size):
        offset = np.zeros_like(point)
        offset[i] = step
        difference = function(point + offset) - function(point - offset)
        if angular_last:
            difference[-1] = models.wrap_angles(difference[-1])
        columns.append(difference / (2 * step))
    return np.array(columns).T


def test_wrap_angle_range():
    angles = np.linspace(-10, 10, 1001)
    wrapped = models.wrap_angles(np.append(angles, [math.pi, -math.pi, 3 * math.pi]))
    assert np.all(wrapped > -math.pi) and np.all(wrapped <= math.pi)
    assert np.allclose(np.cos(wrapped[:-3]), np.cos(angles))
    assert wrapped[-3] == math.pi and wrapped[-2] == math.pi
    assert models.wrap_angle_kernel(-math.pi) == math.pi


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("landmark", LANDMARKS[:3])
def test_measurement_model_value(pose, landmark):
    """h (4.4, corrected): range and bearing against a direct construction in the robot frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    local = np.array([[c, s], [-s, c]]) @ (landmark - pose[:2])
    r, phi = models.measurement(pose, landmark)
    assert r == pytest.approx(np.hypot(*local))
    assert phi == pytest.approx(math.atan2(local[1], local[0]))


def test_bearing_uses_atan2_in_all_quadrants():
    pose = np.zeros(3)
    for landmark, bearing in [((1, 1), 45), ((-1, 1), 135), ((-1, -1), -135), ((1, -1), -45)]:
        assert models.measurement(pose, landmark)[1] == pytest.approx(math.radians(bearing))


def test_atan2_kernel_matches_the_library_atan2():
    """The kernels' own atan2 is within 2 ulp of math.atan2 in every octant, over magnitudes
    from 1e-9 to 1e9, on the axes and with signed zeros."""
    y = RNG.normal(size=20_000) * np.exp(RNG.uniform(-20, 20, 20_000))
    x = RNG.normal(size=20_000) * np.exp(RNG.uniform(-20, 20, 20_000))
    specials = [(0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (-0.0, 1.0), (1.0, 0.0), (-1.0, 0.0),
                (0.0, 0.0), (-0.0, -0.0), (1.0, 1.0), (-1.0, -1.0), (1e-300, 1.0), (1.0, 1e-300),
                (3.0, 3.0 * _TAN_3PI_8), (0.66, 1.0), (1.0, 0.66)]  # fmt: skip
    for a, b in [*zip(y.tolist(), x.tolist(), strict=True), *specials]:
        expected = math.atan2(a, b)
        got = models.atan2_kernel(a, b)
        assert abs(got - expected) <= 2 * math.ulp(expected), (a, b)
        assert math.copysign(1.0, got) == math.copysign(1.0, expected), (a, b)


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("landmark", LANDMARKS)
def test_measurement_jacobians_against_finite_differences(pose, landmark):
    H_x, H_m = models.measurement_jacobians(pose, landmark)
    assert np.allclose(
        H_x, numeric_jacobian(lambda p: models.measurement(p, landmark), pose), atol=1e-6
    )
    assert np.allclose(
        H_m, numeric_jacobian(lambda m: models.measurement(pose, m), landmark), atol=1e-6
    )
    # the corrected signs of docs/errata.md
    delta = landmark - pose[:2]
    q = delta @ delta
    assert H_m[1, 1] == pytest.approx(delta[0] / q)
    assert H_x[1].tolist() == pytest.approx([delta[1] / q, -delta[0] / q, -1.0])


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("z", [np.array([1.3, 0.7]), np.array([0.9, -2.1])])
def test_inverse_measurement_model_and_jacobians(pose, z):
    m = models.inverse_measurement(pose, z)
    assert models.measurement(pose, m) == pytest.approx(z)
    J_x, J_z = models.inverse_measurement_jacobians(pose, z)
    numeric_x = numeric_jacobian(
        lambda p: models.inverse_measurement(p, z), pose, angular_last=False
    )
    numeric_z = numeric_jacobian(
        lambda v: models.inverse_measurement(pose, v), z, angular_last=False
    )
    assert np.allclose(J_x, numeric_x, atol=1e-6)
    assert np.allclose(J_z, numeric_z, atol=1e-6)


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("u", [np.array([0.05, 0.01, 0.1]), np.array([-0.02, 0.03, -0.4])])
def test_odometry_model_and_jacobians(pose, u):
    moved = models.odometry_motion(pose, u)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    assert moved[:2] == pytest.approx(pose[:2] + np.array([[c, -s], [s, c]]) @ u[:2])
    assert moved[2] == pytest.approx(models.wrap_angles(pose[2] + u[2]))
    G, V = models.odometry_jacobians(pose, u)
    assert np.allclose(G, numeric_jacobian(lambda p: models.odometry_motion(p, u), pose), atol=1e-6)
    assert np.allclose(V, numeric_jacobian(lambda v: models.odometry_motion(pose, v), u), atol=1e-6)


@pytest.mark.parametrize("pose", POSES)
def test_move_forward_model_and_jacobian(pose):
    d = 0.03
    moved = models.move_forward_motion(pose, d)
    # corrected (4.2): forward along the heading, counter-clockwise theta
    step = np.array([d * math.cos(pose[2]), d * math.sin(pose[2]), 0.0])
    assert moved == pytest.approx(pose + step)
    G = models.move_forward_jacobian(pose, d)
    assert np.allclose(
        G, numeric_jacobian(lambda p: models.move_forward_motion(p, d), pose), atol=1e-6
    )
    assert G[1, 2] == pytest.approx(d * math.cos(pose[2]))


def test_measurement_noise_readings():
    std = models.measurement_coefficients(0.15, 0.2, 0.01, "std")
    Q = models.measurement_noise(2.0, std)
    assert Q[0, 0] == pytest.approx((0.15 * 2.0) ** 2 + 0.01**2)
    assert Q[1, 1] == pytest.approx(0.2**2)
    variance = models.measurement_coefficients(0.15, 0.2, 0.01, "variance")
    Q = models.measurement_noise(2.0, variance)
    assert Q[0, 0] == pytest.approx(0.15 * 2.0 + 0.01**2)
    assert Q[1, 1] == pytest.approx(0.2)
    assert Q[0, 1] == 0.0


def test_odometry_noise_readings():
    u = np.array([0.03, 0.04, -0.2])  # D = 0.05, T = 0.2
    M = models.odometry_noise(u, models.odometry_coefficients(0.1, 0.2, 0.3, "std"))
    assert np.diag(M) == pytest.approx([0.005**2, 0.005**2, (0.2 * 0.2 + 0.3 * 0.05) ** 2])
    M = models.odometry_noise(u, models.odometry_coefficients(0.1, 0.2, 0.3, "variance"))
    assert np.diag(M) == pytest.approx([0.1 * 0.05, 0.1 * 0.05, 0.2 * 0.2 + 0.3 * 0.05])
    R = models.move_forward_coefficients(0.01, 0.02, "std")
    assert R == pytest.approx([1e-4, 1e-4, 4e-4])


def test_model_functions_reject_wrong_shapes():
    with pytest.raises(ValueError, match="pose"):
        models.measurement(np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="landmark"):
        models.measurement(np.zeros(3), np.zeros(3))
    with pytest.raises(estimators.MeasurementError, match="pose: expected 3 numbers"):
        models.measurement(["x", "y", "theta"], np.zeros(2))
