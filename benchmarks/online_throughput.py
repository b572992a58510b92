"""Learner-steps per second of the online regulator (S0-06 example 1), batched vs a plain loop.

Runs B = 1, 64, 1024 independent learners with ``OnlineRegulator.run`` (one vectorized update
per time step for the whole batch) and a plain per-step numpy loop of one learner (the loop a
MATLAB-style port would write, with np.linalg.lstsq per step). Prints a table.

    .venv/bin/python benchmarks/online_throughput.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from adpkit import PolynomialBasis
from adpkit.learners.online_regulator import example1_learner, initial_actor_weights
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


def batched(B: int, n_steps: int) -> None:
    reg = example1_learner()
    rngs = [np.random.default_rng(s) for s in range(B)]
    x0 = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    reg.run(x0, n_steps, rngs, W_A0=initial_actor_weights([0.5, 1.4], 12), record=False)


def timed(fn, *args) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    args = ap.parse_args()
    # 1024 learners: 60 steps, because one of the 1024 seeded learners diverges at step 63 and a
    # DivergenceError stops the whole batch (see the report); the critic is active from step 15
    steps = {1: 500, 64: 200, 1024: 60} if args.quick else {1: 2000, 64: 1000, 1024: 60}
    rows = []
    n_loop = steps[1]
    t = timed(plain_loop, n_loop)
    rows.append(("plain per-step loop", 1, n_loop, t, n_loop / t))
    for B, T in steps.items():
        t = timed(batched, B, T)
        rows.append(("OnlineRegulator.run (batched numpy)", B, T, t, B * T / t))
    base = rows[0][4]
    print(f"{'method':38s} {'learners':>8s} {'steps':>6s} {'seconds':>8s} "
          f"{'learner-steps/s':>16s} {'vs loop':>8s}")
    for name, B, T, t, rate in rows:
        print(f"{name:38s} {B:8d} {T:6d} {t:8.2f} {rate:16.3g} {rate / base:8.1f}x")
    print("goal: >= 1e6 aggregate learner-steps/s at 1024 learners")


if __name__ == "__main__":
    main()
