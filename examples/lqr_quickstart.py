import numpy as np
import adpkit

system = adpkit.DiscreteLinearSystem(A=[[0.0, -0.8], [0.8, 1.8]], B=[[0.0], [-1.0]])
cost = adpkit.QuadraticCost(Q=np.eye(2), R=1.0)
result = adpkit.policy_iteration(system, cost, K0=[[-0.5, -1.4]], method="data", rng=0)
exact = adpkit.oracles.dare(system.A, system.B, cost.Q, cost.R)
print(result.status, "-", result.message)
print("learned P:\n", result.P, "\nDARE P:\n", exact.P)
