"""DARE/CARE oracles: seed-spec tier A values, residuals, stabilizability errors."""

import numpy as np
import pytest
import scipy.linalg as sla

from adpkit import oracles
from adpkit.errors import (
    DetectabilityWarning,
    InaccurateSolutionError,
    NotPositiveDefiniteError,
    NotStabilizableError,
    NotStabilizingError,
    ShapeError,
)
from adpkit.systems.jagannathan import offline_example1, online_example1

Q2, R1 = np.eye(2), np.array([[1.0]])


def test_a1_a2_online_example1_dare():
    s = online_example1()
    sol = oracles.dare(s.A, s.B, Q2, R1)
    p = [sol.P[0, 0], 2 * sol.P[0, 1], sol.P[1, 1]]
    np.testing.assert_allclose(p, [1.5063, 2.0098, 3.7879], atol=5e-5)  # A1
    np.testing.assert_allclose(np.abs(sol.K.ravel()), [0.632911, 1.256141], atol=1e-6)  # A2
    # full-precision values of S0-02
    np.testing.assert_allclose(sol.P, [[1.506329160, 1.004913040], [1.004913040, 3.787880444]],
                               atol=1e-9)
    assert sol.residual < 1e-12
    assert np.max(np.abs(sol.closed_loop_eigenvalues)) == pytest.approx(0.3656, abs=1e-4)


def test_a3_offline_example1_dare():
    s = offline_example1()
    sol = oracles.dare(s.A, s.B, Q2, R1)
    np.testing.assert_allclose(np.abs(sol.K.ravel()), [0.690966, 1.340499], atol=1e-6)
    np.testing.assert_allclose(sol.P, [[1.733707, 0.761247], [0.761247, 4.242634]], atol=1e-6)
    assert np.max(np.abs(sol.closed_loop_eigenvalues)) == pytest.approx(0.4744, abs=1e-4)


def test_a4_a5_initial_controls_stabilize():
    s = online_example1()
    K0 = -np.array([[0.5, 1.4]])  # u0 = [0.5, 1.4] x
    assert oracles.spectral_radius(s.A - s.B @ K0) == pytest.approx(0.4899, abs=1e-4)  # A4
    # A5: linearization of S0-06 example 2 at 0 with u0 = [0.4, 1.24] x
    A_lin = np.array([[0.0, 0.0], [0.0, 1.8]])
    B = np.array([[0.0], [-1.0]])
    assert oracles.spectral_radius(A_lin - B @ -np.array([[0.4, 1.24]])) == pytest.approx(0.56,
                                                                                        abs=1e-6)


def test_policy_cost_of_u0_matches_spec():
    s = online_example1()
    P0 = oracles.dt_policy_cost(s.A, s.B, Q2, R1, -np.array([[0.5, 1.4]]))
    np.testing.assert_allclose([P0[0, 0], 2 * P0[0, 1], P0[1, 1]], [1.6123, 1.9081, 4.0253],
                               atol=1e-4)
    with pytest.raises(NotStabilizingError, match="spectral radius"):
        oracles.dt_policy_cost(s.A, s.B, Q2, R1, np.zeros((1, 2)))


def test_care_against_scipy_and_closed_form():
    # scalar closed form: xdot = u, Q = q, R = r -> P = sqrt(q r)
    sol = oracles.care([[0.0]], [[1.0]], [[4.0]], [[9.0]])
    assert sol.P[0, 0] == pytest.approx(6.0, rel=1e-12)
    A, B = np.array([[2.0, 3.0], [5.0, 6.0]]), np.diag([1.0, 2.0])
    sol = oracles.care(A, B, np.eye(2), np.eye(2))
    np.testing.assert_allclose(sol.P, sla.solve_continuous_are(A, B, np.eye(2), np.eye(2)),
                               rtol=1e-12)
    assert sol.residual < 1e-10
    # S1-04: steady-state weights [P11, 2 P12, P22] = [3.161, 5.647, 3.678]
    np.testing.assert_allclose([sol.P[0, 0], 2 * sol.P[0, 1], sol.P[1, 1]], [3.161, 5.647, 3.678],
                               atol=1e-3)
    assert np.all(sol.closed_loop_eigenvalues.real < 0)
    P = oracles.ct_policy_cost(A, B, np.eye(2), np.eye(2), sol.K)
    np.testing.assert_allclose(P, sol.P, rtol=1e-9)


