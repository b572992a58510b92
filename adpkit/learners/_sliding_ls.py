r"""Sliding-window least squares for the critic update (26) of the online learners (issue 12).

The problem of each step (eq. (26) of Dierks & Jagannathan, TNNLS 23(7), 2012, read as the
Tikhonov-damped least-squares solution, seed-spec S0-06):

    W = argmin |X^T W - b|^2 + lam |W|^2 = X (X^T X + lam I)^{-1} b = (X X^T + lam I)^{-1} X b,

b = alpha_c E^T - Y^T, X (L x j) the window of the j most recent feature differences dphi
(column 0 the newest). A Cholesky factor of one of the two regularized Gram matrices is carried
from step to step (derived here; not in the source). Two forms, chosen each time the factor is
built from scratch (:func:`critic_window_lanes`):

* j-space ("dual"), F F^T = X^T X + lam I, when j = L and every feature moves in the window
  (X^T X regular). F is kept with the OLDEST sample first (logical index i <-> window column
  j-1-i). The sample leaving is the first row/column: the factor of the trailing block is
  chol(F22 F22^T + f f^T), f = F[1:, 0], a rank-one UPDATE (Givens rotations, backward
  stable; no downdate). The new sample is appended as the last row/column (bordering): F l = g,
  g_i the inner products of the new dphi with the kept ones, pivot p = |dphi|^2 + lam - |l|^2.
  W = X z, F F^T z = b. O(j^2 + jL) per step.
* L-space ("primal"), R^T R = X X^T + lam I (upper R), otherwise (j > L, where X^T X is
  singular and the j-space solve would amplify the part of b outside range(X^T) by 1 / lam
  before X z cancels it; or a feature with dphi = 0 throughout, e.g. a bias unit, which this
  form decouples exactly, weight 0 as in the minimum-norm solution): a rank-one update
  (LINPACK dchud) with the new dphi and a downdate (dchdd) with the one that left, then the
  semi-normal equations R^T R W = X b with one correction step against X itself (corrected
  semi-normal equations). O(L^2 + jL) per step.

lam = ``ridge`` * trace(X^T X) is fixed when the factor is built and kept while the running
trace stays within a factor :data:`LAM_BAND` of the one it was built with (the damping follows
the data's scale, as the per-step "ridge" solver's does).

Conditioning monitor and re-factorization: in exact arithmetic every pivot of the regularized
Gram matrix is >= lam, so a pivot below lam / 2 (or not finite, or a downdate with
|R^{-T} d| >= 1) means rounding dominates: the factor is re-built from scratch; also on a trace
drift out of the band and every ``refactor_every`` steps (bounding the rounding accumulated by
the updates). Exact fallback, the truncated-SVD pseudo-inverse of the "lstsq" solver
(:func:`pinv_solve`, the minimum-norm least-squares solution for a rank-deficient window): when
a fresh factor still breaks down, and in the L-space form when a moving feature has a pivot
R_ii^2 < :data:`RANK_TAU` lam (a numerically rank-deficient window, where one correction would
not give the minimum-norm answer to 1e-9; a test made only where it can tell, ridge * RANK_TAU
< 1: with a large ridge, as the tracker's 1e-2, every moving feature would be flagged and the
damped solution is the one wanted). trace(X^T X) = 0 is exact (W = 0).

Accuracy: on a well-conditioned window the answer is the least-squares one to
O(ridge cond(X)^2) relative (1e-11 at cond 1e2, ridge 1e-15); on example 1 (cond up to 1e15, j
= L) it is the Tikhonov-damped (26) of the "ridge" solver and met Tier B1/B2 on 30 of 30 seeds
(``benchmarks/online_throughput.py``).

Lanes: the j-space slide and solve are written over a trailing axis of G learners
(:func:`critic_window_lanes`), the form in which the compiled regulator runs its blocks of
learners (each operation over the block vectorizes, and the dependency chains of one learner's
small triangular solves overlap with the others'); one learner is the case G = 1. The pivots'
reciprocals are formed off the critical path. Each lane does one learner's arithmetic.

Every function here is compiled with numba (``cache=True``) when numba is installed and stays
plain Python otherwise; both backends of :class:`adpkit.learners.online_regulator.OnlineRegulator`
call these functions (one source of the critic math). numba's cache does not see changes of a
callee in another file; :mod:`adpkit.learners._online_regulator_numba` therefore drops its
kernel's cache when the content of this file changes (a stamp beside the cache).
"""

