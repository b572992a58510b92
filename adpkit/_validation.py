"""Validation helpers: check user input once, at the boundary, with named messages."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit.errors import (
    InvalidParameterError,
    NonFiniteError,
    NotPositiveDefiniteError,
    ShapeError,
    UnknownOptionError,
)

#: dtype kinds accepted as real numbers: signed/unsigned integers, floats, and object arrays
#: (checked entry by entry on conversion); bool 'b', complex 'c', strings 'U'/'S' are refused
_REAL_KINDS = frozenset("iufO")


def as_float_array(
    name: str, value: ArrayLike, ndim: int | None = None, *, finite: bool = True
) -> FloatArray:
    """Convert ``value`` to a finite float64 array, optionally of a given ``ndim``.

    ``finite=False`` lets NaN and inf through (for evaluations whose caller checks them).
    Only real numbers are accepted: strings, bools, complex numbers, ragged nestings and
    objects without a real value are refused with :class:`ShapeError` naming ``name``.
    """
    if isinstance(value, str | bytes):
        raise ShapeError(f"{name} must be a real numeric array, got a string {value!r:.40}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ShapeError(
            f"{name} must be a real numeric array (not ragged), got {type(value).__name__}"
        ) from exc
    if raw.dtype.kind not in _REAL_KINDS:
        raise ShapeError(
            f"{name} must be a real numeric array, got dtype {raw.dtype} "
            f"({type(value).__name__})"
        )
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ShapeError(
            f"{name} must be a real numeric array, got {type(value).__name__} with entries "
            f"that are not real numbers"
        ) from exc
    if ndim is not None and arr.ndim != ndim:
        raise ShapeError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} contains NaN or inf")
    return arr


def as_matrix(name: str, value: ArrayLike, shape: tuple[int | None, int | None]) -> FloatArray:
    """A finite 2-D float matrix; ``None`` entries of ``shape`` are free.

    A scalar or 1-D input is promoted for the 1x1 / column cases (``shape`` decides).
    """
    arr = as_float_array(name, value)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if shape[1] == 1 or (shape[0] is not None and shape[0] == arr.size and shape[1] is None):
            arr = arr.reshape(-1, 1)
        else:
            arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise ShapeError(f"{name} must be a matrix, got shape {arr.shape}")
    if arr.size == 0:
        raise ShapeError(
            f"{name} must have at least one row and at least one column (at least 1 x 1), "
            f"got shape {arr.shape}"
        )
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            expected = tuple("*" if s is None else s for s in shape)
            raise ShapeError(f"{name} must have shape {expected}, got {arr.shape}")
    return arr


def as_square(name: str, value: ArrayLike, n: int | None = None) -> FloatArray:
    """A finite square matrix, of size ``n`` when given."""
    arr = as_matrix(name, value, (n, n))
    if arr.shape[0] != arr.shape[1]:
        raise ShapeError(f"{name} must be square, got shape {arr.shape}")
    return arr


def as_symmetric(
    name: str, value: ArrayLike, n: int | None = None, rtol: float = 1e-10
) -> FloatArray:
    """A finite symmetric matrix (returned exactly symmetrized)."""
    M = as_square(name, value, n)
    scale = max(1.0, float(np.max(np.abs(M))))
    if not np.allclose(M, M.T, atol=rtol * scale, rtol=0.0):
        raise NotPositiveDefiniteError(
            f"{name} must be symmetric; max |{name} - {name}^T| = {np.max(np.abs(M - M.T)):.3g}"
        )
    return 0.5 * (M + M.T)


def check_psd(name: str, M: FloatArray, strict: bool, tol: float = 1e-12) -> None:
    """Raise unless symmetric ``M`` is positive semidefinite (``strict``: definite)."""
    eig = np.linalg.eigvalsh(M)
    scale = max(1.0, float(np.max(np.abs(eig))))
    lo = float(eig.min())
    if strict and lo <= tol * scale:
        raise NotPositiveDefiniteError(
            f"{name} must be positive definite; its smallest eigenvalue is {lo:.6g}"
        )
    if not strict and lo < -tol * scale:
        raise NotPositiveDefiniteError(
            f"{name} must be positive semidefinite; its smallest eigenvalue is {lo:.6g}"
        )


def check_option(name: str, value: Any, valid: Iterable[Any]) -> None:
    """Raise :class:`UnknownOptionError` unless ``value`` is one of ``valid``."""
    valid = tuple(valid)
    if not any(option_equals(value, v) for v in valid):
        raise UnknownOptionError(
            f"unknown {name} {value!r:.60}; valid values are: {', '.join(map(repr, valid))}"
        )


def option_equals(value: Any, valid: Any) -> bool:
    """Whether option ``value`` is the valid choice ``valid``: same kind (a bool is not 1, 1.0
    is not "1") and equal; an array or any object whose ``==`` is not a plain bool never is."""
    if isinstance(value, bool | np.bool_) != isinstance(valid, bool):
        return False
    if isinstance(valid, str):
        return isinstance(value, str) and value == valid
    if isinstance(valid, bool):
        return bool(value) == valid
    if valid is None:
        return value is None
    if isinstance(valid, int):
        return isinstance(value, int | np.integer) and int(value) == valid
    try:
        return bool(type(value) is type(valid) and value == valid)
    except (TypeError, ValueError):
        return False


def as_real(name: str, value: Any) -> float:
    """``value`` as a Python float: a real number (int, float, numpy scalar or 0-d array).

    A bool, a string, a complex number, an array of more than one entry or any other object
    raises :class:`InvalidParameterError` naming ``name``; an int beyond the float range
    becomes +-inf (so that a finiteness check after it names the value). NaN and inf pass.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:
            return math.inf if value > 0 else -math.inf  # copysign would overflow too
    arr = None
    if not isinstance(value, bool | np.bool_ | str | bytes):
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError):
            arr = None
    if arr is None or arr.ndim != 0 or arr.dtype.kind not in "iuf":
        raise InvalidParameterError(
            f"{name} must be a real number, got {value!r:.60} ({type(value).__name__})"
        )
    return float(arr)


