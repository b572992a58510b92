"""Benchmark of the finite-horizon NN least-squares HJB solver (adpkit.solvers.finite_horizon).

(1) solve time of the chained system (21 weights, tf = 3) for 9^3, 15^3, 21^3 meshes, with the
    precomputed-tensor and the per-point right-hand side (set-up and ODE solve separately);
(2) closed-loop cost of the NN feedback vs the CasADi/IPOPT NLP optimum from 20 initial states
    (paper basis eq. 21, eq. 21 + x1 x2 x3, and the linearized LQ feedback for scale; NLP and
    simulation accuracy), and the time of one feedback evaluation (generic ``policy`` and
    ``fast_feedback``, one state and amortized over a batch of 1000) vs one IPOPT solve;
(3) solve time against the state dimension n = 2..6 (degree 2 + 4 monomials, random mesh of 4L
    points) next to a simple explicit finite-difference grid HJB solve (central differences).

Goals (issue 5): chained <= 50 ms after set-up; cost within 0.5% of the NLP; feedback >= 1000x
faster than an NLP solve.  Run: .venv/bin/python benchmarks/finite_horizon.py [--quick]
"""

from __future__ import annotations

import argparse
import time
import timeit
from collections.abc import Callable

import numpy as np

from adpkit.bases import PolynomialBasis
from adpkit.costs import QuadraticCost
from adpkit.mesh import grid_mesh, random_mesh
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.reproductions.cheng2007_chained import make_basis, nlp_reference
from adpkit.reproductions.paper_factories import chained_basis
from adpkit.simulate import simulate_ct
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.chained import ChainedSystem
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
                if best is None or r.stats["solve_seconds"] < best.stats["solve_seconds"]:
                    best = r
            assert best is not None
            per_eval = 1e6 * best.stats["solve_seconds"] / best.stats["n_rhs_evaluations"]
            st = best.stats
            print(f"{per}^3 {rhs:>7} {1e3 * st['setup_seconds']:9.1f} "
                  f"{1e3 * st['solve_seconds']:9.1f} {st['n_rhs_evaluations']:9d} {per_eval:8.1f}")


def _best_us(fn: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean time of ``fn()`` in microseconds (timeit-style)."""
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def section2(quick: bool) -> None:
    print("\n(2) chained system: NN feedback vs NLP optimum (tf = 3, Q = R = I, 9^3 grid on "
          "[-0.5, 0.5]^3, 20 states uniform in [-0.5, 0.5]^3)")
    system, cost = ChainedSystem(), QuadraticCost(np.eye(3), np.eye(2))
    X0 = np.random.default_rng(1).uniform(-0.5, 0.5, size=(20, 3))
    mesh = grid_mesh(-0.5, 0.5, 9, 3)
    res = {b: solve_finite_horizon(system, cost, make_basis(b), mesh, 3.0)
           for b in ("paper", "paper_x1x2x3")}
    refs = {}
    for N in (40,) if quick else (40, 160):
        ref, reason = nlp_reference(system, cost, X0, 3.0, None, N)
        if ref is None:
            print(reason)
            break
        refs[N] = ref
    if refs:
        J_nlp, _ = refs[40]
        if 160 in refs:
            d = 100 * np.max(np.abs(refs[160][0] - J_nlp) / refs[160][0])
            print(f"NLP discretisation: 40 vs 160 Radau intervals differ by at most {d:.1e} %")
        print(f"{'feedback':>34} {'median %':>9} {'mean %':>8} {'max %':>8} {'min %':>8}")
        lq = riccati_de(np.zeros((3, 3)), system.g(np.zeros(3)), cost.Q, cost.R, 3.0)
        tr = simulate_ct(system, lambda x, t: -x @ lq.gain(t).T, X0, 3.0, cost)
        rows = [(f"NN, eq. (21), {res['paper'].basis.n_features} terms (paper)",
                 res["paper"].closed_loop_cost(X0, fast=True)[0]),
                (f"NN, eq. (21) + x1x2x3, {res['paper_x1x2x3'].basis.n_features} terms",
                 res["paper_x1x2x3"].closed_loop_cost(X0, fast=True)[0]),
                ("LQ of the linearization (x3 free)", tr.accumulated_cost)]
        for name, J in rows:
            gap = 100 * (np.asarray(J) - J_nlp) / J_nlp
            print(f"{name:>34} {np.median(gap):9.3f} {np.mean(gap):8.3f} {np.max(gap):8.3f} "
                  f"{np.min(gap):8.3f}")
        J8 = res["paper"].closed_loop_cost(X0)[0]
        J11 = res["paper"].closed_loop_cost(X0, rtol=1e-11, atol=1e-13)[0]
        print("closed-loop simulation rtol 1e-8 vs 1e-11: costs differ by at most "
              f"{100 * np.max(np.abs(J8 - J11) / J11):.1e} %")

    r = res["paper"]
    ff = r.fast_feedback
    x = X0[0]
    Xb = np.random.default_rng(2).uniform(-0.5, 0.5, size=(1000, 3))
    Tb = np.random.default_rng(3).uniform(0.0, 3.0, size=1000)
    n1 = 500 if quick else 4000
    nb = 20 if quick else 200
    t_ctrl = _best_us(lambda: r.policy(x, 1.3), n1 // 4)
    t_fast = _best_us(lambda: ff(x, 1.3), n1)
    t_ctrl_b = _best_us(lambda: r.policy(Xb, 1.3), nb // 4) / 1000
    t_fast_b = _best_us(lambda: ff(Xb, 1.3), nb) / 1000
    t_fast_bt = _best_us(lambda: ff(Xb, Tb), nb) / 1000
    ref_u = np.stack([r.policy(xx, tt) for xx, tt in zip(Xb[:200], Tb[:200], strict=True)])
    err = float(np.max(np.abs(ff(Xb[:200], Tb[:200]) - ref_u)))
    timings = [("policy(x, t), generic, 1 state", t_ctrl),
               ("fast_feedback, 1 state", t_fast),
               ("policy, batch of 1000, per state", t_ctrl_b),
               ("fast_feedback, batch 1000 (one t), per state", t_fast_b),
               ("fast_feedback, batch 1000 (own t), per state", t_fast_bt)]
    nlp_ms = {N: 1e3 * float(np.median(v[1])) for N, v in refs.items()}
    hdr = "".join(f" {'x vs NLP' + str(N):>12}" for N in nlp_ms)
    print(f"\n{'feedback evaluation':>46} {'us':>8}{hdr}")
    for name, us in timings:
        ratios = "".join(f" {1e3 * ms / us:12.0f}" for ms in nlp_ms.values())
        print(f"{name:>46} {us:8.2f}{ratios}")
    for N, ms in nlp_ms.items():
        print(f"NLP solve (IPOPT only, median of 20, {N} intervals): {ms:.2f} ms")
    print(f"fast_feedback vs policy(): max |du| = {err:.1e} on 200 (x, t) pairs "
          f"(dense-output fit error {ff.interpolation_error:.1e})")
    print("goal >= 1000x: " + ", ".join(
        f"{name}: {'met' if all(1e3 * ms / us >= 1000 for ms in nlp_ms.values()) else 'not met'}"
        for name, us in timings[1:2] + timings[3:]))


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
        print(f"{n:2d} {L:4d} {4 * L:5d} {1e3 * r.stats['setup_seconds']:11.1f} "
              f"{1e3 * r.stats['solve_seconds']:11.1f} {fd}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller grids")
    args = ap.parse_args()
    section1(args.quick)
    section2(args.quick)
    section3(args.quick)


if __name__ == "__main__":
    main()
