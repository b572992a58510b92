"""Unicycle kinematics (S0-10): exact arcs vs closed forms, Euler order, look-ahead point model,
wedge geometry, follower-frame error rotation, bad input."""

import numpy as np
import pytest

from adpkit.applications.unicycle import (
    LookAheadUnicycle,
    Unicycle,
    exact_step,
    follower_frame_error,
    reference_circle,
    rotation,
    wedge_desired_pose,
    wrap_angle,
)
from adpkit.errors import InvalidParameterError, ShapeError, UnknownOptionError
from adpkit.systems.base import check_system


def test_exact_step_straight_line_and_circle():
    q0 = np.array([0.2, -0.1, 0.7])
    q = q0.copy()
    for _ in range(50):
        q = exact_step(q, [0.3, 0.0], 0.1)
    np.testing.assert_allclose(q, q0 + [1.5 * np.cos(0.7), 1.5 * np.sin(0.7), 0.0], atol=1e-12)
    v, w, T, n = 0.2, 0.4, 0.1, 123  # radius 0.5, centre to the left of the heading
    c = q0[:2] + 0.5 * np.array([-np.sin(q0[2]), np.cos(q0[2])])
    q = q0.copy()
    for _ in range(n):
        q = exact_step(q, [v, w], T)
    th = q0[2] + w * T * n
    np.testing.assert_allclose(q[:2], c + 0.5 * np.array([np.sin(th), -np.cos(th)]), atol=1e-12)
    np.testing.assert_allclose(q[2], th, atol=1e-12)


def test_reference_circle_is_exact_arc():
    ref = reference_circle(40, 0.1, (0.5, 0.9), 0.5, 0.05)
    nxt = exact_step(ref[:-1], np.broadcast_to([0.05, 0.1], (40, 2)), 0.1)
    np.testing.assert_allclose(nxt, ref[1:], atol=1e-12)


def test_euler_is_first_order():
    q, u = np.array([0.1, 0.2, 0.3]), np.array([0.5, 1.5])
    errs = [np.max(np.abs(Unicycle(T=T).step(q, u) - exact_step(q, u, T))) for T in (0.1, 0.05)]
    assert 3.5 < errs[0] / errs[1] < 4.5  # local error O(T^2)


def test_look_ahead_model(rng):
    q = rng.uniform(-1, 1, size=(8, 3))
    body = LookAheadUnicycle(T=1e-3, d=0.15)
    x = body.from_pose(q)
    np.testing.assert_allclose(body.to_pose(x), q, atol=1e-14)
    u = rng.uniform(-1, 1, size=(8, 2))
    # the look-ahead point of the exactly moved robot vs the model, O(T^2) per step
    p_exact = body.from_pose(exact_step(q, u, 1e-3))[:, :2]
    np.testing.assert_allclose(body.step(x, u)[:, :2], p_exact, atol=5e-6)
    assert np.allclose(np.linalg.det(body.G(q[:, 2])), 0.15)
    world = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")
    nu = rng.normal(size=(8, 2))
    vw = world.body_velocity(x, nu)
    np.testing.assert_allclose(world.step(x, nu), LookAheadUnicycle(T=0.1, d=0.15).step(x, vw),
                               atol=1e-12)
    np.testing.assert_allclose(world.output_g(x), 0.1 * np.broadcast_to(np.eye(2), (8, 2, 2)))
    for sys_ in (Unicycle(), body, world):
        assert check_system(sys_, q).shapes_ok


def test_wedge_geometry(rng):
    leader = rng.uniform(-2, 2, size=(10, 3))
    for psi in (2 * np.pi / 3, -2 * np.pi / 3):
        qd = wedge_desired_pose(leader, 0.8, psi)
        dp = qd[:, :2] - leader[:, :2]
        np.testing.assert_allclose(np.linalg.norm(dp, axis=1), 0.8, atol=1e-12)
        rel = np.arctan2(dp[:, 1], dp[:, 0]) - leader[:, 2]
        np.testing.assert_allclose(wrap_angle(rel - psi), 0.0, atol=1e-12)
        np.testing.assert_allclose(qd[:, 2], leader[:, 2])
        assert np.all(np.einsum("bi,bi->b", dp, np.stack(
            [np.cos(leader[:, 2]), np.sin(leader[:, 2])], -1)) < 0)  # behind the leader


def test_follower_frame_error(rng):
    # robot at the origin facing +y, desired point 1 m ahead and 0.5 m to its left
    e = follower_frame_error([-0.5, 1.0, np.pi / 2 + 0.1], [0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(e, [1.0, 0.5, 0.1], atol=1e-12)
    qd, q = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    e = follower_frame_error(qd, q)
    np.testing.assert_allclose(np.linalg.norm(e[:, :2], axis=1),
                               np.linalg.norm(qd[:, :2] - q[:, :2], axis=1))
    np.testing.assert_allclose(np.einsum("bij,bj->bi", rotation(q[:, 2]), e[:, :2]),
                               qd[:, :2] - q[:, :2], atol=1e-12)
    assert np.all(np.abs(wrap_angle([3 * np.pi, -7.0, 0.5])) <= np.pi)


def test_bad_input():
    with pytest.raises(InvalidParameterError, match="T"):
        Unicycle(T=0.0)
    with pytest.raises(InvalidParameterError, match="d"):
        LookAheadUnicycle(d=-0.1)
    with pytest.raises(UnknownOptionError):
        LookAheadUnicycle(inputs="wheels")
    with pytest.raises(ShapeError, match="leader"):
        wedge_desired_pose(np.zeros(2))
    with pytest.raises(ShapeError):
        exact_step(np.zeros(3), np.zeros(3), 0.1)
