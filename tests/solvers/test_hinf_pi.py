"""H-infinity policy iteration (S1-07) vs the game ARE (tier C3) and its failure modes."""

import warnings

import numpy as np
import pytest
import scipy.signal as ss

from adpkit import Status
from adpkit.bases.polynomial import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.oracles.game import game_care
from adpkit.oracles.riccati import care
from adpkit.solvers.hinf_pi import HinfPIOptions, hinf_policy_iteration
from adpkit.systems.linear import ContinuousLinearSystem
from adpkit.systems.rtac import RTAC

Q = np.diag([1.0, 0.1, 0.1, 0.1])
R = np.eye(1)
GAMMA = 10.0


@pytest.fixture(scope="module")
def rtac_lin():
    A, B, E = RTAC(eps=0.2).linearization()
    return ContinuousLinearSystem(A, B, E), A, B, E


@pytest.fixture(scope="module")
def lqr_run(rtac_lin):
    system, A, B, E = rtac_lin
    K0 = care(A, B, Q, R).K
    return hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, K0, rng=0)


def test_C3_converges_to_game_are(lqr_run, rtac_lin):
    _, A, B, E = rtac_lin
    exact = game_care(A, B, E, Q, R, GAMMA)
    res = lqr_run
    assert res.converged, res.message
    np.testing.assert_allclose(res.P, exact.P, atol=1e-9)
    # the learned saddle policies are the game-ARE gains
    x = res.eval_states
    np.testing.assert_allclose(res.policy(x), -x @ exact.K.T, atol=1e-9)
    np.testing.assert_allclose(res.disturbance(x), x @ exact.L.T, atol=1e-9)
    assert res.stats["hji_residual"] < 1e-10
    assert res.stability_losses == ()


def test_C3_monotone_from_lqr(lqr_run):
    res = lqr_run
    assert res.inner_monotone and res.outer_monotone
    # the claims themselves, checked on the recorded values
    for v in res.inner_values:
        assert np.all(np.diff(v, axis=0) >= -1e-9)
    assert np.all(np.diff(res.outer_values, axis=0) <= 1e-9)
    # u_0 = LQR ignores d: the first inner loop strictly raises the value
    assert np.all(res.inner_values[0][-1] > res.inner_values[0][0])


def test_first_inner_loop_is_the_fixed_u_game(lqr_run, rtac_lin):
    """Inner loop j = 0 reaches the worst-case cost of u_0 = -K0 x: the Riccati equation
    (A - B K0)^T P + P (A - B K0) + Q + K0^T R K0 + P E E^T P / gamma^2 = 0."""
    _, A, B, E = rtac_lin
    K0 = care(A, B, Q, R).K
    # a game with no control freedom: zero input matrix is not allowed, so use the ARE with
    # A_cl, a tiny B, and Q + K0^T R K0 (the control channel contributes O(1e-16))
    Acl = A - B @ K0
    P0 = game_care(Acl, 1e-8 * B, E, Q + K0.T @ R @ K0, R, GAMMA).P
    P_inner = QuadraticBasis(4).P_from_weights(lqr_run.inner_weights[0][-1])
    np.testing.assert_allclose(P_inner, P0, atol=1e-8)


@pytest.mark.filterwarnings("ignore:H-infinity policy iteration")
def test_pole_placement_u0_reports_loss_of_stability(rtac_lin):
    """S1-07 caveat: from u_0 with poles at -1, -1.5, -2, -2.5 a disturbance iterate
    destabilizes the loop; it is reported, and the outer loop still reaches the game ARE."""
    system, A, B, E = rtac_lin
    Kp = ss.place_poles(A, B, [-1.0, -1.5, -2.0, -2.5]).gain_matrix
    with pytest.warns(ConvergenceWarning, match="unstable at x = 0"):
        res = hinf_policy_iteration(
            system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, Kp,
            options=HinfPIOptions(max_inner=30), rng=0,
        )
    assert len(res.stability_losses) > 0
    assert all(s.outer == 0 for s in res.stability_losses)
    assert not res.inner_monotone_by_outer[0]
    assert not res.converged  # the first inner loop cannot converge
    np.testing.assert_allclose(res.P, game_care(A, B, E, Q, R, GAMMA).P, atol=1e-9)
    with pytest.raises(NotStabilizingError, match="d_"):
        hinf_policy_iteration(
            system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, Kp,
            options=HinfPIOptions(max_inner=30, on_instability="raise"), rng=0,
        )


