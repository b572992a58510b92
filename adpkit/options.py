"""Frozen, validated option sets: one :class:`Options` dataclass per solver and learner.

A subclass declares its fields with type hints and, where a range applies, :func:`option`::

    @dataclass(frozen=True)
    class MyOptions(Options):
        max_iter: int = option(100, ge=1)
        tol: float = option(1e-10, gt=0)
        method: Literal["a", "b"] = "a"

Building one checks every field against its type hint (``int``, ``float``, ``bool``, ``str``,
``Literal``, ``X | None``, fixed and variable tuples, nested Options) and its bounds, and refuses
NaN (inf too, unless ``allow_inf=True``). A bad value raises
:class:`~adpkit.errors.InvalidParameterError` naming the class, the field, what it expected
and what it got; an unknown ``Literal`` value raises its subclass
:class:`~adpkit.errors.UnknownOptionError` listing the valid ones. Integral floats (``5.0``)
are accepted for ``int`` fields and stored as ``int``; ``True`` is not a number.

Solvers take ``options=`` or the same fields as keywords (:func:`resolve_options`), never a
Mapping.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np

from adpkit._validation import option_equals
from adpkit.errors import InvalidParameterError, UnknownOptionError

__all__ = ["Options", "option", "resolve_options"]

_NO_DEFAULT: Any = dataclasses.MISSING


def option(
    default: Any = _NO_DEFAULT,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    allow_inf: bool = False,
    default_factory: Callable[[], Any] | None = None,
) -> Any:
    """A dataclass field with bounds checked by :class:`Options` (``ge``: >=, ``gt``: >, ...)."""
    meta = {"ge": ge, "gt": gt, "le": le, "lt": lt, "allow_inf": allow_inf}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _describe(tp: Any) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Literal:
        return "one of " + ", ".join(map(repr, args))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a tuple of {_describe(args[0])}"
        return "a tuple (" + ", ".join(_describe(a) for a in args) + ")"
    if tp is type(None):
        return "None"
    return getattr(tp, "__name__", str(tp))


class _Mismatch(Exception):
    """Internal: a value does not match a type hint (message: what was expected)."""


def _coerce(tp: Any, value: Any, meta: Mapping[str, Any]) -> Any:
    """``value`` converted to the hint ``tp``, or _Mismatch."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin is Literal:
        if not any(option_equals(value, a) for a in args):
            raise _Mismatch(_describe(tp))
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None:
            if type(None) in args:
                return None
            raise _Mismatch(_describe(tp))
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(a, value, meta)
            except _Mismatch:
                pass
        raise _Mismatch(_describe(tp))
    if origin is tuple:
        if isinstance(value, str | bytes) or not isinstance(value, tuple | list | np.ndarray):
            raise _Mismatch(_describe(tp))
        items = list(value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, meta) for v in items)
        if args and len(items) != len(args):
            raise _Mismatch(_describe(tp) + f" of length {len(args)}")
        return tuple(_coerce(a, v, meta) for a, v in zip(args, items, strict=True)) if args \
            else tuple(items)
    if tp is bool:
        if isinstance(value, bool | np.bool_):
            return bool(value)
        raise _Mismatch("a bool")
    if tp is int:
        if isinstance(value, bool | np.bool_):
            raise _Mismatch("an integer")
        if isinstance(value, int | np.integer):
            return int(value)
        if isinstance(value, float | np.floating) and math.isfinite(value) and value.is_integer():
            return int(value)
        raise _Mismatch("an integer")
    if tp is float:
        if isinstance(value, bool | np.bool_ | np.complexfloating) or not isinstance(
            value, int | float | np.integer | np.floating
        ):
            raise _Mismatch("a real number")
        try:
            v = float(value)
        except OverflowError:
            raise _Mismatch("a finite real number") from None
        if math.isnan(v) or (math.isinf(v) and not meta.get("allow_inf")):
            raise _Mismatch("a finite real number")
        return v
    if tp is str:
        if isinstance(value, str):
            return value
        raise _Mismatch("a string")
    if origin is abc.Callable or tp is abc.Callable:
        if callable(value):
            return value
        raise _Mismatch("a callable")
    if isinstance(tp, type):
        if isinstance(value, tp):
            return value
        raise _Mismatch(f"a {tp.__name__}")
    return value  # other generic hints are not checked


def _check_bounds(cls_name: str, name: str, value: Any, meta: Mapping[str, Any]) -> None:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return
    for key, ok, word in (
        ("ge", lambda v, b: v >= b, ">="),
        ("gt", lambda v, b: v > b, ">"),
        ("le", lambda v, b: v <= b, "<="),
        ("lt", lambda v, b: v < b, "<"),
    ):
        bound = meta.get(key)
        if bound is not None and not ok(value, bound):
            raise InvalidParameterError(
                f"{cls_name}.{name} must be {word} {bound:g}, got {value!r}"
            )


@dataclass(frozen=True)
class Options:
    """Base of every solver's and learner's options (see the module docstring)."""

    def __post_init__(self) -> None:
        cls = type(self)
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(self):
            if not f.init:
                continue
            value = getattr(self, f.name)
            tp = hints.get(f.name, Any)
            try:
                coerced = _coerce(tp, value, f.metadata)
            except _Mismatch as exc:
                error = (
                    UnknownOptionError
                    if typing.get_origin(tp) is Literal and isinstance(value, str)
                    else InvalidParameterError
                )
                raise error(
                    f"{cls.__name__}.{f.name} must be {exc}, got {value!r} "
                    f"({type(value).__name__})"
                ) from None
            _check_bounds(cls.__name__, f.name, coerced, f.metadata)
            if isinstance(coerced, tuple):
                for item in coerced:
                    _check_bounds(cls.__name__, f.name, item, f.metadata)
            if coerced is not value:
                object.__setattr__(self, f.name, coerced)
        self._validate()

    def _validate(self) -> None:
        """Cross-field checks of a subclass (raise InvalidParameterError naming the fields)."""

    def replace(self: O, **changes: Any) -> O:
        """A copy with ``changes`` applied (validated again); unknown names are refused."""
        return resolve_options(type(self), self, changes)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls) if f.init]


O = TypeVar("O", bound=Options)


def resolve_options(cls: type[O], options: O | None, overrides: Mapping[str, Any]) -> O:
    """The options a solver runs with: ``options`` (default ``cls()``) updated by keywords.

    ``options`` must be a ``cls`` (a Mapping is refused: pass keywords instead); an unknown
    keyword raises :class:`UnknownOptionError` listing the valid ones.
    """
    if options is None:
        base = None
    elif isinstance(options, cls):
        base = options
    else:
        raise InvalidParameterError(
            f"options must be a {cls.__name__} or None, got {type(options).__name__}"
            + ("; pass the fields as keywords instead of a mapping"
               if isinstance(options, Mapping) else "")
        )
    valid = cls.field_names()
    unknown = [k for k in overrides if k not in valid]
    if unknown:
        raise UnknownOptionError(
            f"unknown option(s) {', '.join(map(repr, unknown))} for {cls.__name__}; valid "
            f"options are: {', '.join(valid)}"
        )
    if base is None:
        return cls(**overrides)
    if not overrides:
        return base
    return dataclasses.replace(base, **overrides)
