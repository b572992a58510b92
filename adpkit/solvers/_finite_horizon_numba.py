r"""Compiled single-state feedback of :func:`adpkit.solvers.finite_horizon.solve_finite_horizon`.

:class:`adpkit.solvers.finite_horizon.CompiledFeedback` evaluates the feedback of
:meth:`FiniteHorizonResult.policy` in one numba-compiled call per state:

1. the gradient matrix at time t: t clipped to [t0, tf], the step j of the weight history
   (:class:`~adpkit.solvers.finite_horizon.PiecewisePolynomial`) with tb_j <= t < tb_{j+1}
   (``bisect_right``; the last step includes tf), local time
   s = (t - (tb_j + tb_{j+1}) / 2) * 2 / (tb_{j+1} - tb_j), and G(t) = sum_k s^k G_jk, where
   G_jk (n, M) = the step's weight coefficients c_jk mapped through the basis gradient
   (:class:`~adpkit.solvers.finite_horizon.FastFeedback` builds G_jk: for sigma_l = x^{E_l},
   d(w^T sigma)/dx_i = sum_l w_l E_li x^{E_l - e_i}, a fixed linear map from w to the
   coefficients of the M distinct gradient monomials x^{D_q}); w(t) = sum_k s^k c_jk, so
   dV/dx(x, t) = G(t) m(x) is the gradient of policy() rearranged (rounding apart);
2. dV/dx = G(t) m(x) with m_q(x) = x^{D_q} (powers by repeated products);
3. g(x) (k(x) for the disturbance) by a small register program: the plant's own numpy ``g``
   traced into a CasADi expression (:func:`adpkit._casadi.trace`, which checks the trace
   against ``g`` at sample states) and its instruction list translated to the operation codes
   below; for a :class:`~adpkit.systems.linear.ContinuousLinearSystem` the program just writes
   the constant B (E), without CasADi;
4. u = -1/2 R^{-1} g^T dV/dx (eq. 14; -1/2 R^{-1} precomputed by the cost's Cholesky solve),
   u_j = -a_j tanh((g^T dV/dx)_j / (2 r_j a_j)) (eq. 23, the tanh-saturated cost), or
   d* = 1/(2 gamma^2) k^T dV/dx (the HJI saddle point; the control of the game is eq. 14/23).

The plant is data (the program), not code: the kernels below are compiled once per machine
(``cache=True``) whatever the plant, basis or weights. A batch with one time (or runs of
equal times) does step 1 once. All of a problem's arrays travel packed in one vector
(:func:`pack`), so one call from Python unboxes two arrays and a float, and a single-state
call allocates once.

This module imports numba at import time; without numba the functions stay plain Python and
:data:`numba` is None (:class:`CompiledFeedback` then raises MissingDependencyError).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from adpkit._numba import njit as _njit
from adpkit._numba import require_numba
from adpkit.errors import NotAvailableError

__all__ = ["feedback1", "feedback_batch", "matrix_program", "pack", "require_numba",
           "traced_program"]


# ----------------------------------------------------------------------------- the program of g
#: operation codes of the register program (instruction = [op, a, b, out])
_NAMES = (
    "INPUT", "OUTPUT", "CONST", "ASSIGN",  # reg[out] = x[a]; g[out] = reg[a]; reg[out] = c[a]
    "ADD", "SUB", "MUL", "DIV", "POW", "CONSTPOW", "ATAN2", "HYPOT", "FMIN", "FMAX",
    "COPYSIGN", "FMOD", "LT", "LE", "EQ", "NE", "AND", "OR", "IF_ELSE_ZERO",
    "NEG", "TWICE", "SQ", "INV", "SQRT", "EXP", "LOG", "EXPM1", "LOG1P", "SIN", "COS", "TAN",
    "ASIN", "ACOS", "ATAN", "SINH", "COSH", "TANH", "ASINH", "ACOSH", "ATANH", "FABS",
    "FLOOR", "CEIL", "SIGN", "ERF", "NOT",
)
OPCODES = {name: i for i, name in enumerate(_NAMES)}


def traced_program(
    fun: Callable[[Any], Any], n: int, rows: int, cols: int, what: str
) -> tuple[np.ndarray, np.ndarray, int]:
    """The register program of the (rows, cols) matrix function ``fun`` (batched numpy,
    (..., n) -> (..., rows, cols)), through its CasADi trace (:func:`adpkit._casadi.trace`,
    checked there against ``fun``). Returns (instructions (N, 4) int64, constants, registers);
    outputs are written row-major into a (rows, cols) matrix."""
    from adpkit._casadi import require_casadi, trace

    ca = require_casadi()
    x = ca.SX.sym("x", n)
    expr = trace(fun, x, what=what)
    if expr.numel() != rows * cols:
        raise NotAvailableError(f"{what} traced to {expr.shape}, expected ({rows}, {cols})")
    F = ca.Function("gain", [x], [ca.densify(ca.reshape(expr, rows * cols, 1))])
    casadi_ops = {int(getattr(ca, "OP_" + name)): code for name, code in OPCODES.items()
                  if hasattr(ca, "OP_" + name)}
    prog, consts = [], []
    for k in range(F.n_instructions()):
        op, ins, outs = int(F.instruction_id(k)), F.instruction_input(k), F.instruction_output(k)
        if op == ca.OP_INPUT:
            prog.append((OPCODES["INPUT"], int(ins[1]), 0, int(outs[0])))
        elif op == ca.OP_OUTPUT:
            flat = int(outs[1])  # column-major (rows, cols), as trace flattens; stored row-major
            prog.append((OPCODES["OUTPUT"], int(ins[0]), 0, (flat % rows) * cols + flat // rows))
        elif op == ca.OP_CONST:
            consts.append(float(F.instruction_constant(k)))
            prog.append((OPCODES["CONST"], len(consts) - 1, 0, int(outs[0])))
        elif op in casadi_ops:
            a = int(ins[0])
            b = int(ins[1]) if len(ins) > 1 else a
            prog.append((casadi_ops[op], a, b, int(outs[0])))
        else:
            raise NotAvailableError(
                f"{what} uses a CasADi operation (code {op}) that the compiled feedback does "
                "not translate; use fast_feedback"
            )
    return (np.array(prog, dtype=np.int64).reshape(-1, 4), np.array(consts, dtype=float),
            max(int(F.sz_w()), 1))


def matrix_program(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The register program writing the constant matrix M (a linear plant's B or E)."""
    M = np.asarray(M, dtype=float)
    cst = OPCODES["CONST"]
    out = OPCODES["OUTPUT"]
    prog = []
    for k in range(M.size):
        prog += [(cst, k, 0, 0), (out, 0, 0, k)]
    return np.array(prog, dtype=np.int64).reshape(-1, 4), M.ravel().copy(), 1


