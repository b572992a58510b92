"""Effect of insufficient iterations using HDP (S0-05c, slides 31-33), on a SUBSTITUTE system.

The slides' dynamics cannot be decoded (S0-05c), so this experiment reproduces the phenomenon,
not the slide: value iteration (HDP with known dynamics, V_0 = 0) stopped after 10 iterations
gives a policy that does not stabilize the plant and the regulation errors blow up; with up to
1000 iterations it converges to the DARE policy and the errors go to zero.

SUBSTITUTE system (not in the source): the Euler sampling (T_s = 0.1 s) of the unstable
xdot = [[0, 1], [20, 1.5]] x + [0, 0.1]^T u (the coefficient 1.5 is kept from the garble; the
rest is chosen so that the open loop grows about 1.5x per step, as the slide's +-3000 within
1.5 s suggests). Decoded settings kept: x0 = [0.5, -4.5], Q = I, R = 1, T_s = 0.1.
With a quadratic critic and a linear actor the iterates are exact (the Riccati difference
equation), so the truncated and converged policies are known exactly.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import ConvergenceWarning
from adpkit.oracles.riccati import dare, spectral_radius
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.dierks2009_offline_hdp_linear import mesh
from adpkit.simulate import simulate
from adpkit.solvers.hdp import HDPOptions, hdp
from adpkit.systems.linear import DiscreteLinearSystem


@dataclass(frozen=True)
class Config:
    """Decoded: x0, Q = I, R = 1, T_s = 0.1, 10 vs 1000 iterations. SUBSTITUTE (not in the
    source): the plant (a21, a22, b), the mesh over [-5, 5]^2 and the minimization box
    (``hdp.u_bounds``). ``hdp`` is shared by both runs; each sets its own ``max_iter``."""

    Ts: float = 0.1
    a21: float = 20.0
    a22: float = 1.5
    b: float = 0.1
    x0: tuple[float, float] = (0.5, -4.5)
    few_iterations: int = 10
    many_iterations: int = 1000
    t_final: float = 10.0
    mesh_per_axis: int = 11
    region_half_width: float = 5.0
    hdp: HDPOptions = HDPOptions(u_bounds=(-1e4, 1e4))


def run(config: Config, rng: np.random.Generator) -> Result:
    c = config
    A = np.eye(2) + c.Ts * np.array([[0.0, 1.0], [c.a21, c.a22]])
    B = c.Ts * np.array([[0.0], [c.b]])
    system = DiscreteLinearSystem(A, B)
    cost = QuadraticCost(np.eye(2), 1.0)
    Xm = mesh(c.region_half_width, c.mesh_per_axis)
    critic, actor = QuadraticBasis(2), PolynomialBasis(2, (1,))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # expected: truncated on purpose
        few = hdp(system, cost, critic, actor, Xm, options=c.hdp, max_iter=c.few_iterations)
    many = hdp(system, cost, critic, actor, Xm, options=c.hdp, max_iter=c.many_iterations)
    n = int(round(c.t_final / c.Ts))
    x0 = np.asarray(c.x0, float)
    tr_few = simulate(system, few.policy, x0, n, divergence_bound=1e300, dt=c.Ts)
    tr_many = simulate(system, many.policy, x0, n, divergence_bound=1e300, dt=c.Ts)
    k15 = int(round(1.5 / c.Ts))
    sol = dare(A, B, cost.Q, cost.R)
    metrics = {
        "few_spectral_radius": spectral_radius(A + B @ few.W_A.T),
        "many_spectral_radius": spectral_radius(A + B @ many.W_A.T),
        "few_max_error_1p5s": float(np.max(np.abs(tr_few.states[: k15 + 1]))),
        "few_max_error": float(np.max(np.abs(tr_few.states))),
        "many_max_error": float(np.max(np.abs(tr_many.states))),
        "many_final_error": float(np.max(np.abs(tr_many.states[-1]))),
        "many_K_error": float(np.max(np.abs(many.W_A[:, 0] + sol.K[0]))),
        "many_converged": float(many.converged),
        "many_iterations_used": float(many.n_iter),
        "few_converged": float(few.converged),
    }
    notes = [
        "SUBSTITUTE system: the slides' f and g are not decodable (S0-05c); the plant is the "
        f"Euler sampling (T_s = {c.Ts}) of xdot = [[0, 1], [{c.a21}, {c.a22}]] x + [0, {c.b}]^T u,"
        " chosen for this library. Only x0, Q, R, T_s and the iteration counts are decoded.",
        f"{c.few_iterations} iterations: {few.message}; closed-loop spectral radius "
        f"{metrics['few_spectral_radius']:.3f}, max |e| by 1.5 s = "
        f"{metrics['few_max_error_1p5s']:.4g} (slide: about 3000 for its own plant).",
        f"up to {c.many_iterations} iterations: {many.message}; max |e| = "
        f"{metrics['many_max_error']:.3g} (slide: within 15), |e(10 s)| = "
        f"{metrics['many_final_error']:.2g}.",
    ]
    arrays = {"t": tr_few.t, "e_few": tr_few.states, "e_many": tr_many.states}
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    k15 = int(np.searchsorted(a["t"], 1.5)) + 1
    for j in range(2):
        axs[0].plot(a["t"][:k15], a["e_few"][:k15, j], label=f"e{j + 1}")
        axs[1].plot(a["t"], a["e_many"][:, j], label=f"e{j + 1}")
    axs[0].set_title("10 iterations (diverges)")
    axs[1].set_title("1000 iterations (converges)")
    for ax in axs:
        ax.set_xlabel("t (s)")
        ax.set_ylabel("regulation error")
        ax.legend()
        ax.grid(alpha=0.3)
    fig.suptitle("Effect of insufficient HDP iterations (substitute system, S0-05c)")
    return {"regulation_errors": fig}


def checks(config: Config) -> list[Check]:
    return [
        Check("few_spectral_radius", 1.0, 0.0, "ge", source="B6: few iterations do not stabilize"),
        Check("few_max_error_1p5s", 100.0, 0.0, "ge",
              source="B6: errors blow up within 1.5 s (slide ~3000; substitute plant)"),
        Check("many_max_error", 15.0, 0.0, "le", source="B6: with 1000 iterations within +-15"),
        Check("many_final_error", 0.0, 1e-3, "abs", source="B6: errors reach zero by 10 s"),
        Check("many_K_error", 0.0, 1e-8, "abs",
              source="converged VI equals the DARE gain (C1-type)"),
    ]


EXPERIMENT = register(Experiment(
    name="hdp_insufficient_iterations",
    description="HDP with 10 vs 1000 iterations: divergence vs regulation (S0-05c, substitute)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={},
))
