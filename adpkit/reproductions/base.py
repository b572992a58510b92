"""Experiment protocol: a registered reproduction of a seed figure or table.

An experiment module defines a frozen ``Config`` dataclass (every UNKNOWN of the spec is a
field with a documented default), ``run(config, rng) -> Result``, optional
``plot(result) -> dict[str, Figure]`` and ``checks(config) -> list[Check]``, and registers
itself with :func:`register`. The CLI finds every module of this package automatically, and
also imports the modules named in the environment variable ``ADPKIT_EXPERIMENTS`` (comma
separated), so users can register their own experiments.
"""

from __future__ import annotations

import dataclasses
import math
import os
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from adpkit._validation import check_option
from adpkit.errors import InvalidParameterError, UnknownOptionError

CheckMode = Literal["abs", "rel", "le", "ge", "true"]
#: why a check's tolerance is what it is (never "the value measured"):
#: ``precision`` the source's printed precision; ``theory`` a theory bound or closed form;
#: ``oracle`` the oracle's own error (DARE/CARE, a tight Riccati ODE, an NLP's tolerance);
#: ``pass_rate`` a pass rate over seeds (the check carries ``pass_rate``); ``baseline`` no worse
#: than the strongest fair baseline computed in the same run (enrichment alone, a known-model
#: LQ tracker, the DARE critic); ``arithmetic`` arithmetic on printed constants (no reproduction)
Basis = Literal["precision", "theory", "oracle", "pass_rate", "baseline", "arithmetic"]
BASES: tuple[str, ...] = ("precision", "theory", "oracle", "pass_rate", "baseline", "arithmetic")
CheckStatus = Literal["pass", "fail", "skipped", "known_failure"]


@dataclass(frozen=True)
class Check:
    """One acceptance check on a scalar metric.

    ``mode``: ``"abs"`` |value - reference| <= tolerance; ``"rel"`` the same relative to
    |reference|; ``"le"`` value <= reference (+ tolerance); ``"ge"`` value >= reference
    (- tolerance); ``"true"`` value is truthy. ``source`` says where reference and tolerance
    come from, ``basis`` which kind of reason that is (:data:`BASES`).

    ``pass_rate``: the check is judged over seeds; it must hold on at least this fraction of
    the experiment's seeds (``Experiment.pass_rate_seeds``; ``basis`` is then ``"pass_rate"``).
    ``skip``: the check cannot run (a missing oracle); it is reported as ``skipped`` with this
    reason, never dropped. Build one with :meth:`skipped`.
    ``known_failure``: the claim is NOT reproduced, and this says why (a finding about the
    reconstructed method, with its evidence). The check still runs: failing, it is reported as
    ``known_failure`` and does not fail the run; passing, it FAILS the run (the expectation is
    out of date, like a strict xfail), so it can never silently stop being checked.
    """

    metric: str
    reference: float
    tolerance: float = 0.0
    mode: CheckMode = "abs"
    source: str = ""
    basis: Basis | Literal[""] = ""
    pass_rate: float | None = None
    skip: str = ""
    known_failure: str = ""

    def __post_init__(self) -> None:
        check_option("mode", self.mode, ("abs", "rel", "le", "ge", "true"))
        if self.basis:
            check_option("basis", self.basis, BASES)
        if self.pass_rate is not None:
            r = float(self.pass_rate)
            if not 0.0 < r <= 1.0:
                raise InvalidParameterError(f"pass_rate must be in (0, 1], got {r!r}")
            if self.basis not in ("", "pass_rate"):
                raise InvalidParameterError(
                    f"check {self.metric!r}: a pass_rate check has basis 'pass_rate', "
                    f"not {self.basis!r}"
                )
            object.__setattr__(self, "basis", "pass_rate")
        elif self.basis == "pass_rate":
            raise InvalidParameterError(
                f"check {self.metric!r}: basis 'pass_rate' needs pass_rate= (the fraction of "
                "seeds on which the check must hold)"
            )

    @classmethod
    def skipped(cls, metric: str, reason: str, *, source: str = "",
                basis: Basis | Literal[""] = "") -> Check:
        """A check that cannot run here (``reason``: what is missing and how to get it)."""
        if not reason:
            raise InvalidParameterError("a skipped check needs its reason")
        return cls(metric, float("nan"), mode="true", source=source, basis=basis, skip=reason)

    def status(self, value: float) -> CheckStatus:
        """``"skipped"`` for a check that cannot run, else ``"pass"`` or ``"fail"``."""
        if self.skip:
            return "skipped"
        return "pass" if self.passed(value) else "fail"

    def passed(self, value: float) -> bool:
        v = float(value)
        if not math.isfinite(v):
            return False
        ref, tol = float(self.reference), float(self.tolerance)
        if self.mode == "abs":
            return abs(v - ref) <= tol
        if self.mode == "rel":
            return abs(v - ref) <= tol * abs(ref)
        if self.mode == "le":
            return v <= ref + tol
        if self.mode == "ge":
            return v >= ref - tol
        return bool(v)

    def describe_tolerance(self) -> str:
        if self.skip:
            return "not run"
        return {
            "abs": f"±{self.tolerance:g}",
            "rel": f"±{self.tolerance:g} rel",
            "le": f"≤ ref + {self.tolerance:g}",
            "ge": f"≥ ref - {self.tolerance:g}",
            "true": "true",
        }[self.mode]


