"""The shared planar geometry: angle wrapping, SE(2) transforms, odometry composed and taken
apart, against closed forms written out independently here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slam_env.se2 import (
    apply_to_poses,
    apply_to_positions,
    integrate_odometry,
    inverse_of_pose,
    relative_motion,
    wrap_angle,
    wrap_angles,
)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (2 * math.pi + 0.5, 0.5),
        (-2 * math.pi - 0.5, -0.5),
        (1e-12, 1e-12),
    ],
)
def test_wrap_angle_maps_into_minus_pi_exclusive_pi_inclusive(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert wrap_angles(np.array([angle]))[0] == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angles_agrees_with_wrap_angle():
    angles = np.random.default_rng(1).uniform(-20, 20, 1000)
    np.testing.assert_allclose(wrap_angles(angles), [wrap_angle(a) for a in angles], atol=1e-12)


def test_wrap_angles_range():
    angles = np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi, 0.1, 7.0, -7.0])
    wrapped = wrap_angles(angles)
    assert (wrapped > -np.pi).all() and (wrapped <= np.pi).all()
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    assert wrapped[0] == np.pi


def test_a_pose_in_its_own_frame_is_the_origin_and_the_frame_is_rigid():
    pose = np.array([0.7, -1.2, 2.5])
    to_pose = inverse_of_pose(pose)
    np.testing.assert_allclose(apply_to_poses(to_pose, pose), 0.0, atol=1e-12)
    ahead = pose[:2] + 0.4 * np.array([math.cos(pose[2]), math.sin(pose[2])])
    np.testing.assert_allclose(apply_to_positions(to_pose, ahead), [0.4, 0.0], atol=1e-12)
    assert np.isnan(apply_to_positions(to_pose, np.array([np.nan, 0.0]))).all()


def composed(start, odometry):
    """(T, 3) poses from ``start`` by composing each odometry row step by step, written out
    here; headings left unwrapped. Row 0 of ``odometry`` is the reset pair's and not used."""
    poses = [np.asarray(start, dtype=float)]
    for dx, dy, dtheta in odometry[1:]:
        x, y, theta = poses[-1]
        c, s = math.cos(theta), math.sin(theta)
        poses.append(np.array([x + c * dx - s * dy, y + s * dx + c * dy, theta + dtheta]))
    return np.array(poses)


def wide_steps():
    steps = np.random.default_rng(3).normal(0.0, 0.3, (20, 3))
    steps[0] = 0.0
    return np.array([0.4, -0.2, 2.9]), steps


def walking_steps():
    rng = np.random.default_rng(2)
    odometry = np.c_[rng.uniform(0, 0.05, 50), rng.normal(0, 0.01, 50), rng.normal(0, 0.1, 50)]
    odometry[0] = 0.0
    return np.array([0.3, -0.2, 2.8]), odometry


@pytest.mark.parametrize("motion", [wide_steps, walking_steps])
def test_relative_motion_inverts_composition(motion):
    start, odometry = motion()
    relative = relative_motion(composed(start, odometry))
    np.testing.assert_array_equal(relative[0], 0.0)
    np.testing.assert_allclose(relative[1:], odometry[1:], atol=1e-12)


@pytest.mark.parametrize("motion", [wide_steps, walking_steps])
def test_integrated_odometry_follows_a_step_by_step_composition(motion):
    start, odometry = motion()
    expected = composed(start, odometry)
    expected[:, 2] = [wrap_angle(theta) for theta in expected[:, 2]]
    np.testing.assert_allclose(integrate_odometry(start, odometry), expected, atol=1e-12)


def test_integrating_the_relative_motion_gives_the_poses_back():
    rng = np.random.default_rng(4)
    poses = np.c_[rng.normal(0, 1, (30, 2)), wrap_angles(rng.normal(0, 2, 30))]
    np.testing.assert_allclose(
        integrate_odometry(poses[0], relative_motion(poses)), poses, atol=1e-12
    )
