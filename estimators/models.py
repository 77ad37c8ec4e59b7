"""Motion and measurement models with analytic Jacobians (thesis 4.3, 4.4, with the errata of
docs/errata.md corrected), and the noise models that turn the thesis' parameters into covariances.

Each model exists twice, sharing one implementation:

* scalar kernels (``*_kernel``), numba-compiled functions of floats returning tuples of floats
  (named where they hold more than a point: :class:`LandmarkJacobian`, :class:`Innovation`),
  which the filters' compiled update loops inline (``inline="always"``: no call, no reference
  counting of array arguments, no allocation);
* array functions (``measurement``, ``measurement_jacobians``, ...) on numpy arrays, the public
  API for users and tests, built on the kernels.

Conventions: a pose is (x [m], y [m], theta [rad]) in the map frame, theta counter-clockwise from
the x axis; a measurement z = (r [m], phi [rad]) with phi in the robot frame; angles are wrapped
to (-pi, pi].

Noise readings. The thesis tabulates sigma^2 (variances) but states "15% of r" and bearing
noise "0.1 to 0.3 radians", which only make sense as standard deviations. Every noise parameter
is therefore read according to ``noise_reading``:

* ``"std"`` (default): the value is a standard deviation, sigma = value (absolute parameters)
  or sigma = value * x (relative parameters, x the range or the distance moved);
* ``"variance"``: the value is a variance in SI units, sigma^2 = value or sigma^2 = value * x.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from estimators.errors import MeasurementError

NOISE_READINGS = ("std", "variance")


# ---------------------------------------------------------------------------------------------
# what the scalar kernels return


class LandmarkJacobian(NamedTuple):
    """H_m = dh/dm (4.7, corrected) = [[h11, h12], [h21, h22]]; the pose Jacobian (4.8,
    corrected) is H_x = [[-h11, -h12, 0], [-h21, -h22, -1]]."""

    h11: float
    h12: float
    h21: float
    h22: float


class Innovation(NamedTuple):
    """What a measurement z = (r, phi) of a landmark m says, seen from a pose x.

    Attributes:
        nu_r, nu_phi: nu = z - h(x, m) [m, rad], the bearing wrapped.
        H: H_m at (x, m), a :class:`LandmarkJacobian`.
        var_r, var_phi: the diagonal of Q (5.4) at the predicted range [m^2, rad^2].
        valid: False for a landmark on the robot (no bearing); the other fields are then
            placeholders (zero nu and H, unit variances).
    """

    nu_r: float
    nu_phi: float
    H: LandmarkJacobian
    var_r: float
    var_phi: float
    valid: bool


# ---------------------------------------------------------------------------------------------
# scalar kernels


# a landmark closer than this to the predicted robot position carries no usable bearing
MIN_PREDICTED_RANGE = 1e-6

# atan on [0, 0.66]: t + t^3 P(t^2) / Q(t^2), Cephes' atan.c (Moshier 1992), relative error
# about 1e-16; larger arguments are reduced with tan(pi/4), tan(3 pi/8) and their low-order bits
_ATAN_P = (
    -8.750608600031904122785e-01,
    -1.615753718733365076637e01,
    -7.500855792314704667340e01,
    -1.228866684490136173410e02,
    -6.485021904942025371773e01,
)
_ATAN_Q = (
    2.485846490142306297962e01,
    1.650270098316988542046e02,
    4.328810604912902668951e02,
    4.853903996359136964868e02,
    1.945506571482613964425e02,
)
_TAN_3PI_8 = 2.41421356237309504880
_PI_2_LOW = 6.123233995736765886130e-17  # pi/2 - float(pi/2)


@njit(cache=True, inline="always")
def _atan_of_non_negative(t):
    """atan(t) for t >= 0 (Cephes' reduction and rational approximation)."""
    if t > _TAN_3PI_8:
        base, low, t = 0.5 * math.pi, _PI_2_LOW, -1.0 / t
    elif t > 0.66:
        base, low, t = 0.25 * math.pi, 0.5 * _PI_2_LOW, (t - 1.0) / (t + 1.0)
    else:
        base, low = 0.0, 0.0
    z = t * t
    p = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    q = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z + _ATAN_Q[4]
    return base + (t * z * p / q + t + low)


@njit(cache=True, inline="always")
def atan2_kernel(y, x):
    """atan2(y, x) within 2 ulp of ``math.atan2`` (signed zeros included), about twice as fast
    in the compiled loops, where the range-bearing model is the hottest call: the ratio of the
    smaller to the larger magnitude, its arctangent, then the octant."""
    ax, ay = abs(x), abs(y)
    if ax >= ay:
        angle = _atan_of_non_negative(ay / ax) if ax > 0.0 else 0.0
    else:
        angle = 0.5 * math.pi - _atan_of_non_negative(ax / ay)
    if math.copysign(1.0, x) < 0.0:
        angle = math.pi - angle
    return math.copysign(angle, y)


@njit(cache=True, inline="always")
def wrap_angle_kernel(angle):
    """``angle`` wrapped to (-pi, pi]; a branch for the common one-turn case, the (slower)
    modulo otherwise."""
    if -math.pi < angle <= math.pi:
        return angle
    if math.pi < angle <= 3.0 * math.pi:
        return angle - 2.0 * math.pi
    if -3.0 * math.pi < angle <= -math.pi:
        return angle + 2.0 * math.pi
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


@njit(cache=True, inline="always")
def range_bearing_kernel(x, y, theta, m_x, m_y):
    """h(x, m_i) of (4.4)-(4.6), corrected: r = |delta|, phi = atan2(delta_y, delta_x) - theta.

    Returns (r, phi, delta_x, delta_y, q) with q = r^2, the pieces the Jacobians need too.
    """
    delta_x = m_x - x
    delta_y = m_y - y
    q = delta_x * delta_x + delta_y * delta_y
    r = math.sqrt(q)
    phi = wrap_angle_kernel(atan2_kernel(delta_y, delta_x) - theta)
    return r, phi, delta_x, delta_y, q


@njit(cache=True, inline="always")
def landmark_jacobian_kernel(delta_x, delta_y, r, q):
    """H_m of (4.7), corrected: [[dx/r, dy/r], [-dy/q, dx/q]], a :class:`LandmarkJacobian`.

    The pose Jacobian (4.8), corrected, follows from it: H_x = [-H_m | (0, -1)^T].
    """
    inverse_q = 1.0 / q
    inverse_r = r * inverse_q
    return LandmarkJacobian(
        delta_x * inverse_r, delta_y * inverse_r, -delta_y * inverse_q, delta_x * inverse_q
    )


@njit(cache=True, inline="always")
def inverse_range_bearing_kernel(x, y, theta, r, phi):
    """The inverse measurement model m = g^-1(x, z): the landmark seen at (r, phi) from pose x.

    Returns (m_x, m_y, c, s) with (c, s) = (cos, sin)(theta + phi) for the Jacobians:
    J_x = dm/dx = [[1, 0, -r s], [0, 1, r c]], J_z = dm/dz = [[c, -r s], [s, r c]].
    """
    c = math.cos(theta + phi)
    s = math.sin(theta + phi)
    return x + r * c, y + r * s, c, s


@njit(cache=True, inline="always")
def innovation_kernel(x, y, theta, m_x, m_y, r, phi, coefficients):
    """The :class:`Innovation` of z = (r, phi) against the landmark (m_x, m_y) seen from the
    pose (x, y, theta); ``coefficients`` (4,) of Q (:func:`measurement_coefficients`). Not
    ``valid`` for a landmark closer than ``MIN_PREDICTED_RANGE`` to the robot, which gives no
    bearing."""
    r_hat, phi_hat, delta_x, delta_y, q = range_bearing_kernel(x, y, theta, m_x, m_y)
    if r_hat < MIN_PREDICTED_RANGE:
        return Innovation(0.0, 0.0, LandmarkJacobian(0.0, 0.0, 0.0, 0.0), 1.0, 1.0, False)
    var_r, var_phi = measurement_variances_kernel(r_hat, coefficients)
    H = landmark_jacobian_kernel(delta_x, delta_y, r_hat, q)
    return Innovation(r - r_hat, wrap_angle_kernel(phi - phi_hat), H, var_r, var_phi, True)


@njit(cache=True, inline="always")
def new_landmark_covariance_kernel(r, c, s, var_r, var_phi):
    """J_z Q J_z^T (2, 2) as (S00, S01, S11): the covariance a landmark seen at z = (r, phi)
    inherits from the measurement noise Q = diag(var_r, var_phi), with J_z of
    :func:`inverse_range_bearing_kernel` and (c, s) = (cos, sin)(theta + phi)."""
    rs2 = r * r * var_phi
    return c * c * var_r + s * s * rs2, c * s * (var_r - rs2), s * s * var_r + c * c * rs2


@njit(cache=True, inline="always")
def odometry_motion_kernel(x, y, theta, u_x, u_y, u_theta):
    """g(u, x) of the odometry model: the motion u = (dx, dy, dtheta), measured in the frame of
    the previous pose, composed onto the pose x.

    Returns (x', y', theta', c, s) with (c, s) = (cos, sin)(theta) for the Jacobians:
    G = dg/dx = [[1, 0, -s dx - c dy], [0, 1, c dx - s dy], [0, 0, 1]],
    V = dg/du = [[c, -s, 0], [s, c, 0], [0, 0, 1]].
    """
    c = math.cos(theta)
    s = math.sin(theta)
    return (
        x + c * u_x - s * u_y,
        y + s * u_x + c * u_y,
        wrap_angle_kernel(theta + u_theta),
        c,
        s,
    )


@njit(cache=True, inline="always")
def move_forward_kernel(x, y, theta, d):
    """g(x) of the move-forward model (4.2), corrected: x' = x + (d cos theta, +d sin theta, 0).

    Returns (x', y', theta', c, s); G (4.3), corrected, is [[1, 0, -d s], [0, 1, +d c], [0, 0, 1]].
    """
    c = math.cos(theta)
    s = math.sin(theta)
    return x + d * c, y + d * s, theta, c, s


@njit(cache=True, inline="always")
def measurement_variances_kernel(r, coefficients):
    """Diagonal of Q (5.4) at range ``r``: the predicted range in updates and gates, the
    measured range when a landmark is initialised.

    ``coefficients`` (4,) = (a, b, c, var_phi) from :func:`measurement_coefficients`:
    sigma_r^2 = a r^2 + b r + c, sigma_phi^2 = var_phi.
    """
    var_r = coefficients[0] * r * r + coefficients[1] * r + coefficients[2]
    return var_r, coefficients[3]


@njit(cache=True, inline="always")
def odometry_variances_kernel(u_x, u_y, u_theta, coefficients):
    """Diagonal of the odometry noise covariance M (in the previous pose frame) for the motion u.

    ``coefficients`` (8,) from :func:`odometry_coefficients`, with D = |(dx, dy)| and
    T = |dtheta|: sigma_dx^2 = sigma_dy^2 = c0 D^2 + c1 D + c6 and
    sigma_dtheta^2 = (c2 T + c3 D)^2 + c4 T + c5 D + c7, where c6 and c7 are the step's extra
    variances (zero, or what the data says beyond the model: ``config.MotionConfig.for_step``).
    """
    distance_sq = u_x * u_x + u_y * u_y
    distance = math.sqrt(distance_sq)
    turn = abs(u_theta)
    var_xy = coefficients[0] * distance_sq + coefficients[1] * distance + coefficients[6]
    std_theta = coefficients[2] * turn + coefficients[3] * distance
    var_theta = (
        std_theta * std_theta
        + coefficients[4] * turn
        + coefficients[5] * distance
        + coefficients[7]
    )
    return var_xy, var_xy, var_theta


# ---------------------------------------------------------------------------------------------
# noise parameters -> kernel coefficients


def measurement_coefficients(
    range_noise: float, bearing_noise: float, min_range_noise: float, noise_reading: str
) -> np.ndarray:
    """Coefficients (4,) of Q for :func:`measurement_variances_kernel`.

    ``"std"``: sigma_r = range_noise * r (plus ``min_range_noise`` [m] in quadrature),
    sigma_phi = bearing_noise [rad]. ``"variance"``: sigma_r^2 = range_noise * r [m^2] (plus
    ``min_range_noise``^2), sigma_phi^2 = bearing_noise [rad^2].
    """
    floor = min_range_noise**2
    if noise_reading == "std":
        return np.array([range_noise**2, 0.0, floor, bearing_noise**2])
    return np.array([0.0, range_noise, floor, bearing_noise])


def odometry_coefficients(
    motion_noise: float, turn_noise: float, drift_noise: float, noise_reading: str
) -> np.ndarray:
    """Coefficients (8,) of the odometry noise M for :func:`odometry_variances_kernel` (the last
    two, a step's extra variances, zero).

    With D the distance moved [m] and T the angle turned [rad] in the step, the odometry error
    is zero-mean Gaussian, independent per component, in the frame of the previous pose:

    * ``"std"``: sigma_dx = sigma_dy = motion_noise * D and
      sigma_dtheta = turn_noise * T + drift_noise * D: standard deviations proportional to the
      motion, as in the odometry model of Probabilistic Robotics (Thrun et al. 2005, 5.4: rotation
      noise from rotation and from translation, translation noise from translation), written for
      a robot that also steps sideways; the simulator's slip noise has exactly this form;
    * ``"variance"``: sigma_dx^2 = sigma_dy^2 = motion_noise * D and
      sigma_dtheta^2 = turn_noise * T + drift_noise * D: variances growing linearly with the
      motion, a random walk per metre and per radian.
    """
    if noise_reading == "std":
        return np.array([motion_noise**2, 0.0, turn_noise, drift_noise, 0.0, 0.0, 0.0, 0.0])
    return np.array([0.0, motion_noise, 0.0, 0.0, turn_noise, drift_noise, 0.0, 0.0])


def move_forward_coefficients(
    motion_noise: float, heading_noise: float, noise_reading: str
) -> np.ndarray:
    """Diagonal (3,) of R (5.2) of the move-forward model: (sigma_x^2, sigma_y^2,
    sigma_theta^2), absolute per step; ``motion_noise`` [m] and ``heading_noise`` [rad] are
    standard deviations (``"std"``) or variances (``"variance"``)."""
    if noise_reading == "std":
        return np.array([motion_noise**2, motion_noise**2, heading_noise**2])
    return np.array([motion_noise, motion_noise, heading_noise])


# ---------------------------------------------------------------------------------------------
# array API


def _vector(value, size: int, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise MeasurementError(f"{name}: expected {size} numbers: {error}") from None
    if array.shape != (size,):
        raise MeasurementError(f"{name}: expected shape ({size},), got {array.shape}")
    return array


def wrap_angles(angles: np.ndarray | float) -> np.ndarray:
    """``angles`` [rad] (an array of any shape, or a scalar) wrapped to (-pi, pi], as float64."""
    return np.pi - np.mod(np.pi - np.asarray(angles, dtype=np.float64), 2.0 * np.pi)


def measurement(pose, landmark) -> np.ndarray:
    """z = h(x, m_i) (4.4)-(4.6), corrected. pose (3,), landmark (2,) -> z (2,) = (r, phi)."""
    x, y, theta = _vector(pose, 3, "pose")
    m_x, m_y = _vector(landmark, 2, "landmark")
    r, phi, _, _, _ = range_bearing_kernel(x, y, theta, m_x, m_y)
    return np.array([r, phi])


def measurement_jacobians(pose, landmark) -> tuple[np.ndarray, np.ndarray]:
    """(H_x (2, 3), H_m (2, 2)) of h at (pose (3,), landmark (2,)): (4.8) and (4.7), corrected."""
    x, y, theta = _vector(pose, 3, "pose")
    m_x, m_y = _vector(landmark, 2, "landmark")
    r, _, delta_x, delta_y, q = range_bearing_kernel(x, y, theta, m_x, m_y)
    h11, h12, h21, h22 = landmark_jacobian_kernel(delta_x, delta_y, r, q)
    H_m = np.array([[h11, h12], [h21, h22]])
    H_x = np.array([[-h11, -h12, 0.0], [-h21, -h22, -1.0]])
    return H_x, H_m


def inverse_measurement(pose, z) -> np.ndarray:
    """m = g^-1(x, z): the landmark (2,) seen at z (2,) = (r, phi) from pose (3,)."""
    x, y, theta = _vector(pose, 3, "pose")
    r, phi = _vector(z, 2, "z")
    m_x, m_y, _, _ = inverse_range_bearing_kernel(x, y, theta, r, phi)
    return np.array([m_x, m_y])


def inverse_measurement_jacobians(pose, z) -> tuple[np.ndarray, np.ndarray]:
    """(J_x (2, 3), J_z (2, 2)) of the inverse model at (pose (3,), z (2,))."""
    x, y, theta = _vector(pose, 3, "pose")
    r, phi = _vector(z, 2, "z")
    _, _, c, s = inverse_range_bearing_kernel(x, y, theta, r, phi)
    return np.array([[1.0, 0.0, -r * s], [0.0, 1.0, r * c]]), np.array([[c, -r * s], [s, r * c]])


def odometry_motion(pose, u) -> np.ndarray:
    """x' = g(u, x) of the odometry model: pose (3,), u (3,) = (dx, dy, dtheta) -> pose (3,)."""
    x, y, theta = _vector(pose, 3, "pose")
    u_x, u_y, u_theta = _vector(u, 3, "u")
    x, y, theta, _, _ = odometry_motion_kernel(x, y, theta, u_x, u_y, u_theta)
    return np.array([x, y, theta])


def odometry_jacobians(pose, u) -> tuple[np.ndarray, np.ndarray]:
    """(G (3, 3) = dg/dx, V (3, 3) = dg/du) of the odometry model at (pose (3,), u (3,))."""
    _, _, theta = _vector(pose, 3, "pose")
    u_x, u_y, _ = _vector(u, 3, "u")
    c, s = math.cos(theta), math.sin(theta)
    G = np.array([[1.0, 0.0, -s * u_x - c * u_y], [0.0, 1.0, c * u_x - s * u_y], [0.0, 0.0, 1.0]])
    V = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return G, V


def move_forward_motion(pose, d: float) -> np.ndarray:
    """x' = g(x) of the move-forward model (4.2), corrected: pose (3,), step d [m] -> pose (3,)."""
    x, y, theta = _vector(pose, 3, "pose")
    x, y, theta, _, _ = move_forward_kernel(x, y, theta, float(d))
    return np.array([x, y, theta])


def move_forward_jacobian(pose, d: float) -> np.ndarray:
    """G (3, 3) of the move-forward model (4.3), corrected (+d cos theta in row 2)."""
    _, _, theta = _vector(pose, 3, "pose")
    return np.array(
        [[1.0, 0.0, -d * math.sin(theta)], [0.0, 1.0, d * math.cos(theta)], [0.0, 0.0, 1.0]]
    )


def measurement_noise(r: float, coefficients: np.ndarray) -> np.ndarray:
    """Q (2, 2) (5.4) for a measurement at range r, from :func:`measurement_coefficients`."""
    var_r, var_phi = measurement_variances_kernel(float(r), np.asarray(coefficients, np.float64))
    return np.diag([var_r, var_phi])


def odometry_noise(u, coefficients: np.ndarray) -> np.ndarray:
    """M (3, 3), the covariance of the odometry u (3,) in the previous pose frame, from
    :func:`odometry_coefficients`; the pose-space motion noise is R = V M V^T."""
    u_x, u_y, u_theta = _vector(u, 3, "u")
    return np.diag(
        odometry_variances_kernel(u_x, u_y, u_theta, np.asarray(coefficients, np.float64))
    )
