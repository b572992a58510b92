"""The seeds' benchmark systems as registered Gymnasium ids (``gymnasium.make("adpkit/...")``).

Importing :mod:`adpkit.gym` registers them (or use ``gymnasium.make("adpkit.gym:adpkit/...")``,
which imports it). Every id is built from the core systems of :mod:`adpkit.systems` (no
reproduction is imported) with Q = I, R = 1 unless stated:

=================================  ==========================================  =====  ====  =====
id                                 system                                      x0 in  H     |u|<=
=================================  ==========================================  =====  ====  =====
adpkit/DierksOnlineExample1-v0     S0-06 example 1, x+ = A x + B u (linear)    1      50    5
adpkit/DierksOnlineExample2-v0     S0-06 example 2, x1+ = x1 x2, ...           0.5    50    5
adpkit/DierksOfflineExample1-v0    S0-05a example 1 (linear)                   0.5    50    5
adpkit/DierksOfflineExample2-v0    S0-05b example 2, x1+ = -sin(0.5 x2), ...   0.5    50    5
adpkit/ConverseHJB-v0              Vamvoudakis-Lewis CT system, rk4, dt 0.05   1      200   5
adpkit/RTAC-v0                     RTAC/TORA CT system, rk4, dt 0.1, tanh W    0.5    300   2
=================================  ==========================================  =====  ====  =====

"x0 in" is the half-width a of the uniform initial-state box [-a, a]^n, H the horizon, |u| <= the
action box. Every id truncates an episode when a state leaves |x_i| <= 10. No id renders: a
``render_mode`` (which ``gymnasium.make`` callers such as stable-baselines3 pass) is accepted and
unused. The action boxes do
not bind on the known optimal inputs from the x0 box (DARE gains: at most 1.9 for example 1,
2.0 for offline example 1; converse-HJB u* = -(cos 2x1 + 2) x2: at most 3).

Version history: v0, first version.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from adpkit._typing import FloatArray
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import InvalidParameterError
from adpkit.gym.env import AdpkitEnv, KnownOptimum, UniformSampler, make_env
from adpkit.systems.converse_hjb import ConverseHJBSystem
from adpkit.systems.jagannathan import (
    DierksOfflineNonlinear,
    DierksOnlineNonlinear,
    offline_example1,
    online_example1,
)
from adpkit.systems.rtac import RTAC

__all__ = [
    "ENV_IDS",
    "converse_hjb_env",
    "dierks_offline_example1_env",
    "dierks_offline_example2_env",
    "dierks_online_example1_env",
    "dierks_online_example2_env",
    "register_envs",
    "rtac_env",
]

#: the escape bound of every registered id (|x_i| <= 10)
STATE_BOUND = 10.0
#: the action bound of the DT ids and of the converse-HJB id
ACTION_BOUND = 5.0
DT_HORIZON = 50


def _box(half: float, n: int) -> UniformSampler:
    return UniformSampler(np.full(n, -half), np.full(n, half))


def _no_render(render_mode: str | None) -> None:
    """``render_mode`` is part of Gymnasium's make protocol (stable-baselines3's make_vec_env
    passes "rgb_array"); adpkit environments do not render, so it is accepted and unused
    (``env.render()`` raises)."""
    if render_mode is not None and not isinstance(render_mode, str):
        raise InvalidParameterError(
            f"render_mode must be a string or None, got {type(render_mode).__name__}"
        )


def dierks_online_example1_env(
    horizon: int = DT_HORIZON, render_mode: str | None = None
) -> AdpkitEnv:
    """``adpkit/DierksOnlineExample1-v0``: S0-06 example 1 (Dierks & Jagannathan 2012).

    Dynamics x+ = [[0, -0.8], [0.8, 1.8]] x + [0, -1]^T u (open-loop unstable, |lambda| = 1.31).
    Reward -(x^T x + u^2). Action u in [-5, 5]. Starting state uniform in [-1, 1]^2 (the
    online regulator's reset box). Truncation at ``horizon`` (50) or |x_i| > 10.
    Known optimum: the DARE, P = [[1.5063, 1.0049], [1.0049, 3.7879]], u* = [0.6329, 1.2561] x.
    """
    _no_render(render_mode)
    return make_env(online_example1(), QuadraticCost(np.eye(2), 1.0), _box(1.0, 2), horizon,
                    action_bound=ACTION_BOUND, state_bound=STATE_BOUND)


def dierks_online_example2_env(
    horizon: int = DT_HORIZON, render_mode: str | None = None
) -> AdpkitEnv:
    """``adpkit/DierksOnlineExample2-v0``: S0-06 example 2 (Dierks & Jagannathan 2012).

    Dynamics x1+ = x1 x2, x2+ = x1^2 + 1.8 x2 - u (g = [0, -1]^T). Reward -(x^T x + u^2).
    Action u in [-5, 5]. Starting state uniform in [-0.5, 0.5]^2 (where the initial control
    u0 = [0.4, 1.24] x stabilizes). Truncation at ``horizon`` (50) or |x_i| > 10.
    Known optimum: none (the DARE of the linearization is exact only at the origin).
    """
    _no_render(render_mode)
    return make_env(DierksOnlineNonlinear(), QuadraticCost(np.eye(2), 1.0), _box(0.5, 2),
                    horizon, action_bound=ACTION_BOUND, state_bound=STATE_BOUND)


def dierks_offline_example1_env(
    horizon: int = DT_HORIZON, render_mode: str | None = None
) -> AdpkitEnv:
    """``adpkit/DierksOfflineExample1-v0``: S0-05a example 1 (Dierks, Thumati & Jagannathan 2009).

    Dynamics x+ = [[0.3, -0.8], [0.8, 1.8]] x + [0, -1]^T u. Reward -(x^T x + u^2). Action u in
    [-5, 5]. Starting state uniform in [-0.5, 0.5]^2 (the HDP training region). Truncation at
    ``horizon`` (50) or |x_i| > 10. Known optimum: the DARE, u* = [0.6910, 1.3405] x.
    """
    _no_render(render_mode)
    return make_env(offline_example1(), QuadraticCost(np.eye(2), 1.0), _box(0.5, 2), horizon,
                    action_bound=ACTION_BOUND, state_bound=STATE_BOUND)


def dierks_offline_example2_env(
    horizon: int = DT_HORIZON, render_mode: str | None = None
) -> AdpkitEnv:
    """``adpkit/DierksOfflineExample2-v0``: S0-05b example 2 (Dierks, Thumati & Jagannathan 2009).

    Dynamics x1+ = -sin(0.5 x2), x2+ = -cos(1.4 x2) sin(0.9 x1) + u. Reward -(x^T x + u^2).
    Action u in [-5, 5]. Starting state uniform in [-0.5, 0.5]^2 (the HDP training region).
    Truncation at ``horizon`` (50) or |x_i| > 10. Known optimum: none in closed form (the
    reference is HDP with the known f, g; the linearization's DARE is exact at the origin).
    """
    _no_render(render_mode)
    return make_env(DierksOfflineNonlinear(), QuadraticCost(np.eye(2), 1.0), _box(0.5, 2),
                    horizon, action_bound=ACTION_BOUND, state_bound=STATE_BOUND)


def _converse_value(x: FloatArray) -> FloatArray:
    return ConverseHJBSystem().optimal_value(x)


def _converse_policy(x: FloatArray) -> FloatArray:
    return ConverseHJBSystem().optimal_control(x)


def converse_hjb_env(
    horizon: int = 200, dt: float = 0.05, render_mode: str | None = None
) -> AdpkitEnv:
    """``adpkit/ConverseHJB-v0``: the converse-HJB system (Vamvoudakis & Lewis 2010), sampled.

    CT dynamics xdot = [-x1 + x2, -0.5 x1 - 0.5 x2 (1 - (cos 2x1 + 2)^2)] + [0, cos 2x1 + 2]^T u,
    one RK4 step of ``dt`` (0.05) per env step with u held. Reward -dt (x^T x + u^2) (rectangle
    rule of the cost integral). Action u in [-5, 5]. Starting state uniform in [-1, 1]^2.
    Truncation at ``horizon`` (200 steps = 10 time units) or |x_i| > 10.
    Known optimum (of the CT problem): V*(x) = 0.5 x1^2 + x2^2, u* = -(cos 2x1 + 2) x2; the
    sampled problem's optimum differs from it by O(dt).
    """
    _no_render(render_mode)
    optimum = KnownOptimum(
        _converse_value, _converse_policy,
        "optimum of the continuous-time problem (converse HJB, Vamvoudakis & Lewis 2010): "
        "V*(x) = 0.5 x1^2 + x2^2, u* = -(cos 2x1 + 2) x2; for the sampled env (rk4, rectangle-"
        "rule cost) it is optimal up to O(dt) and up to the tail of the finite horizon",
    )
    return make_env(ConverseHJBSystem(), QuadraticCost(np.eye(2), 1.0), _box(1.0, 2), horizon,
                    dt=dt, method="rk4", action_bound=ACTION_BOUND, state_bound=STATE_BOUND,
                    optimum=optimum)


def rtac_env(horizon: int = 300, dt: float = 0.1, render_mode: str | None = None) -> AdpkitEnv:
    """``adpkit/RTAC-v0``: the RTAC/TORA benchmark (Bupp, Bernstein & Coppola 1998), sampled.

    CT dynamics of :class:`adpkit.systems.rtac.RTAC` (eps = 0.2) without the disturbance
    (d = 0), one RK4 step of ``dt`` (0.1) per env step. Reward -dt (x^T Q x + W(u)),
    Q = diag(1, 0.1, 0.1, 0.1), W the tanh-saturated input cost of S1-09 with |u| <= 2, R = 1
    (the constrained case of S1-08). Action u in [-2, 2] (the cost's bound). Starting state
    uniform in [-0.5, 0.5]^4. Truncation at ``horizon`` (300 steps = 30 time units) or
    |x_i| > 10. Known optimum: none.
    """
    _no_render(render_mode)
    cost = TanhSaturatedCost(np.diag([1.0, 0.1, 0.1, 0.1]), 1.0, [2.0])
    return make_env(RTAC(eps=0.2), cost, _box(0.5, 4), horizon, dt=dt, method="rk4",
                    state_bound=STATE_BOUND)


_FACTORIES: dict[str, Callable[..., AdpkitEnv]] = {
    "adpkit/DierksOnlineExample1-v0": dierks_online_example1_env,
    "adpkit/DierksOnlineExample2-v0": dierks_online_example2_env,
    "adpkit/DierksOfflineExample1-v0": dierks_offline_example1_env,
    "adpkit/DierksOfflineExample2-v0": dierks_offline_example2_env,
    "adpkit/ConverseHJB-v0": converse_hjb_env,
    "adpkit/RTAC-v0": rtac_env,
}

#: every id :func:`register_envs` registers
ENV_IDS: tuple[str, ...] = tuple(_FACTORIES)


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (done on ``import adpkit.gym``; idempotent)."""
    for env_id, factory in _FACTORIES.items():
        if env_id not in gymnasium.registry:
            entry: Any = f"{__name__}:{factory.__name__}"
            gymnasium.register(id=env_id, entry_point=entry)
