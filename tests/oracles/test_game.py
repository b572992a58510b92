"""Game ARE (H-infinity Riccati) vs the seed's RTAC numbers and an independent Hamiltonian solve."""

import numpy as np
import pytest
import scipy.linalg as sla

from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.oracles.game import game_care, game_care_residual, min_attenuation
from adpkit.oracles.riccati import care
from adpkit.systems.rtac import RTAC

Q_RTAC = np.diag([1.0, 0.1, 0.1, 0.1])
R1 = np.eye(1)


def hamiltonian_solution(A, B, E, Q, R, gamma):
    """Stable invariant subspace of H = [[A, -G], [-Q, -A^T]], G = B R^-1 B^T - E E^T / gamma^2."""
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T) - E @ E.T / gamma**2
    H = np.block([[A, -G], [-Q, -A.T]])
    ev = np.linalg.eigvals(H)
    if np.min(np.abs(ev.real)) < 1e-9:
        return None
    T, U, sdim = sla.schur(H, output="real", sort="lhp")
    assert sdim == n
    P = U[n:, :n] @ np.linalg.inv(U[:n, :n])
    return 0.5 * (P + P.T)


def test_rtac_numbers_of_S1_08():
    A, B, E = RTAC(eps=0.2).linearization()
    sol = game_care(A, B, E, Q_RTAC, R1, 10.0)
    # S1-08 prints the feedbacks u = -K x and d = L x to 4 decimals
    np.testing.assert_allclose(-sol.K[0], [0.9543, 0.5704, -0.3177, -0.9281], atol=5e-5)
    np.testing.assert_allclose(sol.L[0], [0.0004, 0.0719, 0.0030, 0.0068], atol=5e-5)
    assert sol.residual < 1e-12
    assert np.max(sol.closed_loop_eigenvalues.real) < 0
    np.testing.assert_allclose(sol.residual, game_care_residual(A, B, E, Q_RTAC, R1, 10.0, sol.P))


def test_matches_hamiltonian_method(rng):
    for _ in range(5):
        n, m, q = 4, 2, 1
        A = rng.standard_normal((n, n))
        B = rng.standard_normal((n, m))
        E = rng.standard_normal((n, q))
        Q = np.eye(n)
        R = np.diag(rng.uniform(0.5, 2, m))
        gamma = 1.5 * min_attenuation(A, B, E, Q, R)
        sol = game_care(A, B, E, Q, R, gamma)
        P_h = hamiltonian_solution(A, B, E, Q, R, gamma)
        np.testing.assert_allclose(sol.P, P_h, rtol=1e-8, atol=1e-10)


def test_large_gamma_tends_to_care():
    A, B, E = RTAC().linearization()
    lq = care(A, B, Q_RTAC, R1)
    sol = game_care(A, B, E, Q_RTAC, R1, 1e5)
    # P(gamma) = P_care + O(1/gamma^2)
    np.testing.assert_allclose(sol.P, lq.P, atol=1e-7)
    # and the disturbance makes the game value larger: P(gamma) >= P_care
    assert np.min(np.linalg.eigvalsh(game_care(A, B, E, Q_RTAC, R1, 10.0).P - lq.P)) > -1e-12


def test_gamma_below_attenuation_is_refused():
    A, B, E = RTAC().linearization()
    g_star = min_attenuation(A, B, E, Q_RTAC, R1, rtol=1e-8)
    assert 1.0 < g_star < 10.0
    game_care(A, B, E, Q_RTAC, R1, g_star * (1 + 1e-4))
    with pytest.raises(InvalidParameterError, match="achievable attenuation"):
        game_care(A, B, E, Q_RTAC, R1, 0.98 * g_star)
    # independent confirmation: below gamma* the Hamiltonian method gives no PSD stabilizing P
    P_h = hamiltonian_solution(A, B, E, Q_RTAC, R1, 0.98 * g_star)
    assert P_h is None or np.min(np.linalg.eigvalsh(P_h)) < 0


def test_scalar_closed_form():
    # xdot = a x + b u + e d, q, r: p solves 2 a p + q - p^2 (b^2/r - e^2/gamma^2) = 0
    a, b, e, q, r, gamma = 1.0, 1.0, 0.5, 2.0, 1.0, 2.0
    c = b**2 / r - e**2 / gamma**2
    p = (a + np.sqrt(a**2 + q * c)) / c
    sol = game_care([[a]], [[b]], [[e]], [[q]], [[r]], gamma)
    np.testing.assert_allclose(sol.P[0, 0], p, rtol=1e-12)
    np.testing.assert_allclose(sol.K[0, 0], b * p / r, rtol=1e-12)
    np.testing.assert_allclose(sol.L[0, 0], e * p / gamma**2, rtol=1e-12)


def test_bad_input():
    A, B, E = RTAC().linearization()
    with pytest.raises(ShapeError):
        game_care(A, B, np.ones((3, 1)), Q_RTAC, R1, 10.0)
    with pytest.raises(InvalidParameterError, match="gamma"):
        game_care(A, B, E, Q_RTAC, R1, -1.0)
