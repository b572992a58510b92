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
from typing import Any

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import ConvergenceWarning
from adpkit.oracles.riccati import dare, spectral_radius
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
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


def plant(c: Config) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the Euler-sampled substitute plant."""
    A = np.eye(2) + c.Ts * np.array([[0.0, 1.0], [c.a21, c.a22]])
    B = c.Ts * np.array([[0.0], [c.b]])
    return A, B


@dataclass(frozen=True)
class Oracle:
    """The exact answers, computed without the HDP solver: the truncated VI policy is the
    ``few_iterations``-th gain of the Riccati difference equation from P_0 = 0, the converged
    one the DARE gain (u = -K x); their closed-loop trajectories from x0 over ``t_final``, and
    how far a gain within ``GAIN_TOL`` (max-abs) of them can move a trajectory (first order:
    |dx_k| <= sum_i ||A_cl^i|| |B| |dK| max_j |x_j|)."""

    K_rde: np.ndarray
    K_dare: np.ndarray
    traj_rde: np.ndarray
    traj_dare: np.ndarray
    few_state_tol: float
    many_state_tol: float


GAIN_TOL = 1e-8  # seed-spec C1's tolerance for a VI answer that is exact in its basis


def oracle(c: Config) -> Oracle:
    A, B = plant(c)
    Q, R = np.eye(2), np.eye(1)
    P = np.zeros((2, 2))
    K = np.zeros((1, 2))
    for _ in range(c.few_iterations):  # u_i = argmin with V_i, then V_{i+1} (value update)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + K.T @ R @ K + (A - B @ K).T @ P @ (A - B @ K)
    K_dare = dare(A, B, Q, R).K
    n = int(round(c.t_final / c.Ts))
    k15 = int(round(1.5 / c.Ts))

    def traj(Kg: np.ndarray) -> np.ndarray:
        Acl, x = A - B @ Kg, np.asarray(c.x0, float)
        out = [x]
        for _ in range(n):
            x = Acl @ x
            out.append(x)
        return np.array(out)

    def state_tol(Kg: np.ndarray, X: np.ndarray, steps: int) -> float:
        Acl = A - B @ Kg
        powers = sum(np.linalg.norm(np.linalg.matrix_power(Acl, i), 2) for i in range(steps))
        return float(powers * np.linalg.norm(B, 2) * np.sqrt(2) * GAIN_TOL
                     * np.max(np.linalg.norm(X[: steps + 1], axis=1)))

    tr_rde, tr_dare = traj(K), traj(K_dare)
    return Oracle(K, K_dare, tr_rde, tr_dare, state_tol(K, tr_rde, k15),
                  state_tol(K_dare, tr_dare, n))


def run(config: Config, rng: np.random.Generator) -> Result:
    c = config
    A, B = plant(c)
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
    ref = oracle(c)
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
        # added for issue 10: the truncated policy against the exact 10th VI iterate, and the
        # gaps of both policies to the DARE gain
        "few_K_error_rde": float(np.max(np.abs(few.W_A[:, 0] + ref.K_rde[0]))),
        "few_K_gap_dare": float(np.max(np.abs(few.W_A[:, 0] + sol.K[0]))),
        "dare_spectral_radius": float(np.max(np.abs(sol.closed_loop_eigenvalues))),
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
    arrays = {"t": tr_few.t, "e_few": tr_few.states, "e_many": tr_many.states,
              "e_few_rde": ref.traj_rde, "e_many_dare": ref.traj_dare}
    return Result(metrics=metrics, arrays=arrays, notes=notes)


_FLOOR = 1e-18  # exact zeros of the error panels are drawn here


def _with_error(top: Any, low: Any, t: np.ndarray, X: np.ndarray, R: np.ndarray,
                ref_label: str) -> None:
    """DT states (markers up to 80 samples, else steps) with their exact trajectory dashed on
    top, and |state - exact| on a log axis below (the match is at rounding level)."""
    from adpkit.plots import REFERENCE_STYLE, line_styles, plot_dt

    for j, st in enumerate(line_styles(2)):
        plot_dt(top, t, X[:, j], label=f"e{j + 1} (x{j + 1})", color=st["color"])
        top.step(t, R[:, j], where="post", **(REFERENCE_STYLE | {
            "label": ref_label if j == 0 else None}))
        err = np.abs(X[:, j] - R[:, j])
        plot_dt(low, t, np.maximum(err, _FLOOR), color=st["color"], label=f"e{j + 1}")
    low.set_yscale("log")
    low.set_ylim(_FLOOR / 3, None)
    top.grid(alpha=0.3)
    low.grid(alpha=0.3, which="both")
    low.set_title(f"error against the exact trajectory (zeros drawn at {_FLOOR:g})",
                  fontsize=8)


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    t = a["t"]
    k15 = int(np.searchsorted(t, 1.5 + 1e-9))
    fig, axs = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col",
                            gridspec_kw={"height_ratios": [2, 1]})
    _with_error(axs[0, 0], axs[1, 0], t[:k15], a["e_few"][:k15], a["e_few_rde"][:k15],
                "exact: 10th Riccati-difference gain")
    _with_error(axs[0, 1], axs[1, 1], t, a["e_many"], a["e_many_dare"],
                "exact: DARE gain")
    axs[0, 0].set_title("10 iterations (diverges), first 1.5 s")
    axs[0, 1].set_title("up to 1000 iterations (converges)")
    axs[0, 1].axhspan(-15, 15, color="0.85", zorder=0, label="slide: within +-15")
    for ax in axs[0]:
        ax.set_ylabel("regulation error e [-]")
        ax.legend(fontsize=8)
    for ax in axs[1]:
        ax.set_ylabel("|e - exact| [-]")
        ax.set_xlabel("t [s]")
    fig.suptitle("Effect of insufficient HDP iterations (substitute plant, S0-05c; "
                 "T_s = 0.1 s, DT samples)")
    fig.tight_layout()
    return {"regulation_errors": fig}


_SUB = "substitute plant (S0-05c dynamics not decodable)"


def checks(config: Config) -> list[Check]:
    ref = oracle(config)
    k15 = int(round(1.5 / config.Ts))
    few_peak = float(np.max(np.abs(ref.traj_rde[: k15 + 1])))
    exact = (f"{GAIN_TOL:g} = seed-spec C1's tolerance for VI that is exact in its basis "
             "(quadratic critic, linear actor: the iterates are the Riccati difference "
             "equation); HDP stops at relative change 1e-11")
    return [
        Check("few_spectral_radius", 1.0, 0.0, "ge", basis="theory",
              source="B6: the truncated policy does not stabilize (theory: spectral radius "
              ">= 1 means the regulation errors grow without bound)"),
        Check("few_K_error_rde", 0.0, GAIN_TOL, "le", basis="oracle",
              source=f"exact 10th gain of the Riccati difference equation from P0 = 0, "
              f"computed without the HDP solver; tolerance {exact}"),
        Check("few_max_error_1p5s", few_peak, ref.few_state_tol, "abs", basis="oracle",
              source="max |e| over 0-1.5 s of the exact 10-iteration closed loop (Riccati "
              "difference gain); tolerance: a gain within 1e-8 moves it by at most "
              "sum_i ||A_cl^i|| |B| |dK| max|x| (first order)"),
        Check("few_max_error_1p5s", 15.0, 0.0, "ge", basis="precision",
              source=f"B6 / slide 33: the truncated run leaves the +-15 envelope (printed) "
              f"that the converged run keeps, within 1.5 s (slide: ~3000; {_SUB})"),
        Check("many_spectral_radius", 1.0, 0.0, "le", basis="theory",
              source="B6: the converged policy stabilizes (spectral radius < 1)"),
        Check("many_K_error", 0.0, GAIN_TOL, "le", basis="oracle",
              source=f"DARE gain (scipy; the converged VI limit); tolerance {exact}"),
        Check("many_max_error", 15.0, 0.0, "le", basis="precision",
              source=f"B6 / slide 33: with 1000 iterations the errors stay within +-15 "
              f"(printed envelope; {_SUB})"),
        Check("many_final_error", float(np.max(np.abs(ref.traj_dare[-1]))),
              ref.many_state_tol, "abs", basis="oracle",
              source="|e(10 s)| of the exact DARE closed loop (B6: zero by 10 s); tolerance: "
              "a gain within 1e-8 of the DARE gain moves it by at most sum_i ||A_cl^i|| |B| "
              "|dK| max|x| (first order)"),
    ]


EXPERIMENT = register(Experiment(
    name="hdp_insufficient_iterations",
    description="HDP with 10 vs 1000 iterations: divergence vs regulation (S0-05c, substitute)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={},
    source="Jagannathan, CDC 2011 workshop deck (deck 000), slides 31-33 'Effect of "
    "insufficient iterations using HDP' (S0-05c; plant not decodable, substituted)",
    published=(
        Published("regulation errors with 10 iterations", "blow up to about +-3000 within "
                  "1.5 s (for the slide's own plant; this plant is a SUBSTITUTE)",
                  "slides 31-33 (S0-05c)", "few_max_error_1p5s"),
        Published("regulation errors with 1000 iterations", "within +-15",
                  "slides 31-33 (S0-05c)", "many_max_error"),
        Published("regulation errors with 1000 iterations at 10 s", "zero (by about 10 s)",
                  "slides 31-33 (S0-05c)", "many_final_error"),
        Published("initial state x0", "[0.5, -4.5]; Q = I, R = 1, T_s = 0.1 s",
                  "slides 31-33 (S0-05c, decoded)", ""),
    ),
    gaps=(
        Gap("many_K_error", "DARE gain (scipy.linalg.solve_discrete_are): max |K - K_dare|"),
        Gap("few_K_gap_dare", "DARE gain: how far the 10-iteration policy is, max |K - K_dare|"),
        Gap("few_K_error_rde", "exact 10th Riccati-difference iterate from P0 = 0"),
    ),
))
