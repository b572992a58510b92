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

__all__ = ["require_casadi", "trace"]


def require_casadi() -> Any:
    """The ``casadi`` module, or MissingDependencyError naming the ``bench`` extra."""
    try:
        import casadi
    except ImportError as exc:
        raise missing_dependency("casadi", "bench") from exc
    return casadi


def _symbol_array(x: Any) -> np.ndarray:
    return np.array([x[i] for i in range(int(x.numel()))], dtype=object)


def trace(
    fun: Callable[[Any], Any],
    x: Any,
    *,
    check_points: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
    what: str = "function",
) -> Any:
    """``fun(x)`` as a CasADi SX expression (shape of ``fun``'s output, flattened column-major
    for matrices as CasADi does), for ``x`` an ``SX.sym`` column.

    The result is checked against ``fun`` on float inputs at ``check_points`` (default: 5
    points uniform in [-1, 1]^n drawn from ``rng``, default ``default_rng(0)``: a fixed check
    set, not a random result) to 1e-9 relative.
    """
    ca = require_casadi()
    n = int(x.numel())
    try:
        out = np.asarray(fun(_symbol_array(x)), dtype=object)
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
    gen = np.random.default_rng(0) if rng is None else rng
    pts = gen.uniform(-1.0, 1.0, size=(5, n)) if check_points is None else check_points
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