def test_non_stabilizing_u0_refused(rtac_lin):
    system, *_ = rtac_lin
    with pytest.raises(NotStabilizingError, match="u0 must be stabilizing"):
        hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA,
                              np.zeros((1, 4)), rng=0)


def test_gamma_below_attenuation_does_not_converge(rtac_lin):
    """Below gamma* (~5.53) the inner loop of the LQR u_0 has no stabilizing solution."""
    system, A, B, E = rtac_lin
    K0 = care(A, B, Q, R).K
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        res = hinf_policy_iteration(
            system, QuadraticCost(Q, R), QuadraticBasis(4), 3.0, K0,
            options=HinfPIOptions(max_inner=20, max_outer=3), rng=0,
        )
    assert not res.converged
    assert len(res.stability_losses) > 0
    with pytest.raises(InvalidParameterError, match="achievable attenuation"):
        game_care(A, B, E, Q, R, 3.0)


def test_constrained_tanh_cost_with_wide_bound_matches_game_are(rtac_lin):
    """W(u) -> u^T R u as the bound grows: the quadratic weights tend to the game ARE."""
    system, A, B, E = rtac_lin
    K0 = care(A, B, Q, R).K
    a = 50.0
    cost = TanhSaturatedCost(Q, R, [a])
    res = hinf_policy_iteration(
        system, cost, PolynomialBasis(4, (2, 4)), GAMMA,
        lambda x: -a * np.tanh(x @ K0.T / a), options=HinfPIOptions(region=0.5), rng=0,
    )
    assert res.converged
    P = QuadraticBasis(4).P_from_weights(res.weights[:10])
    # the O(u^4 / a^2) part of W changes V by ~|u|^2 / a^2 ~ 1e-4 relative on this region
    np.testing.assert_allclose(P, game_care(A, B, E, Q, R, GAMMA).P, rtol=0, atol=2e-3)


def _hji_residual_from_value(value, xs, A, B, E, a, gamma, h=1e-5):
    """The HJI residual of a value function, written out here independently of the library:
    dV/dx by central differences of ``value``, the plant xdot = A x + B u + E d, h^T h = |x|^2,
    the saddle point u = -a tanh(B^T dV/dx / (2a)) (R = 1, eq. 23), d = E^T dV/dx / (2 gamma^2),
    and the closed form W(u) = 2 a [u atanh(u/a) + a/2 ln(1 - u^2/a^2)] of eq. (22)."""
    dV = np.stack([(value(xs + h * e) - value(xs - h * e)) / (2 * h) for e in np.eye(2)],
                  axis=-1)
    u = -a * np.tanh(dV @ B / (2 * a))
    d = dV @ E / (2 * gamma**2)
    W = (2 * a * (u * np.arctanh(u / a) + 0.5 * a * np.log1p(-((u / a) ** 2))))[:, 0]
    H = (np.sum(dV * (xs @ A.T + u @ B.T + d @ E.T), axis=1) + np.sum(xs**2, axis=1) + W
         - gamma**2 * np.sum(d**2, axis=1))
    return H, u


