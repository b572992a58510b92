"""Systems: shapes, batching, analytic Jacobians vs central differences, validation."""

import numpy as np
import pytest

import adpkit
from adpkit.errors import AdpkitError, InvalidParameterError, NonFiniteError, ShapeError
from adpkit.systems import check_system, numerical_jacobian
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
def test_analytic_jacobian_matches_central_differences(system, rng):
    x = rng.uniform(-1.5, 1.5, size=(9, system.n_states))
    err = check_system(system, x).f_jacobian_error
    assert err < 1e-6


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
