"""A Gymnasium environment around an adpkit system and cost, carrying its model.

The environment samples the DT map of the system with a bounded input:

    observation  o_k = x_k                                   (the state, float64 (n,))
    action       u_k in [low, high]  (Box; clipped to it)    (the plant input, float64 (m,))
    transition   x_{k+1} = F(x_k, u_k)                       (DT system: f(x) + g(x) u)
    reward       -c(x_k, u_k),  c = s * r(x_k, u_k)          (s = 1 for DT, s = dt for CT)
    truncation   k = horizon, or the first x_{k+1} with max_i |x_{k+1,i}| > state_bound

A continuous-time system is sampled with :func:`adpkit.discretize` (input held over each step of
length dt) and its stage cost is the rectangle rule of the running-cost integral, c = dt r(x, u),
so that a return approximates minus the integral cost int r dt. There is no terminal state:
``terminated`` is always False (regulation problems have none).

Leaving the state box is a truncation, not a termination, on purpose: rewards are negative
costs, so ending an episode on a failure would reward it (no more costs). Learners that
bootstrap on truncation (SB3 does) keep the value of the escaped state instead. The last
observation of such an episode lies outside ``observation_space``.

``env.unwrapped.model`` (:class:`EnvModel`) is what a model-based method needs: f, g, their
Jacobians, the exact map :meth:`EnvModel.step`, the cost and its scale, dt, the horizon, the
action box and, where one is known, the optimum (:class:`KnownOptimum`: the DARE P and K of a
linear system with a quadratic cost, V* of the converse-HJB system). ``model.step`` and
``model.stage_cost`` reproduce :meth:`AdpkitEnv.step` to rounding.

``reset(seed=...)`` seeds the initial-state sampler (Gymnasium's ``np_random``) and is
reproducible; ``reset(options={"state": x0})`` starts from a given state instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import (
    as_float_array,
    as_int,
    check_instance,
    check_last_axis,
    check_option,
    check_positive,
)
from adpkit.costs.base import StateQuadraticCost
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    AdpkitError,
    DivergenceError,
    InvalidParameterError,
    NotAvailableError,
    NotStabilizableError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.oracles.riccati import dare
from adpkit.systems.base import ContinuousTimeSystem, DiscreteTimeSystem
from adpkit.systems.linear import DiscreteLinearSystem
from adpkit.systems.transforms import DiscretizationMethod, DiscretizedSystem, discretize

__all__ = [
    "DEFAULT_ACTION_BOUND",
    "DEFAULT_STATE_BOUND",
    "AdpkitEnv",
    "EnvModel",
    "KnownOptimum",
    "ResetNeededError",
    "UniformSampler",
    "make_env",
]

#: |u_i| <= DEFAULT_ACTION_BOUND when neither ``action_bound`` nor a bounded cost gives one:
#: wide enough not to bind for the seeds' problems from states of order one (their optimal
#: inputs stay below 3 there)
DEFAULT_ACTION_BOUND = 10.0
#: default ``state_bound``: the observation box, and the escape bound that truncates an episode
DEFAULT_STATE_BOUND = 1e3

#: the keys ``reset(options=...)`` accepts
RESET_OPTIONS = ("state",)

X0Sampler = Callable[[np.random.Generator], ArrayLike]
"""Draws an initial state (n,) from the generator it is given (the env's ``np_random``)."""


class ResetNeededError(AdpkitError, gymnasium.error.ResetNeeded):
    """``step`` was called before ``reset`` or after the episode ended (also Gymnasium's
    ``ResetNeeded``)."""


@dataclass(frozen=True, eq=False)
class UniformSampler:
    """Initial states uniform in the box [low, high] (each (n,)): a picklable ``x0_sampler``.

    Examples
    --------
    >>> import numpy as np
    >>> s = UniformSampler([-1.0, -1.0], [1.0, 1.0])
    >>> s(np.random.default_rng(0)).shape
    (2,)
    """

    low: FloatArray
    high: FloatArray

    def __post_init__(self) -> None:
        low = np.atleast_1d(as_float_array("low", self.low))
        high = np.atleast_1d(as_float_array("high", self.high))
        if low.ndim != 1 or low.shape != high.shape:
            raise ShapeError(
                f"low and high must be 1-D of the same shape, got {low.shape} and {high.shape}"
            )
        if not np.all(low <= high):
            raise InvalidParameterError(
                f"low must be <= high entrywise, got low = {low.tolist()}, high = {high.tolist()}"
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def __call__(self, rng: np.random.Generator) -> FloatArray:
        """One state uniform in the box, drawn from ``rng``."""
        return np.asarray(rng.uniform(self.low, self.high), dtype=float)


@dataclass(frozen=True, eq=False)
class KnownOptimum:
    """A known optimal solution of an environment's control problem.

    Attributes
    ----------
    value : V*(x), (..., n) -> (...): the optimal cost-to-go, in the env's cost units
        (minus the optimal return from x)
    policy : u*(x), (..., n) -> (..., m): the optimal feedback
    description : where it comes from and in what sense it is optimal for this env
    P, K : for a linear system with a quadratic cost, the stabilizing DARE solution
        (V* = x^T P x) and gain (u* = -K x); None otherwise
    """

    value: Callable[[FloatArray], FloatArray]
    policy: Callable[[FloatArray], FloatArray]
    description: str
    P: FloatArray | None = None
    K: FloatArray | None = None

    @classmethod
    def from_dare(
        cls, A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, description: str = ""
    ) -> KnownOptimum:
        """The infinite-horizon LQ optimum of x+ = A x + B u, cost x^T Q x + u^T R u, from
        :func:`adpkit.oracles.dare` (V* = x^T P x, u* = -K x).

        Examples
        --------
        >>> import numpy as np
        >>> opt = KnownOptimum.from_dare([[0.0, -0.8], [0.8, 1.8]], [[0.0], [-1.0]],
        ...                              np.eye(2), np.eye(1))
        >>> np.round(opt.K, 4)
        array([[-0.6329, -1.2561]])
        """
        sol = dare(A, B, Q, R)
        P, K = sol.P, sol.K

        def value(x: FloatArray) -> FloatArray:
            x = np.asarray(x, dtype=float)
            return np.asarray(np.einsum("...i,ij,...j->...", x, P, x), dtype=float)

        def policy(x: FloatArray) -> FloatArray:
            return -(np.asarray(x, dtype=float) @ K.T)

        text = description or (
            "infinite-horizon optimum of the LQ problem (adpkit.oracles.dare): over the env's "
            "finite horizon H it is optimal up to the tail x_H^T P x_H, as long as the optimal "
            "inputs stay inside the action box"
        )
        return cls(value, policy, text, P, K)


@dataclass(frozen=True, eq=False)
class EnvModel:
    """The model an :class:`AdpkitEnv` samples (``env.unwrapped.model``).

    Attributes
    ----------
    system : the DT system stepped: the given DT system, or the discretization of the given CT
        one (:func:`adpkit.discretize`)
    cost : the running cost r(x, u) = Q(x) + W(u)
    cost_scale : s in the stage cost c = s r(x, u): 1 for a DT system, dt for a CT one
    dt : the sampling period: the discretization step of a CT system, or the label given for a
        DT one (default 1: k counts samples)
    horizon : episode length H (truncation)
    action_low, action_high : (m,) the action box; actions are clipped to it
    state_bound : the observation box |x_i| <= state_bound; leaving it truncates the episode
    continuous_system : the CT system a discretized env came from, else None
    discretization : the discretization method ("euler", "rk4", "zoh"), else None
    optimum : the known optimum (:class:`KnownOptimum`), or None where none is known
    """

    system: DiscreteTimeSystem
    cost: StateQuadraticCost
    cost_scale: float
    dt: float
    horizon: int
    action_low: FloatArray
    action_high: FloatArray
    state_bound: float
    continuous_system: ContinuousTimeSystem | None = None
    discretization: str | None = None
    optimum: KnownOptimum | None = None

    @property
    def n_states(self) -> int:
        """n, the state dimension (the observation size)."""
        return int(self.system.n_states)

    @property
    def n_inputs(self) -> int:
        """m, the input dimension (the action size)."""
        return int(self.system.n_inputs)

    @property
    def control_affine(self) -> bool:
        """Whether :meth:`step` is exactly f(x) + g(x) u (False for rk4/zoh of a nonlinear CT
        system, whose f and g are the affine model at u = 0; see :class:`DiscretizedSystem`)."""
        if isinstance(self.system, DiscretizedSystem):
            return self.system.control_affine
        return True

    def f(self, x: ArrayLike) -> FloatArray:
        """f(x), (..., n) -> (..., n) (for a discretized nonlinear system: F(x, 0))."""
        return np.asarray(self.system.f(self._x(x)), dtype=float)

    def g(self, x: ArrayLike) -> FloatArray:
        """g(x), (..., n) -> (..., n, m) (for a discretized nonlinear system: dF/du (x, 0))."""
        x = self._x(x)
        G = np.asarray(self.system.g(x), dtype=float)
        return np.array(np.broadcast_to(G, x.shape[:-1] + (self.n_states, self.n_inputs)))

    def f_jacobian(self, x: ArrayLike) -> FloatArray:
        """df/dx, (..., n) -> (..., n, n)."""
        return np.asarray(self.system.f_jacobian(self._x(x)), dtype=float)

    def g_jacobian(self, x: ArrayLike) -> FloatArray:
        """dg/dx, (..., n) -> (..., n, m, n), entry [..., i, j, l] = d g_ij / d x_l."""
        return np.asarray(self.system.g_jacobian(self._x(x)), dtype=float)

    def dynamics_jacobian(self, x: ArrayLike, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(dF/dx (..., n, n), dF/du (..., n, m)) of the map F(x, u) at (x, u) (no clipping)."""
        return self.system.dynamics_jacobian(self._x(x), self._u(u))

    def step(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """The map x+ = F(x, u), batched (..., n), (..., m) -> (..., n); ``u`` is not clipped
        (apply :meth:`clip` first to reproduce :meth:`AdpkitEnv.step`)."""
        return np.asarray(self.system.step(self._x(x), self._u(u)), dtype=float)

    def stage_cost(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """c(x, u) = cost_scale r(x, u), batched -> (...); the env's reward is -c."""
        r = self.cost.stage(self._x(x), self._u(u))
        return np.asarray(self.cost_scale * r, dtype=float)

    def clip(self, u: ArrayLike) -> FloatArray:
        """``u`` clipped to the action box, (..., m)."""
        return np.clip(self._u(u), self.action_low, self.action_high)

    def episode_cost(
        self, policy: Callable[[FloatArray], ArrayLike], x0: ArrayLike
    ) -> FloatArray:
        """Accumulated stage cost of ``policy`` over one episode from each initial state.

        Runs what :meth:`AdpkitEnv.step` does, batched: u_k = clip(policy(x_k)), cost
        sum_{k < H} c(x_k, u_k) with H = ``horizon``; a run that leaves the state box (or goes
        non-finite) is +inf. The result equals minus the env's return from the same state.

        Parameters
        ----------
        policy : feedback (B, n) -> (B, m) (or (n,) -> (m,) when x0 is (n,))
        x0 : (n,) or (B, n) initial states

        Returns
        -------
        () or (B,) float array
        """
        X = self._x(x0)
        single = X.ndim == 1
        X = np.atleast_2d(X)
        total = np.zeros(X.shape[0])
        alive = np.ones(X.shape[0], dtype=bool)
        for _ in range(self.horizon):
            U = self.clip(np.reshape(np.asarray(policy(X), dtype=float), (X.shape[0], -1)))
            total = total + np.where(alive, self.stage_cost(X, U), 0.0)
            X = self.step(X, U)
            ok = np.all(np.isfinite(X), axis=-1)
            alive &= ok & (np.max(np.abs(np.where(ok[:, None], X, 0.0)), axis=-1)
                           <= self.state_bound)
            X = np.where(alive[:, None], X, 0.0)
        out = np.where(alive, total, np.inf)
        return out[0] if single else out

    def _x(self, x: ArrayLike) -> FloatArray:
        arr = as_float_array("x", x, finite=False)
        check_last_axis("x", arr, self.n_states)
        return arr

    def _u(self, u: ArrayLike) -> FloatArray:
        arr = as_float_array("u", u, finite=False)
        check_last_axis("u", arr, self.n_inputs)
        return arr


class AdpkitEnv(gymnasium.Env[FloatArray, FloatArray]):
    """A Gymnasium environment sampling an adpkit system (module docstring); build it with
    :func:`make_env` or ``gymnasium.make("adpkit/...")``.

    Attributes
    ----------
    model : :class:`EnvModel`, the dynamics, cost and known optimum
    observation_space : Box(-state_bound, state_bound, (n,), float64)
    action_space : Box(action_low, action_high, (m,), float64)
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, model: EnvModel, x0_sampler: X0Sampler) -> None:
        check_instance("model", model, EnvModel)
        if not callable(x0_sampler):
            raise InvalidParameterError(
                f"x0_sampler must be a callable rng -> x0, got {type(x0_sampler).__name__}"
            )
        self.model = model
        self.x0_sampler = x0_sampler
        b = model.state_bound
        self.observation_space = spaces.Box(-b, b, shape=(model.n_states,), dtype=np.float64)
        self.action_space = spaces.Box(
            model.action_low.copy(), model.action_high.copy(), dtype=np.float64
        )
        self._x: FloatArray | None = None
        self._k = 0
        self._done = True

    @property
    def state(self) -> FloatArray | None:
        """The current state x_k (a copy), or None before the first reset and once the episode
        is over."""
        return None if self._x is None or self._done else self._x.copy()

    @property
    def elapsed_steps(self) -> int:
        """k, the steps taken in the current episode."""
        return self._k

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode: x0 from ``x0_sampler(self.np_random)``, or ``options["state"]``.

        Parameters
        ----------
        seed : seeds ``np_random`` (the sampler's generator): the same seed gives the same x0
        options : None, or a dict with the optional key ``"state"`` ((n,) initial state)

        Returns
        -------
        (x0 (n,) float64, {})
        """
        super().reset(seed=seed)
        self._done = True  # a reset that fails leaves no episode running
        state = None
        if options is not None:
            if not isinstance(options, dict):
                raise InvalidParameterError(
                    f"options must be a dict or None, got {type(options).__name__}"
                )
            unknown = [k for k in options if k not in RESET_OPTIONS]
            if unknown:
                raise UnknownOptionError(
                    f"unknown reset option(s) {', '.join(map(repr, unknown))}; valid keys are: "
                    f"{', '.join(map(repr, RESET_OPTIONS))}"
                )
            state = options.get("state")
        if state is None:
            x0 = self._initial_state("the state drawn by x0_sampler", self.x0_sampler(
                self.np_random))
        else:
            x0 = self._initial_state('options["state"]', state)
        self._x, self._k, self._done = x0, 0, False
        return x0.copy(), {}

    def step(
        self, action: ArrayLike
    ) -> tuple[FloatArray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply u = clip(action) for one step.

        Returns
        -------
        (x_{k+1} (n,), reward -c(x_k, u), terminated (always False), truncated, info) with
        info = {"u": the applied (clipped) input, "stage_cost": c(x_k, u), "escaped": whether
        x_{k+1} left the state box}.

        Raises
        ------
        ResetNeededError : before ``reset`` or after the episode was truncated
        ShapeError, NonFiniteError : an action of the wrong shape, or with NaN/inf
        DivergenceError : the map returned a non-finite state
        """
        if self._x is None or self._done:
            raise ResetNeededError(
                "call reset() before step()" if self._x is None else
                "the episode is over (truncated); call reset() before step()"
            )
        model = self.model
        a = as_float_array("action", action)
        if a.size != model.n_inputs or a.ndim > 1:
            raise ShapeError(f"action must have shape ({model.n_inputs},), got {a.shape}")
        u = model.clip(a.reshape(model.n_inputs))
        x = self._x
        c = float(model.stage_cost(x, u))
        x_next = model.step(x, u)
        if not np.all(np.isfinite(x_next)):
            raise DivergenceError(
                f"the state became non-finite at step {self._k + 1} (from x = {x.tolist()}, "
                f"u = {u.tolist()})"
            )
        self._k += 1
        escaped = bool(np.max(np.abs(x_next)) > model.state_bound)
        truncated = escaped or self._k >= model.horizon
        self._x, self._done = x_next, truncated
        info = {"u": u.copy(), "stage_cost": c, "escaped": escaped}
        return x_next.copy(), -c, False, truncated, info

    def render(self) -> None:
        """Not available: adpkit environments have no renderer (``metadata["render_modes"]`` is
        empty); plot trajectories with :mod:`adpkit.plots` instead."""
        raise NotAvailableError(
            "adpkit environments do not render; record the observations and plot them "
            "(adpkit.plots) instead"
        )

    def _initial_state(self, what: str, value: Any) -> FloatArray:
        x0 = as_float_array(what, value)
        n = self.model.n_states
        if x0.shape != (n,):
            raise ShapeError(f"{what} must have shape ({n},), got {x0.shape}")
        if np.max(np.abs(x0)) > self.model.state_bound:
            raise InvalidParameterError(
                f"{what} {x0.tolist()} lies outside the state box |x_i| <= "
                f"{self.model.state_bound:g} (state_bound)"
            )
        return x0

    def __repr__(self) -> str:
        m = self.model
        return (f"AdpkitEnv({m.system!r}, horizon={m.horizon}, n_states={m.n_states}, "
                f"n_inputs={m.n_inputs})")


def _bound_vector(name: str, value: ArrayLike, m: int) -> FloatArray:
    b = np.atleast_1d(as_float_array(name, value))
    if b.ndim != 1 or b.shape[0] not in (1, m):
        raise ShapeError(f"{name} must be a number or have shape ({m},), got {b.shape}")
    b = np.broadcast_to(b, (m,)).astype(float)
    if not np.all(b > 0):
        raise InvalidParameterError(f"{name} must be > 0, got {b.tolist()}")
    return b


def make_env(
    system: DiscreteTimeSystem | ContinuousTimeSystem,
    cost: StateQuadraticCost,
    x0_sampler: X0Sampler,
    horizon: int,
    *,
    dt: float | None = None,
    method: DiscretizationMethod = "zoh",
    action_bound: ArrayLike | None = None,
    state_bound: float = DEFAULT_STATE_BOUND,
    optimum: KnownOptimum | Literal["auto"] | None = "auto",
) -> AdpkitEnv:
    """Wrap an adpkit system and cost as a Gymnasium environment that carries its model.

    Parameters
    ----------
    system : a DiscreteTimeSystem, or a ContinuousTimeSystem (sampled with
        ``discretize(system, dt, method)``; its disturbance input, if any, is not modelled)
    cost : the running cost r(x, u): a QuadraticCost or a TanhSaturatedCost of matching sizes
    x0_sampler : callable rng -> x0 (n,), e.g. :class:`UniformSampler`; it is given the env's
        ``np_random``, so ``reset(seed=...)`` is reproducible
    horizon : episode length H >= 1 (truncation)
    dt : sampling period; required for a CT system; for a DT system a label (default 1)
    method : discretization of a CT system, "zoh" (default, exact flow), "rk4" or "euler"
        (:func:`adpkit.discretize`; "rk4" is much cheaper per step for a nonlinear system)
    action_bound : |u_i| <= action_bound (a number or (m,)); default: the bounds of a
        TanhSaturatedCost, else :data:`DEFAULT_ACTION_BOUND`. A bounded cost refuses a wider box
        (its W(u) is infinite there).
    state_bound : > 0, the observation box |x_i| <= state_bound; an episode is truncated at
        the first state outside it (default :data:`DEFAULT_STATE_BOUND`)
    optimum : "auto" (default): the DARE solution for a linear system (DT, or CT sampled) with
        a QuadraticCost, else None; or a :class:`KnownOptimum` to attach; or None

    Returns
    -------
    AdpkitEnv
        observation x (n,), action u (m,) in the box, reward -c(x, u) with c = r (DT) or
        dt r (CT), truncation at ``horizon``; ``env.model`` is the :class:`EnvModel`.

    Raises
    ------
    InvalidParameterError, ShapeError, UnknownOptionError
        A system or cost of the wrong type or size, a CT system without dt, a bad bound, an
        x0_sampler whose output is not a finite (n,) state inside the state box, an unknown
        ``method`` or ``optimum``.

    Examples
    --------
    >>> import numpy as np
    >>> from adpkit import DiscreteLinearSystem, QuadraticCost
    >>> env = make_env(DiscreteLinearSystem([[1.0, 0.1], [0.0, 1.0]], [[0.0], [0.1]]),
    ...                QuadraticCost(np.eye(2), 1.0), UniformSampler([-1, -1], [1, 1]), 50)
    >>> x0, _ = env.reset(seed=0)
    >>> x1, reward, terminated, truncated, info = env.step(np.array([0.5]))
    >>> bool(np.allclose(x1, env.model.step(x0, [0.5])))
    True
    >>> bool(np.isclose(reward, -env.model.stage_cost(x0, [0.5])))
    True
    """
    if not isinstance(system, DiscreteTimeSystem | ContinuousTimeSystem):
        raise InvalidParameterError(
            "system must be an adpkit DiscreteTimeSystem or ContinuousTimeSystem, got "
            f"{type(system).__name__}"
        )
    if not isinstance(cost, StateQuadraticCost):
        raise InvalidParameterError(
            f"cost must be an adpkit QuadraticCost or TanhSaturatedCost, got {type(cost).__name__}"
        )
    n, m = int(system.n_states), int(system.n_inputs)
    if cost.n_states != n or cost.n_inputs != m:
        raise ShapeError(
            f"cost must have Q ({n}, {n}) and R ({m}, {m}) for this system, got Q "
            f"{cost.Q.shape} and R {cost.R.shape}"
        )
    H = as_int("horizon", horizon, minimum=1)
    sb = check_positive("state_bound", state_bound)
    if isinstance(optimum, str):
        check_option("optimum", optimum, ("auto",))
    elif optimum is not None:
        check_instance("optimum", optimum, KnownOptimum)
    ct: ContinuousTimeSystem | None = None
    if isinstance(system, ContinuousTimeSystem):
        if dt is None:
            raise InvalidParameterError(
                "dt is required for a ContinuousTimeSystem (the sampling period of discretize)"
            )
        ct = system
        step_dt = check_positive("dt", dt)
        dts = discretize(system, step_dt, method)
        scale = step_dt
    else:
        step_dt = 1.0 if dt is None else check_positive("dt", dt)
        dts, scale = system, 1.0
    # action box: stated bound, the cost's bounds, or the default
    cost_bounds = cost.bounds if isinstance(cost, TanhSaturatedCost) else None
    if action_bound is None:
        high = (np.array(cost_bounds, dtype=float) if cost_bounds is not None
                else np.full(m, DEFAULT_ACTION_BOUND))
    else:
        high = _bound_vector("action_bound", action_bound, m)
        if cost_bounds is not None and np.any(high > cost_bounds):
            raise InvalidParameterError(
                f"action_bound {high.tolist()} exceeds the bounds {cost_bounds.tolist()} of the "
                "TanhSaturatedCost (its W(u) is infinite beyond them)"
            )
    if optimum == "auto":
        optimum = _auto_optimum(dts, cost, scale, ct is not None)
    model = EnvModel(
        dts, cost, float(scale), float(step_dt), H, -high, high.copy(), float(sb), ct,
        None if ct is None else str(method), optimum,
    )
    _check_sampler(x0_sampler, n, sb)
    return AdpkitEnv(model, x0_sampler)


def _auto_optimum(
    system: DiscreteTimeSystem, cost: StateQuadraticCost, scale: float, sampled: bool
) -> KnownOptimum | None:
    """The DARE optimum of a linear DT system (a sampled linear CT one included: its stage cost
    is dt (x^T Q x + u^T R u), so the DARE of (A_d, B_d, dt Q, dt R) is exact)."""
    if not (isinstance(system, DiscreteLinearSystem) and type(cost) is QuadraticCost):
        return None
    text = (
        "infinite-horizon optimum of the sampled LQ problem (adpkit.oracles.dare of "
        "(A_d, B_d, dt Q, dt R)) " if sampled else
        "infinite-horizon optimum of the LQ problem (adpkit.oracles.dare) "
    ) + ("over the env's finite horizon H it is optimal up to the tail x_H^T P x_H, as long "
         "as the optimal inputs stay inside the action box")
    try:
        return KnownOptimum.from_dare(system.A, system.B, scale * cost.Q, scale * cost.R, text)
    except NotStabilizableError:
        return None


def _check_sampler(sampler: Any, n: int, state_bound: float) -> None:
    """Call the sampler once (on a throwaway generator) so that a bad one fails at make_env."""
    if not callable(sampler):
        raise InvalidParameterError(
            f"x0_sampler must be a callable rng -> x0 (n,), got {type(sampler).__name__}"
        )
    x0 = as_float_array("the state drawn by x0_sampler", sampler(np.random.default_rng(0)))
    if x0.shape != (n,):
        raise ShapeError(f"x0_sampler must return a state of shape ({n},), got {x0.shape}")
    if not math.isfinite(state_bound) or np.max(np.abs(x0)) > state_bound:
        raise InvalidParameterError(
            f"x0_sampler drew {x0.tolist()}, outside the state box |x_i| <= {state_bound:g} "
            "(state_bound)"
        )

