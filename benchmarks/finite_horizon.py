"""Benchmark of the finite-horizon NN least-squares HJB solver (adpkit.solvers.finite_horizon).

(1) solve time of the chained system (21 weights, tf = 3) for 9^3, 15^3, 21^3 meshes, with the
    precomputed-tensor and the per-point right-hand side (set-up and ODE solve separately);
(2) closed-loop cost of the NN feedback vs the CasADi/IPOPT NLP optimum from 20 initial states,
    and the time of one feedback evaluation vs one NLP solve;
(3) solve time against the state dimension n = 2..6 (degree 2 + 4 monomials, random mesh of 4L
    points) next to a simple explicit finite-difference grid HJB solve (central differences).

Goals (issue 5): chained <= 50 ms after set-up; cost within 0.5% of the NLP; feedback >= 1000x
faster than an NLP solve.  Run: .venv/bin/python benchmarks/finite_horizon.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from adpkit.bases import PolynomialBasis
from adpkit.costs import QuadraticCost
from adpkit.experiments.cheng2007_chained import nlp_comparison
from adpkit.mesh import grid_mesh, random_mesh
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.chained import ChainedSystem, chained_basis
from adpkit.systems.linear import ContinuousLinearSystem


def section1(quick: bool) -> None:
    print("(1) chained system, 21 weights, tf = 3, Q = R = I, grid on [-1, 1]^3")
    print(f"{'mesh':>6} {'rhs':>7} {'setup ms':>9} {'solve ms':>9} {'rhs evals':>9} {'us/eval':>8}")
    cost = QuadraticCost(np.eye(3), np.eye(2))
    for per in (9, 15, 21):
        for rhs in ("tensor", "points"):
            if quick and per == 21 and rhs == "points":
                continue
            best = None
            for _ in range(1 if quick else 3):
                r = solve_finite_horizon(ChainedSystem(), cost, chained_basis(),
                                         grid_mesh(-1, 1, per, 3), 3.0,
                                         options=FiniteHorizonOptions(rhs=rhs, n_validation=0))
                if best is None or r.solve_seconds < best.solve_seconds:
                    best = r
            assert best is not None
            per_eval = 1e6 * best.solve_seconds / best.n_rhs_evaluations
            print(f"{per}^3 {rhs:>7} {1e3 * best.setup_seconds:9.1f} "
                  f"{1e3 * best.solve_seconds:9.1f} {best.n_rhs_evaluations:9d} {per_eval:8.1f}")


def section2(quick: bool) -> None:
    print("\n(2) chained system: NN feedback vs NLP optimum (tf = 3, 9^3 grid on [-0.6, 0.6]^3)")
    cost = QuadraticCost(np.eye(3), np.eye(2))
    res = solve_finite_horizon(ChainedSystem(), cost, chained_basis(), grid_mesh(-0.6, 0.6, 9, 3),
                               3.0)
    X0 = np.random.default_rng(1).uniform(-0.5, 0.5, size=(20, 3))
    cmp, reason = nlp_comparison(res, ChainedSystem(), cost, X0, None, 40 if quick else 80)
    x = X0[0]
    n_rep = 2000
    t = time.perf_counter()
    for i in range(n_rep):
        res.control(x, 3.0 * i / n_rep)
    feedback_s = (time.perf_counter() - t) / n_rep
    print(f"feedback u(x, t) evaluation: {1e6 * feedback_s:.1f} us")
    if cmp is None:
        print(reason)
        return
    gap = cmp["gap_pct"]
    nlp_s = float(np.median(cmp["nlp_seconds"]))
    print(f"NN cost - NLP cost, % of NLP, over 20 states: median {np.median(gap):.3f}, "
          f"mean {np.mean(gap):.3f}, max {np.max(gap):.3f}, min {np.min(gap):.3f}")
    print(f"NLP solve (IPOPT, median): {1e3 * nlp_s:.1f} ms; ratio NLP / feedback = "
          f"{nlp_s / feedback_s:.0f}x")


def fd_grid_hjb(n: int, N: int, tf: float) -> tuple[float, int]:
    """Explicit finite-difference solve of -V_t = grad V^T A x + x^T x - 1/4 |grad V|^2 on
    [-1, 1]^n with N points per axis (central differences, CFL-limited Euler steps)."""
    axes = [np.linspace(-1, 1, N)] * n
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    A = _A(n)
    fx = X @ A.T
    h = 2.0 / (N - 1)
    V = np.zeros(X.shape[:-1])
    speed = float(np.max(np.abs(fx))) + 1.0
    dt = 0.2 * h / speed
    steps = int(np.ceil(tf / dt))
    dt = tf / steps
    Qx = np.sum(X * X, axis=-1)
    t0 = time.perf_counter()
    for _ in range(steps):
        grads = np.gradient(V, h)
        grads = grads if isinstance(grads, (list, tuple)) else [grads]
        G = np.stack(grads, axis=-1)
        V = V + dt * (np.sum(G * fx, axis=-1) + Qx - 0.25 * np.sum(G * G, axis=-1))
    return time.perf_counter() - t0, steps


def _A(n: int) -> np.ndarray:
    return -np.eye(n) + 0.5 * np.eye(n, k=1)


def section3(quick: bool) -> None:
    print("\n(3) solve time vs state dimension: xdot = A x + u (A = -I + 0.5 shift), Q = R = I, "
          "tf = 1")
    print(f"{'n':>2} {'L':>4} {'mesh':>5} {'NN setup ms':>11} {'NN solve ms':>11} "
          f"{'FD grid pts':>11} {'FD steps':>8} {'FD s':>8}")
    N = 11 if quick else 21
    for n in range(2, 7):
        basis = PolynomialBasis(n, (2, 4))
        L = basis.n_features
        mesh = random_mesh(-1, 1, 4 * L, np.random.default_rng(0), n)
        sys_ = ContinuousLinearSystem(_A(n), np.eye(n))
        r = solve_finite_horizon(sys_, QuadraticCost(np.eye(n), np.eye(n)), basis, mesh, 1.0,
                                 options=FiniteHorizonOptions(n_validation=0))
        pts = N**n
        if n <= (3 if quick else 4):  # n = 5 on 21^5 points already takes minutes
            fd_s, steps = fd_grid_hjb(n, N, 1.0)
            fd = f"{pts:11d} {steps:8d} {fd_s:8.2f}"
        else:
            fd = f"{pts:11d} {'-':>8} {'(skip)':>8}"
        print(f"{n:2d} {L:4d} {4 * L:5d} {1e3 * r.setup_seconds:11.1f} "
              f"{1e3 * r.solve_seconds:11.1f} {fd}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller grids")
    args = ap.parse_args()
    section1(args.quick)
    section2(args.quick)
    section3(args.quick)


if __name__ == "__main__":
    main()
