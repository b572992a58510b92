"""DT LQR by ADP (adpkit.solvers.lqr) against scipy's DARE, closed forms and the model.

Random test systems: adpkit.systems.linear.random_stabilizable (controllable w.p. 1, spectral
radius 1.2, so usually open-loop unstable), Q = I, R = I. Their initial gain K0 is the optimal
gain of a perturbed problem (Q = I, R = 10 I): stabilizing by construction and not optimal for the
problem solved. (A near-deadbeat K0, e.g. from R = 0.1 I, makes trajectory data nearly rank
deficient; the actor-critic then refuses with InsufficientExcitationError, tested below.)
"""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import adpkit
from adpkit import DiscreteLinearSystem, QuadraticCost, TanhSaturatedCost
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NonFiniteError,
    NotStabilizingError,
    UnknownOptionError,
)
from adpkit.oracles import dare, dt_policy_cost
from adpkit.solution import Status
from adpkit.solvers.lqr import (
    Exploration,
    LQROptions,
    Transitions,
    actor_critic,
    closed_loop_estimate,
    collect_transitions,
    evaluate_policy_lstsq,
    improve_policy_lstsq,
    minimal_samples,
    policy_iteration,
    q_evaluate_lstsq,
    q_learning,
    relative_error,
    value_iteration,
    value_update_lstsq,
)
from adpkit.systems.base import DiscreteTimeSystem
from adpkit.systems.linear import random_stabilizable

REL_TOL = 1e-8  # seed-spec A6: 1e-8 relative

A1 = np.array([[0.0, -0.8], [0.8, 1.8]])
B1 = np.array([[0.0], [-1.0]])
K0_EX1 = -np.array([[0.5, 1.4]])  # u0 = [0.5, 1.4] x with u = -K x
P_EX1 = np.array([[1.506329160, 1.004913040], [1.004913040, 3.787880444]])  # S0-02


@pytest.fixture
def ex1():
    return DiscreteLinearSystem(A1, B1), QuadraticCost(np.eye(2), 1.0)


def _all_solvers(system, cost, K0, seed, vi_max_iter=500):
    """(name, result) for every algorithm of the module."""
    out = {}
    out["pi_model"] = policy_iteration(system, cost, K0)
    out["pi_data"] = policy_iteration(
        system, cost, K0, method="data", rng=np.random.default_rng(seed)
    )
    out["vi_model"] = value_iteration(system, cost, max_iter=vi_max_iter)
    out["vi_data"] = value_iteration(system, cost, method="data", rng=np.random.default_rng(seed),
                                     max_iter=vi_max_iter)
    out["actor_critic"] = actor_critic(system, cost, K0, rng=np.random.default_rng(seed))
    out["q_learning"] = q_learning(system, cost, K0, rng=np.random.default_rng(seed))
    return out


def _first_within(result, P_ref, tol=REL_TOL):
    """1-based index of the first value step with |P_j - P*| <= tol |P*| (inf if none)."""
    for j, P in enumerate(result.P_history):
        if relative_error(P, P_ref) <= tol:
            return j + 1
    return np.inf


# --- closed form and example 1 ------------------------------------------------------------


def test_scalar_closed_form():
    # x+ = a x + b u, q, r: the DARE is b^2 P^2 + (r - a^2 r - q b^2) P - q r = 0 (positive root)
    a, b, q, r = 1.5, 0.7, 2.0, 0.5
    c1 = r - a * a * r - q * b * b
    P_exact = (-c1 + np.sqrt(c1 * c1 + 4 * b * b * q * r)) / (2 * b * b)
    system, cost = DiscreteLinearSystem([[a]], [[b]]), QuadraticCost([[q]], [[r]])
    K0 = [[(a - 0.5) / b]]  # closed loop 0.5
    for name, res in _all_solvers(system, cost, K0, seed=3).items():
        np.testing.assert_allclose(res.P[0, 0], P_exact, rtol=REL_TOL, err_msg=name)
        np.testing.assert_allclose(
            res.K[0, 0], a * b * P_exact / (r + b * b * P_exact), rtol=REL_TOL, err_msg=name
        )


