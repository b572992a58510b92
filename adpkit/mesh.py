"""Training and quadrature states on a box: tensor grids, uniform samples, Halton points.

Used as the mesh x_1..x_p of the least-squares / Galerkin solvers (HDP eq. 17, the
finite-horizon weight ODE eq. 17 of deck 001, H-infinity policy evaluation) and as held-out
states for residuals.

Where to put the box. A least-squares fit of V(x, t) = w(t)^T sigma(x) is only as good as its
mesh region Omega: outside it V is an extrapolation, inside a too large box the basis spends its
terms on states the closed loop never visits (on a Van der Pol plant with |u| <= 1, the gap to
the NLP optimum was 29 % on [-2, 2]^2 against 0.3 % on [-0.8, 0.8]^2). :func:`suggest_mesh`
proposes the box from sampled trajectories, and :func:`box_excursion` measures how long states
stay outside a box (the finite-horizon solver's closed-loop check).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_option, check_positive
from adpkit.errors import InvalidParameterError, ShapeError

__all__ = [
    "BoxExcursion",
    "LinearizedLQFeedback",
    "MeshSuggestion",
    "box_excursion",
    "grid_mesh",
    "halton_points",
    "random_mesh",
    "suggest_mesh",
]

#: a state is outside the box when it is beyond a face by more than this fraction of the box
#: width on that axis (so that mesh corners and rounding never count as leaving)
BOX_RTOL = 1e-9


def _box(low: ArrayLike, high: ArrayLike, n: int | None) -> tuple[FloatArray, FloatArray]:
    lo = np.atleast_1d(as_float_array("low", low))
    hi = np.atleast_1d(as_float_array("high", high))
    if n is not None:
        lo, hi = np.broadcast_to(lo, (n,)).copy(), np.broadcast_to(hi, (n,)).copy()
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ShapeError(f"low and high must have the same shape (n,), got {lo.shape}, {hi.shape}")
    if np.any(hi <= lo):
        raise InvalidParameterError(f"need high > low on every axis, got {lo} and {hi}")
    return lo, hi


def grid_mesh(
    low: ArrayLike, high: ArrayLike, per_axis: int, n_states: int | None = None
) -> FloatArray:
    """Tensor grid of ``per_axis`` equally spaced points per axis on the box [low, high].

    ``low``/``high`` are scalars (with ``n_states``) or (n,) arrays; returns (per_axis^n, n).
    The grid includes the box corners; equal weights make it a product trapezoid-like
    quadrature for the Galerkin inner products of eq. (15).
    """
    lo, hi = _box(low, high, n_states)
    if int(per_axis) < 2:
        raise InvalidParameterError(f"per_axis must be >= 2, got {per_axis}")
    axes = [np.linspace(a, b, int(per_axis)) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, lo.size)


def random_mesh(
    low: ArrayLike,
    high: ArrayLike,
    n_points: int,
    rng: np.random.Generator,
    n_states: int | None = None,
) -> FloatArray:
    """``n_points`` uniform random samples on the box [low, high] (Monte Carlo quadrature)."""
    lo, hi = _box(low, high, n_states)
    if int(n_points) < 1:
        raise InvalidParameterError(f"n_points must be >= 1, got {n_points}")
    return lo + (hi - lo) * rng.random((int(n_points), lo.size))


def halton_points(low: ArrayLike, high: ArrayLike, n_points: int) -> FloatArray:
    """Deterministic (unscrambled) Halton points on the box: held-out states for residuals."""
    from scipy.stats import qmc

    lo, hi = _box(low, high, None)
    u = qmc.Halton(d=lo.size, scramble=False).random(int(n_points) + 1)[1:]
    return lo + (hi - lo) * u


# ----------------------------------------------------------------------------- box excursions
@dataclass(frozen=True)
class BoxExcursion:
    """How far and how long trajectories left a box (:func:`box_excursion`).

    Attributes
    ----------
    low, high : (n,) the box
    fraction_outside : (B,) per trajectory, the fraction of the time span spent outside the box
        (trapezoid weights of the sample times; uniform samples: the fraction of samples)
    max_excess : (n,) per axis, the largest distance of a state beyond the box (0 inside)
    first_exit_time : (B,) per trajectory, the first sample time outside the box (NaN: never)
    """

    low: FloatArray
    high: FloatArray
    fraction_outside: FloatArray
    max_excess: FloatArray
    first_exit_time: FloatArray

    @property
    def inside(self) -> bool:
        """True when no trajectory ever left the box."""
        return bool(np.all(self.fraction_outside == 0) and np.all(np.isnan(self.first_exit_time)))

    def describe(self) -> str:
        """One sentence: how many trajectories left, for how long, by how much per axis."""
        k = int(np.sum(~np.isnan(self.first_exit_time)))
        return (
            f"{k} of {self.fraction_outside.size} trajectories leave the box "
            f"[{np.array2string(self.low, precision=3)}, "
            f"{np.array2string(self.high, precision=3)}] (up to "
            f"{100 * float(np.max(self.fraction_outside)):.1f} % of the time, by up to "
            f"{np.array2string(self.max_excess, precision=3)} per axis)"
        )


def box_excursion(
    states: ArrayLike, low: ArrayLike, high: ArrayLike, t: ArrayLike | None = None
) -> BoxExcursion:
    """Measure how long and how far the trajectories ``states`` leave the box [low, high].

    Parameters
    ----------
    states : (T, n) one trajectory or (T, B, n) a batch, sampled at the times ``t``
        (as :attr:`adpkit.Trajectory.states`)
    low, high : (n,) the box
    t : (T,) increasing sample times; default equally spaced

    A state is outside when it passes a face by more than :data:`BOX_RTOL` times the box width
    on that axis. The fraction of time outside is the trapezoid-rule integral of that indicator
    over [t_0, t_T] divided by the span.
    """
    lo, hi = _box(low, high, None)
    X = as_float_array("states", states)
    check_last_axis("states", X, lo.size)
    if X.ndim == 2:
        X = X[:, None, :]
    if X.ndim != 3 or X.shape[0] < 1:
        raise ShapeError(f"states must have shape (T, n) or (T, B, n), got {X.shape}")
    T = X.shape[0]
    tt = np.arange(T, dtype=float) if t is None else as_float_array("t", t, ndim=1)
    if tt.shape != (T,):
        raise ShapeError(f"t must have shape ({T},) like states' first axis, got {tt.shape}")
    if T > 1 and np.any(np.diff(tt) <= 0):
        raise InvalidParameterError("t must be strictly increasing")
    tol = BOX_RTOL * (hi - lo)
    excess = np.maximum(np.maximum(lo - tol - X, X - hi - tol), 0.0)  # (T, B, n)
    out = np.any(excess > 0, axis=-1)  # (T, B)
    if T > 1:
        wts = np.zeros(T)
        dt = np.diff(tt)
        wts[:-1] += 0.5 * dt
        wts[1:] += 0.5 * dt
        fraction = (wts @ out) / (tt[-1] - tt[0])
    else:
        fraction = out[0].astype(float)
    idx = np.argmax(out, axis=0)
    first = np.where(np.any(out, axis=0), tt[idx], np.nan)
    max_excess = np.where(excess > 0, excess + tol, 0.0).max(axis=(0, 1))
    return BoxExcursion(lo, hi, np.asarray(fraction, dtype=float), max_excess, first)


# ----------------------------------------------------------------------------- suggest_mesh
class LinearizedLQFeedback:
    r"""The finite-horizon LQ feedback of the linearization at the origin, through the cost.

    With P(t) the Riccati DE solution of (A, B) = linearization of ``system`` at (0, 0), Q, R of
    ``cost`` and P(tf) = S, V_lin(x, t) = x^T P(t) x and u(x, t) = ``cost.greedy_control(g(x),
    2 P(t) x)``: for a quadratic W the LQ law -R^{-1} g(x)^T P(t) x (eq. 14 with dV/dx = 2 P x),
    for the tanh cost its saturated form (eq. 23). A module-level class, so it pickles.
    """

    def __init__(self, system: Any, cost: Any, t_final: float, terminal_weight: Any,
                 t0: float = 0.0) -> None:
        from adpkit.oracles.finite_horizon import riccati_de
        from adpkit.systems.transforms import linearize

        n, m = int(system.n_states), int(system.n_inputs)
        lin = linearize(system, np.zeros(n), np.zeros(m))
        self.system, self.cost = system, cost
        self.riccati = riccati_de(lin.A, lin.B, cost.Q, cost.R, t_final,
                                  terminal_weight=terminal_weight, t0=t0)

    def __call__(self, x: ArrayLike, t: float) -> FloatArray:
        x = np.asarray(x, dtype=float)
        P = np.asarray(self.riccati(float(t)), dtype=float)
        return np.asarray(self.cost.greedy_control(self.system.g(x), 2.0 * x @ P), dtype=float)


@dataclass(frozen=True)
class MeshSuggestion:
    """A proposed mesh box (:func:`suggest_mesh`).

    Attributes
    ----------
    low, high : (n,) the suggested box: the trajectories' extent widened by ``margin``
    extent_low, extent_high : (n,) the smallest and largest state of the sampled trajectories
    margin : the relative widening used
    method : "closed_loop" or "nlp", where the trajectories came from
    t : (T,) the trajectories' sample times
    states : (T, B, n) the sampled trajectories
    """

    low: FloatArray
    high: FloatArray
    extent_low: FloatArray
    extent_high: FloatArray
    margin: float
    method: str
    t: FloatArray
    states: FloatArray

    def grid(self, per_axis: int) -> FloatArray:
        """:func:`grid_mesh` on the suggested box, (per_axis^n, n)."""
        return grid_mesh(self.low, self.high, per_axis)

    def random(self, n_points: int, rng: np.random.Generator) -> FloatArray:
        """:func:`random_mesh` on the suggested box, (n_points, n)."""
        return random_mesh(self.low, self.high, n_points, rng)

    def halton(self, n_points: int) -> FloatArray:
        """:func:`halton_points` on the suggested box (held-out states), (n_points, n)."""
        return halton_points(self.low, self.high, n_points)

    def contains(self, x: ArrayLike) -> np.ndarray:
        """Whether each state x (..., n) lies in the box (to :data:`BOX_RTOL`), (...)."""
        x = as_float_array("x", x)
        check_last_axis("x", x, self.low.size)
        tol = BOX_RTOL * (self.high - self.low)
        return np.all((x >= self.low - tol) & (x <= self.high + tol), axis=-1)


def suggest_mesh(
    system: Any,
    cost: Any,
    t_final: float,
    x0_samples: ArrayLike,
    *,
    margin: float = 0.1,
    method: Literal["closed_loop", "nlp"] = "closed_loop",
    terminal_cost: ArrayLike | None = None,
    policy: Any = None,
    symmetric: bool = False,
    n_samples: int = 201,
    n_intervals: int = 40,
) -> MeshSuggestion:
    """Propose a mesh box that covers where the (near-)optimal closed loop goes from x0_samples.

    Parameters
    ----------
    system : a :class:`~adpkit.systems.base.ContinuousTimeSystem` (a regulation problem: the
        origin is the equilibrium, f(0) = 0)
    cost : QuadraticCost or TanhSaturatedCost
    t_final : horizon tf (from t0 = 0)
    x0_samples : (B, n) or (n,) initial states the controller must serve
    margin : relative widening of the trajectories' extent on each axis (low - margin * width,
        high + margin * width), >= 0
    method : where the trajectories come from.
        ``"closed_loop"``: :func:`adpkit.simulate_ct` of ``policy(x, t)`` (e.g. a first
        finite-horizon solution's ``policy``), by default the LQ feedback of the linearization
        at the origin (:class:`LinearizedLQFeedback`, saturated through the cost when the input
        is bounded).
        ``"nlp"``: the open-loop optimal trajectories of the direct NLP
        (:func:`adpkit.oracles.nlp.solve_ocp_nlp`, ``n_intervals`` Radau intervals); needs
        CasADi (MissingDependencyError naming the ``bench`` extra without it)
    terminal_cost : None (phi = 0) or an (n, n) PSD matrix S (phi = x^T S x)
    policy : the feedback to simulate with ``method="closed_loop"``; None: the linearized LQ
    symmetric : make the box symmetric about the origin on every axis ([-r_i, r_i] with r_i
        the larger of |low_i|, |high_i|), as for problems with sign symmetries x -> -x
    n_samples : sample times of each closed-loop simulation

    An axis along which no trajectory moves (zero width) is given the largest width of the
    other axes (1 if every axis has zero width), so the box never degenerates.

    Returns
    -------
    MeshSuggestion with the box, its mesh builders (``grid``, ``random``, ``halton``) and the
    trajectories' extent.

    Raises
    ------
    MissingDependencyError
        ``method="nlp"`` without CasADi.
    DivergenceError
        when a closed-loop simulation leaves every bound (the feedback does not regulate).
    """
    from adpkit.costs import QuadraticCost, TanhSaturatedCost
    from adpkit.systems.base import ContinuousTimeSystem

    check_option("method", method, ("closed_loop", "nlp"))
    if not isinstance(system, ContinuousTimeSystem):
        raise InvalidParameterError(
            f"system must be a ContinuousTimeSystem, got {type(system).__name__}"
        )
    if not isinstance(cost, QuadraticCost | TanhSaturatedCost):
        raise InvalidParameterError(
            f"cost must be a QuadraticCost or TanhSaturatedCost, got {type(cost).__name__}"
        )
    n = int(system.n_states)
    X0 = np.atleast_2d(as_float_array("x0_samples", x0_samples))
    check_last_axis("x0_samples", X0, n)
    if X0.ndim != 2 or X0.shape[0] < 1:
        raise ShapeError(f"x0_samples must have shape (B, {n}) or ({n},), got {X0.shape}")
    tf = check_positive("t_final", float(t_final))
    m_ = float(margin)
    if not (np.isfinite(m_) and m_ >= 0):
        raise InvalidParameterError(f"margin must be a finite number >= 0, got {margin!r}")
    S = None
    if terminal_cost is not None:
        from adpkit._validation import as_symmetric

        S = as_symmetric("terminal_cost", terminal_cost, n)

    if method == "nlp":
        from adpkit._casadi import require_casadi

        require_casadi()
        from adpkit.oracles.nlp import solve_ocp_nlp

        runs = [solve_ocp_nlp(system, cost, x0, tf, terminal_weight=S,
                              n_intervals=int(n_intervals)) for x0 in X0]
        t = runs[0].t
        states = np.stack([r.states for r in runs], axis=1)
    else:
        from adpkit.simulate import simulate_ct

        fb = LinearizedLQFeedback(system, cost, tf, S) if policy is None else policy
        traj = simulate_ct(system, fb, X0, tf, n_samples=int(n_samples))
        t, states = traj.t, traj.states
    lo, hi = states.min(axis=(0, 1)), states.max(axis=(0, 1))
    width = hi - lo
    floor = float(width.max()) if width.max() > 0 else 1.0
    width = np.where(width > 0, width, floor)
    low, high = lo - m_ * width, hi + m_ * width
    flat = hi - lo <= 0
    low, high = np.where(flat, lo - 0.5 * width, low), np.where(flat, hi + 0.5 * width, high)
    if symmetric:
        r = np.maximum(np.abs(low), np.abs(high))
        low, high = -r, r
    return MeshSuggestion(low, high, lo, hi, m_, method, np.asarray(t, float), states)
