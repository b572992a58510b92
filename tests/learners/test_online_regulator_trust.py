"""Online regulator, issue 9: conditioning of (26), the default window, freeze on every failure.

The plants are written here. ``ISSUE9`` is the issue's 3-state plant (A = [[1.01, .1, 0],
[0, .98, .1], [0, 0, .9]], B = [0, 0, .5]^T, quadratic critic L = 6, linear actor, resets every
10 steps in [-1, 1]^3); ``SECOND`` is a second 3-state plant with one unstable mode. Each learner
starts from a stabilizing actor; a learner passes when it did not diverge and its gain is within
1e-3 of the DARE's.
"""

import functools
import warnings

import numpy as np
import pytest

from adpkit import PolynomialBasis, QuadraticBasis, QuadraticCost, Status
from adpkit.errors import DivergenceError, IllConditionedWarning
from adpkit.learners.online_regulator import (
    OnlineRegulator,
    OnlineRegulatorOptions,
    default_window,
)
from adpkit.oracles import dare
from adpkit.reproductions import (
    dierks2012_online_regulation_linear as linear_repro,
)
from adpkit.reproductions import (
    dierks2012_online_regulation_nonlinear as nonlinear_repro,
)
from adpkit.systems.base import DiscreteTimeSystem

SEEDS = tuple(range(8))
N_STEPS = 3000
COST = QuadraticCost(np.eye(3), 1.0)


class LinearPlant(DiscreteTimeSystem):
    """x+ = A x + B u for the (A, B) given (written here, not one of adpkit's systems)."""

    n_states, n_inputs = 3, 1

    def __init__(self, A, B):
        self.A, self.B = np.asarray(A, float), np.asarray(B, float)

    def f(self, x):
        return np.asarray(x, dtype=float) @ self.A.T

    def g(self, x):
        return np.broadcast_to(self.B, np.shape(x)[:-1] + (3, 1))


ISSUE9 = LinearPlant([[1.01, 0.1, 0.0], [0.0, 0.98, 0.1], [0.0, 0.0, 0.9]],
                     [[0.0], [0.0], [0.5]])
SECOND = LinearPlant([[0.95, 0.2, 0.0], [0.0, 1.02, 0.1], [0.05, 0.0, 0.97]],
                     [[1.0], [0.0], [0.3]])
PLANTS = {"issue9": ISSUE9, "second": SECOND}


def _initial_actor(plant):
    """issue9: u0 = -(x1 + x2 + x3) (rho = 0.958); second: 0.6 of the DARE gain (0.948)."""
    if plant is ISSUE9:
        return np.full((3, 1), -1.0)
    return -0.6 * dare(plant.A, plant.B, np.eye(3), np.eye(1)).K.T


def _learner(plant, **options):
    return OnlineRegulator(plant, COST, QuadraticBasis(3), PolynomialBasis(3, (1,)), **options)


def _x0():
    return np.stack([np.random.default_rng(100 + s).uniform(-1, 1, 3) for s in SEEDS])


@functools.cache
def _batch(name, j, solver="lstsq"):
    """(result, warnings) of the 8 seeds, 3000 steps, on_divergence="freeze"."""
    plant = PLANTS[name]
    reg = _learner(plant, j=j, solver=solver, on_divergence="freeze")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = reg.run(_x0(), N_STEPS, list(SEEDS), W_A0=_initial_actor(plant), record=False)
    return res, tuple(w for w in caught if issubclass(w.category, IllConditionedWarning))


def _passed(name, res):
    plant = PLANTS[name]
    K = dare(plant.A, plant.B, np.eye(3), np.eye(1)).K[0]
    err = np.max(np.abs(res.W_A[..., 0] + K), axis=-1)
    return ~res.diverged & (err < 1e-3)


