"""An adpkit environment seen as a sampled plant, for adpkit's data-driven learners.

:class:`EnvPlant` is a :class:`~adpkit.DiscreteTimeSystem` whose ``step(x, u)`` is measured by
stepping the environment: a learner that only samples the plant (Q-learning, the online
regulator, an identifier's exploration) then learns from the environment itself, and
:attr:`EnvPlant.n_steps` counts the environment steps it used. A state the learner asks for
that is not the environment's current one (a reset of its exploration scheme) is set with
``env.reset(options={"state": x})``, counted in :attr:`EnvPlant.n_resets`, not in ``n_steps``.
The learner's input is clipped by the environment to its action box; :attr:`EnvPlant.n_clipped`
counts the inputs that were changed by it.

``g`` is the model's input matrix (the online regulator of Dierks & Jagannathan 2012 assumes g
known, f unknown); ``f`` is not available from a sampled plant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import check_instance
from adpkit.errors import NotAvailableError
from adpkit.gym.env import AdpkitEnv, EnvModel
from adpkit.systems.base import DiscreteTimeSystem

__all__ = ["EnvPlant"]


class EnvPlant(DiscreteTimeSystem):
    """A sampled plant: ``step`` steps an :class:`AdpkitEnv` (module docstring).

    Parameters
    ----------
    env : an AdpkitEnv, or a Gymnasium wrapper of one (``gymnasium.make("adpkit/...")``); the
        unwrapped env is stepped

    Attributes
    ----------
    n_steps : environment steps taken so far
    n_resets : resets to a state the learner asked for
    n_clipped : steps whose input the env clipped to its action box

    Examples
    --------
    >>> import numpy as np, gymnasium, adpkit.gym
    >>> plant = EnvPlant(gymnasium.make("adpkit/DierksOnlineExample1-v0"))
    >>> x1 = plant.step(np.array([[0.5, -0.5], [1.0, 0.0]]), np.zeros((2, 1)))
    >>> plant.n_steps, plant.n_resets
    (2, 2)
    """

    def __init__(self, env: Any) -> None:
        inner = getattr(env, "unwrapped", env)
        check_instance("env", inner, AdpkitEnv)
        self.env: AdpkitEnv = inner
        self.model: EnvModel = self.env.model
        self.n_states = self.model.n_states
        self.n_inputs = self.model.n_inputs
        self.n_steps = 0
        self.n_resets = 0
        self.n_clipped = 0

    def step(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """x_{k+1} measured by one env step per row of the batch, (..., n), (..., m) -> (..., n)."""
        xs, us = self._check_xu(x, u)
        xs, us = np.asarray(xs, dtype=float), np.asarray(us, dtype=float)
        batch = np.broadcast_shapes(xs.shape[:-1], us.shape[:-1])
        X = np.broadcast_to(xs, batch + (self.n_states,)).reshape(-1, self.n_states)
        U = np.broadcast_to(us, batch + (self.n_inputs,)).reshape(-1, self.n_inputs)
        out = np.empty_like(X)
        for i in range(X.shape[0]):
            current = self.env.state
            if current is None or not np.array_equal(current, X[i]):
                self.env.reset(options={"state": X[i]})
                self.n_resets += 1
            obs, _, _, _, info = self.env.step(U[i])
            self.n_steps += 1
            self.n_clipped += int(not np.array_equal(info["u"], U[i]))
            out[i] = obs
        return out.reshape(batch + (self.n_states,))

    def rhs(self, x: ArrayLike, u: ArrayLike, d: ArrayLike | None = None) -> FloatArray:
        """The measured map (= :meth:`step`); ``d`` must be None."""
        if d is not None:
            raise NotAvailableError("an EnvPlant has no disturbance input (d)")
        return self.step(x, u)

    def f(self, x: FloatArray) -> FloatArray:
        """Not available: a sampled plant has no drift model (use ``plant.model.f``)."""
        raise NotAvailableError(
            "EnvPlant samples the environment and exposes no f(x); the learner must not use f "
            "(the model's f is env.unwrapped.model.f)"
        )

    def g(self, x: FloatArray) -> FloatArray:
        """The model's input matrix g(x), (..., n) -> (..., n, m)."""
        return self.model.g(x)

    def __repr__(self) -> str:
        return f"EnvPlant({self.env!r}, n_steps={self.n_steps})"
