"""Compiled per-step kernels of the active task: the belief observation and the information
terms of the reward, each one call per env step (a step has about 250 us at the 4,000 steps/s
the task aims for, where a dozen small numpy calls would take it all). The definitions are
those of :mod:`slam_env.active.observations` and :mod:`slam_env.active.rewards`; the tests check
them against independent numpy computations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def slot_of_labels(landmark_ids, pole_ids, slots):
    """slots[i] = the index j with pole_ids[j] == landmark_ids[i], -1 where none; n and the map
    are a handful of landmarks, so a linear search."""
    for i in range(landmark_ids.shape[0]):
        slots[i] = -1
        for j in range(pole_ids.shape[0]):
            if pole_ids[j] == landmark_ids[i]:
                slots[i] = j
                break


@njit(cache=True)
def _log_sigma(variance, low, high):
    value = 0.5 * math.log10(variance) if variance > 1e-300 else low
    if not value >= low:  # also NaN
        return low
    return min(value, high)


@njit(cache=True)
def _clip(value, low, high):
    if not value >= low:
        return low
    return min(value, high)


@njit(cache=True)
def belief_features(
    pose,
    pose_cov,
    landmarks,
    landmark_covs,
    slots,
    last_seen,
    time,
    pan,
    range_scale,
    seen_horizon,
    pan_scale,
    log_low,
    log_high,
    range_high,
    out_landmarks,
    out_robot,
):
    """Fill ``out_landmarks`` (n, 6) and ``out_robot`` (3,) (float32) with the belief
    observation (``slam_env.active.observations``): per slot mapped, sin and cos of the
    bearing relative to the camera axis, range * range_scale, log10 sigma, time since last
    seen / seen_horizon; then log10 of the position and heading sigmas and pan * pan_scale.
    ``slots`` (m,) the slot of each estimated landmark (-1: none)."""
    n = out_landmarks.shape[0]
    for j in range(n):
        for k in range(5):
            out_landmarks[j, k] = 0.0
        since = (time - last_seen[j]) / seen_horizon
        out_landmarks[j, 5] = min(since, 1.0) if since == since else 1.0
    x, y, axis = pose[0], pose[1], pose[2] + pan
    for i in range(slots.shape[0]):
        j = slots[i]
        if j < 0:
            continue
        dx = landmarks[i, 0] - x
        dy = landmarks[i, 1] - y
        relative = math.atan2(dy, dx) - axis
        sine, cosine = math.sin(relative), math.cos(relative)
        out_landmarks[j, 0] = 1.0
        out_landmarks[j, 1] = sine if sine == sine else 0.0
        out_landmarks[j, 2] = cosine if cosine == cosine else 0.0
        out_landmarks[j, 3] = _clip(math.hypot(dx, dy) * range_scale, 0.0, range_high)
        variance = landmark_covs[i, 0, 0] + landmark_covs[i, 1, 1]
        out_landmarks[j, 4] = _log_sigma(variance, log_low, log_high)
    out_robot[0] = _log_sigma(pose_cov[0, 0] + pose_cov[1, 1], log_low, log_high)
    out_robot[1] = _log_sigma(pose_cov[2, 2], log_low, log_high)
    out_robot[2] = _clip(pan * pan_scale, -1.0, 1.0)


@njit(cache=True)
def _log_det_3x3(P, f0, f1, f2):
    """log det(P + diag(f0, f1, f2)) of a symmetric (3, 3) P; -inf if not positive."""
    a, b, c = P[0, 0] + f0, 0.5 * (P[0, 1] + P[1, 0]), 0.5 * (P[0, 2] + P[2, 0])
    d, e = P[1, 1] + f1, 0.5 * (P[1, 2] + P[2, 1])
    g = P[2, 2] + f2
    det = a * (d * g - e * e) - b * (b * g - e * c) + c * (b * e - d * c)
    return math.log(det) if det > 0.0 else -np.inf


@njit(cache=True)
def _log_det_2x2(P, floor):
    b = 0.5 * (P[0, 1] + P[1, 0])
    det = (P[0, 0] + floor) * (P[1, 1] + floor) - b * b
    return math.log(det) if det > 0.0 else -np.inf


@njit(cache=True)
def information_terms(
    previous_pose_cov,
    previous_ids,
    previous_covs,
    pose_cov,
    ids,
    covs,
    pose_floor,
    landmark_floor,
):
    """(position_gain [m^2], map_gain [m^2], pose_logdet_gain, entropy_gain [nats],
    new_landmarks) of one step (``slam_env.active.rewards``); floors are variances: pose_floor
    (3,), landmark_floor."""
    position_gain = (
        previous_pose_cov[0, 0] + previous_pose_cov[1, 1] - pose_cov[0, 0] - pose_cov[1, 1]
    )
    f0, f1, f2 = pose_floor[0], pose_floor[1], pose_floor[2]
    logdet_gain = _log_det_3x3(previous_pose_cov, f0, f1, f2) - _log_det_3x3(pose_cov, f0, f1, f2)
    entropy_gain = 0.5 * logdet_gain
    map_gain = position_gain
    common = 0
    for i in range(previous_ids.shape[0]):
        for k in range(ids.shape[0]):
            if ids[k] == previous_ids[i]:
                common += 1
                before = _log_det_2x2(previous_covs[i], landmark_floor)
                after = _log_det_2x2(covs[k], landmark_floor)
                entropy_gain += 0.5 * (before - after)
                map_gain += previous_covs[i, 0, 0] + previous_covs[i, 1, 1]
                map_gain -= covs[k, 0, 0] + covs[k, 1, 1]
                break
    return position_gain, map_gain, logdet_gain, entropy_gain, ids.shape[0] - common