from __future__ import annotations

import numpy as np

from adpkit._numba import njit

#: the factor is re-built when ridge * trace(G) leaves [lam / LAM_BAND, lam * LAM_BAND]
LAM_BAND = 4.0

#: layout of the per-learner meta vector of a window factor
META_LAM, META_TRACE, META_AGE, META_VALID, META_REFACTORS, META_FALLBACKS, META_FORM = range(7)
META_SIZE = 7

#: L-space form: a moving feature whose pivot R_ii^2 is below RANK_TAU * lam marks the window
#: as numerically rank-deficient (there one correction of the semi-normal equations leaves an
#: error up to (eps / (ridge RANK_TAU))^2 ~ 1e-10); it is solved by the exact pseudo-inverse
RANK_TAU = 1e4

#: return codes of the solvers (:func:`critic_window_lanes`, :func:`p_window_solve`, ...)
UPDATED, REFACTORED, FALLBACK = 0, 1, 2


@njit()
def pinv_solve(X, head, b, rcond, W):  # type: ignore[no-untyped-def]
    """W = pinv(X^T) b with the singular values <= rcond * s_max dropped (the truncated SVD of
    the "lstsq" solver); window column c (0 newest) is X[:, (head + c) % j]. Returns cond X^T.
    """
    L, j = X.shape
    XT = np.empty((j, L))
    bb = np.empty(j)
    for c in range(j):
        p = (head + c) % j
        bb[c] = b[c]
        for l_ in range(L):
            XT[c, l_] = X[l_, p]
    for l_ in range(L):
        W[l_] = np.nan  # a window that is not finite or whose SVD fails: W = NaN
    for c in range(j):
        for l_ in range(L):
            if not np.isfinite(XT[c, l_]):
                return np.nan
    try:
        U_, sv, Vh = np.linalg.svd(XT, full_matrices=False)
    except Exception:  # LAPACK did not converge
        return np.nan
    r = sv.shape[0]
    cond = sv[0] / sv[r - 1] if sv[r - 1] > 0 else np.inf
    cut = rcond * sv[0]
    for l_ in range(L):
        W[l_] = 0.0
    for t in range(r):
        if sv[t] > cut:
            coef = 0.0
            for c in range(j):
                coef += U_[c, t] * bb[c]
            coef /= sv[t]
            for l_ in range(L):
                W[l_] += Vh[t, l_] * coef
    return cond


@njit()
def _refactor(F, meta, X, head, ridge):  # type: ignore[no-untyped-def]
    """F F^T = G + lam I from scratch (logical order oldest first), lam = ridge * trace G.
    Returns False when a pivot is below lam / 2 or not finite (rounding dominates)."""
    L, j = X.shape
    tr = 0.0
    for c in range(j):
        for l_ in range(L):
            tr += X[l_, c] * X[l_, c]
    lam = ridge * tr if tr > 0.0 else 1.0  # X = 0: any lam > 0 gives W = X z = 0
    meta[META_LAM] = lam
    meta[META_TRACE] = tr
    meta[META_AGE] = 0.0
    ok = True
    for a in range(j):  # row a of the factor (logical a <-> window column j-1-a)
        pa = (head + j - 1 - a) % j
        for c in range(a + 1):
            pc = (head + j - 1 - c) % j
            acc = 0.0
            for l_ in range(L):
                acc += X[l_, pa] * X[l_, pc]
            if a == c:
                acc += lam
            for t in range(c):
                acc -= F[a, t] * F[c, t]
            if a == c:
                if not (acc >= 0.5 * lam):  # also NaN
                    ok = False
                    acc = lam
                F[a, a] = np.sqrt(acc)
            else:
                F[a, c] = acc / F[c, c]
    meta[META_VALID] = 1.0 if ok else 0.0
    meta[META_REFACTORS] += 1.0
    return ok


