"""Compiled finite-horizon feedback (``FiniteHorizonResult.compiled_feedback``, issue 12):
the same u(x, t) as ``policy()`` to 1e-12 on plants written here (a Van der Pol oscillator with
a state-dependent input gain, quadratic and tanh-saturated costs; a 2-state, 2-input linear
plant; an HJI game), its register program of g against numpy, and bad input."""

import importlib.util
import pickle
from dataclasses import dataclass

import numpy as np
import pytest

import adpkit._numba
from adpkit.bases import GaussianRBFBasis, PolynomialBasis, QuadraticBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import (
    InvalidParameterError,
    MissingDependencyError,
    NonFiniteError,
    NotAvailableError,
    ShapeError,
)
from adpkit.mesh import grid_mesh
from adpkit.solvers import _finite_horizon_numba as compiled
from adpkit.solvers.finite_horizon import (
    CompiledFeedback,
    FiniteHorizonOptions,
    solve_finite_horizon,
)
from adpkit.systems.base import ContinuousTimeSystem, as_state
from adpkit.systems.linear import ContinuousLinearSystem

pytest.importorskip("numba")  # in the test extra: never skipped in `make test`
#: the nonlinear g is traced by CasADi (bench extra, part of the `make test` install)
needs_casadi = pytest.mark.skipif(importlib.util.find_spec("casadi") is None,
                                  reason="casadi is not installed")

TOL = 1e-12  # the agreement; both sides compute the same formula, rounding apart
FAST = FiniteHorizonOptions(n_validation=0)


