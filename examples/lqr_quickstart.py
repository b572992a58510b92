import numpy as np
import adpkit
from adpkit.solvers.lqr import policy_iteration

system = adpkit.DiscreteLinearSystem(A=[[0.0, -0.8], [0.8, 1.8]], B=[[0.0], [-1.0]])
cost = adpkit.QuadraticCost(Q=np.eye(2), R=1.0)
result = policy_iteration(system, cost, K0=[[-0.5, -1.4]], method="data",
                          rng=np.random.default_rng(0))
exact = adpkit.oracles.dare(system.A, system.B, cost.Q, cost.R)
print("learned P:\n", result.P, "\nDARE P:\n", exact.P, "\niterations:", result.n_iter)