@njit(error_model="numpy")
def _slide_lanes(F, meta, X, head, dold2, ridge, go, ok, x, g, cs, sn):  # type: ignore[no-untyped-def]
    """Delete the oldest sample (rank-one update of the trailing block) and append the newest
    (window column 0, bordering) in every lane q with go[q] != 0; ok[q] = 1 unless the lane
    broke down or its trace drifted. Lanes are the last axis: F (j, j, G), meta (META_SIZE,
    G), X (L, j, G), dold2 / go / ok / cs / sn (G,), x / g (j, G) work. The other lanes are
    left as they were (their arithmetic runs on whatever they hold, hence IEEE division: no
    exception for a lane that is not updated)."""
    L, j, G = X.shape
    for i in range(j - 1):
        for q in range(G):
            x[i, q] = F[i + 1, 0, q]
    for k in range(j - 1):  # chol(F22 F22^T + x x^T), written shifted up-left by one
        for q in range(G):
            a = F[k + 1, k + 1, q]
            xk = x[k, q]
            r = np.sqrt(a * a + xk * xk)
            ir = 1.0 / r  # the only division on the chain of rotations
            cs[q] = a * ir  # Givens rotation [c s; -s c] taking (a, x_k) to (r, 0)
            sn[q] = xk * ir
            g[k, q] = ir  # 1 / pivot k, for the bordering below
            if go[q] != 0.0:
                F[k, k, q] = r
        for i in range(k + 1, j - 1):
            for q in range(G):
                fk = F[i + 1, k + 1, q]
                fi = cs[q] * fk + sn[q] * x[i, q]
                x[i, q] = cs[q] * x[i, q] - sn[q] * fk
                F[i, k, q] = fi if go[q] != 0.0 else F[i, k, q]
    pn = head % j  # the newest column
    for p in range(j):  # x[p] = X[:, p] . X[:, pn], summed over l in order
        for q in range(G):
            x[p, q] = 0.0
    for l_ in range(L):
        for p in range(j):
            for q in range(G):
                x[p, q] += X[l_, p, q] * X[l_, pn, q]
    for q in range(G):
        sn[q] = 0.0  # |l|^2
    pi = pn  # logical i <-> window column j-1-i, physical (head + j-1-i) mod j
    for i in range(j - 1):  # F l = x (forward substitution), l into the last row
        pi = pi - 1 if pi > 0 else j - 1
        for q in range(G):
            cs[q] = x[pi, q]
        for t in range(i):
            for q in range(G):
                cs[q] -= F[i, t, q] * F[j - 1, t, q]
        for q in range(G):
            v = cs[q] * g[i, q]
            if go[q] != 0.0:
                F[j - 1, i, q] = v
            sn[q] += v * v
    for q in range(G):
        ok[q] = 0.0
        if go[q] == 0.0:
            continue
        lam = meta[META_LAM, q]
        gamma = x[pn, q]
        p = gamma + lam - sn[q]
        tr = meta[META_TRACE, q] + gamma - dold2[q]
        meta[META_TRACE, q] = tr
        meta[META_AGE, q] += 1.0
        if p >= 0.5 * lam:
            F[j - 1, j - 1, q] = np.sqrt(p)
            lt = ridge * tr
            if lt * LAM_BAND >= lam and lt <= lam * LAM_BAND:
                ok[q] = 1.0


@njit(error_model="numpy")
def _factor_solve_lanes(F, X, head, b, W, z, d):  # type: ignore[no-untyped-def]
    """W = X z with F F^T z = b in every lane (last axis; b (j, G) in window order, column 0
    newest); z, d: work (j, G).

    The pivots' reciprocals d are formed once (independent divisions); the forward
    substitution is row-oriented, the backward one column-oriented (row t of F), so that each
    pivot adds one multiply and one multiply-add to the critical path."""
    L, j, G = X.shape
    for t in range(j):
        for q in range(G):
            d[t, q] = 1.0 / F[t, t, q]
    for i in range(j):  # forward, F y = b; logical i <-> window column j-1-i
        for q in range(G):
            z[i, q] = b[j - 1 - i, q]
        for t in range(i):
            for q in range(G):
                z[i, q] -= F[i, t, q] * z[t, q]
        for q in range(G):
            z[i, q] *= d[i, q]
    for t in range(j - 1, -1, -1):  # backward, F^T z = y
        for q in range(G):
            z[t, q] *= d[t, q]
        for i in range(t):
            for q in range(G):
                z[i, q] -= F[t, i, q] * z[t, q]
    for l_ in range(L):
        for q in range(G):
            W[l_, q] = 0.0
    pi = head % j
    for i in range(j):
        pi = pi - 1 if pi > 0 else j - 1
        for l_ in range(L):
            for q in range(G):
                W[l_, q] += X[l_, pi, q] * z[i, q]