@dataclass(frozen=True)
class _VanDerPol(ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = -x1 + mu (1 - x1^2) x2 + (1 + 0.5 sin x1) u (written here)."""

    n_states: int = 2
    n_inputs: int = 1
    mu: float = 0.5

    def f(self, x):
        x = as_state(x)
        return np.stack([x[..., 1], -x[..., 0] + self.mu * (1 - x[..., 0] ** 2) * x[..., 1]],
                        axis=-1)

    def g(self, x):
        x = as_state(x)
        zero = 0 * x[..., 0]
        return np.stack([zero, 1 + 0.5 * np.sin(x[..., 0])], axis=-1)[..., None]


@dataclass(frozen=True)
class _Untraceable(_VanDerPol):
    """The same plant with a float conversion in g (cannot be traced into CasADi)."""

    def g(self, x):
        x = np.asarray(x, dtype=float)
        return np.stack([0 * x[..., 0], 1 + 0.5 * np.sin(x[..., 0])], axis=-1)[..., None]


def _times(res):
    """Times that matter: the ends, step boundaries, points inside steps, outside [t0, tf]."""
    tb = res.weight_history.breaks
    inner = [tb[1], tb[len(tb) // 2], 0.5 * (tb[2] + tb[3])] if len(tb) > 3 else []
    return [res.t0, res.t_final, *inner, res.t0 + 0.37 * (res.t_final - res.t0),
            res.t0 - 0.5, res.t_final + 0.5]


def _agree(res, fb, X, ref_fn=None):
    """fb against ref_fn (default policy) at every (x, t): single calls, batches, shapes."""
    ref_fn = ref_fn or res.policy
    T = _times(res)
    ref = np.stack([[ref_fn(x, t) for x in X] for t in T])  # (T, B, m)
    scale = max(1.0, float(np.abs(ref).max()))
    single = np.stack([[fb(x, t) for x in X] for t in T])
    assert single.shape == ref.shape and single.dtype == np.float64
    np.testing.assert_allclose(single, ref, rtol=0, atol=TOL * scale)
    for k, t in enumerate(T):  # a batch with one time, and a 3-D batch
        np.testing.assert_allclose(fb(X, t), ref[k], rtol=0, atol=TOL * scale)
    XX = np.broadcast_to(X, (len(T),) + X.shape)
    TT = np.broadcast_to(np.asarray(T)[:, None], XX.shape[:-1])
    np.testing.assert_allclose(fb(XX, TT), ref, rtol=0, atol=TOL * scale)  # per-state times
    return ref


@pytest.mark.parametrize("bounded", [False, True])
@needs_casadi
def test_van_der_pol_compiled_equals_policy(bounded, rng):
    system = _VanDerPol()
    Q, R = np.eye(2), np.array([[0.5]])
    cost = TanhSaturatedCost(Q, R, [0.4]) if bounded else QuadraticCost(Q, R)
    res = solve_finite_horizon(system, cost, PolynomialBasis(2, (2, 4)),
                               grid_mesh(-1, 1, 7, 2), 1.0, options=FAST)
    fb = res.compiled_feedback()
    assert isinstance(fb, CompiledFeedback) and fb is res.compiled_feedback()  # built once
    assert fb.gain_source == "traced" and (fb.n_states, fb.n_outputs) == (2, 1)
    X = rng.uniform(-1.5, 1.5, size=(25, 2))
    _agree(res, fb, X)
    if bounded:  # the input saturation of eq. (23) is active
        big = fb(X * 20, 0.0)  # tanh rounds to 1 far out: |u| = a there
        assert np.all(np.abs(big) <= 0.4) and np.max(np.abs(big)) > 0.399
        np.testing.assert_allclose(big, res.policy(X * 20, 0.0), rtol=0, atol=TOL)
    # the solution still pickles (the compiled evaluator is a cache, not a field)
    clone = pickle.loads(pickle.dumps(res))
    np.testing.assert_allclose(clone.policy(X[0], 0.2), fb(X[0], 0.2), rtol=0, atol=TOL)


def test_linear_two_inputs_full_R_and_lists(rng):
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B = np.array([[1.0, 0.2], [0.0, 1.5]])
    R = np.array([[2.0, 0.5], [0.5, 1.0]])  # not diagonal: -1/2 R^{-1} couples the inputs
    system = ContinuousLinearSystem(A, B)
    res = solve_finite_horizon(system, QuadraticCost(np.diag([1.0, 3.0]), R),
                               PolynomialBasis(2, (2, 4)), grid_mesh(-1, 1, 6, 2), 2.0,
                               terminal_cost=np.eye(2), options=FAST)
    fb = res.compiled_feedback()
    assert fb.gain_source == "linear"
    _agree(res, fb, rng.uniform(-1, 1, size=(15, 2)))
    # array-likes of any dtype and layout are taken (converted once)
    np.testing.assert_allclose(fb([0.5, -1], 1), res.policy(np.array([0.5, -1.0]), 1.0),
                               rtol=0, atol=TOL)
    ro = np.array([0.1, 0.2])
    ro.flags.writeable = False
    strided = np.array([[0.1, 9.0], [0.2, 9.0]])[:, 0]
    for x, t in ((ro, 0.3), (strided, np.float64(0.3)), (np.array([0.1, 0.2]), np.array(0.3)),
                 (np.array([0.1, 0.2], dtype=np.float32), 0)):
        np.testing.assert_allclose(fb(x, t), res.policy(np.asarray(x, float), float(t)), rtol=0,
                                   atol=TOL)
    Xf = np.asfortranarray(rng.uniform(-1, 1, size=(4, 2)))
    np.testing.assert_allclose(fb(Xf[:, ::-1], 0.5), res.policy(Xf[:, ::-1], 0.5), rtol=0,
                               atol=TOL)


def test_hji_control_and_disturbance(rng):
    A = np.array([[-1.0, 1.0], [0.0, -2.0]])
    system = ContinuousLinearSystem(A, np.array([[0.0], [1.0]]), np.array([[1.0], [0.5]]))
    res = solve_finite_horizon(system, QuadraticCost(np.eye(2), np.eye(1)), QuadraticBasis(2),
                               grid_mesh(-1, 1, 5, 2), 1.5, gamma=5.0, options=FAST)
    X = rng.uniform(-1, 1, size=(10, 2))
    _agree(res, res.compiled_feedback(), X)
    d = res.compiled_feedback(disturbance=True)
    assert d.n_outputs == 1 and d is not res.compiled_feedback()
    _agree(res, d, X, res.disturbance)
    no_game = solve_finite_horizon(system, QuadraticCost(np.eye(2), np.eye(1)),
                                   QuadraticBasis(2), grid_mesh(-1, 1, 5, 2), 1.5, options=FAST)
    with pytest.raises(InvalidParameterError, match="gamma"):
        no_game.compiled_feedback(disturbance=True)


@needs_casadi
def test_register_program_against_numpy(rng):
    """Step 3 alone: the CasADi trace of a g with many operations, run by the kernel's code
    (its Python form: the same statements, without a second compilation)."""

    def g(x):
        x = as_state(x)
        a, b = x[..., 0], x[..., 1]
        rows = [np.stack([np.sin(a) * b**2, np.cos(b) / (2 + a)], axis=-1),
                np.stack([np.exp(-a**2) - np.tanh(b), np.sqrt(1 + a**2) * a**3], axis=-1),
                np.stack([np.arctan(a * b) + np.abs(b), np.log(2 + np.cosh(a)) - b], axis=-1)]
        return np.stack(rows, axis=-2)

    run = getattr(compiled._run_program, "py_func", compiled._run_program)
    prog, consts, n_reg = compiled.traced_program(g, 2, 3, 2, "g")
    for x in rng.uniform(-1, 1, size=(20, 2)):
        out = np.empty(6)
        run(x, prog, consts, np.empty(n_reg), out)
        np.testing.assert_allclose(out.reshape(3, 2), g(x), rtol=1e-14, atol=1e-15)
    M = rng.normal(size=(3, 2))
    prog, consts, n_reg = compiled.matrix_program(M)
    out = np.empty(6)
    run(np.zeros(2), prog, consts, np.empty(n_reg), out)
    np.testing.assert_array_equal(out.reshape(3, 2), M)


@pytest.fixture(scope="module")
def vdp_result():
    return solve_finite_horizon(_VanDerPol(), QuadraticCost(np.eye(2), np.eye(1)),
                                PolynomialBasis(2, (2, 4)), grid_mesh(-1, 1, 7, 2), 1.0,
                                options=FAST)


@needs_casadi
def test_bad_input(vdp_result):
    fb = vdp_result.compiled_feedback()
    for bad in (np.zeros(3), np.zeros((4, 3)), np.zeros(()), np.zeros((2, 0))):
        with pytest.raises(ShapeError):
            fb(bad, 0.5)
    with pytest.raises(ShapeError):
        fb(np.zeros(2), [0.1, 0.2])  # one state, two times
    with pytest.raises(ShapeError):
        fb(np.zeros((4, 2)), np.zeros(3))  # times do not broadcast with the states
    for x, t in (([np.nan, 0.0], 0.5), ([0.0, np.inf], 0.5), ([0.0, 0.0], np.nan)):
        with pytest.raises(NonFiniteError, match="not finite"):
            fb(np.array(x), t)
    X = np.zeros((5, 2))
    X[3, 1] = np.nan
    with pytest.raises(NonFiniteError, match="not finite"):
        fb(X, 0.5)
    with pytest.raises(NonFiniteError, match="not finite"):
        fb(np.zeros((5, 2)), np.array([0.0, 0.1, np.inf, 0.2, 0.3]))


@needs_casadi
def test_not_available_cases(vdp_result, monkeypatch):
    cost = QuadraticCost(np.eye(2), np.eye(1))
    untraceable = solve_finite_horizon(_Untraceable(), cost, PolynomialBasis(2, (2, 4)),
                                       grid_mesh(-1, 1, 7, 2), 1.0, options=FAST)
    with pytest.raises(NotAvailableError, match="trace"):
        untraceable.compiled_feedback()
    system = ContinuousLinearSystem([[0.0, 1.0], [-1.0, -1.0]], [[0.0], [1.0]])
    rbf = solve_finite_horizon(system, cost, GaussianRBFBasis.grid([-1, -1], [1, 1], 3),
                               grid_mesh(-1, 1, 7, 2), 0.3, options=FAST, throw=False)
    with pytest.raises(NotAvailableError, match="PolynomialBasis"):
        rbf.compiled_feedback()
    # without numba: a clear error naming the extra (the numpy fast_feedback still works)
    monkeypatch.setattr(adpkit._numba, "numba", None)
    fresh = pickle.loads(pickle.dumps(vdp_result))
    with pytest.raises(MissingDependencyError, match="numba"):
        fresh.compiled_feedback()
    assert fresh.fast_feedback(np.zeros(2), 0.5).shape == (1,)
