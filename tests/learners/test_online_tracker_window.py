"""Online tracker, solver "window" (issue 12): the carried factor against a fresh solve of every
window, batched learners against single ones, the options, and the S0-07 checks over seeds."""

import numpy as np
import pytest

from adpkit import Status
from adpkit.errors import InvalidParameterError
from adpkit.learners import _sliding_ls as sls
from adpkit.learners.online_tracker import OnlineTrackerOptions, TrackerData, rotating_reference
from adpkit.reproductions.paper_factories import dierks2009_tracker
from tests.learners.test_online_tracker import XD, pendulum_tracker


def _stream(L, j, T, rng, scale):
    """Windows X_k (newest column 0) of a stream of feature differences, the column that left
    each one, and a right-hand side."""
    X = np.zeros((L, j))
    for k in range(T):
        old = X[:, -1].copy()
        X = np.concatenate([(rng.normal(size=L) * scale)[:, None], X[:, :-1]], axis=1)
        if k + 1 >= j:
            yield X.copy(), old, rng.normal(size=j)


def _tikhonov(X, b, lam):
    """(X X^T + lam I)^{-1} X b through the SVD of X^T: sum_i v_i s_i / (s_i^2 + lam) u_i^T b."""
    U, s, Vt = np.linalg.svd(X.T, full_matrices=False)
    return Vt.T @ (s / (s**2 + lam) * (U.T @ b))


def _run_kernel(L, j, ridge, rng, scale, T=300, refactor_every=30):
    R, meta = np.zeros((1, L, L)), np.zeros((1, sls.META_SIZE))
    W, codes = np.zeros((1, L)), np.zeros(1, dtype=np.int64)
    for X, old, b in _stream(L, j, T, rng, scale):
        sls.critic_window_batch(R, meta, X[None], b[None], old[None], ridge, refactor_every,
                                0.1, W, codes, False)  # the tracker's call: L-space form
        yield X, b, W[0].copy(), int(codes[0]), meta[0].copy()