@dataclass(frozen=True)
class Published:
    """A number the seeds report, beside the metric adpkit computes for it (for the report).

    ``quantity`` what it is ("P11 of the DT Riccati solution"); ``value`` as the source prints
    it ("1.618"); ``where`` slide, figure or table; ``metric`` the key of ``Result.metrics``
    holding adpkit's value ("" when adpkit has no counterpart: say why in the notes).
    """

    quantity: str
    value: str
    where: str = ""
    metric: str = ""


@dataclass(frozen=True)
class Gap:
    """A metric that measures the distance to the exact optimum, and which optimum that is
    ("DARE (scipy.linalg.solve_discrete_are)", "direct NLP (CasADi/IPOPT)")."""

    metric: str
    optimum: str


@dataclass
class Result:
    """What an experiment's ``run`` returns.

    Attributes
    ----------
    metrics : scalar numbers (float/int/bool) keyed by name; written to metrics.json
    arrays : named arrays for arrays.npz and for plotting
    notes : lines that say which values are substitutes for UNKNOWN items of the spec
    """

    metrics: dict[str, float]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Experiment:
    """A registered experiment (see the module docstring)."""

    name: str
    description: str
    config_type: type
    run: Callable[[Any, np.random.Generator], Result]
    plot: Callable[[Result], Mapping[str, Any]] | None = None
    checks: Callable[[Any], list[Check]] = lambda config: []
    quick: Mapping[str, Any] = field(default_factory=dict)
    #: the paper, slide or figure reproduced (shown at the top of the experiment in report.html)
    source: str = ""
    #: numbers the seeds report and the metrics adpkit computes for them
    published: tuple[Published, ...] = ()
    #: metrics that measure the distance to an exact optimum
    gaps: tuple[Gap, ...] = ()
    #: (quick, full) number of seeds over which ``pass_rate`` checks are judged
    pass_rate_seeds: tuple[int, int] = (3, 30)

    def n_seeds(self, quick: bool) -> int:
        """How many seeds the ``pass_rate`` checks of a quick/full run are judged over."""
        return int(self.pass_rate_seeds[0 if quick else 1])

    def make_config(self, quick: bool = False, overrides: Mapping[str, str] | None = None) -> Any:
        """Config with the quick-mode values (if ``quick``) and ``--set`` overrides applied."""
        values: dict[str, Any] = dict(self.quick) if quick else {}
        for key, text in (overrides or {}).items():
            values[key] = parse_value(self.config_type, key, text)
        return replace_nested(self.config_type(), values)


_REGISTRY: dict[str, Experiment] = {}


def register(experiment: Experiment) -> Experiment:
    """Add ``experiment`` to the registry (called at import of its module)."""
    _REGISTRY[experiment.name] = experiment
    return experiment


def registry() -> dict[str, Experiment]:
    """All registered experiments, importing every module of ``adpkit.reproductions`` once."""
    import importlib
    import pkgutil

    import adpkit.reproductions as pkg

    for info in pkgutil.iter_modules(pkg.__path__):
        if not info.name.startswith("_") and info.name != "base":
            importlib.import_module(f"{pkg.__name__}.{info.name}")
    # user experiments: modules named in ADPKIT_EXPERIMENTS (comma separated) register too
    for module in os.environ.get("ADPKIT_EXPERIMENTS", "").split(","):
        if module.strip():
            importlib.import_module(module.strip())
    return dict(sorted(_REGISTRY.items()))


