"""linearize and discretize on plants written here: a DT pendulum and a CT Van der Pol."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

import adpkit
from adpkit.errors import InvalidParameterError, ShapeError, UnknownOptionError
from adpkit.systems import DiscretizedSystem, check_system, numerical_jacobian


class Pendulum(adpkit.DiscreteTimeSystem):
    """Euler-sampled damped pendulum: theta+ = theta + h omega,
    omega+ = omega + h (-(g/l) sin theta - c omega) + h u / (m l^2)."""

    n_states, n_inputs = 2, 1
    h, grav, length, damping, mass = 0.05, 9.81, 1.0, 0.2, 1.0

    def f(self, x):
        x = np.asarray(x)
        th, om = x[..., 0], x[..., 1]
        acc = -(self.grav / self.length) * np.sin(th) - self.damping * om
        return np.stack([th + self.h * om, om + self.h * acc], axis=-1)

    def g(self, x):
        x = np.asarray(x)
        col = np.array([[0.0], [self.h / (self.mass * self.length**2)]])
        return np.broadcast_to(col, x.shape[:-1] + (2, 1))


class VanDerPol(adpkit.ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = mu (1 - x1^2) x2 - x1 + (1 + x1^2 / 2) u: the input gain depends on x,
    so the linearization at u != 0 has a dg/dx u term."""

    n_states, n_inputs = 2, 1
    mu = 1.0

    def f(self, x):
        x = np.asarray(x)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x2, self.mu * (1 - x1**2) * x2 - x1], axis=-1)

    def g(self, x):
        x = np.asarray(x)
        x1 = x[..., 0]
        return np.stack([0 * x1, 1 + x1**2 / 2], axis=-1)[..., None]


def fd_dynamics(F, x, u, eps=1e-6):
    """Central differences of F(x, u) in x and in u."""
    return (numerical_jacobian(lambda z: F(z, u), x, eps),
            numerical_jacobian(lambda w: F(x, w), u, eps))


def test_linearize_dt_pendulum_matches_finite_differences():
    s = Pendulum()
    x, u = np.array([0.7, -0.4]), np.array([0.3])
    lin = adpkit.linearize(s, x, u)
    assert isinstance(lin, adpkit.DiscreteLinearSystem)
    Ad, Bd = fd_dynamics(s.step, x, u)
    # central differences of smooth code: O(eps^2) truncation + O(1e-16 / eps) rounding
    np.testing.assert_allclose(lin.A, Ad, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.B, Bd, rtol=0, atol=1e-8)
    # and the closed form at the point
    h, w2 = s.h, s.grav / s.length
    np.testing.assert_allclose(lin.A, [[1, h], [-h * w2 * np.cos(0.7), 1 - h * s.damping]],
                               rtol=0, atol=1e-14)


def test_linearize_ct_van_der_pol_matches_finite_differences():
    s = VanDerPol()
    x, u = np.array([0.8, -1.1]), np.array([0.6])
    lin = adpkit.linearize(s, x, u)
    assert isinstance(lin, adpkit.ContinuousLinearSystem)
    Ad, Bd = fd_dynamics(s.xdot, x, u)
    np.testing.assert_allclose(lin.A, Ad, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.B, Bd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.B, s.g(x), rtol=0, atol=0)
    # A = df/dx + dg/dx u: the input-gain term is 0.8 * 0.6 in A[1, 0]
    x1, x2 = x
    A_exact = [[0, 1], [-2 * s.mu * x1 * x2 - 1 + x1 * u[0], s.mu * (1 - x1**2)]]
    np.testing.assert_allclose(lin.A, A_exact, rtol=0, atol=1e-14)


def test_linearize_bad_input():
    with pytest.raises(ShapeError, match="x must have shape"):
        adpkit.linearize(VanDerPol(), [0.0, 0.0, 0.0], [0.0])
    with pytest.raises(ShapeError, match="u must have shape"):
        adpkit.linearize(VanDerPol(), [0.0, 0.0], [0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="system"):
        adpkit.linearize(object(), [0.0], [0.0])


A_LIN = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 1.0], [0.5, 0.0, -1.0]])
B_LIN = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 2.0]])
E_LIN = np.array([[1.0], [0.0], [0.5]])


