"""Finite-horizon H-infinity (HJI) control of the RTAC benchmark by NN least squares (S1-06, S1-08).

xdot = f(x) + g(x) u + k(x) d (Bupp-Bernstein-Coppola, eps = 0.2), z^T z = x1^2 + 0.1 x2^2 +
0.1 x3^2 + 0.1 x4^2 + ||u||^2_q (||u||_q the tanh cost W(u) of S1-09 when |u| <= 2), gamma = 10.
The HJI weight ODE uses ghat ghat^T = 1/4 g R^{-1} g^T - 1/(4 gamma^2) k k^T (unconstrained) or the
saturated Hamiltonian (|u| <= 2); feedback u(x, t) and worst disturbance d(x, t). Closed loop with
the disturbance d(t): states, control and the attenuation ratio
int_0^t z^T z / int_0^t d^T d against t, which must stay below gamma^2 (Figs. 9-12, 21-24).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.mesh import grid_mesh
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.simulate import simulate_ct
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.rtac import RTAC


@dataclass(frozen=True)
class Config:
    """eps = 0.2, gamma = 10, |u| <= 2 and the z weights are DECODED (S1-08). UNKNOWN, with
    defaults not in the source: tf = 100 (time axis); x0 = 0 (so the ratio is the L2 gain
    of the run); d(t) = d_amplitude sin(t) exp(-t) with amplitude 5 (literature, unverified);
    basis: all monomials of degrees 2 and 4 (45 terms, literature, unverified); mesh:
    mesh_per_axis^4 grid on [-mesh_half_width, mesh_half_width]^4 (0.5: on [-1, 1]^4 the ODE
    escapes in backward time near t = 91). solver: the weight-ODE options."""

    eps: float = 0.2
    gamma: float = 10.0
    u_bound: float = 2.0
    t_final: float = 100.0
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    d_amplitude: float = 5.0
    mesh_half_width: float = 0.5
    mesh_per_axis: int = 7
    n_samples: int = 2001
    solver: FiniteHorizonOptions = FiniteHorizonOptions()


def _closed_loop(res, system, cost, config, d_of):  # type: ignore[no-untyped-def]
    traj = simulate_ct(system, res.policy, np.array(config.x0, float), config.t_final, cost,
                       n_samples=config.n_samples, disturbance=d_of)
    zz = cost.stage(traj.states, traj.inputs)
    dd = np.array([float(np.sum(np.asarray(d_of(t)) ** 2)) for t in traj.t])
    Z, D = cumulative_trapezoid(zz, traj.t, initial=0.0), cumulative_trapezoid(dd, traj.t,
                                                                               initial=0.0)
    ratio = np.where(D > 1e-12, Z / np.maximum(D, 1e-300), 0.0)
    return traj, ratio


def run(config: Config, rng: np.random.Generator) -> Result:
    system = RTAC(eps=config.eps)
    Q = np.diag([1.0, 0.1, 0.1, 0.1])
    basis = PolynomialBasis(4, (2, 4))
    mesh = grid_mesh(-config.mesh_half_width, config.mesh_half_width, config.mesh_per_axis, 4)

    def d_of(t: float) -> np.ndarray:
        return np.array([config.d_amplitude * np.sin(t) * np.exp(-t)])

    A, B, E = system.linearization()
    game = riccati_de(A, B, Q, np.eye(1), config.t_final, E=E, gamma=config.gamma)
    w_game = QuadraticBasis(4).weights_from_P(game(0.0))  # same order as degree 2 of `basis`
    metrics: dict[str, float] = {}
    arrays: dict[str, np.ndarray] = {}
    for tag, cost in (("unc", QuadraticCost(Q, np.eye(1))),
                      ("con", TanhSaturatedCost(Q, np.eye(1), [config.u_bound]))):
        res = solve_finite_horizon(system, cost, basis, mesh, config.t_final, gamma=config.gamma,
                                   options=config.solver)
        traj, ratio = _closed_loop(res, system, cost, config, d_of)
        late = traj.t >= 1.0
        metrics.update({
            f"{tag}_attenuation_max": float(np.max(ratio[late])),
            f"{tag}_attenuation_final": float(ratio[-1]),
            f"{tag}_max_abs_u": float(np.max(np.abs(traj.inputs))),
            f"{tag}_max_abs_state": float(np.max(np.abs(traj.states))),
            f"{tag}_hjb_residual_relative": res.stats["hjb_residual_relative"],
            f"{tag}_quadratic_weights_rel_diff_game_riccati": float(
                np.linalg.norm(res.weights[0, :10] - w_game) / np.linalg.norm(w_game)),
            f"{tag}_solve_seconds": res.stats["solve_seconds"],
        })
        x_probe = np.array([0.2, 0.0, -0.2, 0.1])
        arrays.update({f"{tag}_t": res.t, f"{tag}_weights": res.weights,
                       f"{tag}_traj_t": traj.t, f"{tag}_states": traj.states,
                       f"{tag}_inputs": traj.inputs, f"{tag}_ratio": ratio,
                       f"{tag}_worst_d_probe": np.stack(
                           [res.disturbance(x_probe, float(t)) for t in res.t])})
    metrics["u_bound_margin"] = config.u_bound - metrics["con_max_abs_u"]
    notes = [
        f"x0 = {config.x0}, d(t) = {config.d_amplitude} sin(t) exp(-t), the 45-term basis, the "
        f"{config.mesh_per_axis}^4 mesh on [-{config.mesh_half_width}, "
        f"{config.mesh_half_width}]^4 and tf = {config.t_final} are UNKNOWN in the spec "
        "(defaults not in the source); the slide's attenuation values (about 16 "
        "unconstrained, 10 constrained) come from an unknown x0 and d(t) and are not checked",
        "quadratic_weights_rel_diff_game_riccati compares the degree-2 weights at t0 with the "
        "game Riccati DE of the linearization (same gamma): a consistency figure, no check",
    ]
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import lines_with_references

    a = result.arrays
    figs = {}
    for tag, nums, title in (("unc", (9, 10, 11, 12), "unconstrained"),
                             ("con", (21, 22, 23, 24), "|u| <= 2")):
        t = a[f"{tag}_traj_t"]
        X = a[f"{tag}_states"]
        figs[f"fig{nums[0]}_{tag}_positions"] = lines_with_references(
            t, X[:, [0, 2]], ["r", "theta"], title=f"Fig. {nums[0]}: r, theta ({title})",
            xlabel="t")
        figs[f"fig{nums[1]}_{tag}_velocities"] = lines_with_references(
            t, X[:, [1, 3]], ["r'", "theta'"], title=f"Fig. {nums[1]}: velocities ({title})",
            xlabel="t")
        figs[f"fig{nums[2]}_{tag}_control"] = lines_with_references(
            t, a[f"{tag}_inputs"], ["u"], title=f"Fig. {nums[2]}: control ({title})", xlabel="t")
        figs[f"fig{nums[3]}_{tag}_attenuation"] = lines_with_references(
            t, a[f"{tag}_ratio"], ["int z'z / int d'd"], references=[100.0],
            title=f"Fig. {nums[3]}: attenuation (gamma^2 dashed, {title})", xlabel="t")
    return figs


def checks(config: Config) -> list[Check]:
    g2 = config.gamma**2
    return [
        Check("unc_attenuation_max", g2, 0.0, "le", source="S1-08: attenuation below gamma^2"),
        Check("con_attenuation_max", g2, 0.0, "le", source="S1-08: attenuation below gamma^2"),
        Check("u_bound_margin", 0.0, 0.0, "ge", source="S1-09c: |u| <= 2 (tier C4)"),
    ]


EXPERIMENT = register(Experiment(
    name="cheng2007_rtac_hinf",
    description="S1-08 RTAC finite-horizon H-infinity (HJI) NN controller, with |u| <= 2",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"mesh_per_axis": 5, "t_final": 30.0, "n_samples": 601},
))
