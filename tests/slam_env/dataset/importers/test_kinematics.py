"""The importers' kinematics against closed forms written out independently here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slam_env.dataset.importers.kinematics import (
    integrate_commands,
    interpolate_poses,
    unicycle_arc,
)
from slam_env.se2 import wrap_angles


def arc_in_start_frame(v, omega, duration):
    """(dx, dy, dtheta) of a constant-velocity unicycle arc, in its start frame."""
    if omega == 0.0:
        return (v * duration, 0.0, 0.0)
    radius = v / omega
    turn = omega * duration
    return (radius * math.sin(turn), radius * (1.0 - math.cos(turn)), turn)


def compose(a, b):
    x, y, theta = a
    return (
        x + math.cos(theta) * b[0] - math.sin(theta) * b[1],
        y + math.sin(theta) * b[0] + math.cos(theta) * b[1],
        theta + b[2],
    )


@pytest.mark.parametrize("omega", [0.0, 1e-12, 1e-5, 0.3, -2.0, 40.0])
def test_unicycle_arc_closed_form(omega):
    theta, v, duration = 0.7, 0.25, 0.5
    dx, dy = unicycle_arc(np.array(theta), np.array(v), np.array(omega), np.array(duration))
    local = arc_in_start_frame(v, omega, duration)
    expected = compose((0.0, 0.0, theta), local)
    np.testing.assert_allclose([dx, dy], expected[:2], rtol=0, atol=1e-12)


def test_integrate_commands_composes_arcs():
    times = np.array([0.0, 0.35, 0.6, 1.0])
    v = np.array([0.1, 0.2, 0.0, 0.0])
    omega = np.array([0.2, -0.5, 0.0, 0.0])
    query = np.array([0.0, 0.2, 0.35, 0.5, 1.0])
    poses, travelled = integrate_commands(times, v, omega, query)
    after_first = arc_in_start_frame(0.1, 0.2, 0.35)
    expected = [
        (0.0, 0.0, 0.0),
        arc_in_start_frame(0.1, 0.2, 0.2),
        after_first,
        compose(after_first, arc_in_start_frame(0.2, -0.5, 0.15)),
        compose(after_first, arc_in_start_frame(0.2, -0.5, 0.25)),
    ]
    np.testing.assert_allclose(poses, expected, atol=1e-12)
    np.testing.assert_allclose(travelled, [0.0, 0.02, 0.035, 0.065, 0.085], atol=1e-12)


def test_interpolation_on_the_circle_and_unknown_outside():
    times = np.array([0.0, 1.0, 2.0, 5.0])
    poses = np.array([[0.0, 0.0, 3.0], [1.0, 2.0, -3.0], [2.0, 4.0, -2.9], [5.0, 10.0, 0.0]])
    query = np.array([-0.1, 0.5, 1.0, 1.5, 3.0, 5.0, 5.1])
    result = interpolate_poses(times, poses, query, max_gap=1.5)
    # halfway from 3.0 to -3.0 the short way round is pi, not 0
    np.testing.assert_allclose(result[1], [0.5, 1.0, wrap_angles(3.0 + (2 * np.pi - 6.0) / 2)])
    assert abs(abs(result[1, 2]) - (3.0 + (2 * np.pi - 6.0) / 2)) < 1e-12
    np.testing.assert_array_equal(result[2], poses[1])
    np.testing.assert_allclose(result[3], [1.5, 3.0, -2.95])
    np.testing.assert_array_equal(result[5], poses[3])
    assert np.isnan(result[[0, 4, 6]]).all()  # before, inside a 3 s gap, after
