"""NNIdentifier.fit(method="lms"): the compiled sample loop (backend "numba") against the numpy
loop and against update() called sample by sample (issue 12)."""

import numpy as np
import pytest

import adpkit._numba
from adpkit import Status
from adpkit.errors import DivergenceError, InvalidParameterError, MissingDependencyError
from adpkit.learners.identifier import IdentifierOptions, NNIdentifier

A = np.array([[0.9, 0.2], [-0.1, 0.8]])
Bm = np.array([[0.0], [0.5]])
FIELDS = ("x_tilde", "error_norm", "lam", "lyapunov")


def _data(T, seed):
    """T transitions: episodes of random length (some samples continue the previous one), the
    last sample leading back to the first (a later pass continues across the wrap)."""
    rng = np.random.default_rng(seed)
    X, U = rng.uniform(-1, 1, (T, 2)), rng.uniform(-1, 1, (T, 1))
    for t in range(1, T):
        if rng.random() < 0.7:
            X[t] = X[t - 1] @ A.T + U[t - 1] @ Bm.T
    Xn = X @ A.T + U @ Bm.T
    X[0] = Xn[-1]
    Xn = X @ A.T + U @ Bm.T
    return X, U, Xn


def _pair(**options):
    return [NNIdentifier.random(2, 1, np.random.default_rng(3), n_hidden=8, backend=b,
                                **options) for b in ("numpy", "numba")]


def _assert_same(a, b, rtol=1e-12):
    assert a.status is b.status and a.n_iter == b.n_iter and a.message == b.message
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if x is None:
            assert y is None
            continue
        np.testing.assert_allclose(y, x, rtol=rtol, atol=1e-300, err_msg=f)
    np.testing.assert_allclose(b.state.W, a.state.W, rtol=rtol, atol=1e-14)
    np.testing.assert_allclose(b.state.x_tilde, a.state.x_tilde, rtol=rtol, atol=1e-14)
    assert b.state.lam == pytest.approx(a.state.lam, rel=rtol, abs=1e-300)
    assert b.state.k == a.state.k and b.state.diverged == a.state.diverged
    np.testing.assert_array_equal(b.state.x_expected, a.state.x_expected)


@pytest.mark.parametrize("beta_s", [0.0027, 0.0])
def test_numba_loop_equals_the_numpy_loop(beta_s):
    X, U, Xn = _data(300, 0)
    W_ideal = np.random.default_rng(1).normal(size=(9, 2))
    npy, nb = _pair(beta_s=beta_s)
    _assert_same(npy.fit(X, U, Xn, n_epochs=3, W_ideal=W_ideal),
                 nb.fit(X, U, Xn, n_epochs=3, W_ideal=W_ideal))
    # from a state that continues into the batch (x_k of sample 0 = its x_expected)
    st = npy.init(W0=np.full((9, 2), 0.01), lambda0=0.2)
    st = npy.update(st, (Xn[-1] - 0.1, [0.3], X[0]))
    assert np.any(st.x_tilde != 0)
    _assert_same(npy.fit(X, U, Xn, st), nb.fit(X, U, Xn, st))


def test_numba_loop_equals_update_sample_by_sample():
    X, U, Xn = _data(120, 4)
    _, nb = _pair()
    fit = nb.fit(X, U, Xn, n_epochs=2)
    st = nb.init()
    xts = []
    for _ in range(2):
        for t in range(len(X)):
            st = nb.update(st, (X[t], U[t], Xn[t]))
            xts.append(st.x_tilde)
    np.testing.assert_allclose(fit.x_tilde, xts, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fit.state.W, st.W, rtol=1e-12, atol=1e-15)
    assert fit.state.k == st.k == 240


def test_divergence_is_the_same_in_both_loops():
    X, U, Xn = _data(200, 2)
    npy, nb = _pair(alpha_s=5.0)  # alpha_s ||sigma||^2 >> 2: the error grows
    a, b = npy.fit(X, U, Xn, throw=False), nb.fit(X, U, Xn, throw=False)
    assert a.status is Status.DIVERGED and 0 < a.n_iter < 200
    _assert_same(a, b)
    for ident in (npy, nb):
        with pytest.raises(DivergenceError, match=f"step {a.n_iter + 1}:"):
            ident.fit(X, U, Xn)
    # "freeze": the same last good state, marked diverged
    fz = [ident.fit(X, U, Xn, throw=False) for ident in _pair(alpha_s=5.0,
                                                               on_divergence="freeze")]
    _assert_same(*fz)
    assert fz[1].state.diverged and fz[1].n_iter == a.n_iter


def test_backend_option():
    assert IdentifierOptions().backend == "auto"
    with pytest.raises(InvalidParameterError, match="backend"):
        IdentifierOptions(backend="jax")


def test_backend_numba_without_numba_names_the_extra(monkeypatch):
    X, U, Xn = _data(20, 0)
    npy, nb = _pair()
    monkeypatch.setattr(adpkit._numba, "numba", None)
    with pytest.raises(MissingDependencyError, match="fast"):
        nb.fit(X, U, Xn)
    auto = NNIdentifier.random(2, 1, np.random.default_rng(3), n_hidden=8)
    _assert_same(npy.fit(X, U, Xn), auto.fit(X, U, Xn), rtol=0)  # "auto" falls back
