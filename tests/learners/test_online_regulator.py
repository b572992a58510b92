"""Online regulator (S0-06): Tier B1/B2 on example 1, eqs. (27) and (30), batching, bad input."""

import os

import numpy as np
import pytest

from adpkit import (
    DiscreteLinearSystem,
    PolynomialBasis,
    QuadraticBasis,
    QuadraticCost,
    Status,
    simulate,
)
from adpkit.costs import TanhSaturatedCost
from adpkit.errors import (
    DivergenceError,
    InvalidParameterError,
    NotAvailableError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.learners.online_regulator import (
    OnlineRegulator,
    OnlineRegulatorData,
    OnlineRegulatorOptions,
    critic_update,
    initial_actor_weights,
)
from adpkit.oracles import dare
from adpkit.reproductions.paper_factories import example1_learner
from adpkit.systems.base import DiscreteTimeSystem
from adpkit.systems.jagannathan import online_example1

SYS = online_example1()
COST = QuadraticCost(np.eye(2), 1.0)
SOL = dare(SYS.A, SYS.B, COST.Q, COST.R)
# V* = x^T P x in the 15-term even basis: [P11, 2 P12, P22, 0, ...]; u* = -K x
WC_STAR = np.r_[SOL.P[0, 0], 2 * SOL.P[0, 1], SOL.P[1, 1], np.zeros(12)]
WA_STAR = -SOL.K[0]
WA0 = initial_actor_weights([0.5, 1.4], 12)


def _tier_b(seeds, n_steps=3000):
    reg = example1_learner()
    rngs = [np.random.default_rng(s) for s in seeds]
    x0 = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    return reg.run(x0, n_steps, rngs, W_A0=WA0, record=False)


def _check_b1_b2(res):
    Wc, WA = res.W_c, res.W_A[..., 0]
    # B1: critic within 0.01 of the DARE weights, other 12 |w| <= 0.02
    np.testing.assert_allclose(Wc[:, :3], np.broadcast_to(WC_STAR[:3], Wc[:, :3].shape), atol=0.01)
    assert np.max(np.abs(Wc[:, 3:])) <= 0.02
    # B2: actor within 0.015 of the DARE gain, higher terms |w| <= 0.06
    np.testing.assert_allclose(WA[:, :2], np.broadcast_to(WA_STAR, WA[:, :2].shape), atol=0.015)
    assert np.max(np.abs(WA[:, 2:])) <= 0.06


def test_dare_reference_matches_spec_A1_A2():
    np.testing.assert_allclose(WC_STAR[:3], [1.5063, 2.0098, 3.7879], atol=5e-5)
    np.testing.assert_allclose(WA_STAR, [0.632911, 1.256141], atol=1e-6)


def test_tier_b1_b2_three_seeds():
    _check_b1_b2(_tier_b([0, 1, 2]))


@pytest.mark.slow
def test_tier_b1_b2_more_seeds():
    _check_b1_b2(_tier_b([3, 4, 5, 7, 9]))


def test_eq27_auxiliary_error_contracts_by_alpha_c():
    # well-conditioned case: quadratic critic (L = j = 3), pseudo-inverse solve
    reg = OnlineRegulator(SYS, COST, QuadraticBasis(2), PolynomialBasis(2, (1,)),
                          options=OnlineRegulatorOptions(alpha_c=0.3, excitation="none",
                                                         solver="lstsq"))
    st = reg.init([0.9, -0.7], W_A0=[[0.5], [1.4]])
    rng = np.random.default_rng(0)
    n_checked = 0
    for _ in range(40):
        old = st
        st = reg.update(st, OnlineRegulatorData(reset=rng.uniform(-1, 1, 2)))
        if st.critic_updates > old.critic_updates:
            scale = np.abs(st.Y).max() + np.abs(st.W_c).max() * np.abs(st.X).max()
            np.testing.assert_allclose(st.E_c, 0.3 * old.E_c, rtol=0, atol=1e-12 * scale)
            n_checked += 1
    assert n_checked >= 35
    # on example 1's own buffers (15 x 15 X_k, cond up to ~1e15): the LU solve of (26) makes
    # (27) hold to rounding, relative to |Y| + |W||X| (a backward-stable solve)
    reg = example1_learner(OnlineRegulatorOptions(j=15, cond_warn=np.inf, solver="lstsq"))
    st = reg.init([0.5, 0.5], W_A0=WA0)
    for k in range(60):
        old = st
        st = reg.update(st, OnlineRegulatorData(reset=rng.uniform(-1, 1, 2) if k % 10 == 9
                                                 else None))
        if st.critic_updates > old.critic_updates:
            W = critic_update(st.X, st.Y, old.E_c, 0.5, solver="solve")
            E_next = st.Y + W @ st.X
            scale = np.abs(st.Y).max() + np.abs(W).max() * np.abs(st.X).max()
            np.testing.assert_allclose(E_next, 0.5 * old.E_c, rtol=0, atol=1e-10 * scale)


def test_critic_update_equals_normal_equations_formula():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(4, 6, 6))
    Y, E = rng.normal(size=(4, 6)), rng.normal(size=(4, 6))
    W = critic_update(X, Y, E, 0.2)
    for b in range(4):  # (26) written literally
        ref = X[b] @ np.linalg.inv(X[b].T @ X[b]) @ (0.2 * E[b] - Y[b])
        np.testing.assert_allclose(W[b], ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(critic_update(X, Y, E, 0.2, solver="solve"), W, rtol=1e-9)


def test_eq30_actor_update_shrinks_actor_error_with_exact_critic():
    reg = example1_learner()
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (50, 2))
    W_A = np.broadcast_to(WA0, (50, 12, 1))
    u = np.einsum("bl,blm->bm", reg.sigma(x), W_A)
    x_next = SYS.step(x, u)
    W_c = np.broadcast_to(WC_STAR, (50, 15))
    W_new, e_old = reg.actor_update(W_A, x, x_next, W_c)
    e_new = reg.actor_error(W_new, x, x_next, W_c)
    s2 = np.sum(reg.sigma(x) ** 2, axis=-1)[:, None]
    # e is affine in W_A: e_new = (1 - alpha_a s^T s / (s^T s + 1)) e_old, a strict contraction
    np.testing.assert_allclose(e_new, (1 - 0.1 * s2 / (s2 + 1)) * e_old, rtol=1e-10, atol=1e-14)
    assert np.all(np.abs(e_new) < np.abs(e_old))
    # repeated causal updates with the exact critic drive the actor to the DARE gain (W* is a
    # fixed point with e_a = 0 everywhere; the high-order directions converge slowly, hence
    # 5e-3 after 3000 steps from an initial error of 0.144)
    W = WA0.copy()
    for _ in range(3000):
        xs = rng.uniform(-1, 1, 2)
        xn = SYS.step(xs, reg.sigma(xs) @ W)
        W, _ = reg.actor_update(W, xs, xn, WC_STAR)
    np.testing.assert_allclose(W[:2, 0], WA_STAR, atol=5e-3)
    assert np.max(np.abs(W[2:])) < 0.02


