r"""Sliding-window critic solve (26) of :class:`~adpkit.learners.online_tracker.OnlineTracker`
(``solver="window"``, issue 12), compiled with numba (``cache=True``) when it is installed.

The tracker's (26) is a deliberately regularized solve (its "lstsq" solver drops singular values
below 0.1 s_max), so "window" solves the Tikhonov-damped system of
:mod:`adpkit.learners._sliding_ls` with a LARGE relative weight (``ridge`` ~ 1e-2, not the
regulator's 1e-15):

    W = (X X^T + lam I)^{-1} X b,  lam = ridge * trace(X^T X),  b = alpha_ec E^T - Y^T,

in its L-space form (R^T R = X X^T + lam I carried by a rank-one update with the newest dphi and
a downdate with the one that left, LINPACK dchud/dchdd, then the corrected semi-normal
equations); the bias unit's row of X is 0 and decouples exactly (weight 0, as in the
minimum-norm solution). The building blocks are those of :mod:`adpkit.learners._sliding_ls`
(one source of the factor math). What differs from its ``p_window_solve`` is only that the
exact-pseudo-inverse fallback for a numerically rank-deficient window (a pivot below
``RANK_TAU`` lam, meant for a tiny ridge) is not taken: with ridge * RANK_TAU >= 1 it would fire
on every step, and the damped solution is the one wanted. The truncated SVD (``rcond``) remains
the fallback where a fresh factor breaks down (a non-finite window).

numba's cache does not see changes of the callees in ``_sliding_ls``: after editing that module,
touch this one so that the kernel is compiled again.
"""

from __future__ import annotations

import numpy as np

from adpkit.learners._sliding_ls import (
    FALLBACK,
    META_AGE,
    META_FALLBACKS,
    META_FORM,
    META_VALID,
    REFACTORED,
    UPDATED,
    _p_factor_solve,
    _p_refactor,
    _p_slide,
    njit,
    pinv_solve,
)


@njit()
def tracker_window_batch(R, meta, X, b, dold, ridge, refactor_every, rcond, W, codes):  # type: ignore[no-untyped-def]
    """(26) for a stack of learners: R (B, L, L) and meta (B, META_SIZE) their factors (updated
    in place), X (B, L, j) the windows (column 0 newest), b (B, j) the right-hand sides, dold
    (B, L) the columns that left, W (B, L) out, codes (B,) UPDATED, REFACTORED or FALLBACK."""
    L, j = X.shape[1], X.shape[2]
    work = np.empty(4 * (L + j))
    for i in range(X.shape[0]):
        Ri, mi, Xi = R[i], meta[i], X[i]
        mi[META_FORM] = 1.0  # the L-space form, always
        code = UPDATED
        if mi[META_VALID] == 0.0 or mi[META_AGE] + 1.0 >= refactor_every \
                or not _p_slide(Ri, mi, Xi, 0, dold[i], ridge, work):
            code = REFACTORED
            if not _p_refactor(Ri, mi, Xi, 0, ridge):
                mi[META_FALLBACKS] += 1.0
                pinv_solve(Xi, 0, b[i], rcond, W[i])
                codes[i] = FALLBACK
                continue
        _p_factor_solve(Ri, mi, Xi, 0, b[i], W[i], 1, work)
        codes[i] = code