def get_experiment(name: str) -> Experiment:
    """The registered experiment ``name``; unknown names list the valid ones."""
    reg = registry()
    if name not in reg:
        raise UnknownOptionError(
            f"unknown experiment {name!r}; registered experiments are: {', '.join(reg)}"
        )
    return reg[name]


def parse_value(config_type: type, key: str, text: str) -> Any:
    """Parse ``text`` as the value of field ``key`` of ``config_type`` (for ``--set key=value``).

    Numbers, booleans, strings, Literal options and tuples/lists (JSON or comma separated)
    are supported; an unknown key or an ill-typed value raises :class:`UnknownOptionError`.
    A dotted key reaches a field of a nested dataclass (``tracker.rcond`` is the ``rcond`` of
    the Config's ``tracker`` Options).
    """
    import json

    tp = field_type(config_type, key)
    try:
        return _coerce(tp, json.loads(text) if _looks_json(text) else text)
    except (ValueError, TypeError) as exc:
        raise UnknownOptionError(
            f"cannot use {text!r} for {key!r} (expected {_type_name(tp)}): {exc}"
        ) from exc


def valid_keys(config_type: type, prefix: str = "") -> list[str]:
    """Every ``--set`` key of ``config_type``: its fields, and nested dataclass fields dotted."""
    import typing

    hints = typing.get_type_hints(config_type)
    keys = []
    for f in dataclasses.fields(config_type):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp) and isinstance(tp, type):
            keys.extend(valid_keys(tp, f"{prefix}{f.name}."))
        else:
            keys.append(f"{prefix}{f.name}")
    return keys


def field_type(config_type: type, key: str) -> Any:
    """The type hint of the (possibly dotted) field ``key``; unknown keys list the valid ones."""
    import typing

    tp: Any = config_type
    for part in key.split("."):
        names = (
            [f.name for f in dataclasses.fields(tp)]
            if dataclasses.is_dataclass(tp) and isinstance(tp, type) else []
        )
        if part not in names:
            raise UnknownOptionError(
                f"unknown key {key!r}; valid keys are: {', '.join(valid_keys(config_type))}"
            )
        tp = typing.get_type_hints(tp)[part]
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        raise UnknownOptionError(
            f"{key!r} is a group of settings; set one of its fields: "
            f"{', '.join(valid_keys(tp, key + '.'))}"
        )
    return tp


def replace_nested(config: Any, values: Mapping[str, Any]) -> Any:
    """``config`` with ``values`` applied; dotted keys replace fields of nested dataclasses."""
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        head, dot, rest = key.partition(".")
        if dot:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[key] = value
    for head, sub in nested.items():
        direct[head] = replace_nested(direct.get(head, getattr(config, head)), sub)
    return dataclasses.replace(config, **direct) if direct else config


def _looks_json(text: str) -> bool:
    t = text.strip()
    return t[:1] in "[{" or t in ("true", "false", "null")


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp).replace("typing.", ""))


def _coerce(tp: Any, value: Any) -> Any:
    import typing

    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Literal:
        if value not in args:
            raise ValueError(f"must be one of {', '.join(map(repr, args))}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value in (None, "None", "none", "null"):
            if type(None) in args:
                return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(a, value)
            except (ValueError, TypeError) as exc:
                errors.append(str(exc))
        raise ValueError("; ".join(errors))
    if origin in (tuple, list):
        items = value if isinstance(value, list) else [v for v in str(value).split(",") if v]
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v) for v in items)
        if origin is tuple and args:
            if len(items) != len(args):
                raise ValueError(f"needs {len(args)} entries, got {len(items)}")
            return tuple(_coerce(a, v) for a, v in zip(args, items, strict=True))
        return [_coerce(args[0], v) for v in items] if args else list(items)
    if tp is bool:
        if isinstance(value, bool):
            return value
        low = str(value).lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError("must be true or false")
    if tp is int:
        if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
            raise ValueError("must be an integer")
        return int(str(value)) if isinstance(value, str) else int(value)
    if tp is float:
        v = float(value)
        if not math.isfinite(v):
            raise ValueError("must be finite")
        return v
    if tp is str:
        return str(value)
    if isinstance(value, list) and tp in (tuple, list):
        return tp(value)
    raise TypeError(f"unsupported field type {tp!r}")