def test_discretize_zoh_linear_equals_cont2discrete():
    ct = adpkit.ContinuousLinearSystem(A_LIN, B_LIN, E_LIN)
    dt = 0.37
    d = adpkit.discretize(ct, dt, "zoh")
    assert isinstance(d, adpkit.DiscreteLinearSystem)
    Ad, BEd, *_ = cont2discrete((A_LIN, np.hstack([B_LIN, E_LIN]), np.eye(3),
                                 np.zeros((3, 3))), dt, method="zoh")
    np.testing.assert_allclose(d.A, Ad, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(d.B, BEd[:, :2], rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(d.E, BEd[:, 2:], rtol=1e-13, atol=1e-14)


def test_discretize_linear_euler_and_rk4_are_one_step_of_the_scheme(rng):
    ct = adpkit.ContinuousLinearSystem(A_LIN, B_LIN)
    dt = 0.2
    x, u = rng.standard_normal(3), rng.standard_normal(2)

    def F(z):
        return A_LIN @ z + B_LIN @ u

    euler = adpkit.discretize(ct, dt, "euler")
    np.testing.assert_allclose(euler.step(x, u), x + dt * F(x), rtol=1e-14, atol=1e-14)
    k1 = F(x)
    k2 = F(x + dt / 2 * k1)
    k3 = F(x + dt / 2 * k2)
    k4 = F(x + dt * k3)
    rk4 = adpkit.discretize(ct, dt, "rk4")
    np.testing.assert_allclose(rk4.step(x, u), x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4),
                               rtol=1e-14, atol=1e-14)


def _ode_flow(s, x0, u, t_final):
    sol = solve_ivp(lambda t, z: s.xdot(z, u), (0, t_final), x0, method="DOP853",
                    rtol=1e-13, atol=1e-14)
    return sol.y[:, -1]


def test_discretize_rk4_nonlinear_against_solve_ivp():
    s = VanDerPol()
    x0, u, T = np.array([1.0, -0.5]), np.array([0.2]), 1.0
    ref = _ode_flow(s, x0, u, T)
    errs = []
    for n_steps in (20, 40):
        d = adpkit.discretize(s, T / n_steps, "rk4")
        assert isinstance(d, DiscretizedSystem) and not d.control_affine
        x = x0
        for _ in range(n_steps):
            x = d.step(x, u)
        errs.append(np.max(np.abs(x - ref)))
    # fourth order: halving dt divides the global error by ~16
    assert 12 < errs[0] / errs[1] < 20
    assert errs[1] < 1e-6


def test_discretize_zoh_nonlinear_is_the_flow():
    s = VanDerPol()
    d = adpkit.discretize(s, 0.3, "zoh")
    x0, u = np.array([[1.0, -0.5], [-0.2, 0.9]]), np.array([[0.2], [-1.0]])
    got = d.step(x0, u)
    for b in range(2):
        np.testing.assert_allclose(got[b], _ode_flow(s, x0[b], u[b], 0.3), rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", ["euler", "rk4", "zoh"])
def test_discretized_jacobians_match_finite_differences(method):
    d = adpkit.discretize(VanDerPol(), 0.1, method)
    x, u = np.array([0.9, -0.3]), np.array([0.4])
    A, B = d.dynamics_jacobian(x, u)
    Ad, Bd = fd_dynamics(d.step, x, u)
    # the zoh map is an adaptive solve at rtol 1e-10: its differences carry ~1e-10 / 1e-6 noise
    tol = 1e-8 if method != "zoh" else 1e-5
    np.testing.assert_allclose(A, Ad, rtol=0, atol=tol)
    np.testing.assert_allclose(B, Bd, rtol=0, atol=tol)
    lin = adpkit.linearize(d, x, u)
    np.testing.assert_allclose(lin.A, A, rtol=0, atol=0)


def test_discretized_f_and_g_are_the_affine_model_at_zero_input():
    s = VanDerPol()
    x, u = np.array([0.5, 0.5]), np.array([0.7])
    euler = adpkit.discretize(s, 0.1, "euler")
    assert euler.control_affine
    np.testing.assert_allclose(euler.step(x, u), euler.f(x) + euler.g(x) @ u, rtol=1e-14)
    rk4 = adpkit.discretize(s, 0.1, "rk4")
    np.testing.assert_allclose(rk4.f(x), rk4.step(x, [0.0]), rtol=0, atol=0)
    np.testing.assert_allclose(rk4.g(x), rk4.dynamics_jacobian(x, [0.0])[1], rtol=0, atol=0)
    # rk4 of a state-dependent g is not affine in u: the affine model misses O(dt^2 u^2) terms
    gap = np.max(np.abs(rk4.step(x, u) - rk4.f(x) - rk4.g(x) @ u))
    assert gap > 1e-6
    # the analytic (chain-rule) Jacobian passes the independent check
    out = check_system(rk4, rng=3)
    assert out.f_jacobian_method == "analytic" and out.f_reference_method == "complex-step"


def test_discretized_system_simulates():
    d = adpkit.discretize(VanDerPol(), 0.05, "rk4")
    tr = adpkit.simulate(d, lambda x, k: -x[..., 1:2], np.array([[1.0, 0.0], [0.0, 1.0]]), 40)
    assert tr.states.shape == (41, 2, 2)
    np.testing.assert_allclose(tr.states[1], d.step(tr.states[0], tr.inputs[0]), rtol=0, atol=0)


def test_discretize_bad_input():
    ct = adpkit.ContinuousLinearSystem(A_LIN, B_LIN)
    with pytest.raises(InvalidParameterError, match="dt"):
        adpkit.discretize(ct, 0.0)
    with pytest.raises(InvalidParameterError, match="dt"):
        adpkit.discretize(VanDerPol(), float("nan"))
    with pytest.raises(UnknownOptionError, match="method"):
        adpkit.discretize(ct, 0.1, "tustin")
    with pytest.raises(InvalidParameterError, match="ContinuousTimeSystem"):
        adpkit.discretize(Pendulum(), 0.1)
    with pytest.raises(InvalidParameterError, match="rtol"):
        adpkit.discretize(VanDerPol(), 0.1, rtol=-1.0)