def test_example1_all_algorithms_match_dare_and_A6(ex1):
    system, cost = ex1
    ref = dare(A1, B1, cost.Q, cost.R)
    P_scipy = sla.solve_discrete_are(A1, B1, cost.Q, cost.R)
    np.testing.assert_allclose(P_scipy, P_EX1, atol=1e-9)
    for name, res in _all_solvers(system, cost, K0_EX1, seed=0).items():
        assert res.converged, (name, res.message)
        assert relative_error(res.P, P_scipy) <= REL_TOL, name
        np.testing.assert_allclose(res.K, ref.K, rtol=0, atol=1e-8, err_msg=name)
        np.testing.assert_allclose(np.abs(res.K[0]), [0.632911, 1.256141], atol=1e-6)  # A2
        assert res.K_history.shape == (res.n_iter + 1, 1, 2)
        assert res.P_history.shape == (res.n_iter, 2, 2)
        K_first = np.zeros((1, 2)) if name.startswith("vi") else K0_EX1
        np.testing.assert_array_equal(res.K_history[0], K_first)
        if name.endswith("model"):
            assert res.n_samples == 0
        else:
            assert res.n_samples > 0
        if name.startswith("pi") or name == "q_learning":
            assert _first_within(res, P_scipy) <= 6, name  # A6: PI <= 6 iterations
        if name.startswith("vi"):
            assert _first_within(res, P_scipy) <= 20, name  # A6: VI <= 20 iterations


def test_default_samples_per_iteration_is_twice_minimal(ex1):
    system, cost = ex1
    pi = policy_iteration(system, cost, K0_EX1, method="data", rng=np.random.default_rng(1))
    assert pi.n_samples == pi.n_iter * 2 * minimal_samples(2)
    q = q_learning(system, cost, K0_EX1, rng=np.random.default_rng(1))
    assert q.n_samples == q.n_iter * 2 * minimal_samples(2, 1)
    # the minimal count itself is enough with exact data
    pi_min = policy_iteration(
        system,
        cost,
        K0_EX1,
        method="data",
        rng=np.random.default_rng(1),
        options=LQROptions(samples_per_iter=3),
    )
    assert relative_error(pi_min.P, P_EX1) <= REL_TOL