def pack(
    breaks: np.ndarray, gradient_coefficients: np.ndarray, gradient_exponents: np.ndarray,
    cmat: np.ndarray, cvec: np.ndarray, mode: int,
    program: tuple[np.ndarray, np.ndarray, int],
) -> np.ndarray:
    """A problem's arrays as one contiguous float64 vector, read by ``_unpack``: one array
    argument makes a cheaper call from Python.

    data = [header (10), D (M n), instructions (N 4)] (int64, stored bit for bit) followed by
    [tb (S+1), G (S K n M), cmat (m m), cvec (2 m), constants (C)] (float64); header =
    [n, m, S, K, M, max power, mode, N, registers, C]. dV/dx_i(x, t) = sum_k s^k sum_q
    G_jkiq x^{D_q} on step j (the gradient of the polynomial basis folded into the time
    polynomials, FastFeedback's form). mode 0: u = z^T cmat, mode 1: u = -cvec_0 tanh(z /
    cvec_1), with z = g^T dV/dx.
    """
    S, K, n, M = gradient_coefficients.shape
    m = cmat.shape[0]
    D = np.asarray(gradient_exponents, dtype=np.int64).reshape(M, n)
    prog, consts, n_reg = program
    head = [n, m, S, K, M, int(D.max()) if D.size else 0, int(mode), prog.shape[0], n_reg,
            consts.size]
    idata = np.concatenate([np.array(head, dtype=np.int64), D.ravel(), prog.ravel()])
    fdata = np.concatenate([np.ravel(breaks), np.ravel(gradient_coefficients), np.ravel(cmat),
                            np.ravel(cvec), np.ravel(consts)]).astype(np.float64)
    return np.ascontiguousarray(np.concatenate([idata.astype(np.int64).view(np.float64),
                                                fdata]))


