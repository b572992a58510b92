"""Systems: shapes, batching, analytic Jacobians vs central differences, validation."""

import numpy as np
import pytest

import adpkit
from adpkit.errors import AdpkitError, InvalidParameterError, NonFiniteError, ShapeError
from adpkit.systems import (
    JacobianMismatchError,
    automatic_jacobian,
    check_system,
    complex_step_jacobian,
    numerical_jacobian,
)
from adpkit.systems.chained import ChainedSystem
from adpkit.systems.jagannathan import (
    DierksOfflineNonlinear,
    DierksOnlineNonlinear,
    DierksTrackingSystem,
    offline_example1,
    online_example1,
)
from adpkit.systems.rtac import RTAC

ALL_SYSTEMS = [
    online_example1(),
    offline_example1(),
    DierksOfflineNonlinear(),
    DierksOnlineNonlinear(),
    DierksTrackingSystem(),
    RTAC(),
    ChainedSystem(),
    adpkit.ContinuousLinearSystem([[2, 3], [5, 6]], np.diag([1.0, 2.0])),
]


@pytest.mark.parametrize("system", ALL_SYSTEMS, ids=lambda s: type(s).__name__)
def test_analytic_jacobian_matches_independent_method(system, rng):
    x = rng.uniform(-1.5, 1.5, size=(9, system.n_states))
    out = check_system(system, x)
    assert out.f_jacobian_error < 1e-6
    # every seed system is complex-safe: its analytic df/dx is checked against the complex step
    assert out.f_jacobian_method == "analytic" and out.f_reference_method == "complex-step"