@pytest.mark.parametrize("case", ["example1_reset", "quadratic_both"])
def test_batched_equals_single_learners(case):
    if case == "example1_reset":
        reg, W_A0 = example1_learner(), WA0
    else:  # probing noise too, on a well-conditioned quadratic critic, j = 6 > L = 3
        reg = OnlineRegulator(SYS, COST, QuadraticBasis(2), PolynomialBasis(2, (1,)),
                              options=OnlineRegulatorOptions(excitation="both", noise_std=0.01,
                                                             j=6))
        W_A0 = np.array([[0.5], [1.4]])
    seeds = [10, 11, 12]
    x0 = np.array([[0.3, -0.2], [-0.5, 0.9], [1.0, 0.1]])
    batch = reg.run(x0, 150, [np.random.default_rng(s) for s in seeds], W_A0=W_A0)
    for b, s in enumerate(seeds):
        one = reg.run(x0[b], 150, np.random.default_rng(s), W_A0=W_A0)
        # example 1's X_k has cond up to ~1e15, so rounding differences between the stacked and
        # the single pseudo-inverse reach ~1e-8 in transient high-order critic weights (they are
        # cond * eps); the actor, states and final weights agree to 1e-10
        np.testing.assert_allclose(batch.W_c_hist[:, b], one.W_c_hist, rtol=0, atol=1e-6)
        np.testing.assert_allclose(batch.W_c[b], one.W_c, rtol=0, atol=1e-10)
        np.testing.assert_allclose(batch.W_A_hist[:, b], one.W_A_hist, rtol=0, atol=1e-10)
        np.testing.assert_allclose(batch.states[:, b], one.states, rtol=0, atol=1e-10)
        np.testing.assert_allclose(batch.inputs[:, b], one.inputs, rtol=0, atol=1e-10)