def test_unstabilizable_and_undetectable_are_refused():
    A = np.diag([1.5, 0.5])
    B = np.array([[0.0], [1.0]])  # the unstable mode 1.5 is not reachable
    with pytest.raises(NotStabilizableError, match="not stabilizable"):
        oracles.dare(A, B, np.eye(2), 1.0)
    with pytest.raises(NotStabilizableError, match="on the unit circle are not seen by Q"):
        oracles.dare(np.diag([1.0, 0.5]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))
    with pytest.raises(NotStabilizableError, match="on the imaginary axis"):
        oracles.care(np.diag([0.0, -1.0]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))
    with pytest.raises(NotStabilizableError):
        oracles.care(np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), np.eye(2), 1.0)
    with pytest.raises(NotPositiveDefiniteError, match="R must be positive definite"):
        oracles.dare(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))


def test_undetectable_but_solvable_returns_the_stabilizing_solution():
    """Issue 9: (A, Q) undetectable with the hidden mode off the unit circle still has a
    stabilizing DARE solution; scipy's answer K = [1.766, 0] is returned, with a warning."""
    A, B, Q = np.diag([2.0, 0.5]), np.array([[1.0], [1.0]]), np.diag([0.0, 1.0])
    with pytest.warns(DetectabilityWarning, match=r"\(2\+0j\)"):
        sol = oracles.dare(A, B, Q, 1.0)
    P_ref = sla.solve_discrete_are(A, B, Q, np.eye(1))
    np.testing.assert_allclose(sol.P, P_ref, rtol=1e-12)
    np.testing.assert_allclose(sol.K, [[1.766, 0.0]], atol=1e-3)
    assert not sol.detectable and np.max(np.abs(sol.closed_loop_eigenvalues)) < 1
    assert oracles.dare(online_example1().A, online_example1().B, Q2, R1).detectable


def test_scaled_problems_are_solved_or_refused_loudly():
    s = online_example1()
    ref = oracles.dare(s.A, s.B, Q2, R1)
    big = oracles.dare(s.A, s.B, Q2 * 1e50, R1 * 1e50)  # weights scaled together: P scales
    np.testing.assert_allclose(big.P / 1e50, ref.P, rtol=1e-12)
    # Q = 1e50 I with R = 1: scipy alone raises a raw LinAlgError ("Singular matrix")
    assert oracles.dare(s.A, s.B, Q2 * 1e50, R1).relative_residual < 1e-12
    with pytest.raises(InaccurateSolutionError, match="relative residual"):
        oracles.care(s.A * 1e20, s.B, Q2, R1)
    with pytest.raises(InaccurateSolutionError):
        oracles.dare(s.A * 1e150, s.B, Q2, R1)
    # a controllable pair with a tiny input gain: not called unstabilizable, and solved.
    # (A, 1e-7 B, Q, 1) has the P of (A, B, Q, 1e14) = 1e14 P(A, B, 1e-14 Q, 1); scipy on the
    # raw problem has relative residual 8e-3 (measured), on that well-scaled form 1e-16
    sol = oracles.dare(s.A, s.B * 1e-7, Q2, R1)
    P_ref = 1e14 * sla.solve_discrete_are(s.A, s.B, Q2 * 1e-14, R1)
    np.testing.assert_allclose(sol.P, P_ref, rtol=1e-9)
    assert sol.relative_residual < 1e-10


def test_zero_size_and_empty_inputs_are_shape_errors():
    with pytest.raises(ShapeError, match="at least 1 x 1"):
        oracles.dare(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), 1.0)
    with pytest.raises(ShapeError, match="at least one column"):
        oracles.care(np.eye(2), np.zeros((2, 0)), np.eye(2), np.zeros((0, 0)))


def test_relative_residual_is_reported():
    sol = oracles.care([[0.0]], [[1.0]], [[4.0]], [[9.0]])
    assert 0 <= sol.relative_residual < 1e-14
