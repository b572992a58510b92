"""The result contract shared by every solver and every learner.

Every solver, and every learner's ``run``, returns a frozen subclass of :class:`Solution`:

- ``status`` (:class:`Status`), ``message``, ``n_iter``, ``stats`` (diagnostics: residuals,
  conditioning, timings) and the ``converged`` property (``status is Status.SUCCESS``);
- ``policy(x, t=None)``, which :func:`adpkit.simulate` and :func:`adpkit.simulate_ct` take as
  it is, and ``value(x, t=None)`` wherever there is a critic;
- ``save(path)`` / :func:`adpkit.load` (one ``.npz`` archive: the arrays, plus a JSON document
  that describes everything else), and pickling;
- ``to_casadi()``: the policy as a ``casadi.Function`` ``u = policy(x, t)`` where the policy is
  built from polynomial or quadratic features.

Failures and ``throw`` (as diffrax's ``diffeqsolve(..., throw=...)``): with ``throw=True`` (the
default) a failed solve raises the named error of its status (:data:`STATUS_ERRORS`);
``throw=False`` returns the Solution with that status and its message instead. Bad *input*
(shapes, NaN, invalid options) always raises, whatever ``throw`` says: it is not a result.
A solve that stops at its iteration limit has status MAX_ITER: with ``throw=True`` it warns
:class:`~adpkit.errors.ConvergenceWarning` and returns, since the iterate is often still usable.
"""

from __future__ import annotations

import enum
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

from adpkit._casadi import require_casadi
from adpkit._serialize import load_object, save_object
from adpkit._typing import ArrayLike, FloatArray
from adpkit.errors import (
    AdpkitError,
    BackwardEscapeError,
    ConvergenceWarning,
    DivergenceError,
    InaccurateSolutionError,
    InsufficientExcitationError,
    NotAvailableError,
    NotStabilizingError,
)

if TYPE_CHECKING:
    import os

__all__ = [
    "STATUS_ERRORS",
    "Solution",
    "Status",
    "finish",
    "load",
    "status_of",
]


class Status(enum.Enum):
    """How a solve or a learning run ended."""

    #: met its tolerance; the answer passed its checks (stability, residual, sign)
    SUCCESS = "success"
    #: stopped at its iteration limit before meeting the tolerance
    MAX_ITER = "max_iter"
    #: NaN/inf or a blow-up bound in the states or the weights
    DIVERGED = "diverged"
    #: a backward-in-time weight ODE escaped to infinity before reaching t0
    ESCAPED = "escaped"
    #: the data do not excite every unknown (rank-deficient regressor)
    NOT_EXCITED = "not_excited"
    #: a gain or policy that is, or had to be, stabilizing is not
    NOT_STABILIZING = "not_stabilizing"
    #: finished, but a residual or sign check of the answer failed
    INACCURATE = "inaccurate"


#: the error a failed status raises with ``throw=True`` (MAX_ITER warns instead)
STATUS_ERRORS: dict[Status, type[AdpkitError]] = {
    Status.DIVERGED: DivergenceError,
    Status.ESCAPED: BackwardEscapeError,
    Status.NOT_EXCITED: InsufficientExcitationError,
    Status.NOT_STABILIZING: NotStabilizingError,
    Status.INACCURATE: InaccurateSolutionError,
}


def status_of(error: BaseException) -> Status | None:
    """The status a solver failure error stands for (None: not a solver failure, re-raise).

    The most specific class wins (:class:`BackwardEscapeError` is a DivergenceError).
    """
    for status in (Status.ESCAPED, Status.DIVERGED, Status.NOT_EXCITED, Status.NOT_STABILIZING,
                   Status.INACCURATE):
        if isinstance(error, STATUS_ERRORS[status]):
            return status
    return None


S = TypeVar("S", bound="Solution")


def finish(solution: S, throw: bool, *, stacklevel: int = 3) -> S:
    """Apply the ``throw`` rule to a finished solution and return it.

    SUCCESS returns. MAX_ITER warns ConvergenceWarning when ``throw`` and returns. Any other
    status raises its :data:`STATUS_ERRORS` class with the solution's message when ``throw``,
    else returns the solution.
    """
    status = solution.status
    if status is Status.SUCCESS:
        return solution
    if status is Status.MAX_ITER:
        if throw:
            warnings.warn(solution.message, ConvergenceWarning, stacklevel=stacklevel)
        return solution
    if throw:
        raise STATUS_ERRORS[status](solution.message)
    return solution


@dataclass(frozen=True, eq=False, kw_only=True)
class Solution:
    """Base of every solver's and learner's result (see the module docstring).

    Attributes
    ----------
    status : how the run ended (:class:`Status`)
    message : what happened, in words
    n_iter : iterations (offline solvers) or steps (online learners) performed
    stats : diagnostics keyed by name: residuals, conditioning, timings
    """

    status: Status = Status.SUCCESS
    message: str = ""
    n_iter: int = 0
    stats: Mapping[str, Any] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        """Whether the run ended with :attr:`Status.SUCCESS`."""
        return self.status is Status.SUCCESS

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """The learned feedback u = policy(x, t), batched: x (..., n) -> (..., m)."""
        raise NotAvailableError(f"{type(self).__name__} has no policy")

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """The learned value V(x, t), batched: x (..., n) -> (...)."""
        raise NotAvailableError(f"{type(self).__name__} has no critic, so no value function")

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write this solution to ``path`` (an ``.npz`` archive), atomically."""
        save_object(self, path)

    def to_casadi(self) -> Any:
        """The policy as ``casadi.Function('policy', [x, t], [u])`` (x (n,), t scalar, u (m,)).

        Available where the policy is built from polynomial or quadratic features (or is
        linear); otherwise :class:`~adpkit.errors.NotAvailableError`.
        """
        ca = require_casadi()
        n = self._casadi_n_states()
        x = ca.SX.sym("x", n)
        t = ca.SX.sym("t")
        u = self._casadi_policy(x, t)
        return ca.Function("policy", [x, t], [u], ["x", "t"], ["u"])

    # -- hooks for subclasses ----------------------------------------------------------------
    def _casadi_n_states(self) -> int:
        raise NotAvailableError(f"{type(self).__name__} has no CasADi form of its policy")

    def _casadi_policy(self, x: Any, t: Any) -> Any:
        """The policy as a CasADi expression of the symbols x (n,) and t."""
        raise NotAvailableError(f"{type(self).__name__} has no CasADi form of its policy")


def load(path: str | os.PathLike[str], *, allow: tuple[str, ...] = ()) -> Any:
    """Read a solution written by :meth:`Solution.save`.

    Classes are re-created from the modules recorded in the file: adpkit's own always, other
    modules (a user's plant class, say) only when named in ``allow`` (their top-level package
    name, e.g. ``allow=("myplants",)``); like unpickling, this imports those modules, so load only
    files you trust.
    """
    return load_object(path, allow=allow)
