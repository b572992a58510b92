"""Linearization and discretization of systems: :func:`linearize` and :func:`discretize`.

Linearization at (x*, u*) (deviations dx = x - x*, du = u - u*):

    DT: dx_{k+1} = A dx_k + B du_k,   CT: dxdot = A dx + B du (+ E d),
    A = dF/dx (x*, u*) = df/dx + sum_j dg_{:, j}/dx u*_j,   B = dF/du = g(x*),   E = k(x*),

with the Jacobians of :meth:`~adpkit.ControlAffineSystem.dynamics_jacobian` (analytic where the
system gives them, otherwise the complex step; see :mod:`adpkit.systems.base`).

Discretization of xdot = F(x, u) = f(x) + g(x) u with the input held over [0, dt]:

- ``"euler"``: x+ = x + dt F(x, u) (explicit Euler, one step);
- ``"rk4"``: one classical Runge-Kutta step of size dt;
- ``"zoh"``: the exact flow of the ODE over dt with u held. For a
  :class:`~adpkit.ContinuousLinearSystem` it is the matrix exponential
  exp(dt [[A, B], [0, 0]]) = [[A_d, B_d], [0, I]] (Van Loan; C. Van Loan, IEEE TAC 23 (1978)
  395-404); for a nonlinear system ``scipy.integrate.solve_ivp`` with DOP853 (explicit
  Runge-Kutta of order 8) at ``rtol``/``atol`` (default 1e-10 / 1e-12).

A linear CT system gives a :class:`~adpkit.DiscreteLinearSystem` for every method (euler:
A_d = I + dt A; rk4: A_d = sum_{k<=4} (dt A)^k / k!, B_d = dt sum_{k<=3} (dt A)^k / (k+1)! B).
A nonlinear one gives a :class:`DiscretizedSystem`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_option, check_positive
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError
from adpkit.systems.base import (
    ContinuousTimeSystem,
    ControlAffineSystem,
    DiscreteTimeSystem,
    as_state,
)
from adpkit.systems.linear import ContinuousLinearSystem, DiscreteLinearSystem

DiscretizationMethod = Literal["euler", "rk4", "zoh"]
_METHODS = ("euler", "rk4", "zoh")

__all__ = ["DiscretizedSystem", "discretize", "linearize"]


def linearize(
    system: ControlAffineSystem, x: ArrayLike, u: ArrayLike
) -> DiscreteLinearSystem | ContinuousLinearSystem:
    """The linearization of ``system`` at the state ``x`` (n,) and input ``u`` (m,).

    Returns a :class:`~adpkit.DiscreteLinearSystem` for a DT system and a
    :class:`~adpkit.ContinuousLinearSystem` for a CT one, with A = dF/dx (x, u), B = dF/du (x, u)
    (= g(x) for control-affine F) and, for a system with disturbances, E = k(x). It describes
    the deviations from (x, u); (x, u) need not be an equilibrium.

    Examples
    --------
    >>> import numpy as np, adpkit
    >>> from adpkit.systems.converse_hjb import ConverseHJBSystem
    >>> lin = linearize(ConverseHJBSystem(), np.zeros(2), np.zeros(1))
    >>> lin.A, lin.B
    (array([[-1. ,  1. ],
           [-0.5,  4. ]]), array([[0.],
           [3.]]))
    """
    if not isinstance(system, (DiscreteTimeSystem, ContinuousTimeSystem)):
        raise InvalidParameterError(
            f"system must be a DiscreteTimeSystem or ContinuousTimeSystem, got "
            f"{type(system).__name__}"
        )
    x = _point("x", x, system.n_states)
    u = _point("u", u, system.n_inputs)
    A, B = system.dynamics_jacobian(x, u)
    E = np.asarray(system.k(x), dtype=float) if system.n_disturbances else None
    if isinstance(system, DiscreteTimeSystem):
        return DiscreteLinearSystem(A, B, E)
    return ContinuousLinearSystem(A, B, E)


def _point(name: str, value: ArrayLike, size: int) -> FloatArray:
    arr = as_float_array(name, value)
    if arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got {arr.shape}")
    return arr


def discretize(
    system: ContinuousTimeSystem,
    dt: float,
    method: DiscretizationMethod = "zoh",
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> DiscreteTimeSystem:
    """A DT system x_{k+1} = Phi_dt(x_k, u_k) from a CT one, with u held over each step.

    Parameters
    ----------
    system : ContinuousTimeSystem
    dt : sampling period > 0.
    method : "euler", "rk4" or "zoh" (the exact flow; see the module docstring).
    rtol, atol : solve_ivp tolerances of "zoh" for a nonlinear system.

    Returns
    -------
    DiscreteLinearSystem for a ContinuousLinearSystem (exact matrices of each method, with E
    carried over as a held input), else a :class:`DiscretizedSystem`.

    Examples
    --------
    Zero-order hold of xdot = -x + u with dt = 0.5: A_d = exp(-0.5), B_d = 1 - exp(-0.5):

    >>> import numpy as np, adpkit
    >>> dt_system = discretize(adpkit.ContinuousLinearSystem([[-1.0]], [[1.0]]), 0.5)
    >>> bool(np.allclose([dt_system.A[0, 0], dt_system.B[0, 0]], [np.exp(-0.5), 1 - np.exp(-0.5)]))
    True
    """
    if not isinstance(system, ContinuousTimeSystem):
        raise InvalidParameterError(
            f"system must be a ContinuousTimeSystem, got {type(system).__name__}"
        )
    check_option("method", method, _METHODS)
    dt = check_positive("dt", dt)
    if isinstance(system, ContinuousLinearSystem):
        return _discretize_linear(system, dt, method)
    return DiscretizedSystem(
        system, dt, method, rtol=check_positive("rtol", rtol), atol=check_positive("atol", atol)
    )


def _discretize_linear(
    system: ContinuousLinearSystem, dt: float, method: str
) -> DiscreteLinearSystem:
    A = system.A
    n = A.shape[0]
    BE = system.B if system.E is None else np.hstack([system.B, system.E])
    if method == "zoh":
        M = np.zeros((n + BE.shape[1], n + BE.shape[1]))
        M[:n, :n], M[:n, n:] = A, BE
        Md = expm(dt * M)
        Ad, BEd = Md[:n, :n], Md[:n, n:]
    else:
        order = 1 if method == "euler" else 4
        term, Ad, S = np.eye(n), np.eye(n), np.zeros((n, n))
        for k in range(1, order + 1):
            S = S + term / k  # sum_{j<k} (dt A)^j / (j+1)!
            term = term @ (dt * A) / k
            Ad = Ad + term
        BEd = dt * S @ BE
    m = system.B.shape[1]
    return DiscreteLinearSystem(Ad, BEd[:, :m], None if system.E is None else BEd[:, m:])


@dataclass(frozen=True, eq=False)
class DiscretizedSystem(DiscreteTimeSystem):
    """x_{k+1} = Phi_dt(x_k, u_k): a nonlinear CT system sampled with u held (see discretize).

    :meth:`step` (and :meth:`rhs`) is the discretized map itself. It is affine in u only for
    ``method="euler"`` (``control_affine``): RK4 stages and the exact flow of f(x) + g(x) u are
    nonlinear in u unless g is constant and f linear. ``f`` and ``g`` are therefore defined as

        f(x) = Phi_dt(x, 0),   g(x) = dPhi_dt/du (x, 0),

    the affine model at u = 0, exact for euler. Solvers that use f and g (greedy controls,
    HDP's model) see this model; :func:`adpkit.simulate` steps the true map.

    Jacobians: euler and rk4 by the chain rule through the stages from the CT
    :meth:`dynamics_jacobian`; zoh by integrating the variational equations
    d/dt [x, X_x, X_u] = [F, A X_x, A X_u + B] with the state (same integrator and tolerances).
    The disturbance input k(x) of a CT game is not carried over.
    """

    system: ContinuousTimeSystem
    dt: float
    method: str
    rtol: float = 1e-10
    atol: float = 1e-12
    n_states: int = field(init=False)
    n_inputs: int = field(init=False)

    def __post_init__(self) -> None:
        check_option("method", self.method, _METHODS)
        object.__setattr__(self, "n_states", int(self.system.n_states))
        object.__setattr__(self, "n_inputs", int(self.system.n_inputs))

    @property
    def control_affine(self) -> bool:
        """Whether step(x, u) = f(x) + g(x) u exactly (euler only)."""
        return self.method == "euler"

    def step(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Phi_dt(x, u), batched: x (..., n), u (..., m) -> (..., n)."""
        xs, us = self._check_xu(x, u)
        F, h = self.system.xdot, self.dt
        if self.method == "euler":
            return xs + h * F(xs, us)
        if self.method == "rk4":
            k1 = F(xs, us)
            k2 = F(xs + h / 2 * k1, us)
            k3 = F(xs + h / 2 * k2, us)
            k4 = F(xs + h * k3, us)
            return xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return self._flow(np.asarray(xs, dtype=float), np.asarray(us, dtype=float), False)[0]

    def rhs(self, x: ArrayLike, u: ArrayLike, d: ArrayLike | None = None) -> FloatArray:
        """The map Phi_dt(x, u) (= :meth:`step`); ``d`` must be None."""
        if d is not None:
            raise InvalidParameterError("a DiscretizedSystem has no disturbance input (d)")
        return self.step(x, u)

    def f(self, x: FloatArray) -> FloatArray:
        """Phi_dt(x, 0), shape (..., n)."""
        x = as_state(x)
        return self.step(x, np.zeros(x.shape[:-1] + (self.n_inputs,), dtype=x.dtype))

    def g(self, x: FloatArray) -> FloatArray:
        """dPhi_dt/du at (x, 0), shape (..., n, m)."""
        x = np.asarray(x, dtype=float)
        return self.dynamics_jacobian(x, np.zeros(x.shape[:-1] + (self.n_inputs,)))[1]

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        """dPhi_dt/dx at (x, 0), shape (..., n, n)."""
        x = np.asarray(x, dtype=float)
        return self.dynamics_jacobian(x, np.zeros(x.shape[:-1] + (self.n_inputs,)))[0]

    def dynamics_jacobian(self, x: ArrayLike, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(dPhi_dt/dx (..., n, n), dPhi_dt/du (..., n, m)) at (x, u)."""
        xs, us = self._check_xu(x, u)
        xf, uf = np.asarray(xs, dtype=float), np.asarray(us, dtype=float)
        h, n = self.dt, self.n_states
        if self.method == "euler":
            A, B = self.system.dynamics_jacobian(xf, uf)
            return np.eye(n) + h * A, h * B
        if self.method == "rk4":
            return self._rk4_jacobian(xf, uf)
        _, Px, Pu = self._flow(xf, uf, True)
        return Px, Pu

    def _rk4_jacobian(self, x: FloatArray, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        F, jac, h, n = self.system.xdot, self.system.dynamics_jacobian, self.dt, self.n_states
        eye = np.broadcast_to(np.eye(n), x.shape[:-1] + (n, n))
        zero_u = np.zeros(x.shape[:-1] + (n, self.n_inputs))
        ks: list[FloatArray] = []
        Kx: list[FloatArray] = []
        Ku: list[FloatArray] = []
        for c in (0.0, 0.5, 0.5, 1.0):
            if ks:
                xs = x + c * h * ks[-1]
                Sx, Su = eye + c * h * Kx[-1], c * h * Ku[-1]
            else:
                xs, Sx, Su = x, eye, zero_u
            A, B = jac(xs, u)
            ks.append(F(xs, u))
            Kx.append(A @ Sx)
            Ku.append(A @ Su + B)
        w = (1.0, 2.0, 2.0, 1.0)
        Jx = eye + h / 6 * sum(wi * K for wi, K in zip(w, Kx, strict=True))
        Ju = h / 6 * sum(wi * K for wi, K in zip(w, Ku, strict=True))
        return np.asarray(Jx), np.asarray(Ju)

    def _flow(
        self, x: FloatArray, u: FloatArray, sensitivities: bool
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Integrate over [0, dt] (DOP853): the end state and, if asked, dx(dt)/dx0, dx(dt)/du."""
        n, m = self.n_states, self.n_inputs
        batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        x = np.broadcast_to(x, batch + (n,)).reshape(-1, n)
        u = np.broadcast_to(u, batch + (m,)).reshape(-1, m)
        P = x.shape[0]
        size = n + (n * n + n * m if sensitivities else 0)

        def rhs(t: float, z: FloatArray) -> FloatArray:
            Z = z.reshape(P, size)
            xs = Z[:, :n]
            out = [self.system.xdot(xs, u)]
            if sensitivities:
                A, B = self.system.dynamics_jacobian(xs, u)
                Px = Z[:, n : n + n * n].reshape(P, n, n)
                Pu = Z[:, n + n * n :].reshape(P, n, m)
                out += [(A @ Px).reshape(P, -1), (A @ Pu + B).reshape(P, -1)]
            return np.concatenate(out, axis=1).ravel()

        z0 = [x]
        if sensitivities:
            z0 += [np.tile(np.eye(n).ravel(), (P, 1)), np.zeros((P, n * m))]
        sol = solve_ivp(rhs, (0.0, self.dt), np.concatenate(z0, axis=1).ravel(),
                        method="DOP853", rtol=self.rtol, atol=self.atol)
        if sol.status != 0:
            raise DivergenceError(f"zoh integration over dt = {self.dt:g} failed: {sol.message}")
        Z = sol.y[:, -1].reshape(P, size)
        xe = Z[:, :n].reshape(batch + (n,))
        if not sensitivities:
            return xe, np.empty(0), np.empty(0)
        Px = Z[:, n : n + n * n].reshape(batch + (n, n))
        Pu = Z[:, n + n * n :].reshape(batch + (n, m))
        return xe, Px, Pu

    def __repr__(self) -> str:
        return (
            f"DiscretizedSystem({type(self.system).__name__}, dt={self.dt!r}, "
            f"method={self.method!r})"
        )