def test_issue9_default_j_equal_L_diverged_for_some_of_8_seeds():
    # the old default j = L = 6: every window inside one reset segment (5 steps of 10) holds a
    # single trajectory; learners diverge (frozen) and none reaches the DARE (measured: 2 of 8
    # diverged with the numpy / scipy of 2026-12-16, 4 of 8 with numpy 2.4.6 / scipy 1.17.1:
    # at cond(X_k) ~ 1e14 which learners blow up, and when, moves with the LAPACK build's
    # rounding; the issue saw 3 of 8 with its own seeds and initial actor)
    old, _ = _batch("issue9", 6)
    assert old.n_diverged >= 2
    assert np.count_nonzero(_passed("issue9", old)) == 0
    # with on_divergence="raise" the same batch stops with a DivergenceError at the first
    # learner that the frozen batch froze, at the same step
    steps = np.where(old.diverged, old.diverged_step, np.iinfo(np.int64).max)
    first = int(np.argmin(steps))
    reg = _learner(ISSUE9, j=6, solver="lstsq")
    with pytest.raises(DivergenceError, match=f"online regulator diverged at step "
                       f"{int(steps[first])}: .*learner\\(s\\) \\({first},\\)"), \
            pytest.warns(IllConditionedWarning, match=f"learner\\(s\\) .*\\({first},\\)"):
        reg.run(_x0(), N_STEPS, list(SEEDS), W_A0=_initial_actor(ISSUE9), record=False)


def test_issue9_cond_of_X_about_4e12_is_recorded_and_warned():
    old, caught = _batch("issue9", 6)
    cond = old.stats["critic_cond_max"]
    assert cond.shape == (8,) and np.all(cond >= old.stats["critic_cond_min"])
    ill = old.stats["ill_conditioned"]
    np.testing.assert_array_equal(ill, cond > 1e10)
    # every learner that diverged was flagged: no silent divergence (measured: cond up to
    # 2.8e18 and 2.9e13 for the two that diverged; the issue saw about 4e12)
    assert np.all(ill[old.diverged]) and np.max(cond) > 1e12
    assert len(caught) == 1
    text = str(caught[0].message)
    assert "cond(X_k^T) up to" in text and "cond_warn = 1e+10" in text
    assert "max(L, reset_every + 1)" in text
    assert "stats['ill_conditioned']" in old.message
    # the new default window keeps X_k well conditioned: no flag, no warning (measured: cond
    # at most 3.3e7)
    new, caught = _batch("issue9", None)
    assert not new.stats["ill_conditioned"].any() and caught == ()
    assert np.max(new.stats["critic_cond_max"]) < 1e10


def test_issue9_default_window_passes_every_seed_where_j_equal_L_passed_none():
    # the pass-rate test that justifies the default j = max(L, reset_every + 1) = 11
    # (measured gain errors 3e-7 to 3e-6 after 3000 steps, against 8e-3 to 17 with j = L)
    reg = _learner(ISSUE9)
    assert reg.j == 11 == default_window(6, reg.options)
    new, _ = _batch("issue9", None)
    assert new.status is Status.SUCCESS and new.n_diverged == 0
    assert np.count_nonzero(_passed("issue9", new)) == 8
    old, _ = _batch("issue9", 6)
    assert np.count_nonzero(_passed("issue9", old)) == 0


def test_second_plant_default_window_beats_j_equal_L():
    # measured: j = L = 6 diverged for 4 of 8 (steps 69-1969), passed none (gain errors >= 2.1);
    # the default j = 11 diverged for none, passed 7 (errors <= 1.5e-7); learner 2 stalled at
    # an error of 2.1 with cond(X_k^T) = 1.3e13, and is flagged
    old, _ = _batch("second", 6)
    new, caught = _batch("second", None)
    n_old, n_new = (int(np.count_nonzero(_passed("second", r))) for r in (old, new))
    assert old.n_diverged >= 3 and n_old <= 1
    assert new.n_diverged == 0 and n_new >= 7
    # a learner of the new default that missed the DARE is not silent: it is flagged
    missed = ~_passed("second", new)
    assert np.all(new.stats["ill_conditioned"][missed])
    assert len(caught) == (1 if missed.any() else 0)


def test_issue9_j12_no_seed_diverged_and_K_converged():
    # measured: gain errors 7e-7 to 3.4e-6 after 3000 steps (the issue: 4e-14 after longer)
    res, caught = _batch("issue9", 12)
    assert res.n_diverged == 0 and np.all(_passed("issue9", res))
    assert caught == ()


