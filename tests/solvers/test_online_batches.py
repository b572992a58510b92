"""Batches of independent online learners: ``dhp_online`` and ``adhdp(mode="online")`` with a
sequence of ``rng`` (adpkit.solvers.dhp.SolutionBatch). Learner b against the single-learner
call with rng[b] (the independent answer: the unbatched path), the LQR forms against scipy's
DARE on random stabilizable plants written here, one diverging learner among good ones, and
the error paths."""

from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit import DiscreteTimeSystem, Status
from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import (
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.solvers.adhdp import adhdp
from adpkit.solvers.dhp import SolutionBatch, dhp_online
from tests.solvers.random_dt_lqr import random_dt_lqr

#: the issue's bound: the quadratic-critic forms reach the DARE to 1e-6 (relative, Frobenius)
DARE_TOL = 1e-6
#: learner b of a batch against its own call: the same operations on stacked arrays, so they
#: differ only by the rounding of BLAS on a (B, n) block against a (1, n) row
SAME_TOL = 1e-10


def random_problem(seed: int, n: int = 3, m: int = 2):
    """A random DT LQR problem (:func:`tests.solvers.random_dt_lqr.random_dt_lqr`): the plant,
    the cost, the DARE (P, K) by scipy and a stabilizing gain K0."""
    A, B, Q, R, P, K, K0 = random_dt_lqr(seed, n, m)
    return adpkit.DiscreteLinearSystem(A, B), QuadraticCost(Q, R), P, K, K0


def rel(P, P_ref):
    return np.linalg.norm(P - P_ref) / np.linalg.norm(P_ref)


#: the same with an actor whose roots of (D2) take several Newton steps (a non-LQR critic): the
#: roots stop at |h| <= 1e-10 of the start, so rounding-level differences of the inputs may
#: stop them one Newton step apart, which moves the roots at the level of that stop
ROOT_TOL = 1e-8


def assert_same_learner(batch_sol, single, weights, tol=SAME_TOL):
    """Learner of a batch == the single call: status, iterations, every weight history."""
    assert batch_sol.status is single.status, (batch_sol.message, single.message)
    assert batch_sol.n_iter == single.n_iter
    for name in weights:
        a, b = getattr(batch_sol, name), getattr(single, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=tol,
                                   atol=tol * max(1.0, float(np.max(np.abs(b)))),
                                   err_msg=name)


DHP_WEIGHTS = ("W_L", "W_A", "W_L_history", "W_A_history")
ADHDP_WEIGHTS = ("W_Q", "W_A", "W_Q_history", "W_A_history")


def test_dhp_online_batch_learners_are_the_single_calls():
    system, cost, _, _, _ = random_problem(3)
    lin = PolynomialBasis(3, (1,))
    seeds = [11, 12, 13, 14]
    batch = dhp_online(system, cost, lin, lin, rng=seeds)
    assert isinstance(batch, SolutionBatch) and len(batch) == 4
    for b, seed in enumerate(seeds):
        single = dhp_online(system, cost, lin, lin, rng=seed)
        assert_same_learner(batch[b], single, DHP_WEIGHTS)
        assert batch[b].stats["n_samples"] == single.stats["n_samples"]
        np.testing.assert_allclose(batch.P[b], single.P, rtol=SAME_TOL)
    # a batch of one is the single call bit for bit (the same stacked operations, B = 1)
    one = dhp_online(system, cost, lin, lin, rng=np.array([12]))
    single = dhp_online(system, cost, lin, lin, rng=12)
    assert np.array_equal(one[0].W_L_history, single.W_L_history)
    assert np.array_equal(one[0].W_A_history, single.W_A_history)


def test_dhp_online_batch_non_lqr_critic_and_max_iter():
    """A cubic costate critic (no P: the value is the line integral) and a period cap: the
    MAX_ITER learners and their checks against the single calls, Generators given as such."""
    system, cost, _, _, _ = random_problem(4, n=2, m=1)
    crit, lin = PolynomialBasis(2, (1, 3)), PolynomialBasis(2, (1,))
    x0 = np.array([[0.5, -0.5], [0.1, 0.9], [-0.7, 0.2]])
    batch = dhp_online(system, cost, crit, lin, rng=[np.random.default_rng(s) for s in (1, 2, 3)],
                       x0=x0, max_iter=6, throw=False)
    assert batch.P is None and batch.status is Status.MAX_ITER
    for b, seed in enumerate((1, 2, 3)):
        single = dhp_online(system, cost, crit, lin, rng=np.random.default_rng(seed), x0=x0[b],
                            max_iter=6, throw=False)
        assert_same_learner(batch[b], single, DHP_WEIGHTS, tol=ROOT_TOL)
        for key in ("costate_residual", "min_value", "spectral_radius"):
            np.testing.assert_allclose(batch[b].stats[key], single.stats[key], rtol=1e-8,
                                       atol=1e-12, err_msg=key)
        xs = np.random.default_rng(b).uniform(-1, 1, (5, 2))
        np.testing.assert_allclose(batch[b].value(xs), single.value(xs), rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("m", [2, 1])  # m = 1: the actor's grid seed over each learner's box
def test_adhdp_online_batch_learners_are_the_single_calls(m):
    system, cost, _, _, K0 = random_problem(5, n=3, m=m)
    crit, lin = QuadraticBasis(3 + m), PolynomialBasis(3, (1,))
    seeds = [0, 7, 9]
    batch = adhdp(system, cost, crit, lin, mode="online", W_A0=-K0.T, rng=seeds)
    assert batch.status is Status.SUCCESS, batch.message
    for b, seed in enumerate(seeds):
        single = adhdp(system, cost, crit, lin, mode="online", W_A0=-K0.T, rng=seed)
        assert_same_learner(batch[b], single, ADHDP_WEIGHTS)
        np.testing.assert_allclose(batch[b].H, single.H, rtol=SAME_TOL, atol=SAME_TOL)
        assert batch[b].n_samples == single.n_samples
        np.testing.assert_allclose(batch[b].stats["spectral_radius"],
                                   single.stats["spectral_radius"], rtol=1e-8)


@pytest.mark.parametrize("plant", [0, 1])
def test_batches_reach_the_dare(plant):
    """Each plant, 8 seeds per method: pass rate 8 of 8 (SUCCESS and P, K within 1e-6 of the
    DARE); the batch's P and K stacks, and its policy in simulate, are the learners'."""
    system, cost, P, K, K0 = random_problem(20 + plant)
    n, m = system.n_states, system.n_inputs
    lin = PolynomialBasis(n, (1,))
    seeds = list(range(100, 108))
    d = dhp_online(system, cost, lin, lin, rng=seeds, throw=False)
    q = adhdp(system, cost, QuadraticBasis(n + m), lin, mode="online", W_A0=-K0.T, rng=seeds,
              throw=False)
    for batch in (d, q):
        ok = [s.status is Status.SUCCESS and rel(s.P, P) < DARE_TOL and rel(s.K, K) < DARE_TOL
              for s in batch]
        assert sum(ok) == 8, [(s.status.name, rel(s.P, P)) for s in batch]
        assert batch.status is Status.SUCCESS and batch.succeeded.all()
        assert batch.P.shape == (8, n, n) and batch.K.shape == (8, m, n)
        x0 = np.random.default_rng(plant).uniform(-1, 1, (8, n))
        tr = adpkit.simulate(system, batch.policy, x0, 3)
        np.testing.assert_allclose(tr.inputs[0], np.einsum("bmi,bi->bm", -batch.K, x0),
                                   atol=1e-9 * np.abs(K).max())
        np.testing.assert_allclose(batch.value(x0), np.einsum("bi,ij,bj->b", x0, P, x0),
                                   rtol=1e-6)
        tr1 = adpkit.simulate(system, batch[3].policy, x0, 3)  # one learner, on its own
        np.testing.assert_allclose(tr1.inputs[0], -x0 @ batch.K[3].T, atol=1e-12)


def test_one_diverging_learner_leaves_the_others_alone():
    system, cost, _, _, K0 = random_problem(6)
    n, m = system.n_states, system.n_inputs
    lin = PolynomialBasis(n, (1,))
    seeds = [1, 2, 3]
    # dhp_online: learner 1 starts with a huge gain, its measured states leave state_bound
    W = np.zeros((3, n, m))
    W[1] = 1e4
    d = dhp_online(system, cost, lin, lin, rng=seeds, W_A0=W, throw=False)
    q_W = np.repeat(-K0.T[None], 3, axis=0)
    q_W[1] *= -30.0  # a destabilizing actor: the online data leave divergence_bound
    q = adhdp(system, cost, QuadraticBasis(n + m), lin, mode="online", W_A0=q_W, rng=seeds,
              throw=False)
    for batch, run, weights in (
            (d, lambda s, W0: dhp_online(system, cost, lin, lin, rng=s, W_A0=W0), DHP_WEIGHTS),
            (q, lambda s, W0: adhdp(system, cost, QuadraticBasis(n + m), lin, mode="online",
                                    rng=s, W_A0=W0), ADHDP_WEIGHTS)):
        assert batch.statuses == (Status.SUCCESS, Status.DIVERGED, Status.SUCCESS)
        assert batch.status is Status.DIVERGED and "learner 1" in batch.message
        assert "bound" in batch[1].message  # state_bound, divergence_bound
        assert batch.P is not None and batch.stats["status_counts"] == {"SUCCESS": 2,
                                                                        "DIVERGED": 1}
        for b in (0, 2):  # the good learners as if they had run alone
            assert_same_learner(batch[b], run(seeds[b], (W if batch is d else q_W)[b]),
                                weights)
    with pytest.raises(DivergenceError, match="learner 1"):
        dhp_online(system, cost, lin, lin, rng=seeds, W_A0=W)


def test_batch_input_errors():
    system, cost, _, _, K0 = random_problem(0, n=2, m=1)
    lin, crit = PolynomialBasis(2, (1,)), QuadraticBasis(3)
    dhp = dict(system=system, cost=cost, critic_basis=lin, actor_basis=lin)
    with pytest.raises(ShapeError, match=r"x0 must have shape \(2,\) or \(3, 2\)"):
        dhp_online(**dhp, rng=[0, 1, 2], x0=np.zeros((4, 2)))
    with pytest.raises(ShapeError, match="W_A0"):
        dhp_online(**dhp, rng=[0, 1, 2], W_A0=np.zeros((2, 2, 1)))
    with pytest.raises(ShapeError, match="x0"):
        dhp_online(**dhp, rng=0, x0=np.zeros((3, 2)))  # a batch of x0 needs one rng each
    with pytest.raises(InvalidParameterError, match="empty"):
        dhp_online(**dhp, rng=[])
    g = np.random.default_rng(0)
    with pytest.raises(InvalidParameterError, match="same Generator"):
        dhp_online(**dhp, rng=[g, np.random.default_rng(1), g])
    with pytest.raises(InvalidParameterError, match=r"rng\[1\]"):
        dhp_online(**dhp, rng=[0, None])
    with pytest.raises(InvalidParameterError, match="1-D"):
        dhp_online(**dhp, rng=np.zeros((2, 2), dtype=int))
    online = dict(mode="online", W_A0=-K0.T)
    with pytest.raises(ShapeError, match=r"x0 must have shape \(2,\) or \(2, 2\)"):
        adhdp(system, cost, crit, lin, rng=[0, 1], x0=np.zeros((3, 2)), **online)
    with pytest.raises(ShapeError, match="W_A0"):
        adhdp(system, cost, crit, lin, rng=[0, 1], mode="online", W_A0=np.zeros((3, 2, 1)))
    with pytest.raises(InvalidParameterError, match="mode='online'"):
        adhdp(system, cost, crit, lin, rng=[0, 1])  # batch mode: one data set, one rng
    with pytest.raises(InvalidParameterError, match="x0 is for mode='online'"):
        adhdp(system, cost, crit, lin, rng=0, x0=np.zeros(2))
    batch = adhdp(system, cost, crit, lin, rng=[0, 1], **online)
    with pytest.raises(ShapeError, match=r"\(\.\.\., 2, n\)"):
        batch.policy(np.zeros(2))


def test_too_short_a_period_is_not_excited_for_every_learner():
    """Periods of 3 samples cannot estimate the initial closed loop ([A B], 5 unknowns): each
    learner of an online ADHDP batch (and the one-learner call, the batch of one) ends
    NOT_EXCITED with the estimate's message; throw=True raises InsufficientExcitationError."""
    system, cost, _, _, K0 = random_problem(0)
    n, m = system.n_states, system.n_inputs
    args = (system, cost, QuadraticBasis(n + m), PolynomialBasis(n, (1,)))
    kw = dict(mode="online", W_A0=-K0.T, period=3)
    batch = adhdp(*args, rng=[1, 2], throw=False, **kw)
    assert batch.statuses == (Status.NOT_EXCITED, Status.NOT_EXCITED)
    assert all("3 samples for 5 unknowns" in s.message for s in batch)
    assert adhdp(*args, rng=1, throw=False, **kw).status is Status.NOT_EXCITED
    with pytest.raises(InsufficientExcitationError, match="3 samples for 5 unknowns"):
        adhdp(*args, rng=[1, 2], **kw)


def test_dhp_online_gradient_critic_reaches_the_dare():
    """Prokhorov & Wunsch's per-sample gradient critic (critic_update="gradient", (D3)) on two
    random plants, 8 seeds each in a batch: pass rate 8 of 8 within 1e-6 of the DARE; learner
    b of the batch is its single call; an unknown update or a step outside (0, 2) raises."""
    for plant in (0, 21):
        system, cost, P, K, _ = random_problem(plant)
        lin = PolynomialBasis(3, (1,))
        seeds = list(range(8))
        batch = dhp_online(system, cost, lin, lin, rng=seeds, critic_update="gradient",
                           throw=False)
        ok = [s.status is Status.SUCCESS and rel(s.P, P) < DARE_TOL and rel(s.K, K) < DARE_TOL
              for s in batch]
        assert sum(ok) == 8, [(s.status.name, rel(s.P, P)) for s in batch]
        single = dhp_online(system, cost, lin, lin, rng=seeds[5], critic_update="gradient")
        assert_same_learner(batch[5], single, DHP_WEIGHTS)
        # the per-sample critic is not the period's least squares: other iterates, same limit
        rls = dhp_online(system, cost, lin, lin, rng=seeds[5])
        assert rls.n_iter != single.n_iter
    with pytest.raises(UnknownOptionError, match="critic_update"):
        dhp_online(system, cost, lin, lin, rng=0, critic_update="lms")
    with pytest.raises(InvalidParameterError, match="critic_lr"):
        dhp_online(system, cost, lin, lin, rng=0, critic_update="gradient", critic_lr=2.0)


@dataclass(frozen=True)
class DampedPendulum(DiscreteTimeSystem):
    """x+ = [x1 + h x2, x2 + h (-sin x1 - 0.2 x2 + u)], h = 0.1: a nonlinear plant, stable at
    0 (linearization eigenvalues of modulus sqrt(0.99))."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        return np.stack([x[..., 0] + 0.1 * x[..., 1],
                         x[..., 1] - 0.1 * np.sin(x[..., 0]) - 0.02 * x[..., 1]], axis=-1)

    def g(self, x):
        return np.broadcast_to(np.array([[0.0], [0.1]]), np.shape(x)[:-1] + (2, 1))


def test_batches_on_a_nonlinear_plant_are_the_single_calls():
    """Non-polynomial dynamics and critics whose actor roots need several Newton steps: every
    learner of a batch (capped at a few periods: MAX_ITER) is its single call to ROOT_TOL;
    x0 per learner for ADHDP."""
    system, cost = DampedPendulum(), QuadraticCost(np.eye(2), 1.0)
    odd = PolynomialBasis.odd(2, 3)
    seeds = [4, 5, 6]
    d = dhp_online(system, cost, odd, odd, rng=seeds, max_iter=4, throw=False)
    crit = PolynomialBasis(3, (2, 4))
    x0 = np.array([[0.3, -0.2], [-0.5, 0.1], [0.0, 0.8]])
    q = adhdp(system, cost, crit, odd, mode="online", rng=seeds, x0=x0, max_iter=3,
              throw=False)
    for b, seed in enumerate(seeds):
        assert_same_learner(d[b], dhp_online(system, cost, odd, odd, rng=seed, max_iter=4,
                                             throw=False), DHP_WEIGHTS, tol=ROOT_TOL)
        assert_same_learner(q[b], adhdp(system, cost, crit, odd, mode="online", rng=seed,
                                        x0=x0[b], max_iter=3, throw=False),
                            ADHDP_WEIGHTS, tol=ROOT_TOL)


def test_stacked_rls_update_equals_one_update_per_learner():
    """adpkit._linalg.sqrt_information_update on a stack (the batched online DHP / ADHDP
    critic) against the one-learner call per matrix, and the RLS answer against lstsq."""
    from adpkit._linalg import (
        sqrt_information_prior,
        sqrt_information_solve,
        sqrt_information_update,
    )

    rng = np.random.default_rng(7)
    B, L, N = 5, 4, 30
    rows, rhs = rng.normal(size=(N, B, L)), rng.normal(size=(N, B))
    stack = np.stack([sqrt_information_prior(np.zeros(L), 1e12) for _ in range(B)])
    one = stack.copy()
    for k in range(N):
        sqrt_information_update(stack, rows[k], rhs[k])
        for b in range(B):
            sqrt_information_update(one[b], rows[k, b], rhs[k, b])
    np.testing.assert_array_equal(stack, one)
    for b in range(B):
        ref = np.linalg.lstsq(rows[:, b], rhs[:, b], rcond=None)[0]
        np.testing.assert_allclose(sqrt_information_solve(stack[b]), ref, rtol=1e-8, atol=1e-10)


def test_stacked_full_rank_rule_equals_the_one_matrix_rule():
    """adpkit._linalg.full_rank_rows on a stack: the weights and conditions of
    full_rank_lstsq per matrix (bitwise), and a rank-deficient or non-finite member fails
    with the message that full_rank_lstsq raises for it, the others unaffected."""
    from adpkit._linalg import full_rank_lstsq, full_rank_rows
    from adpkit.errors import InsufficientExcitationError

    rng = np.random.default_rng(11)
    A, b = rng.normal(size=(4, 12, 3)), rng.normal(size=(4, 12, 2))
    A[1, :, 2] = 2.0 * A[1, :, 0]  # rank 2
    A[3, 5, 1] = np.nan
    fit = full_rank_rows(A, b, what="fit", hint="excite more")
    np.testing.assert_array_equal(fit.ok, [True, False, True, False])
    for i in range(4):
        if fit.ok[i]:
            one = full_rank_lstsq(A[i], b[i], what="fit", hint="excite more")
            np.testing.assert_array_equal(fit.w[i], one.w)
            assert fit.condition[i] == one.condition
        else:
            assert np.all(np.isnan(fit.w[i])) and np.isnan(fit.condition[i])
            with pytest.raises(InsufficientExcitationError) as err:
                full_rank_lstsq(A[i], b[i], what="fit", hint="excite more")
            assert str(err.value) == fit.errors[i]
    assert "rank 2" in fit.errors[1] and "NaN" in fit.errors[3]
    short = full_rank_rows(A[:, :2], None, what="fit", hint="excite more")
    assert not short.ok.any() and "2 samples for 3 unknowns" in short.errors[0]
