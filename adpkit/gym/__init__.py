"""Gymnasium environments that carry their models (extra ``gym``: ``pip install 'adpkit[gym]'``).

:func:`make_env` wraps any adpkit system and cost as a :class:`gymnasium.Env` (observation = state,
action = input in a Box, reward = -stage cost, truncation at the horizon) whose
``env.unwrapped.model`` (:class:`EnvModel`) holds f, g, their Jacobians, the cost, dt and the
known optimum. Importing this module registers the seeds' benchmark systems
(:data:`ENV_IDS`, :mod:`adpkit.gym.registry`) for ``gymnasium.make("adpkit/...")``.
:class:`EnvPlant` turns an environment back into a sampled adpkit plant for the data-driven
learners, counting environment steps.

>>> import gymnasium, numpy as np
>>> import adpkit.gym
>>> env = gymnasium.make("adpkit/DierksOnlineExample1-v0")
>>> x0, _ = env.reset(seed=1)
>>> model = env.unwrapped.model
>>> u = model.optimum.policy(x0)
>>> x1, reward, terminated, truncated, _ = env.step(u)
>>> bool(np.allclose(x1, model.step(x0, u))), bool(np.isclose(reward, -model.stage_cost(x0, u)))
(True, True)
"""

from adpkit.errors import missing_dependency

try:
    import gymnasium  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise missing_dependency("gymnasium", "gym") from exc

from adpkit.gym.env import (
    DEFAULT_ACTION_BOUND,
    DEFAULT_STATE_BOUND,
    AdpkitEnv,
    EnvModel,
    KnownOptimum,
    ResetNeededError,
    UniformSampler,
    make_env,
)
from adpkit.gym.plant import EnvPlant
from adpkit.gym.registry import ENV_IDS, register_envs

register_envs()

__all__ = [
    "DEFAULT_ACTION_BOUND",
    "DEFAULT_STATE_BOUND",
    "ENV_IDS",
    "AdpkitEnv",
    "EnvModel",
    "EnvPlant",
    "KnownOptimum",
    "ResetNeededError",
    "UniformSampler",
    "make_env",
    "register_envs",
]