def test_issue9_solver_solve_with_freeze_does_not_stop_the_batch():
    # the issue: solver="solve" raised "X_k^T is singular" for the whole batch despite
    # on_divergence="freeze". Learner 0 sits at the origin until its first reset (step 10):
    # X_k = 0 at the first critic update (step 6, j = L for "solve") is exactly singular
    reg = _learner(ISSUE9, solver="solve", on_divergence="freeze")
    assert reg.j == 6
    x0 = _x0()
    x0[0] = 0.0
    W_A0 = _initial_actor(ISSUE9)
    res = reg.run(x0, 200, list(SEEDS), W_A0=W_A0, record=False, throw=False)
    assert res.status is Status.SUCCESS
    assert res.diverged[0] and res.diverged_step[0] == 6
    assert "learner (0,) diverged at step 6: X_k^T is singular" in res.diagnostics[0]
    # the others are the same as without learner 0 (their own LU solves)
    rest = reg.run(x0[1:], 200, list(SEEDS[1:]), W_A0=W_A0, record=False, throw=False)
    np.testing.assert_array_equal(res.W_c[1:][~res.diverged[1:]],
                                  rest.W_c[~rest.diverged])
    np.testing.assert_array_equal(res.diverged[1:], rest.diverged)
    # the LU path records the condition number too
    assert np.isnan(res.stats["critic_cond_max"][0])
    assert np.all(res.stats["critic_cond_max"][1:] >= 1.0)
    with pytest.raises(DivergenceError, match="X_k\\^T is singular or not finite in update"):
        reg.with_options(on_divergence="raise").run(x0, 200, list(SEEDS), W_A0=W_A0)


class Drifting(DiscreteTimeSystem):
    """x1+ = 1.1 x1 + u, x2+ = 0.8 x2 + u (written here)."""

    n_states, n_inputs = 2, 1

    def f(self, x):
        return np.asarray(x, dtype=float) @ np.array([[1.1, 0.0], [0.0, 0.8]]).T

    def g(self, x):
        return np.broadcast_to(np.array([[1.0], [1.0]]), np.shape(x)[:-1] + (2, 1))


def g_hat_nan_above(x):
    """The learner's g: the plant's, but NaN once x1 > 1.5 (an identifier's g_hat outside its
    data)."""
    x = np.asarray(x, dtype=float)
    return np.where(x[..., :1, None] > 1.5, np.nan, Drifting().g(x))


def test_freeze_covers_a_non_finite_g():
    # learner 1 (u = 0) drifts to x1 = 1.69 at step 2; the first critic update (step 3, j = L
    # = 3, no resets) needs g_hat(x_2) for the actor (30): only learner 1 is frozen, there
    cost = QuadraticCost(np.eye(2), 1.0)
    reg = OnlineRegulator(Drifting(), cost, QuadraticBasis(2), PolynomialBasis(2, (1,)),
                          g=g_hat_nan_above, excitation="none", on_divergence="freeze",
                          cond_warn=np.inf)
    x0 = np.array([[0.5, 0.3], [1.4, 0.2]])
    W_A0 = np.array([[[-0.5], [0.0]], [[0.0], [0.0]]])
    res = reg.run(x0, 30, 0, W_A0=W_A0)
    np.testing.assert_array_equal(res.diverged_step, [-1, 3])
    assert "learner (1,) diverged at step 3: g(x_k) of the actor update (30) is not finite" \
        in res.diagnostics[0]
    one = reg.run(x0[0], 30, 0, W_A0=W_A0[0])
    np.testing.assert_allclose(res.W_c[0], one.W_c, rtol=1e-10, atol=0)
    np.testing.assert_allclose(res.W_A[0], one.W_A, rtol=1e-10, atol=0)
    with pytest.raises(DivergenceError, match="step 3: g\\(x_k\\) of the actor update"):
        reg.with_options(on_divergence="raise").run(x0, 30, 0, W_A0=W_A0)


