"""Learner-steps per second of the online regulator (S0-06 example 1), default path vs a plain loop.

One run measures every ratio (issue 12):

* the plain per-step numpy loop of one learner (the loop a MATLAB-style port would write, with
  ``np.linalg.lstsq`` per step): the baseline;
* ``OnlineRegulator.run`` with the default options (``solver="window"``: the sliding-window
  factor of ``adpkit/learners/_sliding_ls.py``; ``backend="auto"``: the compiled numba kernel
  for this linear plant) at B = 1, 64 and 1024 learners, and the other critic solves
  ("lstsq": one truncated SVD per learner-step, "ridge": a Cholesky from scratch per step) and
  the numpy backend for comparison. Every batched run uses ``on_divergence="freeze"`` and the
  S0-06 window j = L = 15 (``cond_warn`` off, as in the reproduction);
* the first call of the default path in this process (numba cache load, or the compile on a
  fresh machine), excluded from the rates;
* accuracy on example 1 (3000 steps, seeds 0-29; quick: 0-9): the Tier B1/B2 pass count per
  critic solve, with the worst errors against the DARE.

It prints the tables, writes them to ``benchmarks/results.md`` (section ``online_throughput``)
and ends with ``default 1024: <learner-steps/s> learner-steps/s, <ratio>x plain loop``.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/online_throughput.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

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

sys.path.insert(0, str(Path(__file__).parent))  # the shared writer beside this script
from _results import write_section  # noqa: E402

SYS = online_example1()


def plain_loop(n_steps: int, seed: int = 0) -> None:
    """One learner, (23)-(31) written as a per-step loop."""
    rng = np.random.default_rng(seed)
    phi, sig = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    sys_ = online_example1()
    A, Bm = sys_.A, sys_.B[:, 0]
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


def batched(B: int, n_steps: int, seeds: range | None = None,
            **options: object) -> OnlineRegulatorResult:
    """B learners of example 1 (seeds 0..B-1) with the given options on top of the defaults."""
    reg = example1_learner(OnlineRegulatorOptions(
        on_divergence="freeze", j=15, cond_warn=float("inf"), **options))  # type: ignore[arg-type]
    rngs = [np.random.default_rng(s) for s in (range(B) if seeds is None else seeds)]
    x0 = np.stack([r.uniform(-1, 1, 2) for r in rngs])
    return reg.run(x0, n_steps, rngs, W_A0=initial_actor_weights([0.5, 1.4], 12), record=False,
                   throw=False)


def rate(B: int, T: int, reps: int = 1, **options: object) -> tuple[float, float]:
    """(seconds, learner-steps/s) of the best of ``reps`` runs (the run's own wall time)."""
    t = min(float(batched(B, T, **options).stats["wall_time_s"]) for _ in range(reps))
    return t, B * T / t


def accuracy(seeds: range, **options: object) -> tuple[int, int, float, float, float, float]:
    """(B1/B2 passes, diverged, max critic error, max |W_c[3:]|, max actor error, refactors
    per learner-step) on example 1, 3000 steps."""
    sol = dare(SYS.A, SYS.B, np.eye(2), np.eye(1))
    wc = np.r_[sol.P[0, 0], 2 * sol.P[0, 1], sol.P[1, 1]]
    res = batched(len(seeds), 3000, seeds, **options)
    ok = ~np.asarray(res.diverged, bool)
    c = np.abs(res.W_c[:, :3] - wc).max(axis=1)
    h = np.abs(res.W_c[:, 3:]).max(axis=1)
    a = np.abs(res.W_A[:, :2, 0] + sol.K[0]).max(axis=1)
    ah = np.abs(res.W_A[:, 2:, 0]).max(axis=1)
    passed = ok & (c <= 0.01) & (h <= 0.02) & (a <= 0.015) & (ah <= 0.06)
    meta = res.final_state.factor_meta
    refac = float(np.sum(meta[:, 4]) / (len(seeds) * 3000)) if meta is not None else np.nan
    return (int(passed.sum()), int((~ok).sum()), float(np.nanmax(c)), float(np.nanmax(h)),
            float(np.nanmax(a)), refac)


def tracker_rate(B: int, T: int, solver: str = "lstsq") -> tuple[float, float]:
    """(seconds, learner-steps/s) of the S0-07 tracker (numpy path), B learners, T steps, with
    its (26) solved by ``solver``: "lstsq" (the truncated SVD pseudo-inverse of
    ``critic_update``, rcond 0.1, the default) or "window" (the damped (26) with the factor
    carried, compiled kernel; a short warm-up run first loads or compiles it)."""
    from adpkit.learners.online_tracker import OnlineTrackerOptions, rotating_reference
    from adpkit.reproductions.paper_factories import dierks2009_tracker

    tr = dierks2009_tracker(np.random.default_rng(0), OnlineTrackerOptions(solver=solver))
    x0 = np.zeros((B, 2)) if B > 1 else np.zeros(2)
    rng = list(range(B)) if B > 1 else 0
    tr.run(x0, rotating_reference(15), rng, throw=False)  # warm-up (past the first update)
    t0 = time.perf_counter()
    tr.run(x0, rotating_reference(T), rng, throw=False)
    t = time.perf_counter() - t0
    return t, B * T / t


def identifier_rate(T: int, backend: str = "auto") -> tuple[float, float]:
    """(seconds, samples/s) of the identifier's LMS fit over T samples: ``backend`` "numpy"
    (the per-sample loop in Python, the path before issue 12) or "auto" (the compiled loop; a
    short warm-up fit first loads or compiles it)."""
    from adpkit.learners.identifier import NNIdentifier

    rng = np.random.default_rng(0)
    ident = NNIdentifier.random(2, 1, rng, n_hidden=10, backend=backend)
    X, U = rng.uniform(-1, 1, (T, 2)), rng.uniform(-1, 1, (T, 1))
    Xn = X @ SYS.A.T + U @ SYS.B.T
    ident.fit(X[:10], U[:10], Xn[:10], throw=False)  # warm-up
    t0 = time.perf_counter()
    ident.fit(X, U, Xn, throw=False)
    t = time.perf_counter() - t0
    return t, T / t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer steps and seeds")
    args = ap.parse_args()
    if args.quick:
        loop_T, steps = 300, {1: 1000, 64: 500, 1024: 200}
        np_steps, seeds = {1: 100, 1024: 10}, range(10)
    else:
        loop_T, steps = 2000, {1: 3000, 64: 3000, 1024: 1000}
        np_steps, seeds = {1: 300, 1024: 30}, range(30)
    t0 = time.perf_counter()
    batched(2, 20)  # first call of the default path: numba cache load (or compile)
    first_s = time.perf_counter() - t0
    for solver in ("lstsq", "ridge"):
        batched(2, 20, solver=solver)
    rows = []
    t = min(timed_loop(loop_T) for _ in range(2))
    rows.append(("plain per-step loop (np.linalg.lstsq)", 1, loop_T, t, loop_T / t))
    for B, T in steps.items():
        rows.append(("default (window, numba)", B, T, *rate(B, T, reps=2)))
    for solver in ("lstsq", "ridge"):
        B, T = 1024, steps[1024] // (10 if solver == "lstsq" else 2)
        rows.append((f"numba, solver={solver}", B, T, *rate(B, T, solver=solver)))
    for solver in ("window", "lstsq"):
        for B, T in np_steps.items():
            rows.append((f"numpy backend, solver={solver}", B, T,
                         *rate(B, T, solver=solver, backend="numpy")))
    for solver in ("lstsq", "window"):
        for B, T in ((1, np_steps[1] * 2), (64, np_steps[1]), (1024, np_steps[1024])):
            rows.append((f"tracker (S0-07), solver={solver}", B, T,
                         *tracker_rate(B, T, solver)))
    for backend, T in (("numpy", 2000), ("auto", 100_000)):
        rows.append((f"identifier LMS fit, backend={backend}", 1, T,
                     *identifier_rate(T, backend)))
    base = rows[0][4]
    lines = [f"{'path':40s} {'learners':>8s} {'steps':>6s} {'seconds':>8s} "
             f"{'learner-steps/s':>16s} {'vs loop':>8s}"]
    for name, B, T, t, r in rows:
        lines.append(f"{name:40s} {B:8d} {T:6d} {t:8.2f} {r:16.3g} {r / base:7.1f}x")
    lines.append(f"first call of the default path in this process (numba cache load or "
                 f"compile, excluded above): {first_s:.1f} s")
    lines.append("goal (issue 12): >= 1e6 aggregate learner-steps/s at 1024 learners, >= 150x "
                 "the plain loop")
    lines.append("")
    lines.append(f"accuracy on example 1, 3000 steps, seeds {seeds.start}-{seeds.stop - 1} "
                 "(B1: |W_c[:3] - DARE| <= 0.01, |W_c[3:]| <= 0.02; B2: |W_A[:2] - DARE| <= "
                 "0.015, |W_A[2:]| <= 0.06)")
    lines.append(f"{'critic solve':34s} {'B1/B2 pass':>10s} {'diverged':>8s} "
                 f"{'max crit err':>12s} {'max |W_c[3:]|':>13s} {'max actor err':>13s} "
                 f"{'refactor/step':>13s}")
    for name, opts in (("window (default, ridge 1e-15)", {}),
                       ("window, ridge 1e-14", {"ridge": 1e-14}),
                       ("lstsq (SVD pinv, rcond 1e-7)", {"solver": "lstsq"}),
                       ("ridge 1e-15 (per-step Cholesky)", {"solver": "ridge"})):
        p, d, c, h, a, rf = accuracy(seeds, **opts)
        lines.append(f"{name:34s} {p:5d}/{len(seeds):<4d} {d:8d} {c:12.2g} {h:13.2g} "
                     f"{a:13.2g} {rf:13.3g}")
    default_1024 = next(r for r in rows if r[0].startswith("default") and r[1] == 1024)
    final = (f"default 1024: {default_1024[4]:.3g} learner-steps/s, "
             f"{default_1024[4] / base:.0f}x plain loop")
    lines.append("")
    lines.append(final)
    print("\n".join(lines[:-1]))
    write_section("online_throughput",
                  "Online regulator throughput (`benchmarks/online_throughput.py`)", lines,
                  "OPENBLAS_NUM_THREADS=1 python benchmarks/online_throughput.py"
                  + (" --quick" if args.quick else ""),
                  partial="--quick: fewer steps and seeds 0-9" if args.quick else "")
    print(final)


def timed_loop(n_steps: int) -> float:
    t0 = time.perf_counter()
    plain_loop(n_steps)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
