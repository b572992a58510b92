"""Batched closed-loop rollouts: DT maps and CT integration, returning a :class:`Trajectory`.

DT: x_{k+1} = f(x_k) + g(x_k) u_k with u_k = policy(x_k, k), stage cost r_k = r(x_k, u_k) and
accumulated cost J = sum_k r_k. Initial states may be batched: x0 of shape (B, n) gives states
of shape (T+1, B, n).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import (
    as_float_array,
    as_int,
    as_real,
    check_last_axis,
    check_positive,
)
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError
from adpkit.systems.base import ContinuousTimeSystem, DiscreteTimeSystem

Policy = Callable[[FloatArray, int], FloatArray]

#: the most output samples simulate_ct records (a trajectory array holds at most 1000 times
#: as many numbers): a larger request is surely a typo and would only exhaust the memory
MAX_SAMPLES = 10_000_000
"""A feedback law u = policy(x, k) for x of shape (..., n) returning (..., m).

``k`` is the sample index (DT) or the time (CT), passed positionally, so a bound method
``Solution.policy(x, t=None)`` is a Policy as it is. An output of another shape raises
:class:`~adpkit.errors.ShapeError` naming it (one that broadcasts to (..., m) is accepted)."""


@dataclass(frozen=True)
class Trajectory:
    """A (batch of) closed-loop run(s).

    Attributes
    ----------
    t : (T+1,) sample times (k * dt for DT)
    states : (T+1, n) or (T+1, B, n)
    inputs : (T, m) or (T, B, m); for CT, the input at each sample, (T+1, ...)
    stage_costs : (T, ...) r(x_k, u_k), or None when no cost was given
    accumulated_cost : (...) sum of the stage costs (CT: integral), or None
    """

    t: FloatArray
    states: FloatArray
    inputs: FloatArray
    stage_costs: FloatArray | None
    accumulated_cost: FloatArray | None

    def require_costs(self) -> tuple[FloatArray, FloatArray]:
        """(stage_costs, accumulated_cost); raises InvalidParameterError if no cost was given."""
        if self.stage_costs is None or self.accumulated_cost is None:
            raise InvalidParameterError(
                "this Trajectory has no costs: simulate it with a cost (cost=...)"
            )
        return self.stage_costs, self.accumulated_cost


def linear_policy(K: ArrayLike) -> Policy:
    """u = -K x as a :data:`Policy`."""
    K = np.asarray(K, dtype=float)
    return lambda x, k: -(x @ K.T)


def simulate(
    system: DiscreteTimeSystem,
    policy: Policy,
    x0: ArrayLike,
    n_steps: int,
    cost: object | None = None,
    *,
    divergence_bound: float = 1e8,
    dt: float = 1.0,
) -> Trajectory:
    """Roll out u_k = policy(x_k, k) on a DT system from x0 (n,) or a batch (B, n).

    ``cost`` is any object with ``stage(x, u)`` (e.g. :class:`~adpkit.QuadraticCost`).
    Raises :class:`DivergenceError` when a state leaves ``|x| < divergence_bound`` or turns NaN.

    Examples
    --------
    Two initial states at once; with a cost, the accumulated cost of a stabilizing u = -K x tends
    to x0^T P_K x0 (the Lyapunov solution of :func:`adpkit.oracles.dt_policy_cost`):

    >>> import numpy as np, adpkit
    >>> system = adpkit.DiscreteLinearSystem([[1.0, 0.1], [0.0, 1.0]], [[0.0], [0.1]])
    >>> cost = adpkit.QuadraticCost(np.eye(2), 1.0)
    >>> K = [[1.0, 1.5]]
    >>> traj = simulate(system, linear_policy(K), [[1.0, 0.0], [0.0, 1.0]], 2000, cost)
    >>> traj.states.shape, traj.inputs.shape, traj.accumulated_cost.shape
    ((2001, 2, 2), (2000, 2, 1), (2,))
    >>> P_K = adpkit.oracles.dt_policy_cost(system.A, system.B, cost.Q, cost.R, K)
    >>> bool(np.allclose(traj.accumulated_cost, np.diag(P_K)))
    True
    """
    if not isinstance(system, DiscreteTimeSystem):
        raise InvalidParameterError(
            f"system must be a DiscreteTimeSystem, got {type(system).__name__}; "
            "use simulate_ct for continuous-time systems"
        )
    _check_callables(policy, cost)
    x = as_float_array("x0", x0)
    check_last_axis("x0", x, system.n_states)
    T = as_int("n_steps", n_steps, minimum=0)
    divergence_bound = check_positive("divergence_bound", divergence_bound)
    dt = check_positive("dt", dt)
    X = _allocate("n_steps", (T + 1,) + x.shape)
    U = _allocate("n_steps", (T,) + x.shape[:-1] + (system.n_inputs,))
    X[0] = x
    for k in range(T):
        U[k] = _policy_output(policy(X[k], k), U[k].shape, X[k].shape)
        X[k + 1] = system.step(X[k], U[k])
        _check_bounded(X[k + 1], divergence_bound, k + 1)
    r = None if cost is None else np.asarray(cost.stage(X[:-1], U))  # type: ignore[attr-defined]
    J = None if r is None else r.sum(axis=0)
    return Trajectory(np.arange(T + 1, dtype=float) * dt, X, U, r, J)


def simulate_ct(
    system: ContinuousTimeSystem,
    policy: Callable[[FloatArray, float], FloatArray],
    x0: ArrayLike,
    t_final: float,
    cost: object | None = None,
    *,
    n_samples: int = 201,
    t0: float = 0.0,
    disturbance: Callable[[float], FloatArray] | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    divergence_bound: float = 1e8,
) -> Trajectory:
    """Integrate xdot = f + g u(x, t) (+ k d(t)) with the running cost as an extra state.

    ``x0`` is (n,) or (B, n). The accumulated cost is int_{t0}^{tf} Q(x) + W(u) dt
    (``cost`` needs ``stage(x, u)``), integrated with the states by ``solve_ivp`` (RK45).

    Examples
    --------
    xdot = -x + u and u = -x from x0 = 1: x(t) = exp(-2t), int_0^2 x^2 + u^2 dt = (1 - e^-8) / 2:

    >>> import numpy as np, adpkit
    >>> system = adpkit.ContinuousLinearSystem([[-1.0]], [[1.0]])
    >>> traj = simulate_ct(system, lambda x, t: -x, [1.0], 2.0, adpkit.QuadraticCost(1.0, 1.0))
    >>> bool(np.isclose(traj.states[-1, 0], np.exp(-4.0)))
    True
    >>> bool(np.isclose(traj.accumulated_cost, (1 - np.exp(-8.0)) / 2))
    True
    """
    from scipy.integrate import solve_ivp

    if not isinstance(system, ContinuousTimeSystem):
        raise InvalidParameterError(
            f"system must be a ContinuousTimeSystem, got {type(system).__name__}; "
            "use simulate for discrete-time systems"
        )
    _check_callables(policy, cost)
    if disturbance is not None and not callable(disturbance):
        raise InvalidParameterError(
            f"disturbance must be a callable d(t) or None, got {type(disturbance).__name__}"
        )
    x0 = as_float_array("x0", x0)
    check_last_axis("x0", x0, system.n_states)
    t_final, t0 = as_real("t_final", t_final), as_real("t0", t0)
    check_positive("t_final - t0", t_final - t0)
    n_samples = as_int("n_samples", n_samples, minimum=2)
    if n_samples > MAX_SAMPLES:
        raise InvalidParameterError(f"n_samples must be <= {MAX_SAMPLES}, got {n_samples}")
    rtol, atol = check_positive("rtol", rtol), check_positive("atol", atol)
    divergence_bound = check_positive("divergence_bound", divergence_bound)
    shape = x0.shape

    u_shape = shape[:-1] + (system.n_inputs,)

    def u_of(x: FloatArray, t: float) -> FloatArray:
        return _policy_output(policy(x, t), u_shape, shape)

    def rhs(t: float, z: FloatArray) -> FloatArray:
        x = z[: x0.size].reshape(shape)
        u = u_of(x, t)
        d = None if disturbance is None else _output(
            "disturbance", disturbance(t), shape[:-1] + (system.n_disturbances,), shape
        )
        dx = system.xdot(x, u, d)
        dJ = np.zeros(shape[:-1]) if cost is None else cost.stage(x, u)  # type: ignore[attr-defined]
        return np.concatenate([dx.ravel(), np.ravel(dJ)])

    def escaped(t: float, z: FloatArray) -> float:
        return divergence_bound - float(np.max(np.abs(z[: x0.size])))

    escaped.terminal = True  # type: ignore[attr-defined]
    t_eval = np.linspace(t0, t_final, n_samples)
    z0 = np.concatenate([x0.ravel(), np.zeros(int(np.prod(shape[:-1])))])
    sol = solve_ivp(rhs, (t0, t_final), z0, t_eval=t_eval, rtol=rtol, atol=atol, events=escaped)
    if sol.status != 0 or sol.y.shape[1] != len(t_eval):
        raise DivergenceError(
            f"CT simulation stopped at t = {sol.t[-1]:.6g} of {t_final}: {sol.message} "
            f"(state bound {divergence_bound:g})"
        )
    X = sol.y[: x0.size].T.reshape((len(t_eval),) + shape)
    U = np.stack([u_of(X[i], float(t)) for i, t in enumerate(t_eval)])
    Jt = sol.y[x0.size :].T.reshape((len(t_eval),) + shape[:-1])
    r = None if cost is None else cost.stage(X, U)  # type: ignore[attr-defined]
    return Trajectory(t_eval, X, U, r, None if cost is None else Jt[-1])


def _policy_output(u: object, want: tuple[int, ...], x_shape: tuple[int, ...]) -> FloatArray:
    """The policy's output as a float array of shape ``want`` (..., m), or a ShapeError.

    An output that broadcasts to (..., m) is accepted (a constant (m,) input for a batch).
    """
    return _output("the policy", u, want, x_shape)


def _output(what: str, u: object, want: tuple[int, ...], x_shape: tuple[int, ...]) -> FloatArray:
    """A user callable's output ``u`` broadcast to the float shape ``want``, or a ShapeError
    (NaN and inf pass: the divergence check names them)."""
    try:
        arr = as_float_array(f"the output of {what}", u, finite=False)  # type: ignore[arg-type]
    except ShapeError as exc:
        raise ShapeError(f"{what} must return a real numeric array of shape {want}: {exc}") \
            from None
    try:
        return np.broadcast_to(arr, want)
    except ValueError:
        raise ShapeError(
            f"{what} returned shape {arr.shape} for x of shape {x_shape}; expected "
            f"{want} (..., n_inputs)"
        ) from None


def _check_callables(policy: object, cost: object | None) -> None:
    if not callable(policy):
        raise InvalidParameterError(
            f"policy must be a callable policy(x, k), got {type(policy).__name__}"
        )
    if cost is not None and not callable(getattr(cost, "stage", None)):
        raise InvalidParameterError(
            f"cost must have a method stage(x, u) (e.g. a QuadraticCost) or be None, got "
            f"{type(cost).__name__}"
        )


def _allocate(name: str, shape: tuple[int, ...]) -> FloatArray:
    """An empty float array of ``shape``, or InvalidParameterError when it does not fit."""
    size = math.prod(shape)
    if size > MAX_SAMPLES * 1000:
        raise InvalidParameterError(
            f"{name} asks for a trajectory of {size:.3g} numbers (shape {shape}); at most "
            f"{MAX_SAMPLES * 1000:.3g}"
        )
    return np.empty(shape)


def _check_bounded(x: FloatArray, bound: float, k: int) -> None:
    if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > bound:
        raise DivergenceError(
            f"closed loop diverged at step {k}: max |x| = {np.max(np.abs(x)):.3g} "
            f"exceeds the bound {bound:g} (or is not finite)"
        )