def _naive_run(x0, n_steps, rng, rcond=1e-7, alpha_c=1e-6, alpha_a=0.1, j=15, ridge=None):
    """A plain per-step loop of (23)-(31) with np.linalg.lstsq, written independently
    (``ridge``: the Tikhonov normal equations of (26), one np.linalg.solve per step)."""
    phi, sig = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    A, Bm = SYS.A, SYS.B[:, 0]
    resets = rng.uniform(-1, 1, size=(n_steps // 10, 2))
    x, Wc, WA = np.array(x0, float), np.zeros(15), WA0[:, 0].copy()
    Xb, Yb, Ec, filled = np.zeros((15, j)), np.zeros(j), np.zeros(j), 0
    for k in range(n_steps):
        s = sig(x)
        u = s @ WA
        xn = A @ x + Bm * u
        r = x @ x + u * u
        Xb = np.column_stack([phi(xn) - phi(x), Xb[:, :-1]])
        Yb = np.r_[r, Yb[:-1]]
        filled = min(filled + 1, j)
        if filled == j:
            if ridge is None:
                Wc = np.linalg.lstsq(Xb.T, alpha_c * Ec - Yb, rcond=rcond)[0]
            else:
                G = Xb.T @ Xb
                Wc = Xb @ np.linalg.solve(G + ridge * np.trace(G) * np.eye(j), alpha_c * Ec - Yb)
            ea = s @ WA + 0.5 * Bm @ (phi.jacobian(xn).T @ Wc)
            WA = WA - alpha_a * s * ea / (s @ s + 1)
        Ec = Yb + Wc @ Xb
        x = resets[(k + 1) // 10 - 1] if (k + 1) % 10 == 0 else xn
    return Wc, WA


def test_matches_naive_loop():
    x0 = np.array([0.4, -0.8])
    # the naive loop solves (26) by lstsq: the SVD path
    res = example1_learner(OnlineRegulatorOptions(j=15, cond_warn=np.inf, solver="lstsq")).run(
        x0, 120, np.random.default_rng(5), W_A0=WA0, record=False)
    Wc, WA = _naive_run(x0, 120, np.random.default_rng(5))
    np.testing.assert_allclose(res.W_c, Wc, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(res.W_A[:, 0], WA, rtol=1e-6, atol=1e-8)


def test_deterministic_and_pluggable_g():
    reg = example1_learner(OnlineRegulatorOptions(j=15, cond_warn=np.inf, backend="numpy"))
    a = reg.run([0.2, 0.3], 200, np.random.default_rng(0), W_A0=WA0)
    b = reg.run([0.2, 0.3], 200, np.random.default_rng(0), W_A0=WA0)
    np.testing.assert_array_equal(a.W_c_hist, b.W_c_hist)
    # g passed explicitly as a callable (e.g. an identifier's g_hat) gives the same learner
    c = example1_learner(reg.options, g=lambda x: SYS.g(x)).run(
        [0.2, 0.3], 200, np.random.default_rng(0), W_A0=WA0)
    np.testing.assert_allclose(c.W_A_hist, a.W_A_hist, rtol=1e-12)
    # a wrong g changes the actor's target: W_A no longer tends to the DARE gain
    d = example1_learner(g=lambda x: 0.5 * SYS.g(x)).run([0.2, 0.3], 1000,
                                                          np.random.default_rng(0), W_A0=WA0)
    assert np.abs(d.W_A[:2, 0] - WA_STAR).max() > 0.05


def test_bad_input():
    with pytest.raises(InvalidParameterError, match="III note 1"):
        example1_learner(OnlineRegulatorOptions(j=10))
    with pytest.raises(UnknownOptionError, match="excitation"):
        OnlineRegulatorOptions(excitation="wiggle")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="solver='solve'"):
        example1_learner(OnlineRegulatorOptions(j=20, solver="solve"))
    with pytest.raises(ShapeError, match="g\\(x\\) must return shape"):
        example1_learner(g=lambda x: np.ones(x.shape[:-1] + (1, 2))).init([0.1, 0.2])
    with pytest.raises(ShapeError, match="W_A0"):
        example1_learner().init([0.1, 0.2], W_A0=np.zeros(12))
    with pytest.raises(InvalidParameterError, match="alpha_c"):
        OnlineRegulatorOptions(alpha_c=1.5)


def test_exploding_run_stops_with_diagnostic():
    reg = example1_learner(OnlineRegulatorOptions(excitation="none"))
    with pytest.raises(DivergenceError, match="diverged at step"):
        reg.run([1.0, 1.0], 500, np.random.default_rng(0), W_A0=initial_actor_weights([-3, -3], 12))
    # probing noise alone with j = L = 15 diverges on example 1, as in the trials of III note 2
    reg = example1_learner(OnlineRegulatorOptions(excitation="noise", noise_std=0.1))
    with pytest.raises(DivergenceError, match="max \\|"):
        reg.run([0.5, -0.5], 3000, np.random.default_rng(0), W_A0=WA0, record=False)


def test_freeze_stops_only_the_diverging_learner():
    seeds = [20, 21, 22]
    x0 = np.array([[0.3, -0.2], [0.8, 0.9], [-0.6, 0.4]])
    W_A0 = np.stack([WA0, initial_actor_weights([-3.0, -3.0], 12), WA0])  # learner 1 unstable
    rngs = lambda: [np.random.default_rng(s) for s in seeds]  # noqa: E731
    with pytest.raises(DivergenceError, match="diverged at step"):
        example1_learner().run(x0, 200, rngs(), W_A0=W_A0)  # "raise" (default) ends the batch
    reg = example1_learner(OnlineRegulatorOptions(on_divergence="freeze"))
    res = reg.run(x0, 200, rngs(), W_A0=W_A0)
    np.testing.assert_array_equal(res.diverged, [False, True, False])
    assert res.n_diverged == 1
    k_div = int(res.diverged_step[1])
    assert 0 < k_div < 200 and res.diverged_step[0] == res.diverged_step[2] == -1
    assert len(res.diagnostics) == 1
    assert res.diagnostics[0].startswith(f"learner (1,) diverged at step {k_div}")
    # the frozen learner keeps its last good state and weights; it applies no input afterwards
    for hist in (res.states, res.W_c_hist, res.W_A_hist):
        np.testing.assert_array_equal(hist[k_div:, 1], np.broadcast_to(hist[k_div - 1, 1],
                                                                       hist[k_div:, 1].shape))
    assert np.all(np.isfinite(res.inputs[: k_div - 1, 1]))
    assert np.all(np.isnan(res.inputs[k_div - 1:, 1]))
    assert np.max(np.abs(res.states[:k_div, 1])) <= reg.options.state_bound
    # the healthy learners are exactly what a batch without the diverging one gives
    keep = [0, 2]
    ref = reg.run(x0[keep], 200, [np.random.default_rng(seeds[b]) for b in keep],
                  W_A0=W_A0[keep])
    assert ref.n_diverged == 0
    np.testing.assert_allclose(res.W_c_hist[:, keep], ref.W_c_hist, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.W_c[keep], ref.W_c, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.W_A_hist[:, keep], ref.W_A_hist, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.states[:, keep], ref.states, rtol=0, atol=1e-10)
    # a single learner with "freeze" stops too, with the same diagnostic, instead of raising
    # (all of its batch of one diverged: status DIVERGED, returned with throw=False)
    one = reg.run(x0[1], 200, np.random.default_rng(seeds[1]), W_A0=W_A0[1], throw=False)
    assert one.status is Status.DIVERGED and "diverged at step" in one.message
    assert bool(one.diverged) and int(one.diverged_step) == k_div
    assert "diverged at step" in one.diagnostics[0]
    with pytest.raises(DivergenceError, match=f"diverged at step {k_div}"):
        reg.run(x0[1], 200, np.random.default_rng(seeds[1]), W_A0=W_A0[1])
    # the batch with one frozen learner is a SUCCESS whose message and stats say so
    assert res.status is Status.SUCCESS and "1 diverged and were frozen" in res.message
    np.testing.assert_array_equal(res.stats["frozen"], [False, True, False])
    assert res.stats["n_frozen"] == 1 and res.stats["final_weight_change"][1] == 0.0
    assert res.learner(1).status is Status.DIVERGED
    assert res.learner(1).message.startswith(f"learner (1,) diverged at step {k_div}")
    assert res.learner(0).status is Status.SUCCESS


def test_on_divergence_option_is_checked():
    with pytest.raises(UnknownOptionError, match="on_divergence"):
        OnlineRegulatorOptions(on_divergence="ignore")  # type: ignore[arg-type]


def test_numba_backend_gives_the_same_numbers():
    # numba is in the `test` extra (make test): this equivalence test never skips
    seeds = [20, 21, 22]
    x0 = np.array([[0.3, -0.2], [0.8, 0.9], [-0.6, 0.4]])
    W_A0 = np.stack([WA0, initial_actor_weights([-3.0, -3.0], 12), WA0])  # learner 1 diverges
    runs = {}
    for backend in ("numpy", "numba"):
        reg = example1_learner(OnlineRegulatorOptions(on_divergence="freeze", backend=backend,
                                                      solver="lstsq"))
        runs[backend] = reg.run(x0, 300, [np.random.default_rng(s) for s in seeds], W_A0=W_A0)
    a, b = runs["numpy"], runs["numba"]
    np.testing.assert_array_equal(a.diverged, b.diverged)
    np.testing.assert_array_equal(a.diverged_step, b.diverged_step)
    assert a.diagnostics == b.diagnostics
    # same operations; the compiled polynomial powers and SVD round differently, and X_k has
    # cond up to ~1e15, so transient high-order critic weights agree to ~1e-8 (as batched vs
    # single in test_batched_equals_single_learners), everything else to ~1e-10
    np.testing.assert_allclose(b.W_c_hist, a.W_c_hist, rtol=0, atol=1e-6)
    np.testing.assert_allclose(b.W_c, a.W_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.W_A_hist, a.W_A_hist, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.inputs, a.inputs, rtol=0, atol=1e-10)  # NaN where frozen
    np.testing.assert_allclose(b.final_state.E_c, a.final_state.E_c, rtol=0, atol=1e-8)
    assert a.status is b.status is Status.SUCCESS and a.message == b.message
    np.testing.assert_array_equal(a.stats["frozen"], b.stats["frozen"])
    np.testing.assert_allclose(b.stats["final_weight_change"], a.stats["final_weight_change"],
                               rtol=1e-6)
    # the smallest condition number of X_k^T agrees (~1e12-1e14, measured 3e-5 relative); the
    # largest (~1e22) is beyond double precision (s_min is rounding noise) in both backends:
    # that is why (26) is a truncated SVD with cutoff rcond, not a full-rank solve
    np.testing.assert_allclose(b.stats["critic_cond_min"], a.stats["critic_cond_min"],
                               rtol=1e-4)
    ok = ~a.diverged
    assert np.all(a.stats["critic_cond_max"][ok] > 1e16)
    assert np.all(b.stats["critic_cond_max"][ok] > 1e16)
    # Tier B1/B2 through the compiled path, and "raise" still raises there
    reg = example1_learner(OnlineRegulatorOptions(backend="numba"))
    rngs = [np.random.default_rng(s) for s in (0, 1, 2)]
    x0 = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    _check_b1_b2(reg.run(x0, 3000, rngs, W_A0=WA0, record=False))
    with pytest.raises(DivergenceError, match="diverged at step"):
        reg.run(x0[:2], 300, [np.random.default_rng(0), np.random.default_rng(1)],
                W_A0=initial_actor_weights([-3.0, -3.0], 12))
    res = reg.run(x0[:2], 300, [np.random.default_rng(0), np.random.default_rng(1)],
                  W_A0=initial_actor_weights([-3.0, -3.0], 12), throw=False)
    assert res.status is Status.DIVERGED and res.n_diverged == 2
    assert res.message.startswith("online regulator diverged at step")
    # a setup the kernel does not cover is refused with a clear message
    with pytest.raises(InvalidParameterError, match="backend='numba' supports"):
        example1_learner(OnlineRegulatorOptions(backend="numba"), g=SYS.g).run(
            [0.1, 0.2], 10, np.random.default_rng(0), W_A0=WA0)


def test_numba_freezes_on_the_critic_bound_like_numpy():
    # a weight bound of 200 is crossed by the transient critic weights (up to ~2e2 in the first
    # steps) of some learners: both backends freeze the same learners at the same step, with
    # their last good weights
    seeds = range(6)
    x0 = np.stack([np.random.default_rng(s).uniform(-1, 1, 2) for s in seeds])
    runs = {}
    for backend in ("numpy", "numba"):
        reg = example1_learner(OnlineRegulatorOptions(on_divergence="freeze", backend=backend,
                                                      weight_bound=200.0, solver="lstsq"))
        runs[backend] = reg.run(x0, 100, [np.random.default_rng(s) for s in seeds], W_A0=WA0)
    a, b = runs["numpy"], runs["numba"]
    assert 0 < a.n_diverged < len(seeds), a.diagnostics
    assert any("critic weights" in d for d in a.diagnostics)
    np.testing.assert_array_equal(a.diverged, b.diverged)
    np.testing.assert_array_equal(a.diverged_step, b.diverged_step)
    np.testing.assert_allclose(b.W_c, a.W_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.W_A, a.W_A, rtol=0, atol=1e-10)
    assert np.all(np.abs(a.W_c) <= 200.0)


@pytest.mark.parametrize("solver", ["window", "lstsq"])
def test_numba_lanes_are_independent_learners(solver):
    # the kernel runs learners in blocks of LANES (vectorized over a block's lanes): a batch
    # of LANES + 5 (two blocks, the second partly empty), with learners frozen in the middle
    # of both blocks (a diverging initial actor; the critic weight bound 300, crossed by the
    # transient weights of many), gives each learner exactly
    # (bitwise) what that learner gives alone, states, inputs, weights and the final window
    from adpkit.learners._online_regulator_numba import LANES

    B = LANES + 5
    rng = np.random.default_rng(3)
    x0 = rng.uniform(-1, 1, (B, 2))
    W_A0 = np.repeat(WA0[None], B, axis=0)
    bad = [1, LANES - 1, LANES + 2]
    W_A0[bad] = initial_actor_weights([-3.0, -3.0], 12)
    reg = example1_learner(OnlineRegulatorOptions(on_divergence="freeze", backend="numba",
                                                  solver=solver, weight_bound=300.0))
    seeds = range(100, 100 + B)
    batch = reg.run(x0, 200, [np.random.default_rng(s) for s in seeds], W_A0=W_A0, throw=False)
    assert set(bad) <= set(np.flatnonzero(batch.diverged)) and not batch.diverged.all()
    frozen = np.flatnonzero(batch.diverged)  # by the state (bad) and by the critic bound
    assert any("critic weights" in d for d in batch.diagnostics)
    for b in sorted(set(bad) | {0, LANES - 2, LANES, B - 1} | set(frozen[::3])):
        one = reg.run(x0[b:b + 1], 200, [np.random.default_rng(seeds[b])], W_A0=W_A0[b:b + 1],
                      throw=False)
        for got, want in ((batch.states[:, b], one.states[:, 0]),
                          (batch.inputs[:, b], one.inputs[:, 0]),
                          (batch.W_c_hist[:, b], one.W_c_hist[:, 0]),
                          (batch.W_A_hist[:, b], one.W_A_hist[:, 0]),
                          (batch.final_state.X[b], one.final_state.X[0]),
                          (batch.final_state.E_c[b], one.final_state.E_c[0])):
            np.testing.assert_array_equal(got, want)
        assert batch.diverged_step[b] == one.diverged_step[0]


# ------------------------------------------------------------------ optional ridge critic solve
def _ridge_reference(X, Y, E, alpha_c, ridge):
    """W = X z, (X^T X + ridge tr(X^T X) I) z = alpha_c E - Y, one learner at a time."""
    out = np.empty(X.shape[:-2] + X.shape[-2:-1])
    for b in np.ndindex(X.shape[:-2]):
        G = X[b].T @ X[b]
        lam = ridge * np.trace(G)
        out[b] = X[b] @ np.linalg.solve(G + lam * np.eye(G.shape[0]), alpha_c * E[b] - Y[b])
    return out


def test_ridge_critic_update_equals_naive_per_learner_solve():
    rng = np.random.default_rng(7)
    for shape, ridge in (((4, 6, 6), 1e-3), ((2, 3, 5, 5), 1e-8), ((4, 3, 6), 1e-6)):
        X = rng.normal(size=shape)
        Y, E = rng.normal(size=shape[:-2] + shape[-1:]), rng.normal(size=shape[:-2] + shape[-1:])
        W = critic_update(X, Y, E, 0.2, solver="ridge", ridge=ridge)
        np.testing.assert_allclose(W, _ridge_reference(X, Y, E, 0.2, ridge), rtol=1e-10,
                                   atol=1e-12)
    # a Tikhonov-damped (26): as ridge -> 0 it tends to the pseudo-inverse solution
    X = rng.normal(size=(3, 6, 6))
    Y, E = rng.normal(size=(3, 6)), rng.normal(size=(3, 6))
    np.testing.assert_allclose(critic_update(X, Y, E, 0.2, solver="ridge", ridge=1e-14),
                               critic_update(X, Y, E, 0.2), rtol=1e-6, atol=1e-8)
    # an empty buffer (X = 0) gives W = 0, not a singular solve
    W0 = critic_update(np.zeros((2, 6, 6)), Y[:2], E[:2], 0.2, solver="ridge")
    np.testing.assert_array_equal(W0, 0.0)


def test_ridge_run_matches_naive_loop_and_meets_b1_b2():
    x0 = np.array([0.4, -0.8])
    reg = example1_learner(OnlineRegulatorOptions(solver="ridge"))
    res = reg.run(x0, 120, np.random.default_rng(5), W_A0=WA0, record=False)
    Wc, WA = _naive_run(x0, 120, np.random.default_rng(5), ridge=reg.options.ridge)
    np.testing.assert_allclose(res.W_c, Wc, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(res.W_A[:, 0], WA, rtol=1e-6, atol=1e-8)
    # the default ridge weight 1e-14 meets Tier B1/B2 on seeds 0-2 (28 of seeds 0-29, as the
    # pseudo-inverse; benchmarks/online_throughput.py prints the sweep over seeds and weights)
    rngs = [np.random.default_rng(s) for s in (0, 1, 2)]
    x0s = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    _check_b1_b2(reg.run(x0s, 3000, rngs, W_A0=WA0, record=False))


def test_ridge_options_are_checked():
    with pytest.raises(UnknownOptionError, match="solver"):
        OnlineRegulatorOptions(solver="cholesky")  # type: ignore[arg-type]
    for bad in (0.0, -1e-12, float("nan")):
        with pytest.raises(InvalidParameterError, match="ridge"):
            OnlineRegulatorOptions(solver="ridge", ridge=bad)
    # any j >= L works with ridge (no square-X_k restriction as for "solve")
    assert example1_learner(OnlineRegulatorOptions(solver="ridge", j=20)).j == 20


def test_numba_ridge_equals_numpy_ridge():
    # no skip (numba is in the `test` extra); the kernel compiled and cached above is reused
    seeds = [20, 21, 22]
    x0 = np.array([[0.3, -0.2], [0.8, 0.9], [-0.6, 0.4]])
    W_A0 = np.stack([WA0, initial_actor_weights([-3.0, -3.0], 12), WA0])  # learner 1 diverges
    runs = {}
    for backend in ("numpy", "numba"):
        reg = example1_learner(OnlineRegulatorOptions(on_divergence="freeze", backend=backend,
                                                      solver="ridge", ridge=1e-14))
        runs[backend] = reg.run(x0, 300, [np.random.default_rng(s) for s in seeds], W_A0=W_A0)
    a, b = runs["numpy"], runs["numba"]
    np.testing.assert_array_equal(a.diverged, b.diverged)
    np.testing.assert_array_equal(a.diverged_step, b.diverged_step)
    # Cholesky (numba, incrementally shifted X^T X) vs LU (numpy) of the same SPD system with
    # condition up to ~1 / ridge: transient critic weights (up to ~1e2 in the first steps)
    # agree to ~4e-7 relative, final ones to ~1e-8, actor, states and inputs to ~1e-12
    np.testing.assert_allclose(b.W_c_hist, a.W_c_hist, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b.W_c, a.W_c, rtol=0, atol=1e-7)
    np.testing.assert_allclose(b.W_A_hist, a.W_A_hist, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.inputs, a.inputs, rtol=0, atol=1e-10)  # NaN where frozen
    with pytest.raises(InvalidParameterError, match="backend='numba' supports solver"):
        OnlineRegulatorOptions(backend="numba", solver="solve")


# ------------------------------------------------------------ contract: protocol, status, stats
A3 = np.array([[1.0, 0.1, 0.0], [0.0, 0.9, 0.2], [0.1, 0.0, 0.8]])  # an unstable mode (1.05)
B3 = np.array([[0.0], [0.1], [1.0]])
W_A0_3 = np.array([[-0.5], [-0.5], [-0.5]])  # u0 = -0.5 (x1 + x2 + x3): stabilizing


class ThreeStatePlant(DiscreteTimeSystem):
    """x+ = A3 x + B3 u, written here (not one of adpkit's systems)."""

    n_states, n_inputs = 3, 1

    def f(self, x):
        return np.asarray(x, dtype=float) @ A3.T

    def g(self, x):
        return np.broadcast_to(B3, np.shape(x)[:-1] + (3, 1))


def _three_state(cost=None, **options):
    cost = QuadraticCost(np.eye(3), 1.0) if cost is None else cost
    return OnlineRegulator(ThreeStatePlant(), cost, QuadraticBasis(3), PolynomialBasis(3, (1,)),
                           j=12, reset_every=2, **options)


def test_three_state_plant_reaches_the_dare_and_simulates():
    # quadratic critic and linear actor are exact for a linear plant: the fixed point of
    # (26)/(31) is the DARE's (P, K); from errors of 16 (critic) and 1.1 (actor)
    res = _three_state(solver="lstsq").run([0.5, -0.5, 0.3], 500, 0, W_A0=W_A0_3)
    assert res.status is Status.SUCCESS and res.converged and res.n_iter == 500
    sol = dare(A3, B3, np.eye(3), np.eye(1))
    np.testing.assert_allclose(res.W_c, QuadraticBasis(3).weights_from_P(sol.P), atol=1e-8)
    np.testing.assert_allclose(res.W_A[:, 0], -sol.K[0], atol=1e-4)
    x = np.random.default_rng(4).uniform(-1, 1, (20, 3))
    np.testing.assert_allclose(res.value(x), np.einsum("bi,ij,bj->b", x, sol.P, x), rtol=1e-7)
    traj = simulate(ThreeStatePlant(), res.policy, x, 80, QuadraticCost(np.eye(3), 1.0))
    ref = simulate(ThreeStatePlant(), lambda z, k: -z @ sol.K.T, x, 80)
    np.testing.assert_allclose(traj.states, ref.states, atol=1e-4)
    # stats: per-learner diagnostics of the run
    st = res.stats
    assert st["n_learners"] == 1 and st["n_frozen"] == 0 and st["n_steps"] == 500
    assert st["critic_updates"] == 500 - 12 + 1
    assert 1.0 <= st["critic_cond_min"] <= st["critic_cond_max"] < 1e4
    assert 0.0 <= st["final_weight_change"] < 1e-6
    assert not st["frozen"] and st["diverged_step"] == -1


def test_tanh_saturated_cost_is_used_and_tends_to_the_quadratic_one():
    # W(u) = 2 r a (u atanh(u/a) + a/2 ln(1 - u^2/a^2)) = r u^2 (1 + O(u^2/a^2)) and the greedy
    # -a tanh(v / (2 a r)) = -v / (2 r) (1 + O(v^2/a^2)): the learned weights differ from the
    # quadratic cost's by O(1/a^2) (measured 6.5e-6 at a = 100, 6.5e-4 at a = 10)
    quad = _three_state().run([0.5, -0.5, 0.3], 300, 0, W_A0=W_A0_3)
    diff = {}
    for a in (2.0, 10.0, 100.0):
        res = _three_state(TanhSaturatedCost(np.eye(3), 1.0, [a])).run(
            [0.5, -0.5, 0.3], 300, 0, W_A0=W_A0_3)
        assert res.status is Status.SUCCESS
        diff[a] = max(np.abs(res.W_c - quad.W_c).max(), np.abs(res.W_A - quad.W_A).max())
    assert 50 < diff[10.0] / diff[100.0] < 200  # the 1/a^2 rate
    assert diff[2.0] > 1e-2  # the saturation changes the solution where it is active
    # the numba kernel covers the quadratic cost only, and says so
    reg = OnlineRegulator(online_example1(), TanhSaturatedCost(np.eye(2), 1.0, [5.0]),
                          PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5), backend="numba")
    with pytest.raises(InvalidParameterError, match="tanh-saturated cost needs backend='numpy'"):
        reg.run([0.1, 0.2], 10, 0, W_A0=WA0)


def test_update_is_pure_and_data_carries_the_excitation():
    reg = _three_state(excitation="both", noise_std=0.01)
    for mode in ("raise", "freeze"):
        reg_m = reg.with_options(on_divergence=mode)
        st = reg_m.init([[0.5, -0.5, 0.3], [0.1, 0.2, -0.3]], W_A0=W_A0_3)
        for k in range(15):  # past the buffer fill, so the critic and actor update too
            before = {f: np.copy(getattr(st, f)) for f in ("x", "W_c", "W_A", "X", "Y", "E_c",
                                                            "diverged", "diverged_step")}
            data = OnlineRegulatorData(noise=np.full((2, 1), 0.01),
                                       reset=np.zeros((2, 3)) if k == 9 else None)
            new = reg_m.update(st, data)
            for f, v in before.items():
                np.testing.assert_array_equal(getattr(st, f), v, err_msg=f"{mode}: {f}")
            assert new.k == st.k + 1 and new.last is not None
            if k == 9:
                np.testing.assert_array_equal(new.x, 0.0)  # the reset replaced x_{k+1}
                assert not np.array_equal(new.last.x_next, 0.0)
            st = new
        assert st.critic_updates == 15 - 12 + 1
    with pytest.raises(InvalidParameterError, match="data must be an OnlineRegulatorData"):
        reg.update(reg.init([0.1, 0.2, 0.3]), {"noise": None})


def test_raise_with_throw_false_returns_the_batch_before_the_divergence():
    # the numpy backend's "raise" (the compiled loop freezes each learner instead)
    reg = example1_learner(OnlineRegulatorOptions(j=15, cond_warn=np.inf, excitation="none",
                                                  backend="numpy"))
    W_A0 = np.stack([WA0, initial_actor_weights([-3, -3], 12)])  # learner 1 is unstable
    res = reg.run([[0.5, 0.5], [1.0, 1.0]], 500, 0, W_A0=W_A0, throw=False)
    assert res.status is Status.DIVERGED and not res.converged
    assert res.message.startswith(f"online regulator diverged at step {res.n_iter + 1}")
    assert "learner(s) (1,)" in res.message
    assert 0 < res.n_iter < 500
    np.testing.assert_array_equal(res.diverged, [False, True])
    np.testing.assert_array_equal(res.diverged_step, [-1, res.n_iter + 1])
    assert res.states.shape == (res.n_iter + 1, 2, 2) and res.inputs.shape[0] == res.n_iter
    assert np.all(np.abs(res.states) <= reg.options.state_bound)
    np.testing.assert_array_equal(res.states[-1], res.final_state.x)
    assert res.learner(1).status is Status.DIVERGED
    # the healthy learner stopped with the batch: it carries the batch's status and message
    assert res.learner(0).status is Status.DIVERGED and "learner (0,)" in res.learner(0).message
    with pytest.raises(DivergenceError, match="learner\\(s\\) \\(1,\\)"):
        reg.run([[0.5, 0.5], [1.0, 1.0]], 500, 0, W_A0=W_A0)


def test_singular_critic_solve_freezes_only_that_learner():
    # learner 0 sits at the origin without excitation: dphi = 0, X_k = 0 is singular and the
    # LU solve of (26) fails for it alone
    reg = OnlineRegulator(SYS, COST, QuadraticBasis(2), PolynomialBasis(2, (1,)),
                          solver="solve", excitation="none", on_divergence="freeze")
    x0 = np.array([[0.0, 0.0], [0.9, -0.7]])
    res = reg.run(x0, 30, 0, W_A0=[[0.5], [1.4]])
    assert res.status is Status.SUCCESS and res.n_diverged == 1
    np.testing.assert_array_equal(res.diverged, [True, False])
    assert res.diverged_step[0] == 3  # the first critic update, j = L = 3
    assert "X_k^T is singular" in res.diagnostics[0]
    one = reg.run(x0[1], 30, 0, W_A0=[[0.5], [1.4]])
    np.testing.assert_array_equal(res.W_c[1], one.W_c)
    np.testing.assert_array_equal(res.W_A[1], one.W_A)
    # with "raise" the singular solve stops the run with a message that says so
    with pytest.raises(DivergenceError, match="X_k\\^T is singular or not finite in update"):
        reg.with_options(on_divergence="raise").run(x0, 30, 0, W_A0=[[0.5], [1.4]])
    with pytest.raises(DivergenceError, match="singular"):
        critic_update(np.zeros((2, 3, 3)), np.ones((2, 3)), np.ones((2, 3)), 0.5,
                      solver="solve")


def test_critic_lstsq_is_numpys_pinv_and_reports_the_condition():
    rng = np.random.default_rng(8)
    X = rng.normal(size=(5, 15, 15)) * np.logspace(0, -12, 15)[:, None]  # graded rows
    Y, E = rng.normal(size=(5, 15)), rng.normal(size=(5, 15))
    W = critic_update(X, Y, E, 0.3, rcond=1e-7)
    ref = np.einsum("...lj,...j->...l", np.linalg.pinv(np.swapaxes(X, -1, -2), rtol=1e-7),
                    0.3 * E - Y)
    np.testing.assert_array_equal(W, ref)  # the same operations as numpy's pinv


def test_policy_value_batches_and_learner():
    reg = _three_state()
    x0 = np.array([[0.5, -0.5, 0.3], [-0.2, 0.4, 0.8]])
    res = reg.run(x0, 60, [1, np.random.default_rng(2)], W_A0=W_A0_3)
    assert res.batch_shape == (2,)
    x = np.random.default_rng(0).uniform(-1, 1, (2, 3))
    sig, phi = res.actor_basis(x), res.critic_basis(x)
    for b in range(2):
        one = res.learner(b)
        assert one.batch_shape == () and one.status is Status.SUCCESS
        np.testing.assert_array_equal(one.W_A, res.W_A[b])
        np.testing.assert_array_equal(one.states, res.states[:, b])
        np.testing.assert_allclose(res.policy(x)[b], sig[b] @ res.W_A[b], rtol=1e-14)
        np.testing.assert_allclose(res.value(x)[b], phi[b] @ res.W_c[b], rtol=1e-14)
        np.testing.assert_allclose(one.policy(x), sig @ res.W_A[b], rtol=1e-14)
        # a learner of the batch is the same as its single run with the same generator
        single = reg.run(x0[b], 60, [1, 2][b], W_A0=W_A0_3)
        np.testing.assert_allclose(one.W_A, single.W_A, rtol=0, atol=1e-12)
    assert res.policy(x[0]).shape == (2, 1)  # one state, every learner's control
    # the batched policy runs every learner's closed loop from its own initial state
    traj = simulate(ThreeStatePlant(), res.policy, x, 10)
    for b in range(2):
        ref = simulate(ThreeStatePlant(), res.learner(b).policy, x[b], 10)
        np.testing.assert_allclose(traj.states[:, b], ref.states, rtol=1e-13)
    with pytest.raises(NotAvailableError, match="learner\\(index\\)"):
        res.to_casadi()
    for bad in (2, (0, 0), -3):
        with pytest.raises(InvalidParameterError, match="index"):
            res.learner(bad)


def test_rng_and_options_are_explicit():
    reg = _three_state(excitation="both", noise_std=0.01)
    a = reg.run([0.5, -0.5, 0.3], 40, 7, W_A0=W_A0_3)
    b = reg.run([0.5, -0.5, 0.3], 40, np.random.default_rng(7), W_A0=W_A0_3)
    np.testing.assert_array_equal(a.W_c_hist, b.W_c_hist)
    for bad in (None, 1.5, "seed", -1):
        with pytest.raises(InvalidParameterError, match="rng"):
            reg.run([0.5, -0.5, 0.3], 5, bad, W_A0=W_A0_3)
    with pytest.raises(ShapeError, match="rng must be one Generator"):
        reg.run([[0.5, -0.5, 0.3]] * 2, 5, [1, 2, 3], W_A0=W_A0_3)
    # options as keywords or options=, never a mapping; unknown names are refused
    assert _three_state(alpha_a=0.2).options.alpha_a == 0.2
    base = OnlineRegulatorOptions(alpha_a=0.3)
    reg2 = OnlineRegulator(ThreeStatePlant(), QuadraticCost(np.eye(3), 1.0), QuadraticBasis(3),
                           PolynomialBasis(3, (1,)), options=base, j=12)
    assert (reg2.options.alpha_a, reg2.options.j) == (0.3, 12)
    with pytest.raises(UnknownOptionError, match="alpha_q"):
        _three_state(alpha_q=0.1)
    with pytest.raises(InvalidParameterError, match="pass the fields as keywords"):
        OnlineRegulator(SYS, COST, QuadraticBasis(2), PolynomialBasis(2, (1,)),
                        options={"alpha_a": 0.2})
    with pytest.raises(InvalidParameterError, match="reset_low must be < reset_high"):
        OnlineRegulatorOptions(reset_low=1.0, reset_high=1.0)
    with pytest.raises(InvalidParameterError, match="n_steps"):
        reg.run([0.5, -0.5, 0.3], 2.5, 0)
    with pytest.raises(InvalidParameterError, match="cost must be"):
        OnlineRegulator(SYS, np.eye(2), QuadraticBasis(2), PolynomialBasis(2, (1,)))
    with pytest.raises(InvalidParameterError, match="actor_basis must be"):
        OnlineRegulator(SYS, COST, QuadraticBasis(2), lambda x: x)
    # with_options keeps the default g (the numba backend needs it)
    assert example1_learner().with_options(alpha_a=0.2)._default_g


class BreaksAbove2(DiscreteTimeSystem):
    """x1+ = 0.9 x1 + 0.1 x2, x2+ = 0.8 x2 + u, undefined (NaN) once x2 > 2 (written here)."""

    n_states, n_inputs = 2, 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        y = x @ np.array([[0.9, 0.1], [0.0, 0.8]]).T
        return np.where(x[..., 1:] > 2.0, np.nan, y)

    def g(self, x):
        return np.broadcast_to(np.array([[0.0], [1.0]]), np.shape(x)[:-1] + (2, 1))


def test_a_nan_state_after_the_critic_starts_freezes_only_that_learner():
    # learner 1 applies u = 1.5 x2 (x2 grows ~2.3-fold per step): x_4 is NaN, after the first
    # critic update at step 3; its NaN must not reach the others' solve or actor update
    reg = OnlineRegulator(BreaksAbove2(), COST, QuadraticBasis(2), PolynomialBasis(2, (1,)),
                          excitation="none", on_divergence="freeze", solver="lstsq")
    x0 = np.array([[0.5, -0.4], [0.0, 0.3]])
    W_A0 = np.array([[[0.0], [-0.2]], [[0.0], [1.5]]])
    res = reg.run(x0, 20, 0, W_A0=W_A0)
    np.testing.assert_array_equal(res.diverged_step, [-1, 4])
    assert "max |state| = nan" in res.diagnostics[0]
    # learner 0 goes on as its single run: to the rounding of the stacked vs the single SVD,
    # amplified by cond(X_k) (up to 7e7 without excitation: ~cond * eps = 1.5e-8 relative)
    one = reg.run(x0[0], 20, 0, W_A0=W_A0[0])
    assert one.stats["critic_cond_max"] < 1e8
    np.testing.assert_allclose(res.W_c_hist[:, 0], one.W_c_hist, rtol=1e-7, atol=0)
    np.testing.assert_allclose(res.W_A_hist[:, 0], one.W_A_hist, rtol=0, atol=1e-10)
    with pytest.raises(DivergenceError, match="step 4: max \\|state\\| = nan"):
        reg.with_options(on_divergence="raise").run(x0, 20, 0, W_A0=W_A0)


def _compiled_run_exits_cleanly() -> None:
    """A forked child's compiled run (what a process-pool sweep does after the parent ran)."""
    plant = DiscreteLinearSystem([[0.9, 0.2], [0.0, 0.8]], [[0.0], [1.0]])
    reg = OnlineRegulator(plant, QuadraticCost(np.eye(2), 1.0), PolynomialBasis.even(2, 2),
                          PolynomialBasis.odd(2, 1), backend="numba", cond_warn=np.inf)
    W = reg.run(np.array([[0.5, -0.5]]), 20, [np.random.default_rng(0)], throw=False).W_c
    os._exit(0 if np.all(np.isfinite(W)) else 3)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork start method (POSIX) only")
def test_compiled_backend_survives_a_fork_after_use():
    """The demo's pass-rate seeds fork a process pool after seed 0 ran the compiled loop: with
    GNU OpenMP as numba's threading layer the child aborted ("fork() called from a process
    already using GNU OpenMP"); the kernel's module picks a fork-safe layer."""
    pytest.importorskip("numba")
    import multiprocessing

    plant = DiscreteLinearSystem([[0.9, 0.2], [0.0, 0.8]], [[0.0], [1.0]])
    reg = OnlineRegulator(plant, QuadraticCost(np.eye(2), 1.0), PolynomialBasis.even(2, 2),
                          PolynomialBasis.odd(2, 1), backend="numba", cond_warn=np.inf)
    reg.run(np.array([[0.5, -0.5]]), 20, [np.random.default_rng(0)], throw=False)  # parent
    child = multiprocessing.get_context("fork").Process(target=_compiled_run_exits_cleanly)
    child.start()
    child.join(120)
    assert child.exitcode == 0
