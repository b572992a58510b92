r"""Compiled kernel of the online regulator (``OnlineRegulatorOptions(backend="numba")``).

The fused per-learner run of eqs. (23)-(31) for a linear plant x_{k+1} = A x_k + B u_k,
polynomial critic and actor bases and a quadratic cost, each learner's whole trajectory in one
compiled loop (learners in parallel threads with ``prange``). It is the second copy of the
math of :meth:`adpkit.learners.online_regulator.OnlineRegulator.update`, kept small:

* the greedy control of (30) is not written here: the caller passes the gain matrix
  ``M`` (m, n) with u* = M dJ/dx, built by the cost object itself
  (``cost.greedy_control`` on the columns of the identity, a Cholesky solve with R);
* the critic solve (26) is the same truncated SVD pseudo-inverse as numpy's (LAPACK gesdd,
  singular values <= rcond * s_max dropped), or, with ``use_ridge``, the Tikhonov-damped
  normal equations by a hand-written Cholesky;
* the equivalence with the numpy path is tested (``tests/learners/test_online_regulator.py``)
  in ``make test``: numba is part of the ``test`` extra, so those tests never skip.

Every function is compiled with ``cache=True`` (the first compilation, about 30 s, is paid once
per machine). This module imports numba at import time; :mod:`adpkit.learners.online_regulator`
imports it only when the numba backend is used, and without numba the functions stay plain
Python and :func:`kernel` is None.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

try:
    import numba
except ImportError:  # the optional extra 'fast' (or 'test') is not installed
    numba = None  # type: ignore[assignment]


def _njit(**flags: Any) -> Callable[[Callable[..., Any]], Any]:
    if numba is None:
        return lambda fun: fun
    return numba.njit(cache=True, fastmath=False, **flags)  # type: ignore[no-any-return]


prange = range if numba is None else numba.prange


@_njit()
def monomials(x, E, pw, out):  # type: ignore[no-untyped-def]
    """out[l] = prod_i x_i^E[l, i]; pw (n, max power + 1) receives the powers of x."""
    n = x.shape[0]
    for i in range(n):
        pw[i, 0] = 1.0
        for p in range(1, pw.shape[1]):
            pw[i, p] = pw[i, p - 1] * x[i]
    for l_ in range(E.shape[0]):
        v = 1.0
        for i in range(n):
            v *= pw[i, E[l_, i]]
        out[l_] = v


@_njit(parallel=True)
def run_kernel(A, Bm, Q, R, M, Ephi, Esig, x0, Wc0, WA0, noise, resets, reset_every,  # type: ignore[no-untyped-def]
               alpha_c, alpha_a, rcond, use_ridge, ridge, state_bound, weight_bound, j, T,
               record,
               Xs, Us, Wch, WAh, xf, Wcf, WAf, Xf, Yf, Ef, div_step, div_what, div_val,
               n_filled_out, cond_min, cond_max, dw_last):
    """Run every learner b of the batch for T steps (outputs written into the arrays given).

    div_what: 1 state, 2 critic weights, 3 actor weights (div_step = -1: no divergence).
    cond_min/cond_max: extreme condition numbers of X_k^T over the critic updates (lstsq);
    dw_last: max |W(T) - W(T-1)| over both weight sets (0 for a learner frozen before T).
    """
    nb, n = x0.shape
    m = Bm.shape[1]
    L, La = Ephi.shape[0], Esig.shape[0]
    maxp = max(Ephi.max(), Esig.max()) + 1
    for b in prange(nb):
        x = x0[b].copy()
        Wc = Wc0[b].copy()
        WA = WA0[b].copy()
        # the new weights of a step go into their own buffers, allocated once: parallel=True
        # hoists allocations out of the time loop, so an array made inside it would be reused
        Wcn = np.empty(L)
        WAn = np.empty((La, m))
        X = np.zeros((L, j))
        Y = np.zeros(j)
        Xp = np.zeros((L, j))
        Yp = np.zeros(j)
        Ec = np.zeros(j)
        pw = np.empty((n, maxp))
        s = np.empty(La)
        ph = np.empty(L)
        phn = np.empty(L)
        u = np.empty(m)
        xn = np.empty(n)
        dV = np.empty(n)
        rhs = np.empty(j)
        G = np.zeros((j, j))  # X^T X of the current buffer (ridge), kept in step with X
        Gs = np.empty((j, j))
        filled = 0
        cmin, cmax, dw = np.inf, -np.inf, 0.0
        if record:
            Xs[0, b] = x
            Wch[0, b] = Wc
            WAh[0, b] = WA
        for k in range(T):
            monomials(x, Esig, pw, s)
            for q in range(m):
                acc = 0.0
                for l_ in range(La):
                    acc += s[l_] * WA[l_, q]
                if noise.shape[0] > 0:
                    acc += noise[k, b, q]
                u[q] = acc
            big = 0.0
            for i in range(n):
                acc = 0.0
                for p in range(n):
                    acc += A[i, p] * x[p]
                for q in range(m):
                    acc += Bm[i, q] * u[q]
                xn[i] = acc
                if abs(acc) > big or acc != acc:
                    big = abs(acc)
            if not (big <= state_bound):  # also catches NaN
                div_step[b], div_what[b], div_val[b] = k + 1, 1, big
                dw = 0.0
                break
            r = 0.0
            for i in range(n):
                for p in range(n):
                    r += x[i] * Q[i, p] * x[p]
            for q in range(m):
                for p in range(m):
                    r += u[q] * R[q, p] * u[p]
            monomials(x, Ephi, pw, ph)
            monomials(xn, Ephi, pw, phn)
            for c in range(j):  # step-k buffers, restored if the weights diverge
                Yp[c] = Y[c]
                for l_ in range(L):
                    Xp[l_, c] = X[l_, c]
            # (24): shift the buffers, newest transition in column 0
            for c in range(j - 1, 0, -1):
                Y[c] = Y[c - 1]
                for l_ in range(L):
                    X[l_, c] = X[l_, c - 1]
            Y[0] = r
            for l_ in range(L):
                X[l_, 0] = phn[l_] - ph[l_]
            if use_ridge:
                # the shift moves G = X^T X down the diagonal; only row/column 0 is new
                for c in range(j - 1, 0, -1):
                    for c2 in range(j - 1, 0, -1):
                        G[c, c2] = G[c - 1, c2 - 1]
                for c in range(j):
                    acc = 0.0
                    for l_ in range(L):
                        acc += X[l_, 0] * X[l_, c]
                    G[0, c] = acc
                    G[c, 0] = acc
            filled = min(filled + 1, j)
            dw = 0.0
            if filled == j:
                for c in range(j):
                    rhs[c] = alpha_c * Ec[c] - Y[c]
                if use_ridge:
                    # ridge (26): (G + lambda I) z = alpha_c E_c - Y by Cholesky, W = X z
                    tr = 0.0
                    for c in range(j):
                        tr += G[c, c]
                    lam = ridge * tr if tr > 0.0 else 1.0  # X = 0: W = 0
                    for c in range(j):  # lower Cholesky factor of G + lambda I into Gs
                        for c2 in range(c + 1):
                            acc = G[c, c2] + (lam if c == c2 else 0.0)
                            for t in range(c2):
                                acc -= Gs[c, t] * Gs[c2, t]
                            if c == c2:
                                Gs[c, c] = np.sqrt(acc) if acc > 0.0 else np.nan
                            else:
                                Gs[c, c2] = acc / Gs[c2, c2]
                    for c in range(j):  # forward: Gs y = rhs
                        acc = rhs[c]
                        for t in range(c):
                            acc -= Gs[c, t] * rhs[t]
                        rhs[c] = acc / Gs[c, c]
                    for c in range(j - 1, -1, -1):  # backward: Gs^T z = y
                        acc = rhs[c]
                        for t in range(c + 1, j):
                            acc -= Gs[t, c] * rhs[t]
                        rhs[c] = acc / Gs[c, c]
                    for l_ in range(L):
                        acc = 0.0
                        for c in range(j):
                            acc += X[l_, c] * rhs[c]
                        Wcn[l_] = acc
                else:
                    # (26): W = pinv(X^T) (alpha_c E_c - Y), SVD with relative cutoff rcond
                    U_, sv, Vh = np.linalg.svd(X.T.copy())
                    cond = sv[0] / sv[sv.shape[0] - 1] if sv[sv.shape[0] - 1] > 0 else np.inf
                    cmin = min(cmin, cond)
                    cmax = max(cmax, cond)
                    cut = rcond * sv[0]
                    Wcn[:] = 0.0
                    for t in range(sv.shape[0]):
                        if sv[t] > cut:
                            coef = 0.0
                            for c in range(j):
                                coef += U_[c, t] * rhs[c]
                            coef /= sv[t]
                            for l_ in range(L):
                                Wcn[l_] += Vh[t, l_] * coef
                # (30)-(31) at k+1 with x_k, x_{k+1}, W_{c,k+1}; g = B
                for i in range(n):
                    dV[i] = 0.0
                for l_ in range(L):  # grad phi(x_{k+1})^T W_c
                    for i in range(n):
                        e = Ephi[l_, i]
                        if e == 0:
                            continue
                        v = e * Wcn[l_]
                        for p in range(n):
                            v *= pw[p, Ephi[l_, p] - 1] if p == i else pw[p, Ephi[l_, p]]
                        dV[i] += v
                ss = 1.0
                for l_ in range(La):
                    ss += s[l_] * s[l_]
                for q in range(m):
                    ea = 0.0  # e_a (30) = W_A^T sigma(x_k) - u*, u* = M dJ/dx (cost's greedy)
                    for l_ in range(La):
                        ea += s[l_] * WA[l_, q]
                    for i in range(n):
                        ea -= M[q, i] * dV[i]
                    for l_ in range(La):
                        WAn[l_, q] = WA[l_, q] - alpha_a * s[l_] * ea / ss
                bc = 0.0
                for l_ in range(L):
                    if abs(Wcn[l_]) > bc or Wcn[l_] != Wcn[l_]:
                        bc = abs(Wcn[l_])
                ba = 0.0
                for l_ in range(La):
                    for q in range(m):
                        if abs(WAn[l_, q]) > ba or WAn[l_, q] != WAn[l_, q]:
                            ba = abs(WAn[l_, q])
                if not (bc <= weight_bound and ba <= weight_bound):  # the critic is named first
                    critic_bad = not (bc <= weight_bound)
                    div_step[b] = k + 1
                    div_what[b] = 2 if critic_bad else 3
                    div_val[b] = bc if critic_bad else ba
                    X[:, :] = Xp
                    Y[:] = Yp
                    dw = 0.0
                    break
                for l_ in range(L):
                    dw = max(dw, abs(Wcn[l_] - Wc[l_]))
                    Wc[l_] = Wcn[l_]
                for l_ in range(La):
                    for q in range(m):
                        dw = max(dw, abs(WAn[l_, q] - WA[l_, q]))
                        WA[l_, q] = WAn[l_, q]
            for c in range(j):  # E_{c,k+1} (25)
                acc = Y[c]
                for l_ in range(L):
                    acc += Wc[l_] * X[l_, c]
                Ec[c] = acc
            if resets.shape[0] > 0 and (k + 1) % reset_every == 0:
                for i in range(n):
                    x[i] = resets[(k + 1) // reset_every - 1, b, i]
            else:
                for i in range(n):
                    x[i] = xn[i]
            if record:
                Xs[k + 1, b] = x
                Us[k, b] = u
                Wch[k + 1, b] = Wc
                WAh[k + 1, b] = WA
        if record and div_step[b] > 0:  # frozen: hold the last good values, no input
            for kk in range(div_step[b], T + 1):
                Xs[kk, b] = x
                Wch[kk, b] = Wc
                WAh[kk, b] = WA
            for kk in range(div_step[b] - 1, T):
                Us[kk, b] = np.nan
        xf[b] = x
        Wcf[b] = Wc
        WAf[b] = WA
        Xf[b] = X
        Yf[b] = Y
        Ef[b] = Ec
        n_filled_out[b] = filled
        cond_min[b] = cmin if cmin <= cmax else np.nan
        cond_max[b] = cmax if cmin <= cmax else np.nan
        dw_last[b] = dw


#: the compiled kernel, or None without numba
kernel = None if numba is None else run_kernel
