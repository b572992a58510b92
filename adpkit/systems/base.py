"""Control-affine systems, their Jacobians, and the system check.

Discrete time (DT):   x_{k+1} = f(x_k) + g(x_k) u_k
Continuous time (CT): xdot   = f(x) + g(x) u (+ k(x) d for games)

A system is a description: it holds parameters only. Time, state and learned weights live
elsewhere. Every method is batched over leading axes: x (..., n) -> f (..., n), g (..., n, m).

The dynamics are written once, as numpy code for f and g (and k). Write them with
:func:`as_state` instead of ``np.asarray(x, dtype=float)`` and build arrays with the input's
dtype (``np.zeros(shape, dtype=x.dtype)``, ``np.stack``): the same code then runs on float
arrays, on complex arrays (complex-step Jacobians) and on object arrays of CasADi symbols
(:func:`adpkit._casadi.trace`, used by the NLP oracle).

Jacobians (df/dx, dg/dx and the Jacobian of the dynamics in x and u) come from analytic code
where a system overrides :meth:`~ControlAffineSystem.f_jacobian` /
:meth:`~ControlAffineSystem.g_jacobian`, otherwise from :func:`automatic_jacobian`: the
complex step (Squire & Trapp, SIAM Rev. 40 (1998) 110-112)

    dF/dx_i = Im F(x + i h e_i) / h,   h = 1e-20,

exact to rounding for real-analytic numpy code, with central differences (step 1e-6) as the
stated fallback when the code is not complex-safe (it raises on complex input or converts it
to float). :func:`check_system` checks the method in use against an
independent one.
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit._linalg import as_generator
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis
from adpkit.errors import AdpkitError, InvalidParameterError, ShapeError

#: complex-step size h: far below rounding, so Im F(x + i h e) / h is exact to rounding
COMPLEX_STEP = 1e-20
#: central-difference step of :func:`numerical_jacobian` (absolute)
CENTRAL_STEP = 1e-6

_EINSUM_GU = "...ij,...j->...i"


class JacobianMismatchError(AdpkitError, ValueError):
    """A system's Jacobian disagrees with an independent computation (see check_system)."""


def as_state(x: Any) -> Any:
    """``x`` as a numpy array for dynamics code: float, except complex and object arrays.

    Complex arrays (complex-step differentiation) and object arrays (CasADi symbols, see
    :func:`adpkit._casadi.trace`) pass through unchanged; anything else becomes float64.
    Use it in ``f``/``g``/``k`` where ``np.asarray(x, dtype=float)`` would discard them.
    """
    arr = np.asarray(x)
    if arr.dtype == object or np.iscomplexobj(arr):
        return arr
    return arr.astype(float, copy=False)


def zeros_like_state(x: Any, shape: tuple[int, ...]) -> Any:
    """``np.zeros(x.shape[:-1] + shape)`` with the dtype of ``x`` (float, complex or object)."""
    return np.zeros(x.shape[:-1] + tuple(shape), dtype=x.dtype)


