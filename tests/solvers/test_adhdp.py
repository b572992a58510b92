"""Action-dependent HDP (adpkit.solvers.adhdp): the LQR forms (batch value iteration and online
policy iteration) against scipy's DARE on random stabilizable plants written here, a test plant
that refuses to be read (only ``step`` may be called), the nonlinear offline example 2 against
HDP's closed-loop cost, and the error paths."""

from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit import DiscreteTimeSystem, Status
from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.bases.polynomial import monomial_exponents
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import (
    InsufficientExcitationError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.mesh import grid_mesh
from adpkit.solvers.adhdp import adhdp
from adpkit.solvers.hdp import hdp
from adpkit.solvers.lqr import Exploration, Transitions
from adpkit.systems.jagannathan import DierksOfflineNonlinear
from tests.solvers.random_dt_lqr import random_dt_lqr

DARE_TOL = 1e-6  # the bound (relative, Frobenius)
SEEDS = (0, 1)


@dataclass(frozen=True)
class BlackBox(DiscreteTimeSystem):
    """x+ = A x + B u that can only be stepped: f, g and their Jacobians raise."""

    A: np.ndarray
    B: np.ndarray
    n_states: int = 0
    n_inputs: int = 0

    def step(self, x, u):
        return np.asarray(x) @ self.A.T + np.asarray(u) @ self.B.T

    def f(self, x):
        raise AssertionError("ADHDP read f")

    def g(self, x):
        raise AssertionError("ADHDP read g")


def random_problem(seed: int, n: int = 3, m: int = 2):
    """:func:`tests.solvers.random_dt_lqr.random_dt_lqr` behind the black box above."""
    A, B, Q, R, P, K, K0 = random_dt_lqr(seed, n, m)
    return BlackBox(A, B, n, m), QuadraticCost(Q, R), P, K, K0


def rel(P, P_ref):
    return np.linalg.norm(P - P_ref) / np.linalg.norm(P_ref)


@pytest.mark.parametrize("seed", SEEDS)
def test_lqr_forms_reach_the_dare_without_reading_the_model(seed):
    system, cost, P, K, K0 = random_problem(seed)
    n, m = system.n_states, system.n_inputs
    crit, lin = QuadraticBasis(n + m), PolynomialBasis(n, (1,))
    b = adhdp(system, cost, crit, lin, rng=seed)
    assert b.status is Status.SUCCESS, b.message
    assert rel(b.P, P) < DARE_TOL and rel(b.K, K) < DARE_TOL
    assert b.n_samples == 4 * crit.n_features
    o = adhdp(system, cost, crit, lin, mode="online", W_A0=-K0.T, rng=seed)
    assert o.status is Status.SUCCESS, o.message
    assert rel(o.P, P) < DARE_TOL and rel(o.K, K) < DARE_TOL
    # H is the Q-function matrix of the optimum: H_uu^-1 H_ux = K
    np.testing.assert_allclose(np.linalg.solve(o.H[n:, n:], o.H[n:, :n]), K,
                               atol=1e-6 * np.abs(K).max())
    x0 = np.random.default_rng(seed).uniform(-1, 1, (3, n))
    tr = adpkit.simulate(system, o.policy, x0, 3)
    np.testing.assert_allclose(tr.inputs[0], -x0 @ K.T, atol=1e-6 * np.abs(K).max())


def test_batch_from_given_data_needs_no_system():
    system, cost, P, _, _ = random_problem(5, n=2, m=1)
    rng = np.random.default_rng(0)
    x, u = rng.uniform(-1, 1, (30, 2)), rng.standard_normal((30, 1))
    data = Transitions(x, u, system.step(x, u))
    res = adhdp(None, cost, QuadraticBasis(3), PolynomialBasis(2, (1,)), data=data)
    assert res.status is Status.SUCCESS and res.n_samples == 30
    assert rel(res.P, P) < DARE_TOL


def u_quadratic_basis(degrees, n=2, m=1):
    """Monomials of z = [x; u] of the given total degrees with u to the power <= 2 (so
    Q(x, .) is quadratic in u and dQ/du = 0 has one root)."""
    E = [e for d in degrees for e in monomial_exponents(n + m, d) if sum(e[n:]) <= 2]
    return PolynomialBasis(n + m, exponents=np.array(E))


@pytest.mark.slow
def test_batch_adhdp_on_offline_example2_reaches_hdp_cost():
    """Offline example 2 (Dierks et al. 2009), model free from 500 transitions (states uniform
    in the training region, probing std 0.2): within 1 % of HDP's closed-loop cost (known f, g)
    from 20 random initial states (the issue's bound)."""
    system, cost = DierksOfflineNonlinear(), QuadraticCost(np.eye(2), 1.0)
    x0s = np.random.default_rng(0).uniform(-0.5, 0.5, (20, 2))
    h = hdp(system, cost, PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5),
            grid_mesh(-0.5, 0.5, 9, 2), u_bounds=(-1.5, 1.5))
    a = adhdp(system, cost, u_quadratic_basis((2, 4)), PolynomialBasis.odd(2, 5), rng=1,
              n_samples=500, exploration=Exploration(state_scale=0.5, probe_std=0.2),
              u_bounds=(-1.5, 1.5), n_grid=0)
    assert a.status is Status.SUCCESS, a.message

    def J(policy):
        return adpkit.simulate(system, policy, x0s, 100, cost).require_costs()[1].mean()

    assert abs(J(a.policy) / J(h.policy) - 1.0) < 0.01


# ------------------------------------------------------------------------------ errors
def test_error_paths():
    system, cost, _, _, _ = random_problem(6, n=2, m=1)
    crit, lin = QuadraticBasis(3), PolynomialBasis(2, (1,))
    with pytest.raises(InsufficientExcitationError, match="rank"):  # u = 0 x: no probing
        adhdp(system, cost, crit, lin, rng=0, exploration=Exploration(probe_std=0.0))
    res = adhdp(system, cost, crit, lin, rng=0, exploration=Exploration(probe_std=0.0),
                throw=False)
    assert res.status is Status.NOT_EXCITED
    with pytest.raises(NotStabilizingError, match="initial actor"):  # u = 0: A unstable
        adhdp(system, cost, crit, lin, rng=0, mode="online")
    with pytest.raises(InvalidParameterError, match="rng"):
        adhdp(system, cost, crit, lin)
    with pytest.raises(ShapeError, match="critic_basis"):
        adhdp(system, cost, QuadraticBasis(2), lin, rng=0)
    with pytest.raises(ShapeError, match="W_A0"):
        adhdp(system, cost, crit, lin, rng=0, W_A0=np.zeros(3))
    with pytest.raises(UnknownOptionError):
        adhdp(system, cost, crit, lin, rng=0, mode="sideways")
    with pytest.raises(UnknownOptionError):
        adhdp(system, cost, crit, lin, rng=0, not_an_option=1)
    with pytest.raises(InvalidParameterError, match="system is None"):
        adhdp(None, cost, crit, lin, rng=0)
