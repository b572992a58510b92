"""The sample loop of :meth:`adpkit.learners.identifier.NNIdentifier.fit` (``method="lms"``),
compiled with numba (``cache=True``; plain Python without numba).

The step is :func:`adpkit.learners.identifier.lms_step` itself, compiled here (one source of
the laws (5)-(9)), and the record of (10) is :func:`~adpkit.learners.identifier.lyapunov_value`;
the loop around them does what the numpy backend's loop does: the episode resets and the
records. numba's cache does not see changes of those functions in identifier.py, so this
module's cache is dropped when that file changes (:func:`adpkit._numba.drop_stale_cache`).
"""

from __future__ import annotations

import numpy as np

from adpkit._numba import drop_stale_cache, njit
from adpkit.learners import identifier
from adpkit.learners.identifier import lms_step as _lms_step
from adpkit.learners.identifier import lyapunov_value as _lyapunov_value

lms_step = njit()(_lms_step)
lyapunov_value = njit()(_lyapunov_value)


@njit()
def lms_fit(S, Xn, W, lam, xt, keep, keep_wrap, E, alpha_s, beta_s, C_s, bound, Wid, xts,  # type: ignore[no-untyped-def]
            lams, lyap):
    """E passes of (5)-(9) over the samples S (T, L) sigma(z_k), Xn (T, n) x_{k+1}, from W (L, n),
    lam, xt (n,). keep (T,) bool: sample t continues the episode (else x_tilde_t = 0; keep[0]
    for the first pass, ``keep_wrap`` for t = 0 of later ones). Fills xts (E T, n) x_tilde_{k+1},
    lams[1:] lambda_{k+1} and, when Wid (L, n) is not empty, lyap[1:] L_{k+1} of (10).

    Returns (done, W, lam, xt, err): the updates performed, the last good state, and the
    ||x_tilde|| of the step that diverged (done < E T; not finite, above ``bound``, or lambda
    not finite), 0 otherwise.
    """
    T, n = Xn.shape
    done = 0
    for e in range(E):
        for t in range(T):
            if not (keep[t] if e == 0 or t > 0 else keep_wrap):
                xt = np.zeros(n)
            W2, lam2, xt2, err = lms_step(W, lam, xt, S[t], Xn[t], alpha_s, beta_s, C_s)
            if not (np.isfinite(err) and err <= bound and np.isfinite(lam2)):
                return done, W, lam, xt, err
            W, lam, xt = W2, lam2, xt2
            i = e * T + t
            xts[i] = xt
            lams[i + 1] = lam
            if Wid.size:  # NNIdentifier.lyapunov with ideal lambda 0
                lyap[i + 1] = lyapunov_value(W, lam, xt, Wid, 0.0, alpha_s, beta_s)
            done = i + 1
    return done, W, lam, xt, 0.0


if hasattr(lms_fit, "py_func"):  # compiled: lms_step comes from identifier.py
    drop_stale_cache(lms_fit, identifier.__file__)
