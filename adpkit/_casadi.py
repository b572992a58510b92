"""CasADi bridge: the optional import, and tracing numpy code into CasADi expressions.

:func:`trace` evaluates a batched numpy function on an object array of CasADi ``SX`` scalars,
so code written once with numpy operators and ufuncs (``+ * @ ** sin cos tanh exp``, ``np.stack``,
``np.einsum`` on mixed arrays) becomes a symbolic expression. Code that converts to float
(``np.asarray(x, dtype=float)``) or branches on values cannot be traced; the traced expression
is therefore always compared with the numpy function at sample points, and a mismatch raises
:class:`~adpkit.errors.NotAvailableError` instead of returning a wrong expression.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from adpkit.errors import NotAvailableError, missing_dependency

__all__ = ["check_grid", "require_casadi", "trace"]


def require_casadi() -> Any:
    """The ``casadi`` module, or MissingDependencyError naming the ``bench`` extra."""
    try:
        import casadi
    except ImportError as exc:
        raise missing_dependency("casadi", "bench") from exc
    return casadi


def _symbol_array(x: Any) -> np.ndarray:
    return np.array([x[i] for i in range(int(x.numel()))], dtype=object)


def check_grid(n: int, n_points: int = 5) -> np.ndarray:
    """The deterministic check points of :func:`trace`: a Weyl (Kronecker) sequence in [-1, 1]^n.

    Point j, coordinate i: 2 frac((j + 1) sqrt(p_i)) - 1 with p_i the i-th prime (p_0 = 2), so
    the points are spread over the box, differ in every coordinate, and need no seed.
    """
    primes: list[int] = []
    c = 2
    while len(primes) < n:
        if all(c % p for p in primes):
            primes.append(c)
        c += 1
    alpha = np.sqrt(np.asarray(primes, dtype=float))
    j = np.arange(1, n_points + 1, dtype=float)[:, None]
    return 2.0 * np.mod(j * alpha[None, :], 1.0) - 1.0


def trace(
    fun: Callable[[Any], Any],
    x: Any,
    *,
    check_points: np.ndarray | None = None,
    what: str = "function",
) -> Any:
    """``fun(x)`` as a CasADi SX expression (shape of ``fun``'s output, flattened column-major
    for matrices as CasADi does), for ``x`` an ``SX.sym`` column.

    ``fun`` is batched over leading axes, (..., n) -> (..., *p), as all adpkit code is: it is
    evaluated on a (1, n) object array of the scalars of ``x`` and the batch axis dropped.

    The result is checked against ``fun`` on float inputs at ``check_points`` (default:
    :func:`check_grid`, 5 deterministic points in [-1, 1]^n) to 1e-9 relative.
    """
    ca = require_casadi()
    n = int(x.numel())
    try:
        # evaluated on a batch of one, (1, n): batched code then indexes arrays, never scalars
        out = np.asarray(fun(_symbol_array(x)[None, :]), dtype=object)
        if out.ndim == 0 or out.shape[0] != 1:
            raise TypeError(f"a batched function must keep the leading axis, got {out.shape}")
        out = out[0]
        expr = ca.SX(out.shape[0] if out.ndim else 1, out.shape[1] if out.ndim == 2 else 1)
        if out.ndim > 2:
            raise TypeError(f"output of rank {out.ndim}")
        flat = out.reshape(out.shape[0] if out.ndim else 1, -1)
        for i in range(flat.shape[0]):
            for j in range(flat.shape[1]):
                expr[i, j] = ca.SX(flat[i, j])
    except NotAvailableError:
        raise
    except Exception as exc:  # numpy/casadi raise many kinds on untraceable code
        raise NotAvailableError(
            f"cannot trace {what} into CasADi ({type(exc).__name__}: {exc}); write it with "
            "numpy operators and ufuncs only (no float conversion, no value branches)"
        ) from exc
    pts = check_grid(n) if check_points is None else check_points
    F = ca.Function("traced", [x], [expr])
    for p in np.atleast_2d(pts):
        ref = np.asarray(fun(np.asarray(p, dtype=float)), dtype=float)
        got = np.asarray(F(p), dtype=float).reshape(ref.shape)
        scale = max(1.0, float(np.max(np.abs(ref))) if ref.size else 1.0)
        if not np.all(np.isfinite(got)) or np.max(np.abs(got - ref), initial=0.0) > 1e-9 * scale:
            raise NotAvailableError(
                f"tracing {what} into CasADi gave a different value at x = {p.tolist()} "
                "(the code converts to float or branches on values); write it with numpy "
                "operators and ufuncs only"
            )
    return expr
