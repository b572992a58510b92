"""The contract every solver and learner keeps (issue 8), as data: one ContractCase each.

Each ``cases_<family>.py`` module beside this file defines ``CASES: list[ContractCase]`` on
plants written in that module (not taken from adpkit). ``test_contract.py`` loads them all.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from adpkit import Solution, Status, Trajectory


@dataclass(frozen=True)
class ContractCase:
    """One solver or learner under the contract.

    name : the solver or learner, e.g. ``"policy_iteration[model]"``
    solve : ``solve(throw)`` on a well-posed problem; must end with status SUCCESS
    simulate : runs ``adpkit.simulate`` / ``simulate_ct`` with ``solution.policy`` as it is;
        None for a result without a controller (the identifier), whose ``policy`` must then
        raise NotAvailableError
    states : (B, n) states at which policies / values are compared after a round trip
    t : the time passed as ``policy(x, t)`` in comparisons (None for time-invariant policies)
    fail : ``fail(throw)`` on a problem built to fail (None only with a stated reason)
    fail_status : the Status ``fail(False)`` must return
    has_value : the solution has a critic, so ``value(x, t)`` must work
    casadi : ``to_casadi()`` must work (polynomial or quadratic features, or linear)
    """

    name: str
    solve: Callable[[bool], Solution]
    simulate: Callable[[Solution], Trajectory] | None
    states: np.ndarray
    fail: Callable[[bool], Solution] | None
    fail_status: Status | None
    t: float | None = None
    has_value: bool = True
    casadi: bool = False
    no_fail_reason: str = ""
