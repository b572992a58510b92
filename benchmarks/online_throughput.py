"""Learner-steps per second of the online regulator (S0-06 example 1), batched vs a plain loop.

Runs B = 1, 64, 1024 independent learners with ``OnlineRegulator.run`` (one vectorized update
per time step for the whole batch; ``on_divergence="freeze"``, so the one seeded learner of the
1024 that diverges no longer stops the batch), the optional numba backend (each learner's run in
one compiled loop, learners in parallel threads; compile time reported separately), and a plain
per-step numpy loop of one learner (the loop a MATLAB-style port would write, with
np.linalg.lstsq per step). Each batched path runs with the default critic solve
``solver="lstsq"`` (SVD pseudo-inverse of (26)) and the optional ``solver="ridge"`` (Tikhonov
normal equations, one SPD solve per learner-step; numba: a hand-written Cholesky). Also times
the floor of the exact path: one 15 x 15 SVD per learner-step. Then the accuracy of the ridge
path on example 1 (3000 steps, numpy backend): per solver / ridge weight, over a few seeds, the
Tier B1/B2 pass count, the worst critic error vs the DARE, the largest higher-order critic
weight and the worst actor error. Prints both tables.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/online_throughput.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from adpkit import PolynomialBasis
from adpkit.learners.online_regulator import (
    OnlineRegulatorOptions,
    OnlineRegulatorResult,
    initial_actor_weights,
)
from adpkit.oracles import dare
from adpkit.reproductions.paper_factories import example1_learner
from adpkit.systems.jagannathan import online_example1

SYS = online_example1()


def plain_loop(n_steps: int, seed: int = 0) -> None:
    """One learner, (23)-(31) written as a per-step loop."""
    rng = np.random.default_rng(seed)
    phi, sig = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    sys = online_example1()
    A, Bm = sys.A, sys.B[:, 0]
    x, Wc, WA = rng.uniform(-1, 1, 2), np.zeros(15), initial_actor_weights([0.5, 1.4], 12)[:, 0]
    X, Y, E, filled = np.zeros((15, 15)), np.zeros(15), np.zeros(15), 0
    for k in range(n_steps):
        s = sig(x)
        u = s @ WA
        xn = A @ x + Bm * u
        X = np.column_stack([phi(xn) - phi(x), X[:, :-1]])
        Y = np.r_[x @ x + u * u, Y[:-1]]
        filled = min(filled + 1, 15)
        if filled == 15:
            Wc = np.linalg.lstsq(X.T, 1e-6 * E - Y, rcond=1e-7)[0]
            ea = u + 0.5 * Bm @ (phi.jacobian(xn).T @ Wc)
            WA = WA - 0.1 * s * ea / (s @ s + 1)
        E = Y + Wc @ X
        x = rng.uniform(-1, 1, 2) if (k + 1) % 10 == 0 else xn


def batched(B: int, n_steps: int, backend: str = "numpy", solver: str = "lstsq",
            ridge: float = 1e-14, seeds: range | None = None) -> OnlineRegulatorResult:
    # the S0-06 window j = L = 15; X_k reaches cond 1e15 by design there (the rcond cut-off
    # handles it), so the conditioning warning is off as in the reproduction
    reg = example1_learner(OnlineRegulatorOptions(
        on_divergence="freeze", backend=backend, solver=solver, ridge=ridge,  # type: ignore[arg-type]
        j=15, cond_warn=float("inf")))
    rngs = [np.random.default_rng(s) for s in (range(B) if seeds is None else seeds)]
    x0 = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    return reg.run(x0, n_steps, rngs, W_A0=initial_actor_weights([0.5, 1.4], 12), record=False)


def accuracy(solver: str, ridge: float, seeds: range) -> tuple[int, int, float, float, float]:
    """(B1/B2 passes, diverged, max critic error, max |higher-order W_c|, max actor error)."""
    sol = dare(SYS.A, SYS.B, np.eye(2), np.eye(1))
    wc = np.r_[sol.P[0, 0], 2 * sol.P[0, 1], sol.P[1, 1]]
    res = batched(len(seeds), 3000, "numpy", solver, ridge, seeds)
    ok = ~np.asarray(res.diverged, bool)
    c = np.abs(res.W_c[:, :3] - wc).max(axis=1)
    h = np.abs(res.W_c[:, 3:]).max(axis=1)
    a = np.abs(res.W_A[:, :2, 0] + sol.K[0]).max(axis=1)
    ah = np.abs(res.W_A[:, 2:, 0]).max(axis=1)
    passed = ok & (c <= 0.01) & (h <= 0.02) & (a <= 0.015) & (ah <= 0.06)
    return (int(passed.sum()), int((~ok).sum()), float(np.nanmax(c)), float(np.nanmax(h)),
            float(np.nanmax(a)))


def svd_floor(B: int = 1024, reps: int = 5) -> float:
    """Seconds per 15 x 15 SVD (LAPACK gesdd through numpy, batched)."""
    X = np.random.default_rng(0).normal(size=(B, 15, 15))
    np.linalg.svd(X)
    t0 = time.perf_counter()
    for _ in range(reps):
        np.linalg.svd(X)
    return (time.perf_counter() - t0) / (reps * B)


def timed(fn, *args) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    args = ap.parse_args()
    lams: tuple[float, ...]
    if args.quick:
        loop_T, np_steps, nb_steps = 300, {1: 300, 64: 200, 1024: 30}, {1: 1000, 64: 500, 1024: 100}
        seeds, lams = range(3), (1e-15, 1e-14, 1e-12)
    else:
        loop_T, np_steps = 2000, {1: 2000, 64: 1000, 1024: 100}
        nb_steps = {1: 3000, 64: 3000, 1024: 1000}
        seeds, lams = range(10), (1e-16, 1e-15, 1e-14, 1e-13, 1e-12, 1e-10)
    rows = []
    t = timed(plain_loop, loop_T)
    rows.append(("plain per-step loop (lstsq)", 1, loop_T, t, loop_T / t))
    for solver in ("lstsq", "ridge"):
        for B, T in np_steps.items():
            T = T if solver == "lstsq" else 5 * T  # ridge is faster: longer runs, same time
            t = timed(batched, B, T, "numpy", solver)
            rows.append((f"OnlineRegulator.run, numpy, {solver}", B, T, t, B * T / t))
    try:
        import numba

        compile_s = timed(batched, 2, 20, "numba")  # first call compiles the kernel
        for solver in ("lstsq", "ridge"):
            for B, T in nb_steps.items():
                T = T if solver == "lstsq" else 5 * T
                # ridge runs take seconds and vary by ~20% on a shared machine: best of 3
                reps = 1 if solver == "lstsq" else 3
                t = min(timed(batched, B, T, "numba", solver) for _ in range(reps))
                rows.append((f"OnlineRegulator.run, numba ({numba.get_num_threads()} thr), "
                             f"{solver}" + (" (best of 3)" if reps > 1 else ""), B, T, t,
                             B * T / t))
    except ImportError:
        compile_s = float("nan")
        print("numba not installed (pip install 'adpkit[fast]'): numba rows skipped")
    floor = svd_floor()
    base = rows[0][4]
    print(f"{'method':60s} {'learners':>8s} {'steps':>6s} {'seconds':>8s} "
          f"{'learner-steps/s':>16s} {'vs loop':>8s}")
    for name, B, T, t, rate in rows:
        print(f"{name:60s} {B:8d} {T:6d} {t:8.2f} {rate:16.3g} {rate / base:8.1f}x")
    print(f"numba compile (first call, excluded above): {compile_s:.1f} s")
    print(f"numpy batched SVD, per 15x15 matrix (critic (26)): {floor * 1e6:.1f} us "
          f"(-> {1 / floor:.3g} SVDs/s per core); solver lstsq does one per learner-step")
    X = np.random.default_rng(0).normal(size=(1024, 15, 15))
    G = np.swapaxes(X, -1, -2) @ X + np.eye(15)
    t0 = time.perf_counter()
    for _ in range(5):
        np.linalg.solve(G, X[..., :1])
    print(f"numpy batched 15x15 SPD solve (solver ridge): "
          f"{(time.perf_counter() - t0) / 5120 * 1e6:.1f} us per matrix")
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'default')}, "
          f"{os.cpu_count()} CPUs")
    print("goal: >= 1e6 aggregate learner-steps/s at 1024 learners")
    print()
    print(f"accuracy on example 1, 3000 steps, numpy backend, seeds {seeds.start}-"
          f"{seeds.stop - 1} (B1: |W_c[:3] - DARE| <= 0.01, |W_c[3:]| <= 0.02; "
          "B2: |W_A[:2] - DARE| <= 0.015, |W_A[2:]| <= 0.06)")
    print(f"{'critic solve':28s} {'B1/B2 pass':>10s} {'diverged':>8s} {'max crit err':>12s} "
          f"{'max |W_c[3:]|':>13s} {'max actor err':>13s}")
    for solver, lam in [("lstsq", 0.0)] + [("ridge", v) for v in lams]:
        p, d, c, h, a = accuracy(solver, lam or 1e-14, seeds)
        name = "lstsq (pinv, rcond 1e-7)" if solver == "lstsq" else f"ridge {lam:.0e}"
        print(f"{name:28s} {p:5d}/{len(seeds):<4d} {d:8d} {c:12.2g} {h:13.2g} {a:13.2g}")


if __name__ == "__main__":
    main()
