"""Error hierarchy of adpkit.

Every error is an :class:`AdpkitError` and also the matching builtin (``ValueError``,
``TypeError``, ``RuntimeError``, ``ImportError``), so callers can catch either.
Messages name the argument, what was expected and what was found.
"""

from __future__ import annotations


class AdpkitError(Exception):
    """Base class of every error raised by adpkit."""


class ShapeError(AdpkitError, ValueError):
    """An array has the wrong shape or number of dimensions."""


class NonFiniteError(AdpkitError, ValueError):
    """An input contains NaN or inf."""


class NotPositiveDefiniteError(AdpkitError, ValueError):
    """A weighting matrix is not symmetric positive (semi)definite as required."""


class NotStabilizingError(AdpkitError, ValueError):
    """An initial policy that must be admissible (stabilizing) is not."""


class NotStabilizableError(AdpkitError, ValueError):
    """(A, B) is not stabilizable or (A, Q) not detectable: no stabilizing Riccati solution."""


class InsufficientExcitationError(AdpkitError, ValueError):
    """Data are not persistently exciting: the least-squares regressor is rank deficient."""


class InvalidParameterError(AdpkitError, ValueError):
    """A parameter has an invalid value (sign, range, type)."""


class UnknownOptionError(InvalidParameterError):
    """A string option or configuration key is not one of the valid ones."""


class DivergenceError(AdpkitError, RuntimeError):
    """A run diverged (state beyond a bound, NaN/inf weights) and was stopped."""


class BackwardEscapeError(DivergenceError):
    """A backward-in-time weight ODE escaped to infinity before reaching t0."""


class InaccurateSolutionError(AdpkitError, RuntimeError):
    """A solve finished but its answer failed a residual or sign check."""


class NotAvailableError(AdpkitError, AttributeError):
    """The result has no such part (e.g. a value function without a critic, no CasADi form)."""


class SerializationError(AdpkitError, ValueError):
    """An object cannot be saved (a lambda, an open file) or a file cannot be loaded."""


class RunFolderError(AdpkitError, OSError):
    """A run folder cannot be written: it holds a finished run, another process writes it, or
    the output location is not writable. Nothing was computed or deleted."""


class RunFolderBusyError(RunFolderError):
    """Another process holds the run folder's lock (it is writing that run now)."""


class MissingDependencyError(AdpkitError, ImportError):
    """An optional dependency is not installed; the message names the pip extra."""


class ConvergenceWarning(UserWarning):
    """An iterative method stopped before meeting its tolerance."""


class DetectabilityWarning(UserWarning):
    """(A, Q^{1/2}) is not detectable: the stabilizing Riccati solution is the optimum over
    stabilizing feedbacks only."""


class ModelScaleWarning(UserWarning):
    """A fitted model is far beyond the scale of its data (exploding, near-cancelling weights, or
    predictions much larger than the states), so results computed on it are unreliable or slow."""


class ExtrapolationWarning(UserWarning):
    """States (a closed loop, a query) left the region the approximation was fitted on: there the
    answer is an extrapolation, with no residual check behind it."""


class IllConditionedWarning(UserWarning):
    """A linear solve was made from an ill-conditioned matrix (condition number above a stated
    bound): its answer may carry large rounding or truncation errors."""


def missing_dependency(package: str, extra: str) -> MissingDependencyError:
    """Build the error raised when optional ``package`` (pip extra ``extra``) is absent."""
    return MissingDependencyError(
        f"this feature needs the optional package {package!r}; install it with "
        f"`pip install 'adpkit[{extra}]'` (or `pip install {package}`)"
    )
