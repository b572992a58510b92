"""Tutorial 1: a damped pendulum of your own, through HDP, against the LQR of its linearization.

Run from the repository root: ``python docs/tutorials/pendulum_hdp.py``
(``tests/test_tutorials.py`` runs it and checks its numbers against independent answers).
"""

# -- 1. the plant ---------------------------------------------------------------------------------
from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit.mesh import grid_mesh
from adpkit.systems import as_state


@dataclass(frozen=True)
class DampedPendulum(adpkit.DiscreteTimeSystem):
    """theta'' = -(g/l) sin(theta) - c theta' + u, sampled by explicit Euler with step dt.

    State x = (theta [rad], omega [rad/s]), input u: torque per unit inertia [rad/s^2].
    x+ = f(x) + g(x) u with f = (theta + dt omega, omega + dt (-(g/l) sin theta - c omega))
    and g = (0, dt). Equilibrium x = 0, u = 0 (hanging down).
    """

    dt: float = 0.1  # sampling period [s]
    g_over_l: float = 9.81  # gravity over length [1/s^2] (l = 1 m)
    damping: float = 1.0  # viscous damping c [1/s]
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = as_state(x)  # float, complex (complex-step Jacobians) or CasADi symbols
        theta, omega = x[..., 0], x[..., 1]
        return np.stack([theta + self.dt * omega,
                         omega + self.dt * (-self.g_over_l * np.sin(theta)
                                            - self.damping * omega)], axis=-1)

    def g(self, x):
        x = as_state(x)
        return np.broadcast_to(np.array([[0.0], [self.dt]]), x.shape[:-1] + (2, 1))


plant = DampedPendulum()
cost = adpkit.QuadraticCost(Q=np.eye(2), R=0.1)  # r(x, u) = x^T Q x + u^T R u
check = adpkit.check_system(plant, rng=0)  # shapes; Jacobians against an independent method
print(f"Jacobian check: {check.f_jacobian_method} vs {check.f_reference_method}, "
      f"error {check.f_jacobian_error:.1e}")

# -- 2. HDP on the known dynamics -----------------------------------------------------------------
critic = adpkit.PolynomialBasis.even(2, 4)  # V(x) = W_V^T phi(x): x1^2, x1 x2, x2^2, quartics
actor = adpkit.PolynomialBasis.odd(2, 3)  # u(x) = W_A^T sigma(x): x1, x2, cubics
mesh = grid_mesh(-0.5, 0.5, 9, 2)  # 81 training states on [-0.5, 0.5]^2
solution = adpkit.hdp(plant, cost, critic, actor, mesh, max_iter=500, tol=1e-9,
                      n_grid=0, newton_iter=8)
print(f"HDP: {solution.status.name} after {solution.n_iter} iterations, "
      f"Bellman residual {solution.stats['bellman_residual']:.1e}")

# -- 3. the LQR of the linearization --------------------------------------------------------------
linear = adpkit.linearize(plant, np.zeros(2), np.zeros(1))  # A = df/dx (0), B = g(0)
lqr = adpkit.oracles.dare(linear.A, linear.B, cost.Q, cost.R)  # V = x^T P x, u = -K x
P, K = lqr.P, lqr.K
critic_quadratic = solution.W_V[:3]  # the weights of x1^2, x1 x2, x2^2
actor_linear = solution.W_A[:2, 0]  # the weights of x1, x2
print("critic, quadratic part:", np.round(critic_quadratic, 4))
print("DARE [P11, 2 P12, P22]:", np.round([P[0, 0], 2 * P[0, 1], P[1, 1]], 4))
print("actor, linear part:    ", np.round(actor_linear, 4))
print("DARE -K:               ", np.round(-K[0], 4))

# -- 4. both controllers on the nonlinear plant ---------------------------------------------------
x0 = np.array([[0.5, 0.0], [0.0, 1.0], [-0.4, 0.6]])  # three initial states, one batch
hdp_run = adpkit.simulate(plant, solution.policy, x0, 200, cost)
lqr_run = adpkit.simulate(plant, adpkit.linear_policy(K), x0, 200, cost)
J_hdp, J_lqr = hdp_run.accumulated_cost, lqr_run.accumulated_cost
V_hdp = solution.value(x0)  # the critic's prediction of J_hdp
for i in range(len(x0)):
    print(f"x0 = {x0[i]}: cost HDP {J_hdp[i]:.6f}, LQR {J_lqr[i]:.6f} "
          f"(HDP - LQR: {J_hdp[i] - J_lqr[i]:+.2e}), critic V(x0) = {V_hdp[i]:.6f}")
