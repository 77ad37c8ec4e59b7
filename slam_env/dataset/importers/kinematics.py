"""Planar kinematics the importers share: exact unicycle integration of piecewise-constant
velocity commands and interpolation of poses (angle wrapping and the relative motion between
poses are :mod:`slam_env.se2`'s).

Poses are (x [m], y [m], theta [rad]) with theta counter-clockwise from x.
"""

from __future__ import annotations

import numpy as np

from slam_env.se2 import wrap_angles


def unicycle_arc(
    theta: np.ndarray, v: np.ndarray, omega: np.ndarray, duration: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Displacement (dx, dy) in the world frame of a unicycle that starts with heading
    ``theta`` and drives ``duration`` seconds at constant forward velocity ``v`` and turn rate
    ``omega``: the exact arc, with no small-angle branch (``np.sinc`` is exact at 0).

    In the start frame the arc is forward = d sin(phi)/phi, left = d (1 - cos phi)/phi with
    d = v duration and phi = omega duration; ``(1 - cos phi)/phi`` is written as
    ``(phi/2) sinc(phi/2)^2`` to avoid cancellation. All arguments broadcast; returns two
    arrays of the broadcast shape.
    """
    distance = v * duration
    phi = omega * duration
    forward = distance * np.sinc(phi / np.pi)
    left = distance * 0.5 * phi * np.sinc(phi / (2.0 * np.pi)) ** 2
    cos, sin = np.cos(theta), np.sin(theta)
    return forward * cos - left * sin, forward * sin + left * cos


def integrate_commands(
    times: np.ndarray, v: np.ndarray, omega: np.ndarray, query: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate zero-order-hold velocity commands exactly.

    Args:
        times: (N,) non-decreasing command times [s]; command i holds on [times[i], times[i+1]).
        v: (N,) forward velocities [m/s]; omega: (N,) turn rates [rad/s].
        query: (Q,) times in [times[0], times[-1]] at which to report the pose.

    Returns:
        poses: (Q, 3) the pose at each query time in the frame of the pose at ``times[0]``
        (theta unwrapped, i.e. the accumulated turn), and travelled: (Q,) the path length
        integral of v [m] from ``times[0]``.
    """
    durations = np.diff(times)
    theta = np.concatenate(([0.0], np.cumsum(omega[:-1] * durations)))
    dx, dy = unicycle_arc(theta[:-1], v[:-1], omega[:-1], durations)
    x = np.concatenate(([0.0], np.cumsum(dx)))
    y = np.concatenate(([0.0], np.cumsum(dy)))
    distance = np.concatenate(([0.0], np.cumsum(v[:-1] * durations)))
    index = np.clip(np.searchsorted(times, query, side="right") - 1, 0, times.shape[0] - 1)
    remaining = query - times[index]
    qx, qy = unicycle_arc(theta[index], v[index], omega[index], remaining)
    poses = np.stack(
        (x[index] + qx, y[index] + qy, theta[index] + omega[index] * remaining), axis=1
    )
    return poses, distance[index] + v[index] * remaining


def interpolate_poses(
    times: np.ndarray, poses: np.ndarray, query: np.ndarray, max_gap: float
) -> np.ndarray:
    """Linear interpolation of poses, the heading on the circle.

    Args:
        times: (N,) non-decreasing sample times [s]; poses: (N, 3) samples.
        query: (Q,) times.
        max_gap: [s] a query between two samples further apart than this gets NaN.

    Returns:
        (Q, 3) poses, heading wrapped to (-pi, pi]; NaN outside [times[0], times[-1]] and
        inside gaps longer than ``max_gap`` (the truth is unknown there; it is not
        extrapolated).
    """
    result = np.full((query.shape[0], 3), np.nan)
    if times.shape[0] == 0:
        return result
    heading = np.unwrap(poses[:, 2])
    result[:, 0] = np.interp(query, times, poses[:, 0])
    result[:, 1] = np.interp(query, times, poses[:, 1])
    result[:, 2] = wrap_angles(np.interp(query, times, heading))
    after = np.clip(np.searchsorted(times, query, side="left"), 0, times.shape[0] - 1)
    before = np.clip(after - 1, 0, None)
    exact = times[after] == query
    gap = times[after] - times[before]
    unknown = (query < times[0]) | (query > times[-1]) | (~exact & (gap > max_gap))
    result[unknown] = np.nan
    return result
