"""NN identifier (S0-03, S0-04): Lyapunov quantity (10) non-increasing in the ideal case,
batch fit equals streamed updates, g_hat equals d x_hat / du and matches the true g after
training, the error decreases on offline example 1, and the error paths."""

import pickle

import numpy as np
import pytest

import adpkit
from adpkit import SigmoidLayerBasis, Solution, Status
from adpkit.errors import (
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NotAvailableError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.learners.identifier import IdentifierOptions, NNIdentifier
from adpkit.systems.base import numerical_jacobian
from adpkit.systems.jagannathan import DierksOfflineNonlinear, offline_example1


def episodes(system, rng, n_episodes, length, x_range=0.5, u_range=1.0, gain=(0.5, 1.4)):
    """Short episodes from x0 ~ U[-x_range, x_range]^n with u = gain x + U[-u_range, u_range]."""
    X, U, Xn = [], [], []
    for _ in range(n_episodes):
        x = rng.uniform(-x_range, x_range, system.n_states)
        for _ in range(length):
            u = np.array([np.dot(gain, x)]) + rng.uniform(-u_range, u_range, 1)
            xn = system.step(x, u)
            X.append(x), U.append(u), Xn.append(xn)
            x = xn
    return np.array(X), np.array(U), np.array(Xn)


def test_lyapunov_nonincreasing_in_ideal_case(rng):
    """Data from a teacher network with the same hidden layer (eps_s = 0): by the derivation in
    the module docstring, L_{k+1} <= L_k when alpha_s ||sigma||^2 + beta_s / (4 C_s) <= 1."""
    ident = NNIdentifier.random(2, 1, rng, n_hidden=10, lambda0=0.5)
    W_star = rng.uniform(-0.5, 0.5, (11, 2))
    X, U = rng.uniform(-1, 1, (400, 2)), rng.uniform(-1, 1, (400, 1))
    # one long stream: x_{k+1} = W*^T sigma(z_k), continuing from the produced state
    Xs, Xn = [X[0]], []
    for k in range(400):
        Xn.append(ident.predict(W_star, Xs[-1], U[k]))
        Xs.append(Xn[-1])
    Xs, Xn = np.array(Xs[:-1]), np.array(Xn)
    S = ident.basis(np.concatenate([Xs, U], axis=1))
    assert 0.09 * np.max(np.sum(S * S, axis=1)) + 0.0027 / 4 <= 1.0  # the condition holds
    fit = ident.fit(Xs, U, Xn, W_ideal=W_star)
    dL = np.diff(fit.lyapunov)
    assert np.all(dL <= 1e-12), dL.max()
    assert fit.lyapunov[-1] < 0.95 * fit.lyapunov[0]  # the weight term decays slowly
    assert fit.error_norm[-50:].mean() < 0.3 * fit.error_norm[:50].mean()


def test_fit_equals_streamed_updates(rng):
    ident = NNIdentifier.random(2, 1, rng, n_hidden=6, lambda0=0.2)
    X, U, Xn = episodes(offline_example1(), rng, 6, 5)
    fit = ident.fit(X, U, Xn, n_epochs=2)
    st = ident.init()
    errs = []
    for _ in range(2):
        for k in range(len(X)):
            st = ident.update(st, (X[k], U[k], Xn[k]))
            errs.append(st.x_tilde)
    np.testing.assert_allclose(fit.state.W, st.W, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(fit.x_tilde, np.array(errs), rtol=1e-13, atol=1e-15)
    assert fit.state.lam == pytest.approx(st.lam, rel=1e-13)
    assert st.k == 2 * len(X)


def test_robust_term_only_within_an_episode(rng):
    ident = NNIdentifier.random(2, 1, rng, n_hidden=4, lambda0=1.0)
    st = ident.init(W0=rng.uniform(-1, 1, (5, 2)))
    x0, u = np.array([0.1, 0.2]), np.array([0.3])
    st1 = ident.update(st, (x0, u, np.array([0.5, -0.5])))
    # continuing the episode: x_hat = W^T sigma + lambda x_tilde / (x_tilde^T x_tilde + C_s)
    xt = st1.x_tilde
    pred = ident.predict(st1, [0.5, -0.5], u) + st1.lam * xt / (xt @ xt + 1.0)
    st2 = ident.update(st1, ([0.5, -0.5], u, [0.0, 0.0]))
    np.testing.assert_allclose(st2.x_tilde, -pred, atol=1e-14)
    # a jump to another state starts a new episode: no robust term
    st3 = ident.update(st1, ([0.4, 0.4], u, [0.0, 0.0]))
    np.testing.assert_allclose(st3.x_tilde, -ident.predict(st1, [0.4, 0.4], u), atol=1e-14)


def test_g_hat_is_input_jacobian(rng):
    ident = NNIdentifier.random(2, 1, rng, n_hidden=8)
    W = rng.uniform(-1, 1, (9, 2))
    x, u = rng.uniform(-1, 1, (7, 2)), rng.uniform(-1, 1, (7, 1))
    ref = numerical_jacobian(lambda uu: ident.predict(W, x, uu), u)
    np.testing.assert_allclose(ident.g_hat(W, x, u), ref, atol=1e-9)
    assert ident.g_hat(W, x[0], u[0]).shape == (2, 1)


@pytest.mark.parametrize("system", [offline_example1(), DierksOfflineNonlinear()],
                         ids=["offline_example1", "example2"])
def test_trained_identifier_error_decreases_and_g_hat_matches(system):
    """Law (8)-(9) with alpha_s = 0.09, beta_s = 0.0027 on 400 episodes of 5 steps, 30 epochs.

    Tolerances: g_hat within 0.1 of the true g on [-0.5, 0.5]^2 (u = 0) and one-step prediction
    error within 0.15 for |u| <= 1; the slow directions of the LMS law (8) are not converged
    after 30 epochs, so this is the accuracy the offline HDP of the experiments works with.
    Measured (seed 7): g_hat 0.019 / 0.011, prediction 0.029 / 0.12 (example 1 / example 2).
    """
    rng = np.random.default_rng(7)
    ident = NNIdentifier.random(2, 1, rng, n_hidden=30, scale=0.3)
    # offline example 1 is open-loop unstable: explore around the stabilizing u0 = [0.5, 1.4] x
    gain = (0.0, 0.0) if isinstance(system, DierksOfflineNonlinear) else (0.5, 1.4)
    X, U, Xn = episodes(system, rng, 400, 5, gain=gain)
    fit = ident.fit(X, U, Xn, n_epochs=30)
    T = len(X)
    assert fit.error_norm[-T:].mean() < 0.2 * fit.error_norm[:100].mean()
    g = np.linspace(-0.5, 0.5, 11)
    Xm = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    g_hat = ident.g_hat(fit.state, Xm, np.zeros((len(Xm), 1)))
    assert np.max(np.abs(g_hat - system.g(Xm))) < 0.1
    model = ident.model(fit.state)
    Um = np.random.default_rng(0).uniform(-1, 1, (len(Xm), 1))
    assert np.max(np.abs(model.x_next(Xm, Um) - system.step(Xm, Um))) < 0.15


def test_diverging_identifier_raises(rng):
    ident = NNIdentifier.random(2, 1, rng, n_hidden=20, alpha_s=5.0, scale=1.0)
    X, U, Xn = episodes(offline_example1(), rng, 20, 5)
    with pytest.raises(DivergenceError, match="identifier diverged at step"):
        ident.fit(X, U, Xn, n_epochs=5)


def test_bad_input(rng):
    with pytest.raises(ShapeError, match="n \\+ m = 3 inputs"):
        NNIdentifier(SigmoidLayerBasis.random(2, 4, rng), 2, 1)
    ident = NNIdentifier.random(2, 1, rng, n_hidden=4)
    with pytest.raises(ShapeError, match=r"W must have shape \(5, 2\)"):
        ident.predict(np.zeros((4, 2)), [0, 0], [0])
    with pytest.raises(ShapeError, match="X_next of shape"):
        ident.fit(np.zeros((5, 2)), np.zeros((5, 1)), np.zeros((4, 2)))
    with pytest.raises(ShapeError, match=r"u_k must have shape"):
        ident.update(ident.init(), ([0, 0], [0, 0], [0, 0]))
    with pytest.raises(InvalidParameterError, match="C_s"):
        NNIdentifier.random(2, 1, rng, C_s=0.0)


def test_lstsq_recovers_teacher_weights_and_rejects_bad_use(rng):
    """method='lstsq' (not the paper's rule): on data of a teacher network with the same hidden
    layer (eps_s = 0) the batch fit returns the teacher's weights to rounding."""
    ident = NNIdentifier.random(2, 1, rng, n_hidden=10, lambda0=0.3)
    W_star = rng.uniform(-0.5, 0.5, (11, 2))
    X, U = rng.uniform(-1, 1, (300, 2)), rng.uniform(-1, 1, (300, 1))
    Xn = ident.predict(W_star, X, U)
    fit = ident.fit(X, U, Xn, method="lstsq")
    np.testing.assert_allclose(fit.state.W, W_star, atol=1e-10)
    assert fit.error_norm.max() < 1e-10 and fit.lyapunov is None
    assert np.all(fit.lam == 0.3) and fit.x_tilde.shape == (300, 2)
    with pytest.raises(InvalidParameterError, match="n_epochs must be 1"):
        ident.fit(X, U, Xn, method="lstsq", n_epochs=3)
    with pytest.raises(InsufficientExcitationError, match="5 samples for 11 unknowns"):
        ident.fit(X[:5], U[:5], Xn[:5], method="lstsq")
    with pytest.raises(UnknownOptionError, match="valid values are"):
        ident.fit(X, U, Xn, method="newton")


def test_lms_slope_bias_grows_with_input_scale():
    """The conditioning analysis of the module docstring, measured: on offline example 1 the
    LMS model's Jacobian error at the origin (vs [A, B]) is much larger at input scale 0.3 than
    at 0.05 (30 units, 60 passes over 2000 samples), while the batch least squares of the same
    features is accurate at both scales.
    Measured (seed 3): LMS 0.026 / 0.0012, LS 8.6e-4 / 5.8e-7."""
    sysm = offline_example1()
    AB = np.hstack([sysm.A, sysm.B])
    errs = {}
    for scale in (0.3, 0.05):
        rng = np.random.default_rng(3)
        ident = NNIdentifier.random(2, 1, rng, n_hidden=30, scale=scale)
        X, U, Xn = episodes(sysm, rng, 400, 5)
        for method, n_epochs in (("lms", 60), ("lstsq", 1)):
            W = ident.fit(X, U, Xn, n_epochs=n_epochs, method=method).state.W
            J = W.T @ ident.basis.jacobian(np.zeros(3))
            errs[scale, method] = np.max(np.abs(J - AB))
    assert errs[0.3, "lms"] > 5 * errs[0.05, "lms"], errs
    assert errs[0.3, "lstsq"] < 0.2 * errs[0.3, "lms"], errs
    assert errs[0.05, "lstsq"] < 1e-3, errs


# ----------------------------------------------------------------- issue 8: the contract
def _teacher_data(ident, rng, T=60):
    X, U = rng.uniform(-1, 1, (T, 2)), rng.uniform(-1, 1, (T, 1))
    W_star = rng.uniform(-0.5, 0.5, (ident.basis.n_features, 2))
    return X, U, ident.predict(W_star, X, U)


def test_options_object_keywords_and_rng():
    opts = IdentifierOptions(alpha_s=0.05, C_s=2.0)
    a = NNIdentifier.random(2, 1, 5, n_hidden=4, options=opts)
    b = NNIdentifier.random(2, 1, np.random.default_rng(5), n_hidden=4, alpha_s=0.05, C_s=2.0)
    assert a.options == b.options == opts
    np.testing.assert_array_equal(a.basis.V, b.basis.V)  # an int seed is default_rng(seed)
    c = NNIdentifier(a.basis, 2, 1, options=opts, beta_s=0.0)  # keywords override options
    assert c.options == IdentifierOptions(alpha_s=0.05, C_s=2.0, beta_s=0.0)
    with pytest.raises(InvalidParameterError, match="rng must be a numpy.random.Generator"):
        NNIdentifier.random(2, 1, None, n_hidden=4)
    with pytest.raises(UnknownOptionError, match="unknown option.*'alpha'"):
        NNIdentifier(a.basis, 2, 1, alpha=0.1)
    with pytest.raises(InvalidParameterError, match="keywords instead of a mapping"):
        NNIdentifier(a.basis, 2, 1, options={"alpha_s": 0.1})
    with pytest.raises(InvalidParameterError, match="IdentifierOptions.divergence_bound"):
        IdentifierOptions(divergence_bound=-1.0)


def test_fit_is_a_solution_without_controller(rng, tmp_path):
    ident = NNIdentifier.random(2, 1, rng, n_hidden=6)
    X, U, Xn = _teacher_data(ident, rng)
    fit = ident.run(X, U, Xn, n_epochs=2)  # run is the protocol's name of fit
    assert isinstance(fit, Solution) and fit.status is Status.SUCCESS
    assert fit.n_iter == 120 and "120 updates" in fit.message
    assert fit.stats["error_last_pass"] == pytest.approx(fit.error_norm[-60:].mean())
    with pytest.raises(NotAvailableError):
        fit.policy(X[0])
    with pytest.raises(NotAvailableError):
        fit.value(X[0])
    fit.save(tmp_path / "fit.npz")
    back = adpkit.load(tmp_path / "fit.npz")
    np.testing.assert_array_equal(back.state.W, fit.state.W)
    np.testing.assert_array_equal(back.model().x_next(X, U), fit.model().x_next(X, U))
    again = pickle.loads(pickle.dumps(fit))
    np.testing.assert_array_equal(again.model().g_hat(X, U), fit.model().g_hat(X, U))


def test_divergence_raise_and_freeze(rng):
    """on_divergence='raise': update raises, fit(throw=False) returns DIVERGED with the last
    good state; 'freeze': update returns the state marked diverged and then leaves it alone;
    fit ends DIVERGED either way (and raises DivergenceError with throw=True)."""
    X, U, Xn = episodes(offline_example1(), rng, 20, 5)
    for mode in ("raise", "freeze"):
        ident = NNIdentifier.random(2, 1, 9, n_hidden=20, alpha_s=5.0, on_divergence=mode)
        st, good = ident.init(), []
        for k in range(len(X)):
            try:
                new = ident.update(st, (X[k], U[k], Xn[k]))
            except DivergenceError:
                assert mode == "raise"
                break
            if new.diverged:
                assert mode == "freeze" and new.k == st.k
                np.testing.assert_array_equal(new.W, st.W)
                assert ident.update(new, (X[k + 1], U[k + 1], Xn[k + 1])) is new
                break
            st = new
            good.append(st)
        else:
            pytest.fail("no divergence")
        fit = ident.fit(X, U, Xn, n_epochs=5, throw=False)
        assert fit.status is Status.DIVERGED and "identifier diverged at step" in fit.message
        assert fit.state.diverged and fit.n_iter == st.k == len(good)
        np.testing.assert_allclose(fit.state.W, st.W, rtol=1e-13)  # batched sigma(z)
        assert fit.x_tilde.shape == (st.k, 2) and fit.lam.shape == (st.k + 1,)
        with pytest.raises(DivergenceError, match="identifier diverged at step"):
            ident.fit(X, U, Xn, n_epochs=5)


def test_lstsq_not_excited_status(rng):
    """method='lstsq' uses the full-rank rule of adpkit._linalg: collinear features (a
    duplicated hidden unit) give NOT_EXCITED with throw=False; rank_rtol is that rule's
    cut-off."""
    base = SigmoidLayerBasis.random(3, 4, rng)
    V = np.concatenate([base.V, base.V[:, :1]], axis=1)  # unit 5 = unit 1
    b = np.concatenate([base.b, base.b[:1]])
    ident = NNIdentifier(SigmoidLayerBasis(V, b, bias_unit=base.bias_unit), 2, 1)
    L = ident.basis.n_features
    X, U, Xn = _teacher_data(ident, rng)
    fit = ident.fit(X, U, Xn, method="lstsq", throw=False)
    assert fit.status is Status.NOT_EXCITED
    assert f"rank {L - 1} but there are {L} unknowns" in fit.message
    with pytest.raises(InsufficientExcitationError, match=f"rank {L - 1} but"):
        ident.fit(X, U, Xn, method="lstsq")
    ok = NNIdentifier(base, 2, 1).fit(X, U, Xn, method="lstsq")
    assert ok.status is Status.SUCCESS and np.isfinite(ok.stats["condition"])
    strict = NNIdentifier(base, 2, 1, rank_rtol=min(0.5, 2.0 / ok.stats["condition"]))
    assert strict.fit(X, U, Xn, method="lstsq", throw=False).status is Status.NOT_EXCITED


def test_bad_fit_and_update_arguments(rng):
    ident = NNIdentifier.random(2, 1, rng, n_hidden=4)
    with pytest.raises(InvalidParameterError, match="X is empty"):
        ident.fit(np.zeros((0, 2)), np.zeros((0, 1)), np.zeros((0, 2)))
    with pytest.raises(InvalidParameterError, match="n_epochs must be an integer >= 1"):
        ident.fit(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros((3, 2)), n_epochs=2.5)
    with pytest.raises(InvalidParameterError, match=r"data must be the transition"):
        ident.update(ident.init(), ([0, 0], [0]))