# ----------------------------------------------------------------------------- kernels
@_njit()
def _unpack(data):  # type: ignore[no-untyped-def]
    head = data[:10].view(np.int64)
    n, m, S, K, M, maxp, mode = head[0], head[1], head[2], head[3], head[4], head[5], head[6]
    N, n_reg, C = head[7], head[8], head[9]
    D = data[10:10 + M * n].view(np.int64).reshape((M, n))
    o = 10 + M * n
    prog = data[o:o + 4 * N].view(np.int64).reshape((N, 4))
    o += 4 * N
    tb = data[o:o + S + 1]
    o += S + 1
    gcoef = data[o:o + S * K * n * M].reshape((S, K, n, M))
    o += S * K * n * M
    cmat = data[o:o + m * m].reshape((m, m))
    o += m * m
    cvec = data[o:o + 2 * m].reshape((2, m))
    o += 2 * m
    consts = data[o:o + C]
    return n, m, maxp, mode, n_reg, tb, gcoef, cmat, cvec, consts, D, prog


@_njit()
def _run_program(x, prog, consts, reg, out):  # type: ignore[no-untyped-def]
    """Step 3: the register program of g(x) (or k(x)), out (rows cols,) row-major."""
    for k in range(prog.shape[0]):
        op = prog[k, 0]
        a = prog[k, 1]
        o = prog[k, 3]
        if op == 0:  # INPUT
            reg[o] = x[a]
            continue
        if op == 1:  # OUTPUT
            out[o] = reg[a]
            continue
        if op == 2:  # CONST
            reg[o] = consts[a]
            continue
        va = reg[a]
        vb = reg[prog[k, 2]]
        if op == 3:
            r = va
        elif op == 4:
            r = va + vb
        elif op == 5:
            r = va - vb
        elif op == 6:
            r = va * vb
        elif op == 7:
            r = va / vb
        elif op == 8 or op == 9:
            r = va**vb
        elif op == 10:
            r = math.atan2(va, vb)
        elif op == 11:
            r = math.hypot(va, vb)
        elif op == 12:
            r = min(va, vb)
        elif op == 13:
            r = max(va, vb)
        elif op == 14:
            r = math.copysign(va, vb)
        elif op == 15:
            r = np.fmod(va, vb)
        elif op == 16:
            r = 1.0 if va < vb else 0.0
        elif op == 17:
            r = 1.0 if va <= vb else 0.0
        elif op == 18:
            r = 1.0 if va == vb else 0.0
        elif op == 19:
            r = 1.0 if va != vb else 0.0
        elif op == 20:
            r = 1.0 if (va != 0.0 and vb != 0.0) else 0.0
        elif op == 21:
            r = 1.0 if (va != 0.0 or vb != 0.0) else 0.0
        elif op == 22:
            r = vb if va != 0.0 else 0.0
        elif op == 23:
            r = -va
        elif op == 24:
            r = 2.0 * va
        elif op == 25:
            r = va * va
        elif op == 26:
            r = 1.0 / va
        elif op == 27:
            r = math.sqrt(va)
        elif op == 28:
            r = math.exp(va)
        elif op == 29:
            r = math.log(va)
        elif op == 30:
            r = math.expm1(va)
        elif op == 31:
            r = math.log1p(va)
        elif op == 32:
            r = math.sin(va)
        elif op == 33:
            r = math.cos(va)
        elif op == 34:
            r = math.tan(va)
        elif op == 35:
            r = math.asin(va)
        elif op == 36:
            r = math.acos(va)
        elif op == 37:
            r = math.atan(va)
        elif op == 38:
            r = math.sinh(va)
        elif op == 39:
            r = math.cosh(va)
        elif op == 40:
            r = math.tanh(va)
        elif op == 41:
            r = math.asinh(va)
        elif op == 42:
            r = math.acosh(va)
        elif op == 43:
            r = math.atanh(va)
        elif op == 44:
            r = abs(va)
        elif op == 45:
            r = float(math.floor(va))
        elif op == 46:
            r = float(math.ceil(va))
        elif op == 47:
            r = 1.0 if va > 0.0 else (-1.0 if va < 0.0 else va)
        elif op == 48:
            r = math.erf(va)
        else:  # 49 NOT
            r = 1.0 if va == 0.0 else 0.0
        reg[o] = r


@_njit()
def _gradient_at(t, tb, gcoef, Gt):  # type: ignore[no-untyped-def]
    """Step 1: Gt (n, M) = sum_k s^k G_jk at time t (clipped), the step j and local time s
    found as PiecewisePolynomial.segment1 does."""
    S = tb.shape[0] - 1
    tc = min(max(t, tb[0]), tb[S])
    lo = 0
    hi = S + 1
    while lo < hi:  # bisect_right(tb, tc)
        mid = (lo + hi) // 2
        if tc < tb[mid]:
            hi = mid
        else:
            lo = mid + 1
    j = min(max(lo - 1, 0), S - 1)
    s = (tc - 0.5 * (tb[j + 1] + tb[j])) * (2.0 / (tb[j + 1] - tb[j]))
    Gt[:, :] = 0.0
    sk = 1.0
    for k in range(gcoef.shape[1]):
        for i in range(Gt.shape[0]):
            for q in range(Gt.shape[1]):
                Gt[i, q] += sk * gcoef[j, k, i, q]
        sk *= s