def test_freeze_covers_a_failed_svd(monkeypatch):
    # LAPACK's SVD can fail to converge: a stacked SVD then fails for the whole batch. The
    # failure is made here for matrices with an entry above 10 (learner 1 starts far out)
    svd = np.linalg.svd

    def failing_svd(a, *args, **kwargs):
        if np.max(np.abs(a)) > 10.0:
            raise np.linalg.LinAlgError("SVD did not converge")
        return svd(a, *args, **kwargs)

    monkeypatch.setattr(np.linalg, "svd", failing_svd)
    reg = _learner(ISSUE9, excitation="none", on_divergence="freeze", solver="lstsq")
    assert reg.j == 6  # no resets: j = L
    x0 = np.array([[0.5, -0.5, 0.3], [40.0, 0.0, 0.0]])
    W_A0 = _initial_actor(ISSUE9)
    res = reg.run(x0, 20, 0, W_A0=W_A0)
    np.testing.assert_array_equal(res.diverged_step, [-1, 6])
    assert "(or its SVD failed" in res.diagnostics[0]
    one = reg.run(x0[0], 20, 0, W_A0=W_A0)
    np.testing.assert_allclose(res.W_c[0], one.W_c, rtol=1e-9, atol=0)
    with pytest.raises(DivergenceError, match="or its SVD failed"):
        reg.with_options(on_divergence="raise").run(x0, 20, 0, W_A0=W_A0)


def test_cond_warn_is_an_option_and_warns_only_with_throw():
    # the old window on the issue's plant, one learner, 100 steps: cond(X_k^T) reaches 1.3e6
    # (below the default bound; it grows later), so the bound is set to 1e5 here
    reg = _learner(ISSUE9, j=6, cond_warn=1e5, solver="lstsq")
    x0, W_A0 = _x0()[1], _initial_actor(ISSUE9)
    with pytest.warns(IllConditionedWarning, match="the learner solved the critic update"):
        res = reg.run(x0, 100, 1, W_A0=W_A0, record=False)
    assert res.stats["ill_conditioned"] and res.stats["critic_cond_max"] > 1e5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet = reg.run(x0, 100, 1, W_A0=W_A0, record=False, throw=False)
        off = reg.with_options(cond_warn=np.inf).run(x0, 100, 1, W_A0=W_A0, record=False)
        default = reg.with_options(cond_warn=1e10).run(x0, 100, 1, W_A0=W_A0, record=False)
    assert quiet.stats["ill_conditioned"] and "cond_warn" in quiet.message
    assert not off.stats["ill_conditioned"] and not default.stats["ill_conditioned"]
    np.testing.assert_array_equal(off.W_c, res.W_c)  # a monitor: the numbers do not change
    # ridge is not monitored (its conditioning is bounded by (1 + ridge) / ridge)
    ridge = reg.with_options(solver="ridge").run(x0, 30, 2, W_A0=W_A0, record=False)
    assert "ill_conditioned" not in ridge.stats and "critic_cond_max" not in ridge.stats


def test_default_window_rule_and_the_reproductions_keep_j_equal_L():
    opt = OnlineRegulatorOptions()
    assert default_window(6, opt) == 11 and default_window(15, opt) == 15
    assert default_window(6, opt.replace(reset_every=3)) == 6
    for kw in ({"excitation": "none"}, {"excitation": "noise"}, {"solver": "solve"}):
        assert default_window(6, opt.replace(**kw)) == 6
    assert default_window(6, opt.replace(excitation="both")) == 11
    assert _learner(ISSUE9, j=8).j == 8  # an explicit window is kept
    # the paper's window j = L = 15 is set explicitly in the reproductions' Configs
    for cfg in (linear_repro.Config(), nonlinear_repro.Config()):
        assert cfg.regulator.j == 15 and cfg.regulator.cond_warn == np.inf


def test_numba_backend_has_the_same_window_and_conditioning_monitor():
    # the compiled kernel gets the same default window and the same stats / warning
    from adpkit.systems.linear import DiscreteLinearSystem

    plant = DiscreteLinearSystem(ISSUE9.A, ISSUE9.B)
    x0, W_A0, rngs = _x0()[:3], _initial_actor(ISSUE9), [0, 1, 2]
    runs = {}
    for backend in ("numpy", "numba"):
        reg = _learner(plant, cond_warn=1e5, backend=backend, solver="lstsq")
        assert reg.j == 11
        with pytest.warns(IllConditionedWarning, match="solved the critic update"):
            runs[backend] = reg.run(x0, 300, rngs, W_A0=W_A0, record=False)
    a, b = runs["numpy"], runs["numba"]
    assert a.message == b.message
    np.testing.assert_array_equal(a.stats["ill_conditioned"], b.stats["ill_conditioned"])
    np.testing.assert_allclose(b.stats["critic_cond_max"], a.stats["critic_cond_max"],
                               rtol=1e-6)
    np.testing.assert_allclose(b.W_A, a.W_A, rtol=0, atol=1e-10)