# --- random stabilizable systems ------------------------------------------------------------


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 6), m=st.integers(1, 3), seed=st.integers(0, 2**31 - 1))
def test_random_systems_match_scipy_dare(n, m, seed):
    rng = np.random.default_rng(seed)
    A, B = random_stabilizable(n, m, rng)
    Q, R = np.eye(n), np.eye(m)
    P_ref = sla.solve_discrete_are(A, B, Q, R)
    # Badly conditioned problems (cond(P*) > 1e4, about 0.5% of draws: B nearly orthogonal to
    # the unstable mode) make the LS regressors numerically rank deficient; the data solvers
    # refuse them with InsufficientExcitationError (test_ill_conditioned_problem_is_refused).
    assume(np.linalg.cond(P_ref) <= 1e4)
    K_ref = np.linalg.solve(R + B.T @ P_ref @ B, B.T @ P_ref @ A)
    K0 = dare(A, B, Q, 10.0 * R).K  # stabilizing gain of a perturbed problem
    # VI converges linearly at the rate rho(A - B K*)^2 per step: a draw with rho* = 0.98
    # (seed 271) needs about 600 steps to tol 1e-11, past the default max_iter 500
    rho = np.max(np.abs(np.linalg.eigvals(A - B @ K_ref)))
    vi_max_iter = 100 + int(np.ceil(np.log(1e-13) / np.log(max(rho, 1e-3) ** 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        results = _all_solvers(DiscreteLinearSystem(A, B), QuadraticCost(Q, R), K0, seed,
                               vi_max_iter=max(500, vi_max_iter))
    for name, res in results.items():
        assert res.converged, name
        assert relative_error(res.P, P_ref) <= REL_TOL, (name, relative_error(res.P, P_ref))
        assert np.linalg.norm(res.K - K_ref) <= REL_TOL * max(1.0, np.linalg.norm(K_ref)), name


@pytest.mark.parametrize(("n", "m", "seed"), [(6, 1, 270), (5, 1, 271)])
def test_draws_the_property_test_found(n, m, seed):
    """Hypothesis found these: actor-critic called a stabilizing K0 non-stabilizing (its RLS
    prior pulled a barely determined period's critic indefinite; it now measures another chunk),
    and VI needed more than 500 steps (rate rho*^2 with rho* = 0.98)."""
    test_random_systems_match_scipy_dare.hypothesis.inner_test(n=n, m=m, seed=seed)


def test_ill_conditioned_problem_is_not_reported_as_success():
    rng = np.random.default_rng(1160)  # the draw of the property test above with this seed
    n, m = int(rng.integers(1, 7)), int(rng.integers(1, 4))
    A, B = random_stabilizable(n, m, rng)
    P_ref = sla.solve_discrete_are(A, B, np.eye(n), np.eye(m))
    assert np.linalg.cond(P_ref) > 1e4
    system, cost = DiscreteLinearSystem(A, B), QuadraticCost(np.eye(n), np.eye(m))
    # K0 from scipy directly: the scale-aware oracles.dare rounds this K0 differently (9e-9),
    # and from that K0 the same data iteration happens to meet tol after 394 iterations
    P0 = sla.solve_discrete_are(A, B, np.eye(n), 10.0 * np.eye(m))
    K0 = np.linalg.solve(10.0 * np.eye(m) + B.T @ P0 @ B, B.T @ P0 @ A)
    # the library's rank rule (rtol = max(N, L) eps) fits the data; whether the iterates settle
    # to tol before max_iter depends on rounding at a regressor conditioning above 1e6 (seed 0:
    # MAX_ITER with the numpy / scipy of 2026-12-16, SUCCESS after 145 iterations with numpy
    # 2.4.6 / scipy 1.17.1), so
    # over data seeds 0-5: a SUCCESS is never a wrong answer (the DARE to 1e-8), MAX_ITER is
    # not converged, and the conditioning is in stats for each (measured: 2 of 6 SUCCESS)
    for seed in range(6):
        res = policy_iteration(system, cost, K0, method="data", rng=seed, throw=False)
        assert res.status in (Status.SUCCESS, Status.MAX_ITER), res.message
        assert res.converged is (res.status is Status.SUCCESS)
        if res.converged:
            assert relative_error(res.P, P_ref) <= 1e-8
        assert res.stats["condition_value_step"].min() > 1e6  # example 1: 3 to 24
    # a stated cut-off refuses these data instead (the module's tolerance before the shared rule)
    with pytest.raises(InsufficientExcitationError, match="rank"):
        policy_iteration(system, cost, K0, method="data", rng=0, rank_rtol=1e-8)
    # the model-based solver is unaffected
    assert relative_error(policy_iteration(system, cost, K0).P, P_ref) <= REL_TOL


# --- rates and monotonicity -----------------------------------------------------------------


@pytest.mark.parametrize("method", ["model", "data"])
def test_pi_monotone_decreasing_and_quadratic(ex1, method):
    system, cost = ex1
    res = policy_iteration(system, cost, K0_EX1, method=method, rng=np.random.default_rng(5))
    Ps = res.P_history
    for j in range(len(Ps) - 1):  # P_{j+1} <= P_j in the PSD order
        assert np.linalg.eigvalsh(Ps[j] - Ps[j + 1]).min() >= -1e-12
        assert np.linalg.eigvalsh(Ps[j + 1] - P_EX1).min() >= -1e-9  # and P_j >= P*
    P_star = sla.solve_discrete_are(A1, B1, cost.Q, cost.R)
    e = np.array([np.linalg.norm(P - P_star) for P in Ps])
    # quadratic: e_{j+1} <= C e_j^2 with a bounded C, over steps whose e_j^2 is above roundoff
    use = e[:-1] > 1e-7
    ratios = e[1:][use] / e[:-1][use] ** 2
    assert ratios.size >= 3 and ratios.max() < 1.0, ratios
    assert (e[1:][use] / e[:-1][use]).max() < 0.05  # far faster than linear
    assert e[-1] < 1e-13


@pytest.mark.parametrize("method", ["model", "data"])
def test_vi_from_zero_increases_monotonically(ex1, method):
    system, cost = ex1
    res = value_iteration(system, cost, method=method, rng=np.random.default_rng(6))
    Ps = np.concatenate([np.zeros((1, 2, 2)), res.P_history])
    for j in range(len(Ps) - 1):
        assert np.linalg.eigvalsh(Ps[j + 1] - Ps[j]).min() >= -1e-10
        assert np.linalg.eigvalsh(P_EX1 - Ps[j + 1]).min() >= -1e-9  # bounded by P*
    np.testing.assert_allclose(res.P_history[0], np.eye(2), atol=1e-12)  # P_1 = Q


def test_vi_model_is_the_riccati_difference_equation(ex1):
    system, cost = ex1
    with pytest.warns(ConvergenceWarning):
        res = value_iteration(system, cost, options=LQROptions(max_iter=8, tol=1e-300))
    P = np.zeros((2, 2))
    for j in range(8):  # naive loop: P <- Q + A^T P A - A^T P B (R + B^T P B)^{-1} B^T P A
        P = (
            cost.Q
            + A1.T @ P @ A1
            - A1.T @ P @ B1 @ np.linalg.solve(cost.R + B1.T @ P @ B1, B1.T @ P @ A1)
        )
        np.testing.assert_allclose(res.P_history[j], P, rtol=1e-12, atol=1e-12)


# --- the least-squares steps against the model ----------------------------------------------


def test_ls_steps_equal_model_quantities(ex1, rng):
    system, cost = ex1
    data = collect_transitions(system, K0_EX1, 10, rng, Exploration(probe_std=0.0))
    P_K = dt_policy_cost(A1, B1, cost.Q, cost.R, K0_EX1)
    np.testing.assert_allclose(evaluate_policy_lstsq(data, cost, K0_EX1), P_K, rtol=1e-12)
    P1 = value_update_lstsq(data, cost, np.zeros((2, 2)))
    np.testing.assert_allclose(P1, cost.Q + K0_EX1.T @ cost.R @ K0_EX1, atol=1e-12)
    K = improve_policy_lstsq(data, cost, B1, P_K)
    K_model = np.linalg.solve(cost.R + B1.T @ P_K @ B1, B1.T @ P_K @ A1)
    np.testing.assert_allclose(K, K_model, rtol=1e-12)
    qdata = collect_transitions(system, K0_EX1, 20, rng, Exploration(probe_std=1.0))
    H = q_evaluate_lstsq(qdata, cost, K0_EX1)
    AB = np.hstack([A1, B1])
    H_model = sla.block_diag(cost.Q, cost.R) + AB.T @ P_K @ AB  # Q_K(x,u) = r + V_K(Ax + Bu)
    np.testing.assert_allclose(H, H_model, rtol=1e-10, atol=1e-10)


def test_collect_transitions_batched_matches_loop(ex1, rng):
    system, _ = ex1
    ex = Exploration(reset_every=4, state_scale=2.0, state_distribution="normal", probe_std=0.3)
    d = collect_transitions(system, K0_EX1, 10, rng, ex)
    assert d.x.shape == (10, 2) and d.u.shape == (10, 1)
    for k in range(10):  # naive per-sample model check
        np.testing.assert_allclose(d.x_next[k], A1 @ d.x[k] + B1 @ d.u[k], atol=1e-14)
        if k % 4 != 3 and k + 1 < 10:  # consecutive within a 4-step trajectory
            np.testing.assert_array_equal(d.x[k + 1], d.x_next[k])
    probe = d.u - (-d.x @ K0_EX1.T)
    assert 0.05 < np.std(probe) < 1.0
    d_fn = collect_transitions(system, lambda x: -(x @ K0_EX1.T), 5, np.random.default_rng(0))
    d_K = collect_transitions(system, K0_EX1, 5, np.random.default_rng(0))
    np.testing.assert_array_equal(d_fn.x_next, d_K.x_next)


class _BlackBox(DiscreteTimeSystem):
    """x+ = A x + B u behind step() only; reading A (or g when hide_B) raises."""

    def __init__(self, A, B, hide_B=False):
        self._A, self._B, self._hide_B = np.asarray(A), np.asarray(B), hide_B
        self.n_states, self.n_inputs = self._B.shape

    @property
    def A(self):
        raise AssertionError("the solver read A")

    def f(self, x):
        raise AssertionError("the solver read the drift f")

    def g(self, x):
        if self._hide_B:
            raise AssertionError("the solver read B")
        return np.broadcast_to(self._B, np.shape(x)[:-1] + self._B.shape)

    def step(self, x, u):
        return np.asarray(x) @ self._A.T + np.asarray(u) @ self._B.T


def test_data_solvers_never_read_A_and_q_learning_not_B():
    cost = QuadraticCost(np.eye(2), 1.0)
    box = _BlackBox(A1, B1)
    for res in (
        policy_iteration(box, cost, K0_EX1, method="data", rng=np.random.default_rng(0)),
        value_iteration(box, cost, method="data", rng=np.random.default_rng(0)),
        actor_critic(box, cost, K0_EX1, rng=np.random.default_rng(0)),
        q_learning(_BlackBox(A1, B1, hide_B=True), cost, K0_EX1, rng=np.random.default_rng(0)),
    ):
        assert relative_error(res.P, P_EX1) <= REL_TOL, res.algorithm


# --- determinism ------------------------------------------------------------------------------


def test_same_seed_identical_arrays(ex1):
    system, cost = ex1
    a = _all_solvers(system, cost, K0_EX1, seed=11)
    b = _all_solvers(system, cost, K0_EX1, seed=11)
    for name in a:
        np.testing.assert_array_equal(a[name].P_history, b[name].P_history)
        np.testing.assert_array_equal(a[name].K_history, b[name].K_history)
    c = policy_iteration(system, cost, K0_EX1, method="data", rng=np.random.default_rng(12))
    d1 = collect_transitions(system, K0_EX1, 6, np.random.default_rng(11))
    d2 = collect_transitions(system, K0_EX1, 6, np.random.default_rng(12))
    assert not np.array_equal(d1.x, d2.x)
    assert c.n_iter >= 1


# --- bad input and failure modes --------------------------------------------------------------


def test_pi_refuses_non_stabilizing_K0(ex1):
    system, cost = ex1
    with pytest.raises(NotStabilizingError, match=r"spectral radius of A - B K0 is 2\.8"):
        policy_iteration(system, cost, [[0.5, 1.4]])  # u = -[0.5, 1.4] x: |eig| = 2.83 (S0-06)
    with pytest.raises(NotStabilizingError, match="not stabilizing"):
        policy_iteration(system, cost, [[0.5, 1.4]], method="data", rng=np.random.default_rng(0))
    with pytest.raises(ValueError):  # also a ValueError
        policy_iteration(system, cost, np.zeros((1, 2)))


def test_insufficient_excitation_is_reported(ex1):
    system, cost = ex1
    no_probe = LQROptions(exploration=Exploration(probe_std=0.0))
    with pytest.raises(InsufficientExcitationError, match=r"rank 3 but there are 6 unknowns"):
        q_learning(system, cost, K0_EX1, rng=np.random.default_rng(0), options=no_probe)
    few = LQROptions(samples_per_iter=2)
    with pytest.raises(InsufficientExcitationError, match="2 samples for 3 unknowns"):
        policy_iteration(
            system, cost, K0_EX1, method="data", rng=np.random.default_rng(0), options=few
        )
    # all samples on one line x = t v: xbar spans one direction only
    x = np.outer(np.linspace(0.1, 1, 8), [1.0, 2.0])
    u = -x @ K0_EX1.T
    data = Transitions(x, u, x @ A1.T + u @ B1.T)
    with pytest.raises(InsufficientExcitationError, match="rank"):
        evaluate_policy_lstsq(data, cost, K0_EX1)
    # actor-critic: a period too short to excite the 3 critic weights, and no extension
    short = LQROptions(samples_per_iter=2, max_period_chunks=1)
    with pytest.raises(
        InsufficientExcitationError,
        match=r"period 0: the TD regressor: 2 samples for 3 unknowns.*after 1 chunk\(s\) of 2",
    ):
        actor_critic(system, cost, K0_EX1, rng=np.random.default_rng(0), options=short)


def test_actor_critic_extends_short_periods_until_exciting(ex1):
    system, cost = ex1
    opts = LQROptions(samples_per_iter=2, max_period_chunks=10)
    res = actor_critic(system, cost, K0_EX1, rng=np.random.default_rng(0), options=opts)
    assert relative_error(res.P, P_EX1) <= REL_TOL
    assert res.n_samples % 2 == 0 and res.n_samples >= 2 * 2 * res.n_iter  # >= 2 chunks each


def test_unknown_options_are_refused(ex1):
    system, cost = ex1
    with pytest.raises(UnknownOptionError, match="'model', 'data'"):
        policy_iteration(system, cost, K0_EX1, method="montecarlo")
    with pytest.raises(UnknownOptionError, match="valid options are: max_iter, tol"):
        value_iteration(system, cost, max_iters=3)
    with pytest.raises(InvalidParameterError, match="keywords instead of a mapping"):
        value_iteration(system, cost, options={"max_iter": 3})  # no Mapping form
    with pytest.raises(UnknownOptionError, match="'uniform', 'normal'"):
        Exploration(state_distribution="sobol")
    with pytest.raises(InvalidParameterError, match="rng is required"):
        q_learning(system, cost, K0_EX1)


def test_nan_data_raise_nonfinite(ex1):
    _, cost = ex1
    x = np.ones((5, 2))
    x[2, 1] = np.nan
    with pytest.raises(NonFiniteError, match="x contains NaN"):
        Transitions(x, np.zeros((5, 1)), np.ones((5, 2)))
    with pytest.raises(NonFiniteError, match="P_prev"):
        good = Transitions(np.ones((5, 2)), np.zeros((5, 1)), np.ones((5, 2)))
        value_update_lstsq(good, cost, [[np.inf, 0], [0, 1]])


def test_diverging_runs_stop_with_divergence_error(ex1):
    system, cost = ex1
    # VI from K_0 = 0 on 50-step trajectories of the open-loop unstable plant (|eig| 1.31)
    opts = LQROptions(exploration=Exploration(reset_every=60), divergence_bound=1e3)
    with pytest.raises(DivergenceError, match="exceeds divergence_bound"):
        value_iteration(system, cost, method="data", rng=np.random.default_rng(0), options=opts)
    # model VI on a non-stabilizable pair: P grows without bound
    bad = DiscreteLinearSystem([[1.5, 0.0], [0.0, 0.5]], [[0.0], [1.0]])
    with pytest.raises(DivergenceError, match="value_bound"):
        value_iteration(bad, cost, options=LQROptions(value_bound=1e8))

    class NaNSystem(_BlackBox):
        def step(self, x, u):
            return np.full(np.shape(x), np.nan)

    with pytest.raises(DivergenceError, match="diverged"):
        policy_iteration(
            NaNSystem(A1, B1), cost, K0_EX1, method="data", rng=np.random.default_rng(0)
        )


def test_non_convergence_warns_and_flags(ex1):
    system, cost = ex1
    with pytest.warns(ConvergenceWarning, match="not converged after 3 iterations"):
        res = value_iteration(system, cost, options=LQROptions(max_iter=3))
    assert not res.converged and res.n_iter == 3 and "max_iter" in res.message


# --- the result contract: status, throw, stats, policy ------------------------------------------

# An undetectable plant, written here: the unstable mode x1 (eigenvalue 2) is not seen by Q, and
# B = [1; 1] drives both modes. VI from P_0 = 0 keeps P_11 = 0, so its gain leaves x1 alone and
# converges to a non-stabilizing Riccati solution; the DARE's stabilizing solution exists.
A_UND = np.diag([2.0, 0.5])
B_UND = np.array([[1.0], [1.0]])
Q_UND = np.diag([0.0, 1.0])


@pytest.fixture
def undetectable():
    return DiscreteLinearSystem(A_UND, B_UND), QuadraticCost(Q_UND, 1.0)


def test_vi_on_an_undetectable_plant_is_not_stabilizing_not_success(undetectable):
    system, cost = undetectable
    res = value_iteration(system, cost, throw=False)
    assert res.status is Status.NOT_STABILIZING and not res.converged
    assert res.K[0, 0] == 0.0  # the gain ignores the unstable mode
    np.testing.assert_allclose(res.stats["spectral_radius"], 2.0, rtol=1e-12)
    with pytest.raises(NotStabilizingError, match=r"spectral radius of A - B K \(model\) is 2 "):
        value_iteration(system, cost)
    # from data (A unknown): the closed loop is estimated from the last batch. With tol 1e-6 the
    # iterates settle before roundoff in P_11 (growing 4x per step) moves them: the same
    # non-stabilizing fixed point, and the estimate finds the same radius
    data = value_iteration(system, cost, method="data", rng=0, tol=1e-6, throw=False)
    assert data.status is Status.NOT_STABILIZING, data.message
    np.testing.assert_allclose(data.stats["spectral_radius"], 2.0, rtol=1e-9)
    with pytest.raises(NotStabilizingError, match=r"of A_hat - B K.* is 2 \(>= 1\)"):
        value_iteration(system, cost, method="data", rng=0, tol=1e-6)


def test_the_stabilizing_dare_gain_passes_the_closed_loop_check(undetectable):
    system, cost = undetectable
    P = sla.solve_discrete_are(A_UND, B_UND, Q_UND, np.eye(1))
    K = np.linalg.solve(np.eye(1) + B_UND.T @ P @ B_UND, B_UND.T @ P @ A_UND)
    rho = float(np.max(np.abs(np.linalg.eigvals(A_UND - B_UND @ K))))
    assert rho < 1.0
    data = collect_transitions(system, K, 6, np.random.default_rng(0))
    M, _ = closed_loop_estimate(data, K, B_UND)
    np.testing.assert_allclose(M, A_UND - B_UND @ K, atol=1e-12)
    for method in ("model", "data"):
        res = policy_iteration(system, cost, K, method=method, rng=1)
        assert res.status is Status.SUCCESS, res.message
        np.testing.assert_allclose(res.K, K, atol=1e-8)
        np.testing.assert_allclose(res.stats["spectral_radius"], rho, atol=1e-9)
    # VI from data with the default tol: roundoff lifts P_11 off the non-stabilizing fixed point
    # and VI ends at the stabilizing solution; SUCCESS comes with a stabilizing gain only
    vi = value_iteration(system, cost, method="data", rng=0)
    assert vi.status is Status.SUCCESS and vi.stats["spectral_radius"] < 1.0
    np.testing.assert_allclose(vi.K, K, atol=1e-8)


def test_throw_false_returns_each_failure_with_its_last_iterate(ex1):
    system, cost = ex1
    bad_K0 = np.array([[0.5, 1.4]])  # |eig(A - B K0)| = 2.83
    res = policy_iteration(system, cost, bad_K0, throw=False)
    assert res.status is Status.NOT_STABILIZING and "spectral radius of A - B K0" in res.message
    np.testing.assert_array_equal(res.K, bad_K0)
    np.testing.assert_array_equal(res.P, np.zeros((2, 2)))
    assert res.n_iter == 0 and res.P_history.shape == (0, 2, 2) and res.K_history.shape == (1, 1, 2)
    res = policy_iteration(system, cost, bad_K0, method="data", rng=0, throw=False)
    assert res.status is Status.NOT_STABILIZING and "negative eigenvalue" in res.message
    res = q_learning(system, cost, K0_EX1, rng=0, exploration=Exploration(), throw=False)
    assert res.status is Status.NOT_EXCITED and "rank 3 but there are 6 unknowns" in res.message
    res = actor_critic(system, cost, K0_EX1, rng=0, samples_per_iter=2, max_period_chunks=1,
                       throw=False)
    assert res.status is Status.NOT_EXCITED and res.n_iter == 0
    res = value_iteration(system, cost, method="data", rng=0, divergence_bound=1e3,
                          exploration=Exploration(reset_every=60), throw=False)
    assert res.status is Status.DIVERGED and "divergence_bound" in res.message
    unstabilizable = DiscreteLinearSystem([[1.5, 0.0], [0.0, 0.5]], [[0.0], [1.0]])
    res = value_iteration(unstabilizable, cost, value_bound=1e8, throw=False)
    assert res.status is Status.DIVERGED and res.n_iter > 10  # the iterates before the blow-up
    assert np.max(np.abs(res.P)) <= 1e8 and res.K_history.shape == (res.n_iter + 1, 1, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)  # MAX_ITER is silent without throw
        res = value_iteration(system, cost, max_iter=3, throw=False)
    assert res.status is Status.MAX_ITER and res.n_iter == 3


def test_keywords_options_and_int_seeds_are_the_same_run(ex1):
    system, cost = ex1
    a = policy_iteration(system, cost, K0_EX1, method="data", rng=np.random.default_rng(4),
                         options=LQROptions(max_iter=4, samples_per_iter=5), throw=False)
    b = policy_iteration(system, cost, K0_EX1, method="data", rng=4, max_iter=4,
                         samples_per_iter=5, throw=False)
    c = policy_iteration(system, cost, K0_EX1, method="data", rng=4, throw=False,
                         options=LQROptions(max_iter=1), max_iter=4, samples_per_iter=5)
    for other in (b, c):
        np.testing.assert_array_equal(a.P_history, other.P_history)
        assert other.options == a.options
    with pytest.raises(InvalidParameterError, match="rng must be a numpy.random.Generator"):
        q_learning(system, cost, K0_EX1, rng="0")
    with pytest.raises(InvalidParameterError, match="LQROptions.max_iter must be >= 1"):
        value_iteration(system, cost, max_iter=0)
    with pytest.raises(InvalidParameterError, match="cost must be a QuadraticCost"):
        value_iteration(system, TanhSaturatedCost(np.eye(2), [[1.0]], [1.0]))


def test_stats_hold_the_diagnostics(ex1):
    system, cost = ex1
    res = policy_iteration(system, cost, K0_EX1, method="data", rng=2)
    rho = float(np.max(np.abs(np.linalg.eigvals(A1 - B1 @ res.K))))
    np.testing.assert_allclose(res.stats["spectral_radius"], rho, rtol=1e-9)  # estimated
    assert res.stats["rel_change"] <= res.options.tol
    for key in ("condition_value_step", "condition_improvement"):
        c = res.stats[key]
        assert c.shape == (res.n_iter,) and np.all(c >= 1.0) and np.all(np.isfinite(c))
    q = q_learning(system, cost, K0_EX1, rng=2)
    assert q.stats["condition_value_step"].shape == (q.n_iter,)
    assert "[A_hat B_hat]" in q.stats["spectral_radius_of"]
    model = value_iteration(system, cost)
    assert model.stats["spectral_radius_of"] == "A - B K (model)"
    assert "condition_value_step" not in model.stats


def test_closed_loop_estimate_without_B_needs_probing(ex1):
    system, _ = ex1
    probed = collect_transitions(system, K0_EX1, 8, np.random.default_rng(0),
                                 Exploration(probe_std=1.0))
    M, cond = closed_loop_estimate(probed, K0_EX1)
    np.testing.assert_allclose(M, A1 - B1 @ K0_EX1, atol=1e-12)
    assert cond >= 1.0
    on_policy = collect_transitions(system, K0_EX1, 8, np.random.default_rng(0))
    with pytest.raises(InsufficientExcitationError, match="rank 2 but there are 3 unknowns"):
        closed_loop_estimate(on_policy, K0_EX1)


def test_result_policy_value_save_and_pickle(ex1, tmp_path):
    system, cost = ex1
    res = q_learning(system, cost, K0_EX1, rng=3)
    x = np.random.default_rng(0).standard_normal((4, 3, 2))
    u = res.policy(x, 7)
    assert u.shape == (4, 3, 1)
    np.testing.assert_array_equal(u, -(x @ res.K.T))
    np.testing.assert_allclose(res.value(x), np.einsum("abi,ij,abj->ab", x, res.P, x))
    traj = adpkit.simulate(system, res.policy, np.array([1.0, -1.0]), 30, cost)
    assert np.max(np.abs(traj.states[-1])) < 1e-6
    res.save(tmp_path / "q.npz")
    for again in (adpkit.load(tmp_path / "q.npz"), pickle.loads(pickle.dumps(res))):
        assert type(again) is type(res) and again.status is Status.SUCCESS
        np.testing.assert_array_equal(again.H, res.H)
        np.testing.assert_array_equal(again.stats["condition_value_step"],
                                      res.stats["condition_value_step"])
        assert again.options == res.options
    with pytest.raises(ValueError, match=r"x must have shape \(\.\.\., 2\)"):
        res.policy(np.ones(3))