def test_constrained_hji_residual_checked_independently_and_saturation_active():
    """Tight bound |u| <= 0.5 on a 2-state linear game. The HJI residual is recomputed in the
    test from the returned value alone (_hji_residual_from_value): at held-out states it is
    far below that of the unconstrained game-ARE value x^T P x (the baseline the basis can
    represent), it equals the solver's own residual at its evaluation states, the policy is the
    saturated saddle control of the value, and it saturates where the game-ARE control would
    be twice the bound."""
    A = np.array([[0.0, 1.0], [-1.0, -0.2]])
    B = np.array([[0.0], [1.0]])
    E = np.array([[0.0], [0.5]])
    a, gamma = 0.5, 5.0
    system = ContinuousLinearSystem(A, B, E)
    cost = TanhSaturatedCost(np.eye(2), np.eye(1), [a])
    basis = PolynomialBasis(2, (2, 4, 6))
    res = hinf_policy_iteration(
        system, cost, basis, gamma, lambda x: -0.5 * np.tanh(x[..., 1:2]),
        options=HinfPIOptions(region=1.5, n_mesh=600), rng=0,
    )
    assert res.converged
    xs = np.random.default_rng(3).uniform(-1.5, 1.5, (500, 2))
    H, u = _hji_residual_from_value(res.value, xs, A, B, E, a, gamma)
    are = game_care(A, B, E, np.eye(2), np.eye(1), gamma)
    H_are, _ = _hji_residual_from_value(
        lambda x: np.einsum("bi,ij,bj->b", x, are.P, x), xs, A, B, E, a, gamma)
    assert np.max(np.abs(H)) < 0.1 * np.max(np.abs(H_are))  # measured 0.016
    # the solver's residual (max over its evaluation states) is the same quantity
    H_eval, _ = _hji_residual_from_value(res.value, res.eval_states, A, B, E, a, gamma)
    np.testing.assert_allclose(res.stats["hji_residual"], np.max(np.abs(H_eval)), rtol=1e-6)
    np.testing.assert_allclose(res.policy(xs), u, atol=1e-7)
    # saturation is active where it should be: where -K x of the game ARE exceeds 2 a
    wide = np.abs(xs @ are.K.T)[:, 0] > 2 * a
    assert wide.sum() > 50
    assert np.min(np.abs(res.policy(xs[wide]))) > 0.9 * a


def test_rtac_nonlinear_quadratic_part_near_origin():
    """On a small region the nonlinear RTAC value's quadratic part is the linearization's P."""
    rtac = RTAC()
    A, B, E = rtac.linearization()
    K0 = care(A, B, Q, R).K
    res = hinf_policy_iteration(
        rtac, QuadraticCost(Q, R), PolynomialBasis(4, (2, 4)), GAMMA, K0,
        options=HinfPIOptions(region=0.1, n_mesh=600), rng=0,
    )
    assert res.converged
    P = QuadraticBasis(4).P_from_weights(res.weights[:10])
    exact = game_care(A, B, E, Q, R, GAMMA).P
    # quartic terms absorb the nonlinearity; what leaks into the quadratic part is O(region^2)
    np.testing.assert_allclose(P, exact, atol=5e-3 * np.max(np.abs(exact)))


@pytest.mark.filterwarnings("ignore:H-infinity policy iteration")
def test_determinism(rtac_lin):
    system, A, B, _ = rtac_lin
    K0 = care(A, B, Q, R).K
    runs = [
        hinf_policy_iteration(
            RTAC(), QuadraticCost(Q, R), PolynomialBasis(4, (2,)), GAMMA, K0,
            rng=np.random.default_rng(7), options=HinfPIOptions(region=0.3, max_outer=3),
        )
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].outer_weights, runs[1].outer_weights)


def test_bad_input(rtac_lin):
    system, A, B, _ = rtac_lin
    K0 = care(A, B, Q, R).K
    cost = QuadraticCost(Q, R)
    with pytest.raises(InvalidParameterError, match="disturbance"):
        hinf_policy_iteration(ContinuousLinearSystem(A, B), cost, QuadraticBasis(4), GAMMA, K0,
                              rng=0)
    with pytest.raises(ShapeError, match="u0"):
        hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, np.zeros((2, 4)), rng=0)
    with pytest.raises(ShapeError, match="basis"):
        hinf_policy_iteration(system, cost, QuadraticBasis(3), GAMMA, K0, rng=0)
    with pytest.raises(InvalidParameterError, match="gamma"):
        hinf_policy_iteration(system, cost, QuadraticBasis(4), 0.0, K0, rng=0)
    with pytest.raises(InsufficientExcitationError):
        hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, K0,
                              options=HinfPIOptions(n_mesh=5), rng=0)
    # the unsaturated LQR gain exceeds |u| <= 0.1 on the mesh: W(u) = inf
    with pytest.raises(InvalidParameterError, match="input bounds"):
        hinf_policy_iteration(system, TanhSaturatedCost(Q, R, [0.1]), QuadraticBasis(4),
                              GAMMA, K0, rng=0)