@njit()
def ridge_solve(F, meta, X, head, b, ridge, rcond, W, work):  # type: ignore[no-untyped-def]
    """The "ridge" solver: the j-space factor F F^T = X^T X + lam I built from scratch, then
    W = X z (exact truncated-SVD fallback, ``rcond``, when a pivot breaks down). One
    learner: F (j, j), meta (META_SIZE,), X (L, j), b (j,), W (L,), work >= 2 j. Returns
    REFACTORED or FALLBACK."""
    j = X.shape[1]
    if not _refactor(F, meta, X, head, ridge):
        meta[META_FALLBACKS] += 1.0
        pinv_solve(X, head, b, rcond, W)
        return FALLBACK
    _factor_solve_lanes(F[:, :, np.newaxis], X[:, :, np.newaxis], head, b[:, np.newaxis],
                        W[:, np.newaxis], work[:j, np.newaxis], work[j:2 * j, np.newaxis])
    return REFACTORED


# ---------------------------------------------------------------- primal (L-space) variant
@njit()
def _p_refactor(R, meta, X, head, ridge):  # type: ignore[no-untyped-def]
    """R^T R = X X^T + lam I from scratch (upper R, L x L)."""
    L, j = X.shape
    tr = 0.0
    for c in range(j):
        for l_ in range(L):
            tr += X[l_, c] * X[l_, c]
    lam = ridge * tr if tr > 0.0 else 1.0
    meta[META_LAM] = lam
    meta[META_TRACE] = tr
    meta[META_AGE] = 0.0
    ok = True
    for a in range(L):
        for c in range(a, L):
            acc = 0.0
            for t in range(j):
                acc += X[a, t] * X[c, t]
            if a == c:
                acc += lam
            for t in range(a):
                acc -= R[t, a] * R[t, c]
            if a == c:
                if not (acc >= 0.5 * lam):
                    ok = False
                    acc = lam
                R[a, a] = np.sqrt(acc)
            else:
                R[a, c] = acc / R[a, a]
    meta[META_VALID] = 1.0 if ok else 0.0
    meta[META_REFACTORS] += 1.0
    return ok


@njit()
def _p_slide(R, meta, X, head, dold, ridge, work):  # type: ignore[no-untyped-def]
    """Rank-one update with the newest column, downdate with the one that left (dold)."""
    L, j = X.shape
    lam = meta[META_LAM]
    pn = head % j
    x = work[:L]
    gamma = 0.0
    for l_ in range(L):
        x[l_] = X[l_, pn]
        gamma += x[l_] * x[l_]
    for k in range(L):  # update (LINPACK dchud)
        a = R[k, k]
        r = np.sqrt(a * a + x[k] * x[k])
        ir = 1.0 / r
        c = a * ir  # Givens rotation taking (a, x_k) to (r, 0)
        s = x[k] * ir
        R[k, k] = r
        for i in range(k + 1, L):
            rk = R[k, i]
            R[k, i] = c * rk + s * x[i]
            x[i] = c * x[i] - s * rk
    # downdate (LINPACK dchdd): R^T a = dold, alpha = sqrt(1 - |a|^2)
    a_ = work[L:2 * L]
    cs = work[2 * L:3 * L]
    sn = work[3 * L:4 * L]
    nrm = 0.0
    d2 = 0.0
    for i in range(L):
        acc = dold[i]
        d2 += dold[i] * dold[i]
        for t in range(i):
            acc -= R[t, i] * a_[t]
        a_[i] = acc / R[i, i]
        nrm += a_[i] * a_[i]
    tr = meta[META_TRACE] + gamma - d2
    meta[META_TRACE] = tr
    meta[META_AGE] += 1.0
    if not (nrm < 1.0):
        return False
    alpha = np.sqrt(1.0 - nrm)
    for i in range(L - 1, -1, -1):
        scale = alpha + abs(a_[i])
        aa = alpha / scale
        bb = a_[i] / scale
        nn = np.sqrt(aa * aa + bb * bb)
        cs[i] = aa / nn
        sn[i] = bb / nn
        alpha = scale * nn
    for col in range(L):
        xx = 0.0
        for i in range(col, -1, -1):
            t = cs[i] * xx + sn[i] * R[i, col]
            R[i, col] = cs[i] * R[i, col] - sn[i] * xx
            xx = t
    for i in range(L):
        if R[i, i] < 0.0:  # keep a positive diagonal
            for c2 in range(i, L):
                R[i, c2] = -R[i, c2]
        if not (R[i, i] * R[i, i] >= 0.5 * lam):
            return False
    lt = ridge * tr
    return lt * LAM_BAND >= lam and lt <= lam * LAM_BAND