@pytest.mark.parametrize("system", ALL_SYSTEMS, ids=lambda s: type(s).__name__)
def test_seed_systems_are_complex_safe_and_traceable(system, rng):
    x = rng.uniform(-1.5, 1.5, size=(4, system.n_states))
    J, method = automatic_jacobian(system.f, x)
    assert method == "complex-step"
    np.testing.assert_allclose(J, system.f_jacobian(x), rtol=0, atol=1e-13)
    ca = pytest.importorskip("casadi", reason="casadi (the 'bench' extra) is not installed")
    from adpkit._casadi import trace

    n, m = system.n_states, system.n_inputs
    z = ca.SX.sym("z", n + m)
    F = ca.Function("F", [z], [trace(lambda v: system.rhs(v[..., :n], v[..., n:]), z)])
    u = rng.standard_normal(m)
    np.testing.assert_allclose(np.asarray(F(np.r_[x[0], u])).ravel(), system.rhs(x[0], u),
                               rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("system", ALL_SYSTEMS, ids=lambda s: type(s).__name__)
def test_batched_rhs_equals_naive_loop(system, rng):
    x = rng.standard_normal((3, 4, system.n_states))
    u = rng.standard_normal((3, 4, system.n_inputs))
    batched = system.rhs(x, u)
    for i in range(3):
        for j in range(4):
            naive = system.f(x[i, j]) + system.g(x[i, j]) @ u[i, j]
            np.testing.assert_allclose(batched[i, j], naive, rtol=0, atol=1e-14)


def test_linear_system_dt_step():
    s = online_example1()
    x = np.array([1.0, -2.0])
    np.testing.assert_allclose(s.step(x, [0.5]), s.A @ x + s.B @ [0.5])
    assert s.n_states == 2 and s.n_inputs == 1


def test_linear_system_validation():
    with pytest.raises(ShapeError, match="A must be square"):
        adpkit.DiscreteLinearSystem(np.ones((2, 3)), np.ones((2, 1)))
    with pytest.raises(ShapeError, match="B must have shape"):
        adpkit.DiscreteLinearSystem(np.eye(2), np.ones((3, 1)))
    with pytest.raises(NonFiniteError, match="A contains NaN"):
        adpkit.DiscreteLinearSystem([[np.nan, 0], [0, 1]], [[0], [1]])
    with pytest.raises(ShapeError, match="u must have shape"):
        online_example1().step([1.0, 1.0], [1.0, 2.0])
    assert issubclass(ShapeError, ValueError) and issubclass(ShapeError, AdpkitError)


def test_rtac_linearization_is_the_jacobian_at_zero():
    s = RTAC()
    A, B, E = s.linearization()
    np.testing.assert_allclose(numerical_jacobian(s.f, np.zeros(4)), A, atol=1e-9)
    np.testing.assert_allclose(s.g(np.zeros(4)), B, atol=1e-15)
    np.testing.assert_allclose(s.k(np.zeros(4)), E, atol=1e-15)
    with pytest.raises(InvalidParameterError):
        RTAC(eps=1.5)


def test_from_statespace_optional_dependency():
    control = pytest.importorskip("control", reason="python-control not installed (bench extra)")
    sysd = control.ss([[0, -0.8], [0.8, 1.8]], [[0], [-1]], np.eye(2), np.zeros((2, 1)), dt=1)
    s = adpkit.DiscreteLinearSystem.from_statespace(sysd)
    np.testing.assert_allclose(s.A, online_example1().A)
    with pytest.raises(InvalidParameterError, match="continuous-time"):
        adpkit.ContinuousLinearSystem.from_statespace(sysd)


def test_from_statespace_without_control_names_the_extra(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "control":
            raise ImportError("no control")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match=r"adpkit\[bench\]"):
        adpkit.DiscreteLinearSystem.from_statespace(object())


def test_chained_system_rhs_and_basis_order():
    from adpkit.reproductions.paper_factories import chained_basis

    s = ChainedSystem()
    x, u = np.array([0.5, -1.0, 2.0]), np.array([0.3, -0.7])
    np.testing.assert_allclose(s.xdot(x, u), [0.3, -0.7, 0.5 * -0.7])
    names = chained_basis().feature_names
    assert len(names) == 21
    assert names[:6] == ["x1^2", "x2^2", "x3^2", "x1*x2", "x1*x3", "x2*x3"]
    assert names[-1] == "x2*x3^3"


class Pendulum(adpkit.DiscreteTimeSystem):
    """Euler-sampled pendulum x+ = [th + h om, om - h (sin th + c om)] + [0, h] u (no Jacobian)."""

    n_states, n_inputs, h, c = 2, 1, 0.05, 0.2

    def f(self, x):
        x = np.asarray(x)
        th, om = x[..., 0], x[..., 1]
        return np.stack([th + self.h * om, om - self.h * (np.sin(th) + self.c * om)], axis=-1)

    def g(self, x):
        x = np.asarray(x)
        return np.broadcast_to(np.array([[0.0], [self.h]]), x.shape[:-1] + (2, 1))


class PendulumWrongJacobian(Pendulum):
    """An analytic df/dx with a sign error in d(om+)/d(th) (+ cos instead of - cos)."""

    def f_jacobian(self, x):
        x = np.asarray(x, dtype=float)
        J = np.zeros(x.shape[:-1] + (2, 2))
        J[..., 0, 0], J[..., 0, 1] = 1.0, self.h
        J[..., 1, 0] = self.h * np.cos(x[..., 0])
        J[..., 1, 1] = 1.0 - self.h * self.c
        return J


class PendulumRightJacobian(PendulumWrongJacobian):
    def f_jacobian(self, x):
        J = super().f_jacobian(x)
        J[..., 1, 0] *= -1.0
        return J


class PendulumWrongInputJacobian(Pendulum):
    """An analytic dg/dx that is not zero although g is constant."""

    def g_jacobian(self, x):
        x = np.asarray(x, dtype=float)
        return np.ones(x.shape[:-1] + (2, 1, 2))


class FloatCast(Pendulum):
    """Not complex-safe: the state is cast to float (the imaginary part would be discarded)."""

    def f(self, x):
        return super().f(np.asarray(x, dtype=float))


class AbsDrift(Pendulum):
    """Complex-safe by the checks of the complex step, but np.abs is not analytic: the complex
    step gives d|om|/d(om) = 0, central differences give sign(om)."""

    def f(self, x):
        x = np.asarray(x)
        return np.stack([x[..., 0] + self.h * np.abs(x[..., 1]), x[..., 1]], axis=-1)


X_CHECK = np.array([[0.4, 0.7], [-0.9, 0.3], [1.2, -0.5]])


def test_check_system_catches_a_wrong_analytic_jacobian():
    assert check_system(PendulumRightJacobian(), X_CHECK).f_jacobian_method == "analytic"
    with pytest.raises(JacobianMismatchError, match=r"f_jacobian \(analytic\).*complex-step"):
        check_system(PendulumWrongJacobian(), X_CHECK)
    with pytest.raises(JacobianMismatchError, match=r"g_jacobian \(analytic\)"):
        check_system(PendulumWrongInputJacobian(), X_CHECK)
    assert issubclass(JacobianMismatchError, AdpkitError)


def test_check_system_without_analytic_jacobian_compares_two_methods():
    out = check_system(Pendulum(), X_CHECK)
    assert out.f_jacobian_method == "complex-step"
    assert out.f_reference_method == "central-difference"
    # a real comparison: central differences at step 1e-6 differ from the exact complex step
    # by their O(h^2) truncation and O(eps / h) rounding, not by exactly zero
    assert 0.0 < out.f_jacobian_error < out.f_tolerance
    h, c = Pendulum.h, Pendulum.c
    exact = np.stack([[[1, h], [-h * np.cos(t), 1 - h * c]] for t in X_CHECK[:, 0]])
    np.testing.assert_allclose(Pendulum().f_jacobian(X_CHECK), exact, rtol=0, atol=1e-15)


def test_check_system_falls_back_for_code_that_is_not_complex_safe():
    with pytest.raises(InvalidParameterError, match="complex-safe"):
        complex_step_jacobian(FloatCast().f, X_CHECK)
    out = check_system(FloatCast(), X_CHECK)
    assert out.f_jacobian_method == "central-difference"
    assert out.f_reference_method == "five-point-stencil"
    assert 0.0 < out.f_jacobian_error < 1e-8


def test_check_system_catches_a_non_analytic_automatic_jacobian():
    with pytest.raises(JacobianMismatchError, match="complex-step.*central-difference"):
        check_system(AbsDrift(), X_CHECK)


def test_check_system_rng_is_explicit():
    with pytest.raises(InvalidParameterError, match="rng"):
        check_system(Pendulum())
    a = check_system(Pendulum(), rng=7)
    b = check_system(Pendulum(), rng=np.random.default_rng(7))
    assert a == b
    with pytest.raises(ShapeError, match="x"):
        check_system(Pendulum(), np.zeros((3, 5)))


def test_check_system_catches_wrong_shapes():
    class BadG(Pendulum):
        def g(self, x):
            return np.zeros(np.shape(x)[:-1] + (2, 2))

    with pytest.raises(ShapeError, match="g\\(x\\) must have shape"):
        check_system(BadG(), X_CHECK)


def test_tracer_refuses_code_that_casts_to_float():
    """np.asarray(x, dtype=float) turns CasADi symbols into NaN: the tracer checks and refuses."""
    ca = pytest.importorskip("casadi", reason="casadi (the 'bench' extra) is not installed")
    from adpkit._casadi import trace
    from adpkit.errors import NotAvailableError

    with pytest.raises(NotAvailableError, match="FloatCast.f"):
        trace(FloatCast().f, ca.SX.sym("x", 2), what="FloatCast.f")
    expr = trace(Pendulum().f, ca.SX.sym("x", 2))
    assert expr.shape == (2, 1)
