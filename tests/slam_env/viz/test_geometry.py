"""The viewer's geometry: covariance ellipses, robot outlines, camera cones, observation rays,
estimates moved onto the field."""

from __future__ import annotations

import numpy as np

from slam_env.se2 import integrate_odometry
from slam_env.viz import geometry


def test_covariance_ellipses_lie_at_the_requested_mahalanobis_distance():
    rng = np.random.default_rng(1)
    factors = rng.normal(size=(5, 2, 2))
    covariances = factors @ np.swapaxes(factors, 1, 2) + 1e-3 * np.eye(2)
    means = rng.normal(size=(5, 2))
    outlines = geometry.covariance_ellipses(means, covariances, scale=2.0, points=40)
    assert outlines.shape == (5, 40, 2)
    offsets = outlines - means[:, None, :]
    distances = np.einsum("npi,nij,npj->np", offsets, np.linalg.inv(covariances), offsets)
    np.testing.assert_allclose(distances, 4.0, rtol=1e-9)
    np.testing.assert_allclose(outlines[:, 0], outlines[:, -1])


def test_a_rotated_covariance_ellipse_is_long_along_its_principal_axis():
    angle = np.deg2rad(30.0)
    axis = np.array([np.cos(angle), np.sin(angle)])
    covariance = 0.09 * np.outer(axis, axis) + 0.0001 * np.eye(2)
    outline = geometry.covariance_ellipses(np.zeros((1, 2)), covariance[None])[0]
    farthest = outline[np.argmax(np.hypot(outline[:, 0], outline[:, 1]))]
    assert abs(abs(farthest @ axis) - 2 * np.sqrt(0.09 + 0.0001)) < 1e-3


def test_dead_reckoning_of_exact_odometry_is_the_truth(dataset):
    poses = dataset.infos["pose"]
    reckoned = integrate_odometry(poses[0], dataset.observations["odometry"])
    np.testing.assert_allclose(reckoned, poses, atol=1e-9)


def test_robot_outline_and_camera_cone_are_placed_at_the_pose():
    poses = np.array([[1.0, 2.0, np.pi / 2]])
    outline = geometry.robot_outlines(poses, length=0.3, width=0.1)[0]
    np.testing.assert_allclose(outline[2], [1.0, 2.0 + 0.15 + 0.05], atol=1e-12)  # the nose
    np.testing.assert_allclose(outline[0], outline[-1])
    cone = geometry.fov_cones(poses[:, :2], np.array([0.0]), np.deg2rad(60.0), 2.0)[0]
    np.testing.assert_allclose(cone[0], [1.0, 2.0])
    np.testing.assert_allclose(cone[-1], [1.0, 2.0])
    arc = cone[1:-1] - [1.0, 2.0]
    np.testing.assert_allclose(np.hypot(arc[:, 0], arc[:, 1]), 2.0)
    np.testing.assert_allclose(np.arctan2(arc[[0, -1], 1], arc[[0, -1], 0]), np.deg2rad([-30, 30]))


def test_rays_are_classified_against_the_true_signature():
    classes = geometry.ray_classes(np.array([3, 2, -1, 4]), np.array([3, 3, 1, -1]))
    assert list(classes) == ["correct", "misidentified", "unidentified", "unverified"]


def test_rays_start_at_the_camera_and_end_where_range_and_bearing_put_the_pole():
    valid = np.array([[True, True, False]])
    camera = np.array([[[1.0, 0.0, 0.0], [np.nan, np.nan, np.nan], [0.0, 0.0, 0.0]]])
    reference = np.broadcast_to(np.array([0.0, 1.0, np.pi / 2]), camera.shape)
    drawn, rays = geometry.observation_rays(
        valid, camera, reference, np.full((1, 3), 2.0), np.full((1, 3), -np.pi / 2)
    )
    assert drawn.tolist() == [[True, False, False]]  # unknown camera pose, invalid slot
    np.testing.assert_allclose(rays, [[[1.0, 0.0], [2.0, 1.0]]], atol=1e-12)


def test_estimates_move_onto_the_field_with_their_covariances(history):
    field_from_map = np.array([1.0, -0.5, np.pi / 2])
    moved = geometry.to_field(field_from_map, history)
    np.testing.assert_allclose(
        moved.poses[0, :2], history.poses[0, :2] @ [[0, 1], [-1, 0]] + [1.0, -0.5]
    )
    covariance = history.pose_covs[0, :2, :2]
    np.testing.assert_allclose(moved.pose_covs[0], np.diag(covariance.diagonal()[::-1]), atol=1e-15)
    assert moved.particles.shape == history.particles.shape
