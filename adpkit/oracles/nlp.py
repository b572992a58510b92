"""Direct-method NLP reference for fixed-final-time CT optimal control (CasADi + IPOPT).

Problem (seed-spec S1-02, with W(u) of S1-09 for bounded inputs):

    min_u  J = phi(x(tf)) + int_0^tf [Q(x) + W(u)] dt
    s.t.   xdot = f(x) + g(x) u,   x(0) = x0,   |u_i| <= a_i (TanhSaturatedCost only)

with Q(x) = x^T Q x, W(u) = u^T R u (QuadraticCost) or the tanh non-quadratic
W(u) = sum_i 2 r_i a_i [u_i atanh(u_i/a_i) + a_i/2 ln(1 - u_i^2/a_i^2)] (TanhSaturatedCost, eq. 22),
and phi(x) = x^T S x (``terminal_weight`` S) or a symbolic ``terminal_cost(x)``.

Transcriptions (``method``):

- ``"multiple_shooting"``: N intervals of length h = tf/N, a piecewise-constant input per interval,
  the state and the running cost integrated by RK4 with ``rk4_substeps`` steps per interval;
  continuity X_{k+1} = F(X_k, U_k) as equality constraints.
- ``"collocation"``: Legendre-Gauss-Radau direct collocation of degree ``degree`` on each interval,
  with the state polynomial through X_k and d collocation states, an input value at every
  collocation point (so u varies inside an interval), the cost by the Radau quadrature weights.
  Its error decays much faster with N than multiple shooting with a zero-order hold.

The cost reported is the NLP objective, an upper-bound-like approximation of the CT optimum whose
discretisation error vanishes as N grows (O(h^2) for the shooting zero-order hold in the LQ test).

How the dynamics reach CasADi: the user writes f and g once, in numpy. The right-hand side
f(x) + g(x) u is taken, in this order, from

1. ``casadi_rhs=callable(x, u) -> xdot``, if given: x and u are CasADi column vectors (n, 1)
   and (m, 1); return an (n, 1) expression (optional: for dynamics the tracer cannot read);
2. ``ContinuousLinearSystem``: A x + B u directly;
3. tracing: ``system.xdot(x, u)`` is evaluated on object arrays of CasADi ``SX`` scalars by
   :func:`adpkit._casadi.trace`, which compares the expression with the numpy code at
   deterministic check points and refuses a mismatch. Numpy code written with operators and
   ufuncs traces (write ``adpkit.systems.base.as_state(x)``, not ``np.asarray(x, dtype=float)``);
4. otherwise (code that converts to float or branches on values): a ``casadi.Callback`` that
   evaluates the numpy ``system.xdot`` and gives IPOPT its Jacobian from
   ``system.dynamics_jacobian`` (analytic, else the complex step, else central differences:
   see :mod:`adpkit.systems.base`). The NLP is then built with MX symbols and IPOPT uses a
   limited-memory (L-BFGS) Hessian, as a callback has no second derivatives;
   ``NLPResult.rhs_source`` says which one was used.

CasADi is in the ``bench`` extra; it is imported lazily and its absence raises
:class:`MissingDependencyError` naming the extra.

Reference: J. T. Betts, *Practical Methods for Optimal Control Using Nonlinear Programming*, SIAM;
J. A. E. Andersson et al., "CasADi", Math. Prog. Comp. 11 (2019).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._casadi import require_casadi, trace
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, as_symmetric, check_option, check_positive, check_psd
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    ConvergenceWarning,
    InvalidParameterError,
    NotAvailableError,
    ShapeError,
)
from adpkit.systems.base import ContinuousTimeSystem
from adpkit.systems.linear import ContinuousLinearSystem

Method = Literal["multiple_shooting", "collocation"]
_METHODS = ("multiple_shooting", "collocation")


#: IPOPT return statuses counted as a converged solve
ACCEPTED_STATUSES = (
    "Solve_Succeeded",
    "Solved_To_Acceptable_Level",
    "Search_Direction_Becomes_Too_Small",
)


def _casadi() -> Any:
    return require_casadi()


@dataclass(frozen=True)
class NLPResult:
    """Solution of :func:`solve_ocp_nlp`.

    Attributes
    ----------
    cost : float
        Optimal objective J = phi(x(tf)) + int_0^tf Q(x) + W(u) dt of the transcribed problem.
    running_cost, terminal_cost : float
        The two parts of ``cost``.
    t : (N+1,) mesh times t_k = k tf / N.
    states : (N+1, n) states at the mesh times.
    input_times : (N,) interval start times (shooting) or (N d,) collocation times.
    inputs : (N, m) or (N d, m) the inputs at ``input_times`` (zero-order hold for shooting).
    solve_time : float
        Wall-clock seconds of the IPOPT solve (building the NLP excluded).
    build_time : float
        Wall-clock seconds to build the NLP and the solver.
    success : bool
        IPOPT's status is one of ``ACCEPTED_STATUSES``: solved, solved to the acceptable level, or
        "Search_Direction_Becomes_Too_Small" (converged to rounding: typical when an input sits
        on its bound, where dW/du is unbounded).
    status : str
        IPOPT return status.
    iterations : int
        IPOPT iteration count.
    method : str
        The transcription used.
    rhs_source : str
        Where the dynamics came from: ``"casadi_rhs"``, ``"linear"``, ``"traced"`` (the numpy
        f and g traced into SX) or ``"callback"`` (numpy callback, L-BFGS Hessian).
    """

    cost: float
    running_cost: float
    terminal_cost: float
    t: FloatArray
    states: FloatArray
    input_times: FloatArray
    inputs: FloatArray
    solve_time: float
    build_time: float
    success: bool
    status: str
    iterations: int
    method: str
    rhs_source: str

    def input_at(self, t: ArrayLike) -> FloatArray:
        """Open-loop input at times ``t`` (...,) -> (..., m).

        Zero-order hold for multiple shooting; for collocation the input of the interval's
        collocation point nearest from the right (a zero-order hold on the collocation times).
        """
        t = np.asarray(t, dtype=float)
        idx = np.searchsorted(self.input_times, t, side="right") - 1
        if self.method == "collocation":
            idx = np.searchsorted(self.input_times, t, side="left")
        idx = np.clip(idx, 0, self.input_times.shape[0] - 1)
        return self.inputs[idx]


def _rhs_function(
    ca: Any, system: Any, casadi_rhs: Callable[..., Any] | None
) -> tuple[Any, str, Any]:
    """(casadi.Function rhs(x, u), its source, the callback to keep alive or None)."""
    n, m = int(system.n_states), int(system.n_inputs)
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u", m)
    if casadi_rhs is not None:
        xdot, source = casadi_rhs(x, u), "casadi_rhs"
    elif isinstance(system, ContinuousLinearSystem):
        xdot, source = ca.mtimes(ca.DM(system.A), x) + ca.mtimes(ca.DM(system.B), u), "linear"
    elif not isinstance(system, ContinuousTimeSystem):
        raise InvalidParameterError(
            f"system must be a ContinuousTimeSystem (numpy f and g), got "
            f"{type(system).__name__}; or pass casadi_rhs=lambda x, u: <casadi expression of "
            "f(x) + g(x) u> (x: (n, 1), u: (m, 1) CasADi symbols)"
        )
    else:
        z = ca.SX.sym("z", n + m)
        try:
            expr = trace(_StackedXdot(system), z, what=f"{type(system).__name__}.xdot")
        except NotAvailableError:
            callback = _numpy_rhs(system)
            return callback, "callback", callback
        xdot = ca.substitute(ca.vec(expr), z, ca.vertcat(x, u))
        source = "traced"
    xdot = ca.vec(ca.SX(xdot)) if not isinstance(xdot, ca.SX) else ca.vec(xdot)
    if xdot.shape != (n, 1):
        what = "casadi_rhs" if source == "casadi_rhs" else f"{type(system).__name__}.xdot"
        raise ShapeError(f"{what} must return an ({n}, 1) expression, got {xdot.shape}")
    return ca.Function("rhs", [x, u], [xdot]), source, None


class _StackedXdot:
    """z = [x; u] -> system.xdot(x, u): the one-argument form that :func:`trace` reads."""

    def __init__(self, system: Any) -> None:
        self.system = system
        self.n = int(system.n_states)

    def __call__(self, z: Any) -> Any:
        return self.system.xdot(z[..., : self.n], z[..., self.n :])


def _numpy_rhs_class(ca: Any) -> type:
    """The casadi.Callback classes (built lazily: casadi is optional)."""

    class NumpyRhs(ca.Callback):  # type: ignore[misc, name-defined]
        """xdot = system.xdot(x, u) evaluated in numpy; Jacobian from dynamics_jacobian."""

        def __init__(self, system: Any) -> None:
            ca.Callback.__init__(self)
            self.system = system
            self.n, self.m = int(system.n_states), int(system.n_inputs)
            self._jac: Any = None
            self.construct("numpy_rhs", {"enable_fd": False})

        def get_n_in(self) -> int:
            return 2

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(self.n if i == 0 else self.m, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return ca.Sparsity.dense(self.n, 1)

        def eval(self, arg: Any) -> Any:
            x, u = arg[0].full().ravel(), arg[1].full().ravel()
            return [ca.DM(np.asarray(self.system.xdot(x, u), dtype=float))]

        def has_jacobian(self) -> bool:
            return True

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            self._jac = NumpyRhsJacobian(self.system, name, opts)
            return self._jac

    class NumpyRhsJacobian(ca.Callback):  # type: ignore[misc, name-defined]
        """(x, u, xdot) -> (dxdot/dx, dxdot/du) from system.dynamics_jacobian."""

        def __init__(self, system: Any, name: str, opts: Any) -> None:
            ca.Callback.__init__(self)
            self.system = system
            self.n, self.m = int(system.n_states), int(system.n_inputs)
            self.construct(name, dict(opts))

        def get_n_in(self) -> int:
            return 3

        def get_n_out(self) -> int:
            return 2

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense((self.n, self.m, self.n)[i], 1)

        def get_sparsity_out(self, i: int) -> Any:
            return ca.Sparsity.dense(self.n, self.n if i == 0 else self.m)

        def eval(self, arg: Any) -> Any:
            x, u = arg[0].full().ravel(), arg[1].full().ravel()
            A, B = self.system.dynamics_jacobian(x, u)
            return [ca.DM(np.asarray(A, dtype=float)), ca.DM(np.asarray(B, dtype=float))]

    return NumpyRhs


def _numpy_rhs(system: Any) -> Any:
    """A casadi.Callback xdot(x, u) evaluating the numpy ``system.xdot``, with its Jacobian."""
    return _numpy_rhs_class(_casadi())(system)


def _running_cost_function(ca: Any, cost: Any, n: int, m: int) -> Any:
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u", m)
    Lx = ca.mtimes([x.T, ca.DM(cost.Q), x])
    if isinstance(cost, TanhSaturatedCost):
        a = ca.DM(cost.bounds)
        r = ca.DM(cost.r)
        z = u / a
        # eq. (22), closed form per input
        Wu = ca.sum1(2 * r * a * (u * ca.atanh(z) + 0.5 * a * ca.log(1 - z * z)))
    else:
        Wu = ca.mtimes([u.T, ca.DM(cost.R), u])
    return ca.Function("L", [x, u], [Lx + Wu])


def _terminal_function(
    ca: Any,
    n: int,
    terminal_weight: ArrayLike | None,
    terminal_cost: Callable[..., Any] | None,
) -> Any:
    x = ca.SX.sym("x", n)
    if terminal_weight is not None and terminal_cost is not None:
        raise InvalidParameterError("give terminal_weight or terminal_cost, not both")
    if terminal_weight is not None:
        S = as_symmetric("terminal_weight", terminal_weight, n)
        check_psd("terminal_weight", S, strict=False)
        phi = ca.mtimes([x.T, ca.DM(S), x])
    elif terminal_cost is not None:
        phi = ca.SX(terminal_cost(x))
        if phi.shape != (1, 1):
            raise ShapeError(f"terminal_cost must return a scalar expression, got {phi.shape}")
    else:
        phi = ca.SX(0.0)
    return ca.Function("phi", [x], [phi])


def solve_ocp_nlp(
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    x0: ArrayLike,
    t_final: float,
    *,
    terminal_weight: ArrayLike | None = None,
    terminal_cost: Callable[..., Any] | None = None,
    casadi_rhs: Callable[..., Any] | None = None,
    n_intervals: int = 100,
    method: Method = "collocation",
    degree: int = 3,
    rk4_substeps: int = 4,
    warm_start: NLPResult | None = None,
    tol: float = 1e-9,
    max_iter: int = 3000,
    verbose: bool = False,
) -> NLPResult:
    """Solve a fixed-final-time optimal control problem by a direct NLP (CasADi + IPOPT).

    Parameters
    ----------
    system : ContinuousTimeSystem
        Any CT system written in numpy; its dynamics come from ``casadi_rhs`` if given, from
        A, B (ContinuousLinearSystem), by tracing ``system.xdot``, or through a numpy callback
        (see the module docstring). No CasADi code is needed.
    cost : QuadraticCost or TanhSaturatedCost
        Running cost Q(x) + W(u); for the tanh cost the bounds become box constraints
        |u_i| <= a_i (W is finite on the closed box, its gradient blows up at the bounds).
    x0 : (n,) initial state.
    t_final : horizon tf > 0 (t0 = 0).
    terminal_weight : (n, n) PSD S for phi(x) = x^T S x; default none (phi = 0).
    terminal_cost : callable(x) -> CasADi scalar, alternative to ``terminal_weight``.
    casadi_rhs : callable(x, u) -> (n, 1) CasADi expression of f(x) + g(x) u, optional.
    n_intervals : number N of mesh intervals.
    method : "collocation" (Radau, default) or "multiple_shooting" (RK4, zero-order hold).
    degree : collocation degree d (collocation only).
    rk4_substeps : RK4 steps per interval (multiple shooting only).
    warm_start : a previous result of the same N and method, used as the initial guess.
    tol : IPOPT tolerance.
    max_iter : IPOPT iteration limit.
    verbose : print IPOPT's log.

    Returns
    -------
    NLPResult
        ``success`` is False (with IPOPT's status, and a ConvergenceWarning) if IPOPT did not
        converge; no exception.
    """
    ca = _casadi()
    check_option("method", method, _METHODS)
    if not isinstance(cost, (QuadraticCost, TanhSaturatedCost)):
        raise InvalidParameterError(
            f"cost must be a QuadraticCost or TanhSaturatedCost, got {type(cost).__name__}"
        )
    n, m = int(system.n_states), int(system.n_inputs)
    if cost.n_states != n or cost.n_inputs != m:
        raise ShapeError(
            f"cost is for (n, m) = ({cost.n_states}, {cost.n_inputs}), system has ({n}, {m})"
        )
    x0 = as_float_array("x0", x0, ndim=1)
    if x0.shape != (n,):
        raise ShapeError(f"x0 must have shape ({n},), got {x0.shape}")
    tf = check_positive("t_final", t_final)
    N = int(n_intervals)
    if N < 1 or degree < 1 or rk4_substeps < 1:
        raise InvalidParameterError(
            f"n_intervals, degree and rk4_substeps must be >= 1, got {N}, {degree}, {rk4_substeps}"
        )

    t_build = time.perf_counter()
    F_rhs, rhs_source, callback = _rhs_function(ca, system, casadi_rhs)
    # a numpy callback needs MX symbols; traced or given expressions stay in SX
    Sym = ca.MX if callback is not None else ca.SX
    F_L = _running_cost_function(ca, cost, n, m)
    F_phi = _terminal_function(ca, n, terminal_weight, terminal_cost)
    h = tf / N
    if isinstance(cost, TanhSaturatedCost):
        u_hi = cost.bounds.copy()
    else:
        u_hi = np.full(m, np.inf)

    n_u = N if method == "multiple_shooting" else N * degree
    Xg, Ug = _initial_guess(x0, warm_start, method, N, n_u, m, u_hi)

    X = [Sym.sym(f"X{k}", n) for k in range(N + 1)]
    w: list[Any] = []
    w0: list[float] = []
    lbw: list[float] = []
    ubw: list[float] = []
    g: list[Any] = []
    J_run = Sym(0.0)

    def add_var(v: Any, lo: FloatArray, hi: FloatArray, guess: FloatArray) -> None:
        w.append(v)
        w0.extend(guess.tolist())
        lbw.extend(lo.tolist())
        ubw.extend(hi.tolist())

    free = np.full(n, np.inf)
    add_var(X[0], x0, x0, x0)
    U_syms: list[Any] = []
    if method == "multiple_shooting":
        # RK4 on the augmented state [x; q], qdot = Q(x) + W(u), input held over the interval
        xs, us = Sym.sym("xs", n), Sym.sym("us", m)
        dt = h / rk4_substeps
        xk, qk = xs, Sym(0.0)
        for _ in range(rk4_substeps):
            k1, l1 = F_rhs(xk, us), F_L(xk, us)
            k2, l2 = F_rhs(xk + dt / 2 * k1, us), F_L(xk + dt / 2 * k1, us)
            k3, l3 = F_rhs(xk + dt / 2 * k2, us), F_L(xk + dt / 2 * k2, us)
            k4, l4 = F_rhs(xk + dt * k3, us), F_L(xk + dt * k3, us)
            xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            qk = qk + dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
        F_step = ca.Function("F", [xs, us], [xk, qk])
        for k in range(N):
            Uk = Sym.sym(f"U{k}", m)
            U_syms.append(Uk)
            add_var(Uk, -u_hi, u_hi, Ug[k])
            add_var(X[k + 1], -free, free, Xg[k + 1])
            x_end, q = F_step(X[k], Uk)
            J_run = J_run + q
            g.append(X[k + 1] - x_end)
        input_times = h * np.arange(N, dtype=float)
    else:
        tau = np.append(0.0, np.asarray(ca.collocation_points(degree, "radau")))
        # Lagrange basis on tau: C[j, r] = dl_j/dtau(tau_r), D[j] = l_j(1), B[j] = int_0^1 l_j
        C = np.zeros((degree + 1, degree + 1))
        D = np.zeros(degree + 1)
        Bq = np.zeros(degree + 1)
        for j in range(degree + 1):
            p = np.poly1d([1.0])
            for r in range(degree + 1):
                if r != j:
                    p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
            D[j] = p(1.0)
            dp = np.polyder(p)
            C[j] = [dp(tau[r]) for r in range(degree + 1)]
            Bq[j] = np.polyint(p)(1.0)
        for k in range(N):
            Xc = [Sym.sym(f"X{k}_{j}", n) for j in range(1, degree + 1)]
            Uc = [Sym.sym(f"U{k}_{j}", m) for j in range(1, degree + 1)]
            Xall = [X[k], *Xc]
            for j in range(degree):
                # collocation states: guessed by the interval's end state
                add_var(Xc[j], -free, free, Xg[k + 1])
                add_var(Uc[j], -u_hi, u_hi, Ug[k * degree + j])
                U_syms.append(Uc[j])
                # collocation condition at tau_{j+1}: sum_r C[r, j+1] X_r = h xdot
                xp = sum(C[r, j + 1] * Xall[r] for r in range(degree + 1))
                g.append(h * F_rhs(Xc[j], Uc[j]) - xp)
                J_run = J_run + Bq[j + 1] * h * F_L(Xc[j], Uc[j])
            add_var(X[k + 1], -free, free, Xg[k + 1])
            g.append(sum(D[r] * Xall[r] for r in range(degree + 1)) - X[k + 1])
        input_times = (h * (np.arange(N, dtype=float)[:, None] + tau[None, 1:])).ravel()

    J_phi = F_phi(X[N])
    wv = ca.vertcat(*w)
    nlp = {"x": wv, "f": J_run + J_phi, "g": ca.vertcat(*g)}
    opts = {
        "ipopt.tol": tol,
        "ipopt.max_iter": int(max_iter),
        "ipopt.print_level": 5 if verbose else 0,
        "print_time": bool(verbose),
        # keep u strictly inside |u| <= a: W(u) is not defined outside the box
        "ipopt.bound_relax_factor": 0.0,
        "ipopt.sb": "yes",
    }
    if callback is not None:
        opts["ipopt.hessian_approximation"] = "limited-memory"
    solver = ca.nlpsol("ocp", "ipopt", nlp, opts)
    F_parts = ca.Function("parts", [wv], [J_run, J_phi, ca.horzcat(*X).T, ca.horzcat(*U_syms).T])
    build_time = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
    solve_time = time.perf_counter() - t_solve
    stats = solver.stats()
    J_r, J_p, Xs, Us = F_parts(sol["x"])
    status = str(stats.get("return_status", ""))
    if status not in ACCEPTED_STATUSES:
        warnings.warn(
            f"IPOPT did not converge (status {status!r} after {stats.get('iter_count')} "
            "iterations); the returned cost is not an optimum",
            ConvergenceWarning,
            stacklevel=2,
        )
    return NLPResult(
        cost=float(sol["f"]),
        running_cost=float(J_r),
        terminal_cost=float(J_p),
        t=h * np.arange(N + 1, dtype=float),
        states=np.asarray(Xs, dtype=float).reshape(N + 1, n),
        input_times=input_times,
        inputs=np.asarray(Us, dtype=float).reshape(-1, m),
        solve_time=solve_time,
        build_time=build_time,
        success=status in ACCEPTED_STATUSES,
        status=status,
        iterations=int(stats.get("iter_count", -1)),
        method=method,
        rhs_source=rhs_source,
    )


def _initial_guess(
    x0: FloatArray,
    warm_start: NLPResult | None,
    method: str,
    N: int,
    n_u: int,
    m: int,
    u_hi: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Initial guess (states (N+1, n), inputs (n_u, m)): constant x0 and u = 0, or a warm start."""
    if warm_start is None:
        return np.tile(x0, (N + 1, 1)), np.zeros((n_u, m))
    if (
        warm_start.method != method
        or warm_start.t.shape[0] != N + 1
        or warm_start.inputs.shape != (n_u, m)
    ):
        raise InvalidParameterError(
            "warm_start must come from the same method, n_intervals and degree, got "
            f"{warm_start.method!r} with N = {warm_start.t.shape[0] - 1} and "
            f"{warm_start.inputs.shape[0]} input samples"
        )
    states = warm_start.states.copy()
    states[0] = x0
    # strictly inside the box: W(u) has an infinite gradient at the bounds
    inputs = np.clip(warm_start.inputs, -u_hi * (1 - 1e-9), u_hi * (1 - 1e-9))
    return states, inputs
