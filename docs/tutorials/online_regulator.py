"""Tutorial 3: the online regulator (no policy or value iterations) on a plant of your own, and
its learning curve.

Run from the repository root: ``python docs/tutorials/online_regulator.py [OUT_DIR]``; the
figure goes to ``OUT_DIR/online_regulator_learning_curve.png`` (default: the current folder).
``tests/test_tutorials.py`` runs it and checks its numbers against independent answers.
"""

# -- 1. the plant ---------------------------------------------------------------------------------
import sys
from pathlib import Path

import numpy as np

import adpkit

# x+ = A x + B u: a sampled, open-loop unstable plant (eigenvalues 0.881 and 1.169)
plant = adpkit.DiscreteLinearSystem(A=[[1.0, 0.1], [0.2, 1.05]], B=[[0.0], [0.1]])
cost = adpkit.QuadraticCost(Q=np.eye(2), R=0.1)
K0 = np.array([[4.0, 4.0]])  # an initial stabilizing gain (closed-loop |eig| 0.93, 0.72)

# -- 2. the learner -------------------------------------------------------------------------------
# critic J(x) = W_c^T phi(x) with phi = [x1^2, x1 x2, x2^2]; actor u = W_A^T sigma(x), sigma = x
regulator = adpkit.OnlineRegulator(plant, cost, adpkit.QuadraticBasis(2),
                                   adpkit.PolynomialBasis(2, (1,)), alpha_a=0.6)
# four learners at once, each with its own excitation (state resets every 10 steps)
run = regulator.run(np.tile([0.5, -0.5], (4, 1)), 300, rng=[0, 1, 2, 3], W_A0=-K0.T)
print(f"online regulator: {run.status.name}, {run.message}")

# -- 3. the exact answer and the learning curve ---------------------------------------------------
dare = adpkit.oracles.dare(plant.A, plant.B, cost.Q, cost.R)  # V* = x^T P x, u* = -K x
p_star = np.array([dare.P[0, 0], 2 * dare.P[0, 1], dare.P[1, 1]])  # in the critic's basis
critic_error = np.linalg.norm(run.W_c_hist - p_star, axis=-1) / np.linalg.norm(p_star)
actor_error = np.linalg.norm(run.W_A_hist[..., 0] + dare.K[0], axis=-1) / np.linalg.norm(dare.K)
print("final critic weights (4 learners):\n", np.round(run.W_c, 6))
print("DARE [P11, 2 P12, P22]:", np.round(p_star, 6))
print("final actor weights (4 learners):\n", np.round(run.W_A[..., 0], 5))
print("DARE -K:", np.round(-dare.K[0], 5))
for k in (0, 50, 100, 200, 300):
    print(f"step {k:3d}: worst relative critic error {critic_error[k].max():.1e}, "
          f"actor error {actor_error[k].max():.1e}")

# -- 4. the figure --------------------------------------------------------------------------------
from matplotlib.figure import Figure  # noqa: E402 (matplotlib: the plots extra)

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path.cwd()
fig = Figure(figsize=(7.0, 3.2), layout="constrained")
ax = fig.add_subplot()
steps = np.arange(len(critic_error))
for b in range(critic_error.shape[1]):
    ax.semilogy(steps, critic_error[:, b], color="C0", lw=1, label="critic" if b == 0 else None)
    ax.semilogy(steps, actor_error[:, b], color="C1", lw=1, label="actor" if b == 0 else None)
ax.set_xlabel("online step k")
ax.set_ylabel("relative error to the DARE")
ax.set_title("Online regulator, 4 learners: |W_c - p*| / |p*| and |W_A + K| / |K|")
ax.legend()
figure_path = out / "online_regulator_learning_curve.png"
fig.savefig(figure_path, dpi=120)
print(f"learning curve written to {figure_path.name}")