@pytest.mark.parametrize("j", [7, 10])
def test_kernel_equals_a_fresh_tikhonov_solve_at_every_step(j):
    # the tracker's case: a bias unit (feature 3: dphi = 0 throughout) and ridge 1e-2; against
    # the damped solve of the same window and lam computed from its SVD (an independent route)
    rng = np.random.default_rng(j)
    scale = np.array([1.0, 0.5, 2.0, 0.0, 1.0, 0.3, 1.5])
    codes = []
    for X, b, W, code, meta in _run_kernel(7, j, 1e-2, rng, scale):
        codes.append(code)
        lam = meta[sls.META_LAM]
        tr = np.sum(X**2)  # lam is ridge * trace at the last build, within the band since
        assert tr / sls.LAM_BAND <= lam / 1e-2 <= tr * sls.LAM_BAND
        ref = _tikhonov(X, b, lam)
        np.testing.assert_allclose(W, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
        assert W[3] == 0.0  # decoupled exactly, as in the minimum-norm solution
    assert codes.count(sls.UPDATED) > 200 and sls.FALLBACK not in codes
    assert codes.count(sls.REFACTORED) >= len(codes) // 30


def test_kernel_with_a_tiny_ridge_is_the_least_squares_solution():
    # well-conditioned windows (cond <= 1e2) with a tiny ridge: the minimum-norm least-squares
    # solution of a fresh SVD (np.linalg.lstsq), the bias unit's weight 0
    rng = np.random.default_rng(5)
    scale = np.array([1.0, 2.0, 0.0, 1.0, 0.5])
    n = 0
    for X, b, W, code, _ in _run_kernel(5, 8, 1e-15, rng, scale):
        moving = X[[0, 1, 3, 4]]
        if np.linalg.cond(moving.T) > 1e2:
            continue
        ref = np.linalg.lstsq(X.T, b, rcond=None)[0]
        np.testing.assert_allclose(W, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
        assert code != sls.FALLBACK
        n += 1
    assert n >= 100


@pytest.mark.parametrize("j", [7, 9])
def test_tracker_window_step_is_the_damped_26(j):
    # each critic update of a run: W_ec = (X X^T + lam I)^{-1} X (alpha_ec E_k - Y) of the
    # window the step built, E_k the previous state's (25), lam from the carried factor
    tr = pendulum_tracker(solver="window").with_options(j=j)
    st = tr.init([0.3, -0.2])
    assert st.factor is not None and st.factor.shape == (7, 7)
    w = np.random.default_rng(0).normal(0.0, 1e-2, (120, 2))
    n = 0
    for k in range(120):
        prev = st
        st = tr.update(st, TrackerData(XD[k], XD[k + 1], w[k]))
        if st.n_filled < j:
            np.testing.assert_array_equal(st.W_ec, 0.0)
            continue
        b = tr.options.alpha_ec * prev.E - st.Y
        ref = _tikhonov(st.X, b, st.factor_meta[sls.META_LAM])
        np.testing.assert_allclose(st.W_ec, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
        n += 1
    assert n == 120 - j + 1 and st.factor_meta[sls.META_FALLBACKS] == 0


def test_batch_equals_single_learners_and_freeze_keeps_the_others():
    tr = pendulum_tracker(solver="window")
    x0 = np.array([[0.3, -0.2], [0.0, 0.1], [-0.4, 0.4]])
    seeds = [5, 6, 7]
    batch = tr.run(x0, XD, [np.random.default_rng(s) for s in seeds])
    assert batch.stats["critic_refactors"].shape == (3,)
    for b in range(3):
        one = tr.run(x0[b], XD, np.random.default_rng(seeds[b]))
        for name in ("states", "inputs", "theta_hist", "W_ec_hist", "W_ea_hist"):
            np.testing.assert_allclose(getattr(batch, name)[:, b], getattr(one, name),
                                       rtol=1e-10, atol=1e-12, err_msg=name)
    # freeze: learner 1 diverges at once; the others' factors and numbers are unaffected
    theta0 = np.zeros((3, 9, 2))
    theta0[1] = 1e3
    frz = pendulum_tracker(solver="window", on_divergence="freeze", state_bound=50.0)
    out = frz.run(x0, XD, [np.random.default_rng(s) for s in seeds], theta0=theta0,
                  throw=False)
    assert out.status is Status.DIVERGED
    np.testing.assert_array_equal(out.diverged, [False, True, False])
    for b in (0, 2):
        np.testing.assert_allclose(out.W_ec_hist[:, b], batch.W_ec_hist[:, b], rtol=1e-10,
                                   atol=1e-12)


def test_update_is_pure_and_takes_a_state_without_factor():
    tr = pendulum_tracker(solver="window")
    st = tr.init([0.3, -0.2])
    for k in range(8):  # past the first critic update (j = 7)
        st = tr.update(st, TrackerData(XD[k], XD[k + 1]))
    F, M = st.factor.copy(), st.factor_meta.copy()
    a = tr.update(st, TrackerData(XD[8], XD[9]))
    b = tr.update(st, TrackerData(XD[8], XD[9]))
    np.testing.assert_array_equal(st.factor, F)
    np.testing.assert_array_equal(st.factor_meta, M)
    np.testing.assert_array_equal(a.W_ec, b.W_ec)
    # a state of solver "lstsq" (no factor): "window" builds one at its next critic update
    lst = pendulum_tracker().init([0.3, -0.2])
    assert lst.factor is None
    nxt = tr.update(lst, TrackerData(XD[0], XD[1]))
    assert nxt.factor is not None and nxt.factor.shape == (7, 7)


def test_window_options_are_checked():
    assert OnlineTrackerOptions().solver == "lstsq"
    with pytest.raises(InvalidParameterError, match="solver"):
        OnlineTrackerOptions(solver="svd")
    for bad in ({"ridge": 0.0}, {"ridge": 1.0}, {"ridge": -1e-3}, {"refactor_every": 0}):
        with pytest.raises(InvalidParameterError, match=next(iter(bad))):
            OnlineTrackerOptions(**bad)
    tr = pendulum_tracker(solver="window", ridge=3e-2, refactor_every=5)
    assert (tr.options.ridge, tr.options.refactor_every) == (3e-2, 5)


def _s007_checks(options, seed):
    """The S0-07 test's checks (test_tracker_bounded_and_better_than_initial_controller)."""
    xd = rotating_reference(2000)
    learned = dierks2009_tracker(np.random.default_rng(seed), options).run(
        [0.0, 0.0], xd, np.random.default_rng(100 + seed), throw=False)
    alone = dierks2009_tracker(np.random.default_rng(seed), options, learn=False).run(
        [0.0, 0.0], xd, np.random.default_rng(100 + seed))
    hists = (learned.theta_hist, learned.W_ec_hist, learned.W_ea_hist)
    th = learned.theta_hist
    return bool(learned.converged and learned.rms_error() < 0.5 * alone.rms_error()
                and all(np.all(np.isfinite(h)) and np.max(np.abs(h)) < 100.0 for h in hists)
                and np.max(np.abs(th[-1] - th[-500])) < 0.5 * np.max(np.abs(th[-1])))


@pytest.mark.slow
def test_window_passes_the_s007_checks_as_often_as_lstsq():
    seeds = range(10)
    lstsq = sum(_s007_checks(OnlineTrackerOptions(), s) for s in seeds)
    window = sum(_s007_checks(OnlineTrackerOptions(solver="window"), s) for s in seeds)
    assert window >= lstsq and window >= 9