# ----------------------------------------------------------------------------- issue 8 contract
def test_options_validated_and_passed_as_keywords(rtac_lin, lqr_run):
    for bad in ("max_outer", "n_eval", "max_inner"):
        with pytest.raises(InvalidParameterError, match=bad):
            HinfPIOptions(**{bad: 0})
    with pytest.raises(InvalidParameterError, match="region"):
        HinfPIOptions(region=(1.0, -1.0))
    system, A, B, _ = rtac_lin
    K0 = care(A, B, Q, R).K
    with pytest.raises(UnknownOptionError, match="max_iter"):
        hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, K0, rng=0,
                              max_iter=3)
    again = hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, K0,
                                  rng=0, max_outer=50)  # the default, as a keyword
    np.testing.assert_array_equal(again.weights, lqr_run.weights)


def test_rng_is_required(rtac_lin):
    system, A, B, _ = rtac_lin
    K0 = care(A, B, Q, R).K
    with pytest.raises(InvalidParameterError, match="rng"):
        hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, K0)
    a = hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, K0, rng=5)
    b = hinf_policy_iteration(system, QuadraticCost(Q, R), QuadraticBasis(4), GAMMA, K0,
                              rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a.eval_states, b.eval_states)


class _NaNAwayFromZero:
    """u = -K0 x near x = 0 (stabilizing there), NaN where |x_1| > 0.5 (on part of the mesh)."""

    def __init__(self, K0):
        self.K0 = K0

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        u = -x @ self.K0.T
        return np.where(np.abs(x[..., :1]) > 0.5, np.nan, u)


def test_statuses_with_throw_false(rtac_lin):
    system, A, B, _ = rtac_lin
    K0 = care(A, B, Q, R).K
    cost = QuadraticCost(Q, R)
    few = hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, K0, rng=0, n_mesh=5,
                                throw=False)
    assert few.status is Status.NOT_EXCITED and "5 samples for 10 unknowns" in few.message
    assert few.n_outer == 0 and np.all(np.isnan(few.weights))
    unstable = hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, np.zeros((1, 4)),
                                     rng=0, throw=False)
    assert unstable.status is Status.NOT_STABILIZING and "u0 must be stabilizing" in (
        unstable.message)
    Kp = ss.place_poles(A, B, [-1.0, -1.5, -2.0, -2.5]).gain_matrix
    lost = hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, Kp, rng=0,
                                 max_inner=30, on_instability="raise", throw=False)
    assert lost.status is Status.NOT_STABILIZING and len(lost.stability_losses) == 1
    assert lost.n_outer == 1 and lost.inner_weights[0].shape[0] >= 1  # kept as far as it got
    nan_u0 = hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, _NaNAwayFromZero(K0),
                                   rng=0, throw=False)
    assert nan_u0.status is Status.DIVERGED and "NaN" in nan_u0.message
    with pytest.raises(DivergenceError, match="NaN"):
        hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, _NaNAwayFromZero(K0), rng=0)
    with pytest.warns(ConvergenceWarning, match="did not converge in 1"):
        short = hinf_policy_iteration(system, cost, QuadraticBasis(4), GAMMA, K0, rng=0,
                                      max_outer=1)
    assert short.status is Status.MAX_ITER and short.n_iter == 1


def test_policy_and_value_ignore_t(lqr_run):
    x = lqr_run.eval_states[:5]
    np.testing.assert_array_equal(lqr_run.policy(x, 3.0), lqr_run.policy(x))
    np.testing.assert_array_equal(lqr_run.value(x, 3.0), lqr_run.value(x))
    assert lqr_run.status is Status.SUCCESS and lqr_run.n_iter == lqr_run.n_outer
    assert lqr_run.stats["n_policy_evaluations"] == sum(lqr_run.n_inner)
