"""Chained (nonholonomic) system of Cheng, Lewis & Abu-Khalaf (seed-spec S1-05, eq. 20).

    xdot1 = u1,  xdot2 = u2,  xdot3 = x1 u2     (decoded with rule R5)

State x = (x1, x2, x3), input u = (u1, u2), f = 0, g(x) = [[1, 0], [0, 1], [0, x1]].
Basis of eq. (21): the 21 monomials of degrees 2 and 4 in the decoded slide order.
Reference: Cheng, Lewis & Abu-Khalaf, Automatica 43(3):482-490, 2007.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit._typing import FloatArray
from adpkit.systems.base import ContinuousTimeSystem, as_state, zeros_like_state


@dataclass(frozen=True)
class ChainedSystem(ContinuousTimeSystem):
    """Chained form xdot = [u1, u2, x1 u2] (S1-05, eq. 20).

    State x = (x1, x2, x3), input u = (u1, u2), no drift. Equilibrium: every x with u = 0; the
    origin is not stabilizable by continuous static feedback (Brockett), so no smooth
    infinite-horizon value exists. Reference: Cheng, Lewis & Abu-Khalaf, Automatica 2007.
    """

    n_states: int = 3
    n_inputs: int = 2

    def f(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        return zeros_like_state(x, (3,))

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        G = zeros_like_state(x, (3, 2))
        G[..., 0, 0] = 1.0
        G[..., 1, 1] = 1.0
        G[..., 2, 1] = x[..., 0]
        return G

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return np.zeros(x.shape[:-1] + (3, 3))