@_njit()
def _control(x, Gt, D, maxp, prog, consts, cmat, cvec, mode, work, u):  # type: ignore[no-untyped-def]
    """Steps 2-4 at one state x (n,) with the gradient matrix Gt of step 1; u (m,) out."""
    n = x.shape[0]
    M = D.shape[0]
    m = u.shape[0]
    pw = work[:n * (maxp + 1)].reshape((n, maxp + 1))
    o = n * (maxp + 1)
    mono = work[o:o + M]
    o += M
    gmat = work[o:o + n * m]
    o += n * m
    z = work[o:o + m]
    o += m
    reg = work[o:]
    # 2. dV/dx = Gt m(x), m_q = x^{D_q}, powers of x by repeated products
    for i in range(n):
        pw[i, 0] = 1.0
        for q in range(1, maxp + 1):
            pw[i, q] = pw[i, q - 1] * x[i]
    for q in range(M):
        v = 1.0
        for i in range(n):
            v *= pw[i, D[q, i]]
        mono[q] = v
    # 3. g(x) (or k(x)), row-major (n, m)
    _run_program(x, prog, consts, reg, gmat)
    # 4. z = g^T dV/dx and the greedy input of eq. (14) / (23), or the disturbance
    z[:] = 0.0
    for i in range(n):
        p = 0.0
        for q in range(M):
            p += Gt[i, q] * mono[q]
        for c in range(m):
            z[c] += gmat[i * m + c] * p
    for c in range(m):
        if mode == 1:  # eq. (23): cvec = [a, 2 r a]
            u[c] = -cvec[0, c] * math.tanh(z[c] / cvec[1, c])
        else:  # eq. (14) (cmat = -1/2 R^{-1}) and d* (cmat = I / (2 gamma^2))
            v = 0.0
            for r in range(m):
                v += z[r] * cmat[r, c]
            u[c] = v


@_njit()
def feedback1(x, t, data):  # type: ignore[no-untyped-def]
    """u(x, t), (m,), for one state x (n,) and one time t (ValueError when x has the wrong
    length or x or t is not finite)."""
    n, m, maxp, mode, n_reg, tb, gcoef, cmat, cvec, consts, D, prog = _unpack(data)
    if x.shape[0] != n:
        raise ValueError("the state x has the wrong shape")
    for i in range(n):
        if not math.isfinite(x[i]):
            raise ValueError("the state x is not finite")
    if not math.isfinite(t):
        raise ValueError("the time t is not finite")
    M = D.shape[0]
    # one allocation: u, then G(t) and the scratch of steps 2-4
    buf = np.empty(m + n * M + n * (maxp + 1) + M + n * m + m + n_reg)
    u = buf[:m]
    Gt = buf[m:m + n * M].reshape((n, M))
    _gradient_at(t, tb, gcoef, Gt)
    _control(x, Gt, D, maxp, prog, consts, cmat, cvec, mode, buf[m + n * M:], u)
    return u


@_njit()
def feedback_batch(X, T, data):  # type: ignore[no-untyped-def]
    """u(x_b, t_b), (B, m), for states X (B, n) and times T (B,) or (1,) (one for all); step
    1 is redone only when the time changes from one state to the next."""
    n, m, maxp, mode, n_reg, tb, gcoef, cmat, cvec, consts, D, prog = _unpack(data)
    B = X.shape[0]
    for b in range(B):
        for i in range(X.shape[1]):
            if not math.isfinite(X[b, i]):
                raise ValueError("a state x is not finite")
    for b in range(T.shape[0]):
        if not math.isfinite(T[b]):
            raise ValueError("a time t is not finite")
    M = D.shape[0]
    U = np.empty((B, m))
    work = np.empty(n * (maxp + 1) + M + n * m + m + n_reg)
    Gt = np.empty((n, M))
    one = T.shape[0] == 1
    for b in range(B):
        t = T[0] if one else T[b]
        if b == 0 or (not one and t != T[b - 1]):
            _gradient_at(t, tb, gcoef, Gt)
        _control(X[b], Gt, D, maxp, prog, consts, cmat, cvec, mode, work, U[b])
    return U