def as_int(name: str, value: Any, minimum: int | None = None) -> int:
    """``value`` as a Python int: an int, a numpy integer or an integral finite float (5.0).

    A bool, a string, a fractional or non-finite float or any other object raises
    :class:`InvalidParameterError` naming ``name``, as does a value below ``minimum``.
    """
    if isinstance(value, bool | np.bool_):
        ok = False
    elif isinstance(value, int | np.integer):
        ok = True
    else:
        ok = isinstance(value, float | np.floating) and math.isfinite(value) and float(
            value).is_integer()
    if not ok:
        raise InvalidParameterError(
            f"{name} must be an integer, got {value!r:.60} ({type(value).__name__})"
        )
    v = int(value)
    if minimum is not None and v < minimum:
        raise InvalidParameterError(f"{name} must be >= {minimum}, got {v}")
    return v


def check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    """Raise unless ``value`` is a finite positive (or non-negative) number."""
    bound = ">= 0" if allow_zero else "> 0"
    v = as_real(name, value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise InvalidParameterError(f"{name} must be finite and {bound}, got {value!r:.60}")
    return v


def check_last_axis(name: str, arr: FloatArray, size: int) -> None:
    """Raise unless the last axis of ``arr`` has ``size`` entries."""
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ShapeError(f"{name} must have shape (..., {size}), got {arr.shape}")


def batched_weights(
    name: str, W: ArrayLike | None, batch: tuple[int, ...], shape: tuple[int, ...]
) -> FloatArray:
    """Initial weights for a batch of learners: zeros (None), one ``shape`` array shared by the
    whole batch, or one per learner of shape ``batch + shape``; a fresh writable copy."""
    if W is None:
        return np.zeros(batch + shape)
    W = as_float_array(name, W)
    if W.shape == shape or W.shape == batch + shape:
        return np.array(np.broadcast_to(W, batch + shape))
    raise ShapeError(f"{name} must have shape {shape} or {batch + shape}, got {W.shape}")


def check_instance(name: str, value: Any, types: type | tuple[type, ...]) -> None:
    """Raise :class:`InvalidParameterError` unless ``value`` is an instance of ``types``."""
    if not isinstance(value, types):
        group = types if isinstance(types, tuple) else (types,)
        want = " or ".join(t.__name__ for t in group)
        raise InvalidParameterError(f"{name} must be a {want}, got {type(value).__name__}")
