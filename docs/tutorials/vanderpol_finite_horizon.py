"""Tutorial 2: a Van der Pol oscillator with |u| <= 1, through the finite-horizon NN solver,
against a direct NLP optimum (CasADi + IPOPT).

Run from the repository root: ``python docs/tutorials/vanderpol_finite_horizon.py``
(``tests/test_tutorials.py`` runs it and checks its numbers against independent answers).
"""

# -- 1. the plant and the bounded input -----------------------------------------------------------
import importlib.util
from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit.mesh import grid_mesh
from adpkit.systems import as_state


@dataclass(frozen=True)
class VanDerPol(adpkit.ContinuousTimeSystem):
    """x1' = x2, x2' = -x1 + mu (1 - x1^2) x2 + u (dimensionless). Equilibrium x = 0, u = 0,
    open-loop unstable for mu > 0 (a stable limit cycle surrounds it)."""

    mu: float = 1.0
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = as_state(x)  # slices and operators only: the NLP oracle traces this into CasADi
        x1, x2 = x[..., 0:1], x[..., 1:2]
        return np.concatenate([x2, -x1 + self.mu * (1 - x1**2) * x2], axis=-1)

    def g(self, x):
        x1 = as_state(x)[..., 0:1]
        return np.concatenate([0.0 * x1, 1.0 + 0.0 * x1], axis=-1)[..., None]


plant = VanDerPol()
# W(u) = 2 int_0^u a atanh(v / a) r dv with a = 1: the greedy control is u = -tanh(...), |u| < 1
cost = adpkit.TanhSaturatedCost(Q=np.eye(2), R=1.0, bounds=[1.0])
t_final = 3.0

# -- 2. the fixed-final-time HJB by NN least squares ----------------------------------------------
basis = adpkit.PolynomialBasis(2, (2, 4, 6))  # V(x, t) = w(t)^T sigma(x), 15 even monomials
mesh = grid_mesh(-0.8, 0.8, 7, 2)  # 49 mesh states on [-0.8, 0.8]^2
result = adpkit.solve_finite_horizon(plant, cost, basis, mesh, t_final)  # phi = 0
print(f"finite horizon: {result.status.name}, relative HJB residual "
      f"{result.stats['hjb_residual_relative']:.3f}, value sign check {result.stats['sign_check']}")

# -- 3. the NN feedback in closed loop ------------------------------------------------------------
x0 = np.array([[0.6, -0.4], [-0.5, 0.7]])
J_nn, trajectory = result.closed_loop_cost(x0)  # int_0^tf Q(x) + W(u) dt along u(x, t)
u_max = float(np.max(np.abs(trajectory.inputs)))
V0 = result.value(x0, 0.0)  # the critic's prediction of J_nn
for i in range(len(x0)):
    print(f"x0 = {x0[i]}: NN closed-loop cost {J_nn[i]:.6f}, critic V(x0, 0) = {V0[i]:.6f}")
print(f"largest |u| along the closed loops: {u_max:.4f} (bound 1)")
excursion = result.check_trajectory(trajectory)  # outside the mesh box V is an extrapolation
print(f"closed loops inside the mesh box [-0.8, 0.8]^2: {excursion.inside}")

# -- 4. the direct NLP optimum (CasADi, the bench extra) ------------------------------------------
if importlib.util.find_spec("casadi") is None:
    J_nlp = None
    print("NLP comparison skipped: CasADi is not installed (pip install 'adpkit[bench]')")
else:
    J_nlp = np.array([adpkit.oracles.solve_ocp_nlp(plant, cost, x, t_final, n_intervals=40).cost
                      for x in x0])
    for i in range(len(x0)):
        gap = 100 * (J_nn[i] - J_nlp[i]) / J_nlp[i]
        print(f"x0 = {x0[i]}: NLP optimum {J_nlp[i]:.6f}, NN - NLP gap {gap:+.3f} %")