@njit()
def _p_rsolve(R, v, d):  # type: ignore[no-untyped-def]
    """v <- (R^T R)^{-1} v in place, d (L,) = 1 / diag(R) (:func:`_p_factor_solve`)."""
    L = R.shape[0]
    for t in range(L):  # R^T y = v, column-oriented (row t of R, contiguous)
        yt = v[t] * d[t]
        v[t] = yt
        for i in range(t + 1, L):
            v[i] -= R[t, i] * yt
    for i in range(L - 1, -1, -1):  # R w = y
        acc = v[i]
        for t in range(i + 1, L):
            acc -= R[i, t] * v[t]
        v[i] = acc * d[i]


@njit()
def _p_factor_solve(R, meta, X, head, b, W, refine, work):  # type: ignore[no-untyped-def]
    L, j = X.shape
    for l_ in range(L):
        acc = 0.0
        for c in range(j):
            acc += X[l_, (head + c) % j] * b[c]
        W[l_] = acc
    d = work[j + L:j + 2 * L]
    for t in range(L):
        d[t] = 1.0 / R[t, t]
    _p_rsolve(R, W, d)
    lam = meta[META_LAM]
    rr = work[:j]
    v = work[j:j + L]
    for _ in range(refine):  # corrected semi-normal equations
        for c in range(j):
            p = (head + c) % j
            acc = b[c]
            for l_ in range(L):
                acc -= X[l_, p] * W[l_]
            rr[c] = acc
        for l_ in range(L):
            acc = -lam * W[l_]
            for c in range(j):
                acc += X[l_, (head + c) % j] * rr[c]
            v[l_] = acc
        _p_rsolve(R, v, d)
        for l_ in range(L):
            W[l_] += v[l_]


@njit()
def p_window_solve(R, meta, X, head, b, dold, ridge, refactor_every, rcond, W, refine, work):  # type: ignore[no-untyped-def]
    """One learner's sliding-window solve in the L-space form (j > L, or a feature that does
    not move; :func:`critic_window_lanes` picks it): R^T R = X X^T + lam I, rank-one update
    with the newest column, downdate (LINPACK dchdd) with the one that left (``dold``), then
    the semi-normal equations with ``refine`` corrections against X itself."""
    code = UPDATED
    if meta[META_VALID] == 0.0 or meta[META_AGE] + 1.0 >= refactor_every \
            or not _p_slide(R, meta, X, head, dold, ridge, work):
        code = REFACTORED
        if not _p_refactor(R, meta, X, head, ridge):
            meta[META_FALLBACKS] += 1.0
            pinv_solve(X, head, b, rcond, W)
            return FALLBACK
    if ridge * RANK_TAU < 1.0 and _p_degenerate(R, X, meta[META_LAM]):
        # (the factor stays valid for the next step; with ridge * RANK_TAU >= 1 every moving
        # feature would be flagged: there the damped solution is the one wanted)
        meta[META_FALLBACKS] += 1.0
        pinv_solve(X, head, b, rcond, W)
        return FALLBACK
    _p_factor_solve(R, meta, X, head, b, W, refine, work)
    return code


@njit()
def _p_degenerate(R, X, lam):  # type: ignore[no-untyped-def]
    """Whether a feature that moves in the window (a nonzero row of X) has a pivot
    R_ii^2 < RANK_TAU * lam (a feature with dphi = 0 throughout is decoupled exactly)."""
    L, j = X.shape
    for i in range(L):
        if R[i, i] * R[i, i] < RANK_TAU * lam:
            for c in range(j):
                if X[i, c] != 0.0:
                    return True
    return False


