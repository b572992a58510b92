"""Random DT LQR problems for the ADP-family tests (written here, not adpkit's systems)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are


def random_dt_lqr(seed: int, n: int = 3, m: int = 2):
    """(A, B, Q, R, P, K, K0): a random (A, B) (controllable with probability one, open-loop
    unstable at scale 1.2), Q = I, R = I, the DARE (P, K) by scipy (independent of adpkit's
    oracle) and a stabilizing initial gain K0 (the DARE gain of a 10x heavier Q)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.2 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, m))
    Q, R = np.eye(n), np.eye(m)
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    P0 = solve_discrete_are(A, B, 10 * Q, R)
    K0 = np.linalg.solve(R + B.T @ P0 @ B, B.T @ P0 @ A)
    return A, B, Q, R, P, K, K0
