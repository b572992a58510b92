"""Learner-steps per second of the online regulator (S0-06 example 1), batched vs a plain loop.

Runs B = 1, 64, 1024 independent learners with ``OnlineRegulator.run`` (one vectorized update
per time step for the whole batch; ``on_divergence="freeze"``, so the one seeded learner of the
1024 that diverges no longer stops the batch), the optional numba backend (each learner's run in
one compiled loop, learners in parallel threads; compile time reported separately), and a plain
per-step numpy loop of one learner (the loop a MATLAB-style port would write, with
np.linalg.lstsq per step). Also times the floor of every exact backend: one 15 x 15 SVD (the
pseudo-inverse of (26)) per learner-step. Prints a table.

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
    example1_learner,
    initial_actor_weights,
)
from adpkit.systems.jagannathan import online_example1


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


def batched(B: int, n_steps: int, backend: str = "numpy") -> None:
    reg = example1_learner(OnlineRegulatorOptions(on_divergence="freeze", backend=backend))
    rngs = [np.random.default_rng(s) for s in range(B)]
    x0 = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    reg.run(x0, n_steps, rngs, W_A0=initial_actor_weights([0.5, 1.4], 12), record=False)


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
    if args.quick:
        loop_T, np_steps, nb_steps = 300, {1: 300, 64: 200, 1024: 30}, {1: 1000, 64: 500, 1024: 100}
    else:
        loop_T, np_steps = 2000, {1: 2000, 64: 1000, 1024: 100}
        nb_steps = {1: 3000, 64: 3000, 1024: 1000}
    rows = []
    t = timed(plain_loop, loop_T)
    rows.append(("plain per-step loop", 1, loop_T, t, loop_T / t))
    for B, T in np_steps.items():
        t = timed(batched, B, T)
        rows.append(("OnlineRegulator.run, numpy", B, T, t, B * T / t))
    try:
        import numba

        compile_s = timed(batched, 2, 20, "numba")  # first call compiles the kernel
        for B, T in nb_steps.items():
            t = timed(batched, B, T, "numba")
            rows.append((f"OnlineRegulator.run, numba ({numba.get_num_threads()} thr)", B, T, t,
                         B * T / t))
    except ImportError:
        compile_s = float("nan")
        print("numba not installed (pip install 'adpkit[fast]'): numba rows skipped")
    floor = svd_floor()
    base = rows[0][4]
    print(f"{'method':44s} {'learners':>8s} {'steps':>6s} {'seconds':>8s} "
          f"{'learner-steps/s':>16s} {'vs loop':>8s}")
    for name, B, T, t, rate in rows:
        print(f"{name:44s} {B:8d} {T:6d} {t:8.2f} {rate:16.3g} {rate / base:8.1f}x")
    print(f"numba compile (first call, excluded above): {compile_s:.1f} s")
    print(f"numpy batched SVD, per 15x15 matrix (critic (26)): {floor * 1e6:.1f} us "
          f"(-> {1 / floor:.3g} SVDs/s per core); both backends do one SVD per learner-step")
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'default')}, "
          f"{os.cpu_count()} CPUs")
    print("goal: >= 1e6 aggregate learner-steps/s at 1024 learners")


if __name__ == "__main__":
    main()
