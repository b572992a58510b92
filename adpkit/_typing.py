"""Array shape conventions used throughout adpkit.

Leading ``...`` axes are batch axes; every system, cost and basis works on a batch at once.

========================  ==================================
object                    shape
========================  ==================================
state x                   (..., n)
input u                   (..., m)
disturbance d             (..., q)
f(x)                      (..., n)
g(x)                      (..., n, m)
k(x)                      (..., n, q)
basis phi(x)              (..., L)
basis jacobian dphi/dx    (..., L, n)
trajectory states         (T+1, n) or (T+1, B, n)
========================  ==================================
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray: TypeAlias = NDArray[np.float64]

__all__ = ["ArrayLike", "FloatArray"]