class ControlAffineSystem(ABC):
    """Common interface of DT and CT control-affine systems.

    Subclasses define ``n_states``, ``n_inputs``, :meth:`f` and :meth:`g` (and :meth:`k` for
    games). Analytic Jacobians (:meth:`f_jacobian`, :meth:`g_jacobian`) are optional: the
    defaults use :func:`automatic_jacobian` (complex step, central differences as the
    fallback), and :func:`check_system` checks either against an independent method.
    """

    n_states: int
    n_inputs: int
    #: number of disturbance inputs (0 when the system has no k(x))
    n_disturbances: int = 0

    @abstractmethod
    def f(self, x: FloatArray) -> FloatArray:
        """Drift, shape (..., n)."""

    @abstractmethod
    def g(self, x: FloatArray) -> FloatArray:
        """Input matrix, shape (..., n, m)."""

    def k(self, x: FloatArray) -> FloatArray:
        """Disturbance input matrix, shape (..., n, q); only for systems with disturbances."""
        raise NotImplementedError(f"{type(self).__name__} has no disturbance input k(x)")

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        """df/dx, shape (..., n, n): analytic where a subclass overrides it, else
        :func:`automatic_jacobian` (complex step; central differences if not complex-safe)."""
        return automatic_jacobian(self.f, as_float_array("x", x))[0]

    def g_jacobian(self, x: FloatArray) -> FloatArray:
        """dg/dx, shape (..., n, m, n), entry [..., i, j, l] = d g_ij / d x_l: analytic where a
        subclass overrides it, else :func:`automatic_jacobian`."""
        return automatic_jacobian(self.g, as_float_array("x", x))[0]

    def dynamics_jacobian(self, x: ArrayLike, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Jacobians of the dynamics F(x, u) (the DT map or the CT vector field) at (x, u).

        For F = f(x) + g(x) u:  dF/dx = df/dx + sum_j dg_{:, j}/dx u_j  (..., n, n) and
        dF/du = g(x)  (..., n, m), from :meth:`f_jacobian` and :meth:`g_jacobian`.
        """
        xs, us = self._check_xu(x, u)
        A = self.f_jacobian(xs) + np.einsum("...ijl,...j->...il", self.g_jacobian(xs), us)
        B = np.broadcast_to(self.g(xs), xs.shape[:-1] + (self.n_states, self.n_inputs))
        return np.asarray(A, dtype=float), np.array(B, dtype=float)

    def rhs(self, x: ArrayLike, u: ArrayLike, d: ArrayLike | None = None) -> FloatArray:
        """f(x) + g(x) u (+ k(x) d), batched (float, complex and object arrays alike)."""
        xs, us = self._check_xu(x, u)
        out = self.f(xs) + np.einsum(_EINSUM_GU, self.g(xs), us)
        if d is not None:
            ds = as_state(d)
            check_last_axis("d", ds, self.n_disturbances)
            out = out + np.einsum(_EINSUM_GU, self.k(xs), ds)
        return out

    def _check_xu(self, x: ArrayLike, u: ArrayLike) -> tuple[Any, Any]:
        xs, us = as_state(x), as_state(u)
        check_last_axis("x", xs, self.n_states)
        check_last_axis("u", us, self.n_inputs)
        return xs, us


class DiscreteTimeSystem(ControlAffineSystem):
    """x_{k+1} = f(x_k) + g(x_k) u_k."""

    time_domain = "discrete"

    def step(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """One step of the map, batched: x (..., n), u (..., m) -> x+ (..., n)."""
        return self.rhs(x, u)


class ContinuousTimeSystem(ControlAffineSystem):
    """xdot = f(x) + g(x) u (+ k(x) d)."""

    time_domain = "continuous"

    def xdot(self, x: ArrayLike, u: ArrayLike, d: ArrayLike | None = None) -> FloatArray:
        """Vector field, batched."""
        return self.rhs(x, u, d)


def numerical_jacobian(
    fun: Callable[[FloatArray], Any], x: ArrayLike, eps: float = CENTRAL_STEP
) -> FloatArray:
    """Central-difference Jacobian of a batched map ``fun`` (step ``eps``, error O(eps^2)).

    ``fun`` maps ``(..., n) -> (..., *p)``; the result has shape ``(..., *p, n)``.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    cols = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        cols.append((np.asarray(fun(x + e)) - np.asarray(fun(x - e))) / (2 * eps))
    return np.stack(cols, axis=-1)


def five_point_jacobian(
    fun: Callable[[FloatArray], Any], x: ArrayLike, eps: float = 1e-3
) -> FloatArray:
    """Fourth-order central-difference Jacobian (stencil -2, -1, 1, 2; error O(eps^4)).

    A reference independent of :func:`numerical_jacobian` (other formula, other step), used by
    :func:`check_system` when the code is not complex-safe.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    cols = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        fp1, fm1 = np.asarray(fun(x + e)), np.asarray(fun(x - e))
        fp2, fm2 = np.asarray(fun(x + 2 * e)), np.asarray(fun(x - 2 * e))
        cols.append((8 * (fp1 - fm1) - (fp2 - fm2)) / (12 * eps))
    return np.stack(cols, axis=-1)


class _NotComplexSafe(Exception):
    """The code cannot be evaluated faithfully on complex input."""


def complex_step_jacobian(
    fun: Callable[[Any], Any], x: ArrayLike, h: float = COMPLEX_STEP
) -> FloatArray:
    """Complex-step Jacobian Im fun(x + i h e_i) / h of a batched map, shape ``(..., *p, n)``.

    Exact to rounding for real-analytic code written with numpy operators and ufuncs. Raises
    :class:`~adpkit.errors.InvalidParameterError` when the code is not complex-safe: it raises
    on complex input, warns that it discards the imaginary part (``np.asarray(x, dtype=float)``
    does), or its complex evaluation differs from its float one. A real output (a constant
    g, say) has derivative zero. Code using ``abs``, ``np.real`` or comparisons on the
    state passes these tests but gives wrong derivatives: :func:`check_system` catches that.
    """
    x = np.asarray(x, dtype=float)
    try:
        return _complex_step(fun, x, h)
    except _NotComplexSafe as exc:
        raise InvalidParameterError(f"the function is not complex-safe: {exc}") from exc


def _complex_step(fun: Callable[[Any], Any], x: FloatArray, h: float) -> FloatArray:
    n = x.shape[-1]
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        try:
            ref = np.asarray(fun(x))
            base = np.asarray(fun(x.astype(complex)))
            if base.shape != ref.shape or not np.allclose(
                base.real, ref, rtol=1e-12, atol=1e-300, equal_nan=True
            ) or np.any(base.imag != 0):
                raise _NotComplexSafe("its complex evaluation differs from its float one")
            cols = []
            for i in range(n):
                z = x.astype(complex)
                z[..., i] += 1j * h
                cols.append(np.asarray(fun(z)).imag / h)
        except _NotComplexSafe:
            raise
        except Exception as exc:  # numpy raises many kinds on complex-unsafe code
            raise _NotComplexSafe(f"{type(exc).__name__}: {exc}") from exc
    return np.stack(cols, axis=-1)


def automatic_jacobian(
    fun: Callable[[Any], Any], x: ArrayLike
) -> tuple[FloatArray, str]:
    """Jacobian of a batched map and the method that gave it: ``(J, method)``.

    ``method`` is ``"complex-step"`` (:func:`complex_step_jacobian`, exact to rounding) where
    the code is complex-safe, else ``"central-difference"`` (:func:`numerical_jacobian`, step
    1e-6, error O(1e-12 |F'''|) + O(1e-10 |F|)).
    """
    x = np.asarray(x, dtype=float)
    try:
        return _complex_step(fun, x, COMPLEX_STEP), "complex-step"
    except _NotComplexSafe:
        return numerical_jacobian(fun, x), "central-difference"


def _overrides(system: object, name: str) -> bool:
    return getattr(type(system), name) is not getattr(ControlAffineSystem, name)


@dataclass(frozen=True)
class SystemCheck:
    """Outcome of :func:`check_system`.

    Attributes
    ----------
    f_jacobian_error, g_jacobian_error : float
        max |J_used - J_reference| over the check states, for df/dx and dg/dx.
    shapes_ok : bool
        f, g (and k) have the documented shapes (always True: a wrong shape raises).
    f_jacobian_method, g_jacobian_method : str
        The method the system uses: ``"analytic"`` (overridden), ``"complex-step"`` or
        ``"central-difference"`` (see :func:`automatic_jacobian`).
    f_reference_method, g_reference_method : str
        The independent method compared with: ``"complex-step"``, ``"central-difference"``
        or ``"five-point-stencil"``.
    f_tolerance, g_tolerance : float
        The largest allowed error: ``atol`` plus, for a finite-difference reference, its
        estimated error (see :func:`check_system`).
    """

    f_jacobian_error: float
    shapes_ok: bool
    g_jacobian_error: float = 0.0
    f_jacobian_method: str = ""
    g_jacobian_method: str = ""
    f_reference_method: str = ""
    g_reference_method: str = ""
    f_tolerance: float = 0.0
    g_tolerance: float = 0.0


def check_system(
    system: ControlAffineSystem,
    x: ArrayLike | None = None,
    rng: np.random.Generator | int | None = None,
    atol: float = 1e-5,
) -> SystemCheck:
    """Check a system's shapes, and its Jacobians against an independent method.

    Parameters
    ----------
    system : the system to check.
    x : (..., n) states to check at; default 7 states uniform in [-1, 1]^n drawn from ``rng``.
    rng : numpy Generator or int seed; required when ``x`` is not given (nothing is seeded
        silently).
    atol : absolute tolerance on the Jacobian error.

    The method in use (analytic, complex step or central differences) is compared with an
    independent one:

    - analytic vs complex step where the code is complex-safe (both exact to rounding:
      allowed error ``atol``), else vs central differences;
    - complex step vs central differences;
    - central differences (step h = 1e-6) vs the fourth-order five-point stencil (step 1e-3).

    A central-difference reference D_h is allowed its estimated error on top of ``atol``:
    |D_h - D_2h| (three times its O(h^2) truncation error) plus 8 eps_mach max|F| / h
    (rounding).

    Returns
    -------
    SystemCheck
        The errors, the methods compared and the tolerances.

    Raises
    ------
    ShapeError
        f, g or k has the wrong shape.
    JacobianMismatchError
        A Jacobian differs from the reference by more than its tolerance.
    InvalidParameterError
        Neither ``x`` nor ``rng`` was given.
    """
    if x is None:
        if rng is None:
            raise InvalidParameterError(
                "check_system needs the states x or an rng (Generator or int seed) to draw "
                "them from; nothing is seeded silently"
            )
        x = as_generator(rng).uniform(-1, 1, size=(7, system.n_states))
    x = as_float_array("x", x)
    n, m = system.n_states, system.n_inputs
    check_last_axis("x", x, n)
    fx, gx = np.asarray(system.f(x)), np.asarray(system.g(x))
    if fx.shape != x.shape:
        raise ShapeError(f"f(x) must have shape {x.shape}, got {fx.shape}")
    if gx.shape != x.shape[:-1] + (n, m):
        raise ShapeError(f"g(x) must have shape {x.shape[:-1] + (n, m)}, got {gx.shape}")
    if system.n_disturbances:
        kx = np.asarray(system.k(x))
        q = system.n_disturbances
        if kx.shape != x.shape[:-1] + (n, q):
            raise ShapeError(f"k(x) must have shape {x.shape[:-1] + (n, q)}, got {kx.shape}")
    f_res = _compare_jacobian(system, "f", x, atol, (n, n))
    g_res = _compare_jacobian(system, "g", x, atol, (n, m, n))
    return SystemCheck(
        f_jacobian_error=f_res[0],
        shapes_ok=True,
        g_jacobian_error=g_res[0],
        f_jacobian_method=f_res[1],
        g_jacobian_method=g_res[1],
        f_reference_method=f_res[2],
        g_reference_method=g_res[2],
        f_tolerance=f_res[3],
        g_tolerance=g_res[3],
    )


def _compare_jacobian(
    system: ControlAffineSystem, which: str, x: FloatArray, atol: float, shape: tuple[int, ...]
) -> tuple[float, str, str, float]:
    """(error, method used, reference method, tolerance) for df/dx or dg/dx."""
    fun = getattr(system, which)
    jac_name = f"{which}_jacobian"
    if _overrides(system, jac_name):
        used, method = np.asarray(getattr(system, jac_name)(x)), "analytic"
    else:
        used, method = automatic_jacobian(fun, x)
    want = x.shape[:-1] + shape
    if used.shape != want:
        raise ShapeError(f"{jac_name}(x) must have shape {want}, got {used.shape}")
    if method == "central-difference":
        ref, ref_method, slack = five_point_jacobian(fun, x), "five-point-stencil", None
    else:
        try:
            if method == "complex-step":
                raise _NotComplexSafe("the method in use is the complex step")
            ref, ref_method, slack = _complex_step(fun, x, COMPLEX_STEP), "complex-step", 0.0
        except _NotComplexSafe:
            ref, ref_method, slack = numerical_jacobian(fun, x), "central-difference", None
    if slack is None:
        h = CENTRAL_STEP
        coarse = numerical_jacobian(fun, x, eps=2 * h)
        fine = ref if ref_method == "central-difference" else numerical_jacobian(fun, x)
        scale = float(np.max(np.abs(np.asarray(fun(x)))))
        slack = float(np.max(np.abs(fine - coarse))) + 8 * np.finfo(float).eps * scale / h
    tol = atol + slack
    err = float(np.max(np.abs(used - ref), initial=0.0))
    if not err <= tol:
        raise JacobianMismatchError(
            f"{type(system).__name__}.{jac_name} ({method}) differs from the {ref_method} "
            f"Jacobian by {err:.3g} > tolerance {tol:.3g}"
        )
    return err, method, ref_method, float(tol)