@njit(error_model="numpy")
def critic_window_lanes(F, meta, X, head, b, dold, ridge, refactor_every, rcond, W, codes,  # type: ignore[no-untyped-def]
                        dual_ok, active, wk):
    """The sliding-window critic solve of G learners at once (lanes, the last axis): F (f, f,
    G) and meta (META_SIZE, G) the factors (updated in place), X (L, j, G) the windows
    (column c of lane q is X[:, (head + c) % j, q], c = 0 the newest), b (j, G) the
    right-hand sides in window order, ``dold`` (L, G) the feature differences that left the
    windows, W (L, G) the weights out, codes (G,) UPDATED / REFACTORED / FALLBACK, ``active``
    (G,) the lanes to solve (others untouched, W garbage), wk (:func:`lane_work_rows`, G)
    scratch.

    The form is chosen whenever a lane's factor is re-built: the j-space one (F F^T = X^T X +
    lam I) when ``dual_ok``, j = L and every feature moves in the window (then X^T X is
    regular), else the L-space one with one correction (R^T R = X X^T + lam I; any j >= L; a
    feature whose dphi is 0 is decoupled exactly, as in the minimum-norm solution). In the
    j-space form with a singular X^T X the component of b outside range(X^T) would be
    amplified by 1 / lam before X z cancels it, hence the rule. The j-space slide and solve
    run vectorized over the lanes; re-factorizations, fallbacks and the L-space form lane by
    lane (the same functions). Each lane's arithmetic is that of a single learner.
    """
    L, j, G = X.shape
    x, g, z, d = wk[:j], wk[j:2 * j], wk[2 * j:3 * j], wk[3 * j:4 * j]
    go, ok, plan, d2, cs, sn = (wk[4 * j], wk[4 * j + 1], wk[4 * j + 2], wk[4 * j + 3],
                                wk[4 * j + 4], wk[4 * j + 5])
    slide = False
    for q in range(G):  # plan: 0 idle, 1 j-space solve, 2 fallback, 3 L-space form
        go[q] = 0.0
        plan[q] = 0.0
        codes[q] = UPDATED
        if not active[q]:
            continue
        if meta[META_VALID, q] == 0.0 or meta[META_AGE, q] + 1.0 >= refactor_every:
            dual = dual_ok and j == L
            if dual:
                for l_ in range(L):
                    moving = False
                    for c in range(j):
                        if X[l_, c, q] != 0.0:
                            moving = True
                            break
                    if not moving:
                        dual = False
                        break
            meta[META_FORM, q] = 0.0 if dual else 1.0
            meta[META_VALID, q] = 0.0  # re-built below in the chosen form
        if meta[META_FORM, q] != 0.0:
            plan[q] = 3.0
            continue
        plan[q] = 1.0
        if meta[META_VALID, q] != 0.0:
            go[q] = 1.0
            slide = True
            acc = 0.0
            for l_ in range(L):
                acc += dold[l_, q] * dold[l_, q]
            d2[q] = acc
    if slide:
        _slide_lanes(F, meta, X, head, d2, ridge, go, ok, x, g, cs, sn)
    solve = False
    for q in range(G):
        if plan[q] != 1.0:
            continue
        if go[q] == 0.0 or ok[q] == 0.0:
            codes[q] = REFACTORED
            if not _refactor(F[:, :, q], meta[:, q], X[:, :, q], head, ridge):
                meta[META_FALLBACKS, q] += 1.0
                plan[q] = 2.0
                continue
        solve = True
    if solve:
        _factor_solve_lanes(F, X, head, b, W, z, d)
    for q in range(G):
        if plan[q] == 2.0:
            codes[q] = FALLBACK
            pinv_solve(X[:, :, q], head, b[:, q], rcond, W[:, q])
        elif plan[q] == 3.0:
            codes[q] = p_window_solve(F[:, :, q], meta[:, q], X[:, :, q], head, b[:, q],
                                      dold[:, q], ridge, refactor_every, rcond, W[:, q], 1,
                                      wk[:, q])


@njit()
def critic_window(F, meta, X, head, b, dold, ridge, refactor_every, rcond, W, work):  # type: ignore[no-untyped-def]
    """:func:`critic_window_lanes` for one learner with the j-space form allowed (F (L, L),
    meta (META_SIZE,), X (L, j), b (j,), dold (L,), W (L,), work: :func:`work_size`).
    Returns UPDATED, REFACTORED or FALLBACK."""
    L, j = X.shape
    codes = np.empty(1, np.int64)
    active = np.ones(1, np.bool_)
    critic_window_lanes(F[:, :, np.newaxis], meta[:, np.newaxis], X[:, :, np.newaxis], head,
                        b[:, np.newaxis], dold[:, np.newaxis], ridge, refactor_every, rcond,
                        W[:, np.newaxis], codes, True, active,
                        work[:lane_work_rows(L, j), np.newaxis])
    return codes[0]


