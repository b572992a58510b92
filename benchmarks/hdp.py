"""Benchmark: wall time and iterations of HDP (adpkit.solvers.hdp) against mesh size and state
dimension, and the vectorized implementation against a per-point loop of the same algorithm.

Run: .venv/bin/python benchmarks/hdp.py [--quick]

Cases: example 2 of S0-05b (15/12 polynomial bases) on meshes 11^2, 21^2, 41^2 of [-0.5, 0.5]^2,
and a 4-state, 2-input system (two copies of example 2 with a weak coupling; critic: even
monomials of orders 2, 4 (45 terms), actor: odd of orders 1, 3 (24 terms)) on a 7^4 mesh.
The per-point loop runs the same iteration with every training state handled on its own
(one-row calls of the same bounded minimizer and critic target), so both give the same weights.
A second table times the gradient actor (eq. 19) with the Chebyshev-interpolated action error
against exact evaluation (known example 2 and the identified model of example 1).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from adpkit._linalg import full_rank_pinv
from adpkit.bases import PolynomialBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.mesh import grid_mesh
from adpkit.solvers.hdp import HDPOptions, _bounded_argmin, _Model, hdp
from adpkit.systems.base import DiscreteTimeSystem
from adpkit.systems.jagannathan import DierksOfflineNonlinear


@dataclass(frozen=True)
class CoupledExample2(DiscreteTimeSystem):
    """Two copies of example 2, (x1, x2) and (x3, x4), coupled by 0.1 sin(x3) in x1+; g = blocks."""

    n_states: int = 4
    n_inputs: int = 2

    def f(self, x):  # type: ignore[no-untyped-def]
        x = np.asarray(x, float)
        e = DierksOfflineNonlinear()
        a, b = e.f(x[..., :2]), e.f(x[..., 2:])
        a = a + np.stack([0.1 * np.sin(x[..., 2]), 0 * x[..., 0]], axis=-1)
        return np.concatenate([a, b], axis=-1)

    def g(self, x):  # type: ignore[no-untyped-def]
        x = np.asarray(x, float)
        G = np.zeros((4, 2))
        G[1, 0] = G[3, 1] = 1.0
        return np.broadcast_to(G, x.shape[:-1] + (4, 2))


def grid(n: int, per_axis: int, half: float = 0.5) -> np.ndarray:
    return grid_mesh(-half, half, per_axis, n)


def loop_hdp(model, cost, critic, actor, X, max_iter, tol, u_bound):  # type: ignore[no-untyped-def]
    """The same HDP as adpkit.solvers.hdp.hdp(actor='minimize'), one training state at a time."""
    mdl = _Model(model)
    m = mdl.m
    opts = HDPOptions(max_iter=max_iter, tol=tol)
    Phi_pinv, Sig = full_rank_pinv(critic(X))[0], actor(X)
    Sig_pinv = full_rank_pinv(Sig)[0]
    lo, hi = np.full(m, -u_bound), np.full(m, u_bound)
    W_V, W_A = np.zeros(critic.n_features), np.zeros((actor.n_features, m))
    for i in range(1, max_iter + 1):
        U_star = np.empty((len(X), m))
        for k in range(len(X)):
            x = X[k : k + 1]
            u0 = np.clip(Sig[k : k + 1] @ W_A, lo, hi)
            U_star[k] = _bounded_argmin(mdl, cost, critic, W_V, x, cost.state_cost(x), u0, lo, hi,
                                        opts)[0]
        W_A = Sig_pinv @ U_star
        d = np.empty(len(X))
        for k in range(len(X)):
            x, u = X[k], Sig[k] @ W_A
            d[k] = cost.state_cost(x) + cost.input_cost(u) + critic.value(W_V, mdl.F(x, u))
        W_new = Phi_pinv @ d
        change = np.max(np.abs(W_new - W_V))
        W_V = W_new
        if change <= tol * max(1.0, np.max(np.abs(W_V))):
            return W_V, W_A, i
    return W_V, W_A, max_iter


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller meshes, loop only on 11^2")
    args = ap.parse_args()
    tol, u_bound = 1e-10, 2.0
    cases = [("example 2", DierksOfflineNonlinear(), 2, 1, (2, 4, 6), (1, 3, 5), p)
             for p in ((11, 21) if args.quick else (11, 21, 41))]
    cases.append(("4-state coupled", CoupledExample2(), 4, 2, (2, 4), (1, 3),
                  5 if args.quick else 7))
    loop_limit = 121 if args.quick else 441
    rows = []
    for name, sys, n, m, dv, da, per_axis in cases:
        cost = QuadraticCost(np.eye(n), np.eye(m))
        critic, actor = PolynomialBasis(n, dv), PolynomialBasis(n, da)
        X = grid(n, per_axis)
        t0 = time.perf_counter()
        res = hdp(sys, cost, critic, actor, X, tol=tol, u_bounds=(-u_bound, u_bound))
        t_vec = time.perf_counter() - t0
        t_loop, diff = float("nan"), float("nan")
        if len(X) <= loop_limit:
            t0 = time.perf_counter()
            W_V, W_A, _ = loop_hdp(sys, cost, critic, actor, X, 300, tol, u_bound)
            t_loop = time.perf_counter() - t0
            diff = float(max(np.max(np.abs(W_V - res.W_V)), np.max(np.abs(W_A - res.W_A))))
        rows.append((name, f"{per_axis}^{n}", len(X), critic.n_features, actor.n_features * m,
                     res.n_iter, t_vec, t_loop, diff))
    head = ("system", "mesh", "N", "L_V", "L_A*m", "iters", "vectorized s", "loop s",
            "speed-up", "max|dW|")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        sp = r[7] / r[6] if np.isfinite(r[7]) else float("nan")
        loop = f"{r[7]:.2f}" if np.isfinite(r[7]) else "skipped"
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {r[6]:.3f} | {loop} | "
              f"{sp:.1f} | {r[8]:.1e} |")
    gradient_actor_table(args.quick)


def gradient_actor_table(quick: bool) -> None:
    """actor='gradient' (eq. 19, actor_iter = 2000 inner steps, a fixed number of outer
    iterations, so MAX_ITER is expected: throw=False): Chebyshev-interpolated action error
    (default) vs exact evaluation."""
    from adpkit.reproductions.dierks2009_offline_hdp_linear import Config, identify
    from adpkit.systems.jagannathan import offline_example1

    cost = QuadraticCost(np.eye(2), 1.0)
    critic, actor = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    ex1 = offline_example1()
    _, fit, *_ = identify(ex1, Config(n_epochs=40), np.random.default_rng(0))
    outer = 3 if quick else 10
    print(f"\nactor='gradient', 15/12 bases, 21^2 mesh, actor_iter=2000, {outer} outer iterations")
    print("| model | interpolated s | exact s | speed-up | max|dW| |")
    print("|---|---|---|---|---|")
    for name, model in (("example 2, known", DierksOfflineNonlinear()),
                        ("example 1, identified", fit.model())):
        t, res = {}, {}
        for fast in (True, False):
            t0 = time.perf_counter()
            res[fast] = hdp(model, cost, critic, actor, grid(2, 21), actor="gradient",
                            actor_iter=2000, actor_tol=1e-14, max_iter=outer,
                            u_bounds=(-1.5, 1.5), actor_interpolation=fast, throw=False)
            t[fast] = time.perf_counter() - t0
        d = max(np.max(np.abs(res[True].W_A - res[False].W_A)),
                np.max(np.abs(res[True].W_V - res[False].W_V)))
        print(f"| {name} | {t[True]:.2f} | {t[False]:.2f} | {t[False] / t[True]:.1f} | {d:.1e} |")


if __name__ == "__main__":
    main()
