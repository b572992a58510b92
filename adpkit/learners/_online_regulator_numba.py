r"""Compiled kernel of the online regulator (``OnlineRegulatorOptions(backend="numba")``).

The fused run of eqs. (23)-(31) for a linear plant x_{k+1} = A x_k + B u_k, polynomial
critic and actor bases and a quadratic cost, every learner's whole trajectory in one compiled
loop: learners in blocks of :data:`LANES`, every operation of a step over the block's
lanes (the last axis of its arrays: the small solves of one learner overlap with the others'
and vectorize; issue 12), blocks in parallel threads with ``prange``. It is the second copy of the
math of :meth:`adpkit.learners.online_regulator.OnlineRegulator.update`, kept small:

* the greedy control of (30) is not written here: the caller passes the gain matrix
  ``M`` (m, n) with u* = M dJ/dx, built by the cost object itself
  (``cost.greedy_control`` on the columns of the identity, a Cholesky solve with R);
* the critic solve (26) is not written here either: it calls the functions of
  :mod:`adpkit.learners._sliding_ls` that the numpy path calls too (``mode`` 0: the truncated
  SVD pseudo-inverse of "lstsq", 1: the Tikhonov-damped system factored from scratch,
  "ridge", 2: the sliding-window factor, "window"); the window is a circular buffer here
  (no column shifts), handed to those functions with its head index;
* the equivalence with the numpy path is tested (``tests/learners/test_online_regulator.py``)
  in ``make test``: numba is part of the ``test`` extra, so those tests never skip.

Every function is compiled with ``cache=True`` (the first compilation, minutes on a loaded
2-core machine, is paid once per machine; later processes load the cache). This module imports numba
at import time; :mod:`adpkit.learners.online_regulator` imports it only when the numba backend is
used, and without numba the functions stay plain Python and :func:`kernel` is None.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from adpkit._numba import drop_stale_cache, njit, numba, prange
from adpkit.learners import _sliding_ls as sliding

if numba is not None and getattr(numba.config, "THREADING_LAYER", "") == "default":
    # the compiled learners also run before process pools fork (sweeps, pass-rate seeds), and
    # GNU OpenMP, numba's first choice on Linux, aborts a child forked after its use; so a
    # fork-safe layer (TBB where installed, else the workqueue; the sweep's workers are
    # single-threaded). NUMBA_THREADING_LAYER, when set, wins.
    numba.config.THREADING_LAYER = "forksafe"  # type: ignore[attr-defined]


def _njit(**flags: Any) -> Any:
    # IEEE division (error_model="numpy"): a frozen lane keeps running on what it holds
    return njit(error_model="numpy", **flags)


#: learners per vectorized block of the kernel (the lanes: the last axis of every block array)
LANES = 32


@_njit()
def monomials(x, E, pw, out):  # type: ignore[no-untyped-def]
    """out[l, q] = prod_i x[i, q]^E[l, i] for every lane q; pw (n, max power + 1, G) receives
    the powers of x."""
    n, G = x.shape
    for i in range(n):
        for q in range(G):
            pw[i, 0, q] = 1.0
        for p in range(1, pw.shape[1]):
            for q in range(G):
                pw[i, p, q] = pw[i, p - 1, q] * x[i, q]
    for l_ in range(E.shape[0]):
        for q in range(G):
            out[l_, q] = 1.0
        for i in range(n):
            e = E[l_, i]
            for q in range(G):
                out[l_, q] *= pw[i, e, q]


@_njit()
def _store_lane(q, b, h, filled, x, Wc, WA, X, Y, Ec, Fl, Ml, cmin, cmax, dw,  # type: ignore[no-untyped-def]
                xf, Wcf, WAf, Xf, Yf, Ef, Fac0, meta, n_filled_out, cond_min, cond_max,
                dw_last):
    """Lane q of a block -> learner b of the outputs (the window in the state's layout,
    column 0 newest, from head h)."""
    L, j = X.shape[0], X.shape[1]
    for i in range(x.shape[0]):
        xf[b, i] = x[i, q]
    for l_ in range(L):
        Wcf[b, l_] = Wc[l_, q]
    for l_ in range(WA.shape[0]):
        for c in range(WA.shape[1]):
            WAf[b, l_, c] = WA[l_, c, q]
    pc = h
    for c in range(j):
        Yf[b, c] = Y[pc, q]
        for l_ in range(L):
            Xf[b, l_, c] = X[l_, pc, q]
        Ef[b, c] = Ec[c, q]
        pc = pc + 1 if pc < j - 1 else 0
    for a in range(Fl.shape[0]):
        for c in range(Fl.shape[1]):
            Fac0[b, a, c] = Fl[a, c, q]
    for t in range(Ml.shape[0]):
        meta[b, t] = Ml[t, q]
    n_filled_out[b] = filled
    cond_min[b] = cmin[q] if cmin[q] <= cmax[q] else np.nan
    cond_max[b] = cmax[q] if cmin[q] <= cmax[q] else np.nan
    dw_last[b] = dw[q]


@_njit(parallel=True)
def run_kernel(A, Bm, Q, R, M, Ephi, Esig, x0, Wc0, WA0, noise, resets, reset_every,  # type: ignore[no-untyped-def]
               alpha_c, alpha_a, rcond, mode, ridge, refactor_every, state_bound,
               weight_bound, j, T, record, Fac0, meta,
               Xs, Us, Wch, WAh, xf, Wcf, WAf, Xf, Yf, Ef, div_step, div_what, div_val,
               n_filled_out, cond_min, cond_max, dw_last):
    """Run every learner of the batch for T steps (outputs written into the arrays given).

    Learners go in blocks of :data:`LANES` (threads over the blocks with ``prange``); in a
    block every operation runs over the lanes (the last axis), so that the dependency chains
    of one learner's small solves overlap with the other lanes' and vectorize. Each lane does
    one learner's arithmetic, in one learner's order. A lane that diverges is stored and
    frozen at once (it keeps running, unread, on the values it holds; spare lanes of the last
    block copy lane 0). div_what: 1 state, 2 critic weights, 3 actor weights (div_step = -1:
    no divergence). cond_min/cond_max: extreme condition numbers of X_k^T over the critic
    updates (lstsq); dw_last: max |W(T) - W(T-1)| over both weight sets (0 for a learner
    frozen before T).
    """
    nb, n = x0.shape
    m = Bm.shape[1]
    L, La = Ephi.shape[0], Esig.shape[0]
    f = Fac0.shape[1]
    maxp = max(Ephi.max(), Esig.max()) + 1
    G = min(LANES, nb)
    rows = sliding.lane_work_rows(L, j)
    for blk in prange((nb + G - 1) // G):
        b0 = blk * G
        nl = min(G, nb - b0)
        # the block's arrays, lanes last; allocated here, once per block (parallel=True would
        # hoist an allocation out of the time loop and reuse it)
        x, xn = np.empty((n, G)), np.empty((n, G))
        Wc, Wcn = np.empty((L, G)), np.zeros((L, G))
        WA, WAn = np.empty((La, m, G)), np.zeros((La, m, G))
        X = np.zeros((L, j, G))  # circular: window column c (0 newest) is X[:, (h + c) % j]
        Y = np.zeros((j, G))
        dold = np.zeros((L, G))  # the column the newest sample overwrites (it leaves)
        yold = np.zeros(G)
        Ec = np.zeros((j, G))  # E_c in window order
        Ep = np.empty((j, G))  # E_c by physical column
        pw = np.empty((n, maxp, G))
        s, ph, phn = np.empty((La, G)), np.empty((L, G)), np.empty((L, G))
        u, dV, rhs = np.empty((m, G)), np.empty((n, G)), np.empty((j, G))
        r, big, ss, ea, tv = np.empty(G), np.empty(G), np.empty(G), np.empty(G), np.empty(G)
        Fl, Ml = np.empty((f, f, G)), np.empty((sliding.META_SIZE, G))
        wk = np.empty((rows, G))  # scratch of the critic solvers
        codes = np.empty(G, np.int64)
        alive = np.zeros(G, np.bool_)
        cmin, cmax, dw = np.full(G, np.inf), np.full(G, -np.inf), np.zeros(G)
        for q in range(G):
            bq = b0 + (q if q < nl else 0)
            alive[q] = q < nl
            for i in range(n):
                x[i, q] = x0[bq, i]
            for l_ in range(L):
                Wc[l_, q] = Wc0[bq, l_]
            for l_ in range(La):
                for c in range(m):
                    WA[l_, c, q] = WA0[bq, l_, c]
            for a in range(f):
                for c in range(f):
                    Fl[a, c, q] = Fac0[bq, a, c]
            for t in range(sliding.META_SIZE):
                Ml[t, q] = meta[bq, t]
        n_alive = nl
        h = 0
        filled = 0
        fresh = True  # phi(x_k) must be evaluated (first step or after a reset)
        if record:
            for q in range(nl):
                Xs[0, b0 + q] = x[:, q]
                Wch[0, b0 + q] = Wc[:, q]
                WAh[0, b0 + q] = WA[:, :, q]
        for k in range(T):
            if n_alive == 0:
                break
            monomials(x, Esig, pw, s)
            for c in range(m):  # (23) u_k = W_A^T sigma(x_k) (+ probing noise)
                for q in range(G):
                    u[c, q] = 0.0
                for l_ in range(La):
                    for q in range(G):
                        u[c, q] += s[l_, q] * WA[l_, c, q]
                if noise.shape[0] > 0:
                    for q in range(G):
                        u[c, q] += noise[k, b0 + (q if q < nl else 0), c]
            for i in range(n):
                for q in range(G):
                    xn[i, q] = 0.0
                for p in range(n):
                    for q in range(G):
                        xn[i, q] += A[i, p] * x[p, q]
                for c in range(m):
                    for q in range(G):
                        xn[i, q] += Bm[i, c] * u[c, q]
            for q in range(G):
                big[q] = 0.0
                for i in range(n):
                    v = xn[i, q]
                    if abs(v) > big[q] or v != v:
                        big[q] = abs(v)
            for q in range(nl):
                if alive[q] and not (big[q] <= state_bound):  # also catches NaN
                    div_step[b0 + q], div_what[b0 + q], div_val[b0 + q] = k + 1, 1, big[q]
                    dw[q] = 0.0
                    _store_lane(q, b0 + q, h, filled, x, Wc, WA, X, Y, Ec, Fl, Ml, cmin, cmax,
                                dw, xf, Wcf, WAf, Xf, Yf, Ef, Fac0, meta, n_filled_out,
                                cond_min, cond_max, dw_last)
                    alive[q] = False
                    n_alive -= 1
            for q in range(G):  # r(x_k, u_k)
                r[q] = 0.0
            for i in range(n):
                for p in range(n):
                    for q in range(G):
                        r[q] += x[i, q] * Q[i, p] * x[p, q]
            for c in range(m):
                for p in range(m):
                    for q in range(G):
                        r[q] += u[c, q] * R[c, p] * u[p, q]
            if fresh:
                monomials(x, Ephi, pw, ph)
            monomials(xn, Ephi, pw, phn)  # pw keeps the powers of x_{k+1} for grad phi
            # (24): the newest transition becomes window column 0 (it overwrites the oldest)
            hp = h
            h = (h + j - 1) % j
            for q in range(G):
                yold[q] = Y[h, q]
                Y[h, q] = r[q]
                dw[q] = 0.0
            for l_ in range(L):
                for q in range(G):
                    dold[l_, q] = X[l_, h, q]
                    X[l_, h, q] = phn[l_, q] - ph[l_, q]
            filled = min(filled + 1, j)
            if filled == j:
                pc = h
                for c in range(j):
                    for q in range(G):
                        rhs[c, q] = alpha_c * Ec[c, q] - Y[pc, q]
                    pc = pc + 1 if pc < j - 1 else 0
                if mode == 0:  # (26): W = pinv(X^T) (alpha_c E_c - Y), truncated SVD
                    for q in range(nl):
                        if alive[q]:
                            cond = sliding.pinv_solve(X[:, :, q], h, rhs[:, q], rcond,
                                                      Wcn[:, q])
                            cmin[q] = min(cmin[q], cond)
                            cmax[q] = max(cmax[q], cond)
                elif mode == 1:  # ridge: the j-space factor from scratch every step
                    for q in range(nl):
                        if alive[q]:
                            sliding.ridge_solve(Fl[:, :, q], Ml[:, q], X[:, :, q], h,
                                                rhs[:, q], ridge, rcond, Wcn[:, q], wk[:, q])
                else:  # the sliding window (module _sliding_ls), all lanes at once
                    sliding.critic_window_lanes(Fl, Ml, X, h, rhs, dold, ridge,
                                                refactor_every, rcond, Wcn, codes, True, alive,
                                                wk)
                # (30)-(31) at k+1 with x_k, x_{k+1}, W_{c,k+1}; g = B
                for i in range(n):
                    for q in range(G):
                        dV[i, q] = 0.0
                for l_ in range(L):  # grad phi(x_{k+1})^T W_c
                    for i in range(n):
                        e = Ephi[l_, i]
                        if e == 0:
                            continue
                        for q in range(G):
                            tv[q] = e * Wcn[l_, q]
                        for p in range(n):
                            ep = Ephi[l_, p] - 1 if p == i else Ephi[l_, p]
                            for q in range(G):
                                tv[q] *= pw[p, ep, q]
                        for q in range(G):
                            dV[i, q] += tv[q]
                for q in range(G):
                    ss[q] = 1.0
                for l_ in range(La):
                    for q in range(G):
                        ss[q] += s[l_, q] * s[l_, q]
                for c in range(m):
                    # e_a (30) = W_A^T sigma(x_k) - u*, u* = M dJ/dx (the cost's greedy)
                    for q in range(G):
                        ea[q] = 0.0
                    for l_ in range(La):
                        for q in range(G):
                            ea[q] += s[l_, q] * WA[l_, c, q]
                    for i in range(n):
                        for q in range(G):
                            ea[q] -= M[c, i] * dV[i, q]
                    for l_ in range(La):
                        for q in range(G):
                            WAn[l_, c, q] = WA[l_, c, q] - alpha_a * s[l_, q] * ea[q] / ss[q]
                for q in range(nl):
                    if not alive[q]:
                        continue
                    bc = 0.0
                    for l_ in range(L):
                        v = Wcn[l_, q]
                        if abs(v) > bc or v != v:
                            bc = abs(v)
                    ba = 0.0
                    for l_ in range(La):
                        for c in range(m):
                            v = WAn[l_, c, q]
                            if abs(v) > ba or v != v:
                                ba = abs(v)
                    if not (bc <= weight_bound and ba <= weight_bound):  # critic named first
                        critic_bad = not (bc <= weight_bound)
                        div_step[b0 + q] = k + 1
                        div_what[b0 + q] = 2 if critic_bad else 3
                        div_val[b0 + q] = bc if critic_bad else ba
                        for l_ in range(L):  # back to the step-k window
                            X[l_, h, q] = dold[l_, q]
                        Y[h, q] = yold[q]
                        Ml[sliding.META_VALID, q] = 0.0  # the factor is re-built if resumed
                        _store_lane(q, b0 + q, hp, j, x, Wc, WA, X, Y, Ec, Fl, Ml, cmin,
                                    cmax, dw, xf, Wcf, WAf, Xf, Yf, Ef, Fac0, meta,
                                    n_filled_out, cond_min, cond_max, dw_last)
                        alive[q] = False
                        n_alive -= 1
                        continue
                    d_ = 0.0
                    for l_ in range(L):
                        d_ = max(d_, abs(Wcn[l_, q] - Wc[l_, q]))
                        Wc[l_, q] = Wcn[l_, q]
                    for l_ in range(La):
                        for c in range(m):
                            d_ = max(d_, abs(WAn[l_, c, q] - WA[l_, c, q]))
                            WA[l_, c, q] = WAn[l_, c, q]
                    dw[q] = d_
            # E_{c,k+1} (25) = Y + X^T W_c per physical column, then in window order
            for p in range(j):
                for q in range(G):
                    Ep[p, q] = Y[p, q]
            for l_ in range(L):
                for p in range(j):
                    for q in range(G):
                        Ep[p, q] += Wc[l_, q] * X[l_, p, q]
            pc = h
            for c in range(j):
                for q in range(G):
                    Ec[c, q] = Ep[pc, q]
                pc = pc + 1 if pc < j - 1 else 0
            if resets.shape[0] > 0 and (k + 1) % reset_every == 0:
                kr = (k + 1) // reset_every - 1
                for q in range(G):
                    for i in range(n):
                        x[i, q] = resets[kr, b0 + (q if q < nl else 0), i]
                fresh = True
            else:
                for i in range(n):
                    for q in range(G):
                        x[i, q] = xn[i, q]
                for l_ in range(L):
                    for q in range(G):
                        ph[l_, q] = phn[l_, q]
                fresh = False
            if record:
                for q in range(nl):
                    if alive[q]:
                        Xs[k + 1, b0 + q] = x[:, q]
                        Us[k, b0 + q] = u[:, q]
                        Wch[k + 1, b0 + q] = Wc[:, q]
                        WAh[k + 1, b0 + q] = WA[:, :, q]
        for q in range(nl):
            b = b0 + q
            if alive[q]:
                _store_lane(q, b, h, filled, x, Wc, WA, X, Y, Ec, Fl, Ml, cmin, cmax, dw, xf,
                            Wcf, WAf, Xf, Yf, Ef, Fac0, meta, n_filled_out, cond_min,
                            cond_max, dw_last)
            elif record:  # frozen: hold the last good values, no input
                for kk in range(div_step[b], T + 1):
                    Xs[kk, b] = xf[b]
                    Wch[kk, b] = Wcf[b]
                    WAh[kk, b] = WAf[b]
                for kk in range(div_step[b] - 1, T):
                    Us[kk, b] = np.nan


#: the compiled kernel, or None without numba
kernel = None if numba is None else run_kernel
if kernel is not None:  # the kernel compiles in the critic functions of _sliding_ls.py
    drop_stale_cache(kernel, sliding.__file__)