@njit()
def critic_window_batch(F, meta, X, b, dold, ridge, refactor_every, rcond, W, codes, dual_ok):  # type: ignore[no-untyped-def]
    """:func:`critic_window_lanes` for a stack of learners with the learner axis first (the
    numpy backends; window column 0 newest): F (B, f, f), meta (B, META_SIZE), X (B, L, j),
    b (B, j), dold (B, L), W (B, L), codes (B,); F, meta, W, codes in place."""
    B, L, j = X.shape
    Fl = np.ascontiguousarray(F.transpose(1, 2, 0))
    Ml = np.ascontiguousarray(meta.T)
    Wl = np.empty((L, B))
    active = np.ones(B, np.bool_)
    wk = np.empty((lane_work_rows(L, j), B))
    critic_window_lanes(Fl, Ml, np.ascontiguousarray(X.transpose(1, 2, 0)), 0,
                        np.ascontiguousarray(b.T), np.ascontiguousarray(dold.T), ridge,
                        refactor_every, rcond, Wl, codes, dual_ok, active, wk)
    F[...] = Fl.transpose(2, 0, 1)
    meta[...] = Ml.T
    W[...] = Wl.T


@njit()
def lane_work_rows(L, j):  # type: ignore[no-untyped-def]
    """Rows of the lane scratch ``wk`` of :func:`critic_window_lanes`: 4 j + 6 for the
    vectorized part, 4 (L + j) for a lane in the L-space form."""
    return max(4 * j + 6, 4 * (L + j))


def empty_factor(batch: tuple[int, ...], L: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """(factor, meta) of learners whose window factor is still to be built (validity 0):
    zeros (*batch, f, f) and (*batch, META_SIZE), f = :func:`factor_size`."""
    f = factor_size(L, j)
    return np.zeros(tuple(batch) + (f, f)), np.zeros(tuple(batch) + (META_SIZE,))


def window_step(
    factor: np.ndarray | None, meta: np.ndarray | None, X: np.ndarray, b: np.ndarray,
    d_old: np.ndarray, ridge: float, refactor_every: int, rcond: float, dual_ok: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One critic solve of the numpy learners, pure: (W (..., L), new factor, new meta) from
    the windows X (..., L, j) (column 0 newest), the right-hand sides b (..., j) and the
    columns that left d_old (..., L), any leading batch shape (:func:`critic_window_batch` on
    copies of the factors; ``factor`` None: built at this step)."""
    batch, (L, j) = X.shape[:-2], X.shape[-2:]
    B = int(np.prod(batch)) if batch else 1
    if factor is None or meta is None:
        factor, meta = empty_factor(batch, L, j)
    f = factor_size(L, j)
    F = np.array(factor, dtype=float).reshape(B, f, f)
    M = np.array(meta, dtype=float).reshape(B, META_SIZE)
    W = np.empty((B, L))
    critic_window_batch(F, M, np.ascontiguousarray(np.reshape(X, (B, L, j)), dtype=float),
                        np.ascontiguousarray(np.reshape(b, (B, j)), dtype=float),
                        np.ascontiguousarray(np.reshape(d_old, (B, L)), dtype=float),
                        float(ridge), int(refactor_every), float(rcond), W,
                        np.empty(B, dtype=np.int64), bool(dual_ok))
    return (W.reshape(batch + (L,)), F.reshape(batch + (f, f)),
            M.reshape(batch + (META_SIZE,)))


def factor_counts(meta: np.ndarray) -> dict[str, np.ndarray]:
    """The per-learner re-factorizations and exact fallbacks recorded in the factors' meta
    (``stats["critic_refactors"]``, ``stats["critic_fallbacks"]`` of the learners)."""
    meta = np.asarray(meta)
    return {"critic_refactors": meta[..., META_REFACTORS].astype(int),
            "critic_fallbacks": meta[..., META_FALLBACKS].astype(int)}


def work_size(L: int, j: int) -> int:
    """The length of the scratch array ``work`` of the one-learner solvers."""
    return int(lane_work_rows(int(L), int(j)))


def factor_size(L: int, j: int) -> int:
    """The side of a learner's factor: L (= j when the j-space form is used, j = L)."""
    return int(L)
