"""Fuzz test (issue 9): random bad input into the public constructors, oracles and solvers.

Every call gets wrong shapes, wrong dtypes (strings, objects, complex, bool, None, ragged
lists), NaN and inf, zero sizes, extreme scales (1e-300 .. 1e300) or wrong option types in one
or more arguments, the other arguments being valid. The contract checked for each call:

- only an :class:`~adpkit.errors.AdpkitError` may come out, never a raw numpy, scipy or Python
  exception (TypeError, ValueError, LinAlgError, IndexError, OverflowError, ...);
- the call returns within :data:`BOUND_S` seconds (a ``setitimer`` watchdog fails it as a hang);
- a call that succeeds returns finite numbers where that is cheap to check (oracle solutions);
  a solver that returns a Solution whose numbers are not finite must not say SUCCESS.

Warnings are allowed. The examples are few and the problems tiny so that the file stays fast.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import os
import pkgutil
import signal
import traceback
import typing
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import adpkit
from adpkit import oracles
from adpkit.bases import GaussianRBFBasis, PolynomialBasis, QuadraticBasis, SigmoidLayerBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import AdpkitError
from adpkit.options import Options
from adpkit.systems import ContinuousLinearSystem, DiscreteLinearSystem, discretize, linearize
from adpkit.systems.base import ContinuousTimeSystem, DiscreteTimeSystem

#: seconds one fuzzed call may take before it counts as a hang
BOUND_S = 5.0

#: ADPKIT_FUZZ_SCALE=k runs k times more examples, randomized (a longer search by hand); the
#: default run is derandomized, so that it is reproducible and fast
SCALE = int(os.environ.get("ADPKIT_FUZZ_SCALE", "0"))
FUZZ = settings(
    max_examples=25 * max(SCALE, 1),
    deadline=None,
    derandomize=SCALE == 0,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
FEW = settings(FUZZ, max_examples=12 * max(SCALE, 1))


class Hang(BaseException):
    """Raised by the watchdog; a BaseException so that no ``except Exception`` swallows it."""


def _alarm(signum: int, frame: Any) -> None:
    raise Hang()


def call(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[bool, Any]:
    """Run ``fn(*args, **kwargs)`` under the watchdog.

    Returns (True, result) on success and (False, error) for an AdpkitError; fails the test
    for any other exception (with the input and the traceback) and for a hang.
    """
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, BOUND_S)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with np.errstate(all="ignore"):
                return True, fn(*args, **kwargs)
    except Hang:
        pytest.fail(f"hang: {_name(fn)} did not return within {BOUND_S} s; "
                    f"args={_show(args)} kwargs={_show(kwargs)}")
    except AdpkitError as exc:
        return False, exc
    except Exception as exc:  # noqa: BLE001 - the point of the test is to catch these
        pytest.fail(
            f"raw {type(exc).__module__}.{type(exc).__name__} (not an AdpkitError) from "
            f"{_name(fn)}: {exc}\nargs={_show(args)} kwargs={_show(kwargs)}\n"
            + "".join(traceback.format_exception(exc)[-6:])
        )
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
    raise AssertionError("unreachable")


def _name(fn: Callable[..., Any]) -> str:
    return getattr(fn, "__qualname__", repr(fn))


def _show(obj: Any) -> str:
    with np.printoptions(threshold=20, edgeitems=2):
        text = repr(obj)
    return text if len(text) < 600 else text[:600] + "..."


def _finite(*arrays: Any) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


# ---------------------------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------------------------

EXTREME = [0.0, -0.0, 5e-324, 1e-300, -1e-300, 1e-150, 1e150, 1e300, -1e300, math.nan,
           math.inf, -math.inf]
SCALES = [1e-300, 1e-150, 1e-50, 1e-20, 1e-8, 1.0, 1e8, 1e20, 1e50, 1e150, 1e300]


def numbers() -> st.SearchStrategy[float]:
    return st.one_of(st.floats(-10, 10), st.sampled_from(EXTREME))


def arrays(shape: tuple[int, ...]) -> st.SearchStrategy[np.ndarray]:
    """Arrays of the right shape with ordinary, NaN, inf or extreme entries."""
    size = int(np.prod(shape))
    return st.lists(numbers(), min_size=size, max_size=size).map(
        lambda v: np.array(v, dtype=float).reshape(shape))


def wrong_shapes() -> st.SearchStrategy[Any]:
    shape = st.lists(st.integers(0, 3), min_size=0, max_size=3).map(tuple)
    return shape.flatmap(arrays)


JUNK = [
    None, "abc", "1.0", b"\x00", object(), {"a": 1}, [[1.0, "a"]], [[1.0, 2.0], [3.0]],
    [], [[]], np.zeros((0, 0)), np.zeros(0), np.zeros((2, 0)), np.zeros((0, 2)),
    np.array([[1 + 2j, 0], [0, 1]]), np.array([[True, False], [False, True]]),
    np.array([[1, None], [None, 1]], dtype=object), np.array(["a", "b"]), 1j, True, False,
    math.nan, math.inf, -1, 0, 1e300, np.eye(2) * 1e300, np.eye(2) * 1e-300,
    np.full((2, 2), math.nan), lambda x: x, slice(1), Ellipsis,
]


def junk() -> st.SearchStrategy[Any]:
    """Values of a wrong type or kind for an array argument."""
    return st.sampled_from(JUNK)


def bad(shape: tuple[int, ...]) -> st.SearchStrategy[Any]:
    """Anything that may be wrong for an argument of this ``shape``."""
    return st.one_of(arrays(shape), wrong_shapes(), junk())


def scaled(value: np.ndarray) -> st.SearchStrategy[np.ndarray]:
    return st.sampled_from(SCALES).map(lambda s: np.asarray(value, dtype=float) * s)


def maybe_bad(good: Any, shape: tuple[int, ...]) -> st.SearchStrategy[Any]:
    """The valid ``good`` value (often), an extreme scaling of it, or something bad."""
    return st.one_of(st.just(good), scaled(good), bad(shape))


def bad_scalars() -> st.SearchStrategy[Any]:
    return st.one_of(numbers(), st.integers(-3, 3), st.sampled_from(JUNK))


def arg_sets(good: dict[str, Any], bad_for: dict[str, st.SearchStrategy[Any]]
             ) -> st.SearchStrategy[dict[str, Any]]:
    """Keyword sets with one to all arguments replaced by a draw of their bad strategy."""
    names = sorted(bad_for)

    @st.composite
    def build(draw: Any) -> dict[str, Any]:
        chosen = draw(st.lists(st.sampled_from(names), min_size=1, max_size=len(names),
                               unique=True))
        out = dict(good)
        for name in chosen:
            out[name] = draw(bad_for[name])
        return out

    return build()


# ---------------------------------------------------------------------------------------------
# valid reference problems (tiny)
# ---------------------------------------------------------------------------------------------

A2 = np.array([[0.0, -0.8], [0.8, 1.8]])
B2 = np.array([[0.0], [-1.0]])
AC = np.array([[0.0, 1.0], [-1.0, -0.5]])
BC = np.array([[0.0], [1.0]])
EC = np.array([[0.0], [0.5]])
Q2, R1 = np.eye(2), np.eye(1)
K_DT = np.array([[-0.5, -1.4]])  # stabilizing for (A2, B2)
K_CT = np.array([[0.5, 0.5]])


@dataclass(frozen=True)
class Pendulum(DiscreteTimeSystem):
    """Euler-sampled damped pendulum (a plant written here)."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.stack([x[..., 0] + 0.3 * x[..., 1],
                         x[..., 1] + 0.3 * (-np.sin(x[..., 0]) - x[..., 1])], axis=-1)

    def g(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [0.3]]), x.shape[:-1] + (2, 1))


@dataclass(frozen=True)
class Oscillator(ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = -x1 - 0.5 x2 + u + 0.5 d (a plant written here)."""

    n_states: int = 2
    n_inputs: int = 1
    n_disturbances: int = 1

    def f(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.stack([x[..., 1], -x[..., 0] - 0.5 * x[..., 1]], axis=-1)

    def g(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))

    def k(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [0.5]]), x.shape[:-1] + (2, 1))


DT_LIN = DiscreteLinearSystem(A2, B2)
CT_LIN = ContinuousLinearSystem(AC, BC, EC)
COST = QuadraticCost(Q2, R1)
SAT = TanhSaturatedCost(Q2, R1, [1.0])


# ---------------------------------------------------------------------------------------------
# constructors
# ---------------------------------------------------------------------------------------------


@FUZZ
@given(arg_sets({"A": A2, "B": B2}, {"A": maybe_bad(A2, (2, 2)), "B": maybe_bad(B2, (2, 1))}))
def test_discrete_linear_system(kw: dict[str, Any]) -> None:
    ok, sys = call(DiscreteLinearSystem, **kw)
    if ok:
        assert _finite(sys.A, sys.B)
        call(sys.step, np.ones(sys.n_states), np.ones(sys.n_inputs))


@FUZZ
@given(arg_sets({"A": AC, "B": BC, "E": EC},
                {"A": maybe_bad(AC, (2, 2)), "B": maybe_bad(BC, (2, 1)),
                 "E": maybe_bad(EC, (2, 1))}))
def test_continuous_linear_system(kw: dict[str, Any]) -> None:
    ok, sys = call(ContinuousLinearSystem, **kw)
    if ok:
        assert _finite(sys.A, sys.B)
        call(sys.rhs, np.ones(sys.n_states), np.ones(sys.n_inputs))


@FUZZ
@given(arg_sets({"Q": Q2, "R": R1}, {"Q": maybe_bad(Q2, (2, 2)), "R": maybe_bad(R1, (1, 1))}))
def test_quadratic_cost(kw: dict[str, Any]) -> None:
    ok, cost = call(QuadraticCost, **kw)
    if ok:
        call(cost.stage, np.ones(cost.n_states), np.ones(cost.n_inputs))
        call(cost.greedy_control, np.ones((cost.n_states, cost.n_inputs)),
             np.ones(cost.n_states))


@FUZZ
@given(arg_sets({"Q": Q2, "R": R1, "bounds": np.ones(1)},
                {"Q": maybe_bad(Q2, (2, 2)), "R": maybe_bad(R1, (1, 1)),
                 "bounds": maybe_bad(np.ones(1), (1,))}))
def test_tanh_saturated_cost(kw: dict[str, Any]) -> None:
    ok, cost = call(TanhSaturatedCost, **kw)
    if ok:
        call(cost.stage, np.ones(cost.n_states), np.zeros(cost.n_inputs))
        call(cost.greedy_control, np.ones((cost.n_states, cost.n_inputs)),
             np.ones(cost.n_states))


@FUZZ
@given(arg_sets({"n_inputs": 2, "degrees": (2, 4)},
                {"n_inputs": bad_scalars(),
                 "degrees": st.one_of(st.lists(bad_scalars(), max_size=3), junk())}))
def test_polynomial_basis(kw: dict[str, Any]) -> None:
    ok, basis = call(PolynomialBasis, **kw)
    if ok:
        call(basis, np.ones(basis.n_inputs))


@FUZZ
@given(st.one_of(wrong_shapes(), junk(), st.lists(st.lists(st.integers(-2, 3), min_size=2,
                                                            max_size=2), max_size=3)))
def test_polynomial_basis_exponents(exponents: Any) -> None:
    ok, basis = call(PolynomialBasis, 2, exponents=exponents)
    if ok:
        call(basis.jacobian, np.ones(2))


@FUZZ
@given(arg_sets({"n_inputs": 2, "order": "lex"},
                {"n_inputs": bad_scalars(), "order": st.one_of(st.sampled_from(
                    ["lex", "squares_first", "LEX", ""]), junk())}))
def test_quadratic_basis(kw: dict[str, Any]) -> None:
    ok, basis = call(QuadraticBasis, **kw)
    if ok:
        call(basis.weights_from_P, np.eye(basis.n_inputs))


@FUZZ
@given(arg_sets({"centers": np.zeros((3, 2)), "widths": 1.0},
                {"centers": maybe_bad(np.zeros((3, 2)) + 0.5, (3, 2)),
                 "widths": st.one_of(maybe_bad(np.ones(3), (3,)), bad_scalars())}))
def test_gaussian_rbf_basis(kw: dict[str, Any]) -> None:
    ok, basis = call(GaussianRBFBasis, **kw)
    if ok:
        call(basis, np.ones(basis.n_inputs))


@FUZZ
@given(arg_sets({"V": np.ones((2, 3)), "b": None, "activation": "tanh", "bias_unit": False},
                {"V": maybe_bad(np.ones((2, 3)), (2, 3)), "b": maybe_bad(np.zeros(3), (3,)),
                 "activation": st.one_of(st.sampled_from(["tanh", "sigmoid", "relu"]), junk()),
                 "bias_unit": st.one_of(st.booleans(), junk())}))
def test_sigmoid_layer_basis(kw: dict[str, Any]) -> None:
    ok, basis = call(SigmoidLayerBasis, **kw)
    if ok:
        call(basis.jacobian, np.ones(basis.n_inputs))


@FUZZ
@given(st.sampled_from([PolynomialBasis(2, (1, 2)), QuadraticBasis(2),
                        GaussianRBFBasis(np.zeros((3, 2)), 1.0),
                        SigmoidLayerBasis(np.ones((2, 3)))]),
       bad((2,)), st.one_of(arrays((3,)), bad((3,))))
def test_basis_evaluation(basis: Any, x: Any, W: Any) -> None:
    call(basis, x)
    call(basis.jacobian, x)
    call(basis.value, W, x)
    call(basis.value_gradient, W, x)


def _options_classes() -> list[type[Options]]:
    for info in pkgutil.walk_packages(adpkit.__path__, "adpkit."):
        if not info.name.endswith("__main__"):
            importlib.import_module(info.name)
    out, todo = set(), list(Options.__subclasses__())
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        if cls.__module__.startswith("adpkit."):
            out.add(cls)
    return sorted(out, key=lambda c: f"{c.__module__}.{c.__qualname__}")


OPTIONS = _options_classes()


@pytest.mark.parametrize("cls", OPTIONS, ids=lambda c: c.__qualname__)
@FEW
@given(data=st.data())
def test_options(cls: type[Options], data: Any) -> None:
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    chosen = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True))
    values = {name: data.draw(bad_scalars() | st.just(2.7) | st.just("5") | st.just(10**400),
                              label=name) for name in chosen}
    ok, opts = call(cls, **values)
    if ok:
        hints = typing.get_type_hints(cls)
        for name in chosen:
            if hints[name] in (int, float):
                assert isinstance(getattr(opts, name), hints[name]), (name, opts)


# ---------------------------------------------------------------------------------------------
# oracles
# ---------------------------------------------------------------------------------------------

LQ_BAD = {"A": maybe_bad(A2, (2, 2)), "B": maybe_bad(B2, (2, 1)), "Q": maybe_bad(Q2, (2, 2)),
          "R": maybe_bad(R1, (1, 1))}
LQ_BAD_CT = dict(LQ_BAD, A=maybe_bad(AC, (2, 2)), B=maybe_bad(BC, (2, 1)))


def _check_riccati(ok: bool, sol: Any) -> None:
    if ok:
        assert _finite(sol.P, sol.K), sol


@FUZZ
@given(arg_sets({"A": A2, "B": B2, "Q": Q2, "R": R1}, LQ_BAD))
def test_dare(kw: dict[str, Any]) -> None:
    _check_riccati(*call(oracles.dare, **kw))


@FUZZ
@given(arg_sets({"A": AC, "B": BC, "Q": Q2, "R": R1}, LQ_BAD_CT))
def test_care(kw: dict[str, Any]) -> None:
    _check_riccati(*call(oracles.care, **kw))


@FUZZ
@given(arg_sets({"A": A2, "B": B2, "Q": Q2, "R": R1, "K": K_DT},
                dict(LQ_BAD, K=maybe_bad(K_DT, (1, 2)))))
def test_dt_policy_cost(kw: dict[str, Any]) -> None:
    ok, P = call(oracles.dt_policy_cost, **kw)
    if ok:
        assert _finite(P)


@FUZZ
@given(arg_sets({"A": AC, "B": BC, "Q": Q2, "R": R1, "K": K_CT},
                dict(LQ_BAD_CT, K=maybe_bad(K_CT, (1, 2)))))
def test_ct_policy_cost(kw: dict[str, Any]) -> None:
    ok, P = call(oracles.ct_policy_cost, **kw)
    if ok:
        assert _finite(P)


@FUZZ
@given(arg_sets({"A": AC, "B": BC, "E": EC, "Q": Q2, "R": R1, "gamma": 5.0},
                dict(LQ_BAD_CT, E=maybe_bad(EC, (2, 1)), gamma=bad_scalars())))
def test_game_care(kw: dict[str, Any]) -> None:
    _check_riccati(*call(oracles.game_care, **kw))


@FEW
@given(arg_sets({"A": AC, "B": BC, "Q": Q2, "R": R1, "t_final": 1.0, "n_samples": 5},
                dict(LQ_BAD_CT, t_final=bad_scalars(), terminal_weight=maybe_bad(Q2, (2, 2)),
                     t0=bad_scalars(), n_samples=bad_scalars(),
                     method=st.one_of(st.sampled_from(["RK45", "nope"]), junk()),
                     escape_bound=bad_scalars())))
def test_riccati_de(kw: dict[str, Any]) -> None:
    ok, sol = call(oracles.riccati_de, **kw)
    if ok:
        assert _finite(sol.P), sol


# ---------------------------------------------------------------------------------------------
# simulate, linearize, discretize
# ---------------------------------------------------------------------------------------------


def _policy_returning(value: Any) -> Callable[..., Any]:
    return lambda x, k: value


POLICIES = st.one_of(
    st.just(adpkit.linear_policy(K_DT)),
    bad((1,)).map(_policy_returning),
    st.just(lambda x: x),  # wrong signature
    junk(),
)


@FUZZ
@given(arg_sets({"system": DT_LIN, "policy": adpkit.linear_policy(K_DT), "x0": np.ones(2),
                 "n_steps": 3},
                {"system": st.sampled_from([DT_LIN, Pendulum(), CT_LIN, None, "sys"]),
                 "policy": POLICIES, "x0": maybe_bad(np.ones(2), (2,)),
                 "n_steps": bad_scalars(), "cost": st.sampled_from([COST, SAT, None, "c", 1]),
                 "divergence_bound": bad_scalars(), "dt": bad_scalars()}))
def test_simulate(kw: dict[str, Any]) -> None:
    if isinstance(kw["n_steps"], (int, float)) and not math.isnan(kw["n_steps"]):
        kw["n_steps"] = min(kw["n_steps"], 20)
    call(adpkit.simulate, **kw)


@FEW
@given(arg_sets({"system": CT_LIN, "policy": adpkit.linear_policy(K_CT), "x0": np.ones(2),
                 "t_final": 1.0, "n_samples": 5},
                {"system": st.sampled_from([CT_LIN, Oscillator(), DT_LIN, None]),
                 "policy": POLICIES, "x0": maybe_bad(np.ones(2), (2,)),
                 "t_final": st.one_of(st.floats(-2, 2), st.sampled_from(JUNK)),
                 "cost": st.sampled_from([COST, SAT, None, "c"]),
                 "n_samples": bad_scalars(), "t0": st.one_of(st.floats(-2, 2), junk()),
                 "rtol": bad_scalars(), "atol": bad_scalars(),
                 "divergence_bound": bad_scalars(),
                 "disturbance": st.sampled_from([None, lambda t: np.ones(1), "d",
                                                 lambda t: "x"])}))
def test_simulate_ct(kw: dict[str, Any]) -> None:
    call(adpkit.simulate_ct, **kw)


@FUZZ
@given(st.sampled_from([DT_LIN, CT_LIN, Pendulum(), Oscillator(), None, "s"]),
       maybe_bad(np.zeros(2), (2,)), maybe_bad(np.zeros(1), (1,)))
def test_linearize(system: Any, x: Any, u: Any) -> None:
    ok, lin = call(linearize, system, x, u)
    if ok:
        assert _finite(lin.A, lin.B)


@FUZZ
@given(st.sampled_from([CT_LIN, Oscillator(), DT_LIN, None]), bad_scalars(),
       st.one_of(st.sampled_from(["zoh", "euler", "rk4", "tustin"]), junk()))
def test_discretize(system: Any, dt: Any, method: Any) -> None:
    ok, sys = call(discretize, system, dt, method)
    if ok:
        call(sys.step, np.ones(2), np.ones(1))


# ---------------------------------------------------------------------------------------------
# solvers and learners
# ---------------------------------------------------------------------------------------------

LQR_FAST = {"max_iter": 5}
OPTION_VALUES = st.one_of(bad_scalars(), st.just(2.7), st.just("5"))


def _solution_check(ok: bool, sol: Any, *fields: str) -> None:
    """A returned Solution whose numbers are not finite must not report SUCCESS."""
    if not ok:
        return
    assert isinstance(sol, adpkit.Solution), sol
    values = [getattr(sol, f) for f in fields if getattr(sol, f, None) is not None]
    if not _finite(*values):
        assert sol.status is not adpkit.Status.SUCCESS, sol


@FUZZ
@given(arg_sets({"system": DT_LIN, "cost": COST, "K0": K_DT},
                {"system": st.sampled_from([DT_LIN, Pendulum(), CT_LIN, None]),
                 "cost": st.sampled_from([COST, SAT, None, "c"]),
                 "K0": maybe_bad(K_DT, (1, 2)),
                 "method": st.sampled_from(["model", "data", "nope", None, 1]),
                 "rng": st.sampled_from([0, None, -1, "s", 1.5, np.random.default_rng(0)]),
                 "max_iter": OPTION_VALUES, "tol": OPTION_VALUES,
                 "samples_per_iter": OPTION_VALUES, "throw": st.sampled_from([True, False])}))
def test_policy_iteration(kw: dict[str, Any]) -> None:
    kw.setdefault("max_iter", 5)
    _solution_check(*call(adpkit.policy_iteration, **kw), "P", "K")


@FUZZ
@given(arg_sets({"system": DT_LIN, "cost": COST},
                {"system": st.sampled_from([DT_LIN, DiscreteLinearSystem(A2 * 1e150, B2),
                                            DiscreteLinearSystem(np.diag([2.0, 0.5]),
                                                                 [[1.0], [1.0]]), None]),
                 "cost": st.sampled_from([COST, QuadraticCost(np.diag([0.0, 1.0]), 1.0),
                                          QuadraticCost(Q2 * 1e50, R1), None]),
                 "K0": maybe_bad(K_DT, (1, 2)),
                 "method": st.sampled_from(["model", "data", "nope"]),
                 "rng": st.sampled_from([0, None, "s"]),
                 "max_iter": OPTION_VALUES, "value_bound": OPTION_VALUES,
                 "throw": st.sampled_from([True, False])}))
def test_value_iteration(kw: dict[str, Any]) -> None:
    kw.setdefault("max_iter", 5)
    ok, sol = call(adpkit.value_iteration, **kw)
    _solution_check(ok, sol, "P", "K")
    if ok and sol.status is adpkit.Status.SUCCESS:
        A = kw["system"].A
        B = kw["system"].B
        assert max(abs(np.linalg.eigvals(A - B @ sol.K))) < 1.0, sol


@FEW
@given(st.sampled_from([adpkit.q_learning, adpkit.actor_critic]),
       arg_sets({"system": DT_LIN, "cost": COST, "K0": K_DT, "rng": 0},
                {"system": st.sampled_from([DT_LIN, Pendulum(), CT_LIN, None]),
                 "cost": st.sampled_from([COST, SAT, None]),
                 "K0": maybe_bad(K_DT, (1, 2)),
                 "rng": st.sampled_from([0, None, "s", -1]),
                 "max_iter": OPTION_VALUES, "samples_per_iter": OPTION_VALUES,
                 "rank_rtol": OPTION_VALUES, "throw": st.sampled_from([True, False])}))
def test_q_learning_actor_critic(solver: Callable[..., Any], kw: dict[str, Any]) -> None:
    kw.setdefault("max_iter", 3)
    _solution_check(*call(solver, **kw), "P", "K")


HDP_MESH = np.array([[x, y] for x in (-0.5, 0.0, 0.5) for y in (-0.5, 0.0, 0.5)])
HDP_CRITIC, HDP_ACTOR = QuadraticBasis(2), PolynomialBasis(2, (1,))


@FEW
@given(arg_sets({"model": Pendulum(), "cost": COST, "critic_basis": HDP_CRITIC,
                 "actor_basis": HDP_ACTOR, "training_states": HDP_MESH},
                {"model": st.sampled_from([Pendulum(), DT_LIN, CT_LIN, None]),
                 "cost": st.sampled_from([COST, SAT, None]),
                 "critic_basis": st.sampled_from([HDP_CRITIC, QuadraticBasis(3), None]),
                 "actor_basis": st.sampled_from([HDP_ACTOR, PolynomialBasis(3, (1,)), "b"]),
                 "training_states": maybe_bad(HDP_MESH, (9, 2)),
                 "W_V0": maybe_bad(np.zeros(3), (3,)), "W_A0": maybe_bad(np.zeros((2, 1)),
                                                                         (2, 1)),
                 "equilibrium": maybe_bad(np.zeros(2), (2,)),
                 "max_iter": OPTION_VALUES, "tol": OPTION_VALUES,
                 "throw": st.sampled_from([True, False])}))
def test_hdp(kw: dict[str, Any]) -> None:
    kw.setdefault("max_iter", 3)
    kw.update(n_grid=0, newton_iter=3)
    _solution_check(*call(adpkit.hdp, **kw), "W_V", "W_A")


FH_MESH = np.array([[x, y] for x in (-1.0, 0.0, 1.0) for y in (-1.0, 0.0, 1.0)])


@FEW
@given(arg_sets({"system": Oscillator(), "cost": COST, "basis": QuadraticBasis(2),
                 "mesh": FH_MESH, "t_final": 1.0},
                {"system": st.sampled_from([Oscillator(), CT_LIN, DT_LIN, None]),
                 "cost": st.sampled_from([COST, SAT, None]),
                 "basis": st.sampled_from([QuadraticBasis(2), QuadraticBasis(3)]),
                 "mesh": maybe_bad(FH_MESH, (9, 2)),
                 "t_final": bad_scalars(), "t0": bad_scalars(),
                 "terminal_cost": st.one_of(maybe_bad(Q2, (2, 2)), st.just(None)),
                 "gamma": st.one_of(st.just(None), bad_scalars()),
                 "throw": st.sampled_from([True, False])}))
def test_solve_finite_horizon(kw: dict[str, Any]) -> None:
    kw["n_validation"] = 0
    call(adpkit.solve_finite_horizon, **kw)


@FEW
@given(arg_sets({"system": Oscillator(), "cost": COST, "basis": QuadraticBasis(2),
                 "gamma": 5.0, "u0": K_CT, "rng": 0},
                {"system": st.sampled_from([Oscillator(), CT_LIN, DT_LIN, None]),
                 "cost": st.sampled_from([COST, SAT, None]),
                 "basis": st.sampled_from([QuadraticBasis(2), QuadraticBasis(3)]),
                 "gamma": st.one_of(st.floats(-10, 10), st.sampled_from(
                     [0.0, 1e300, math.nan, math.inf, -math.inf])),
                 "u0": maybe_bad(K_CT, (1, 2)),
                 "rng": st.sampled_from([0, None, "s"]),
                 "max_outer": OPTION_VALUES, "n_eval": OPTION_VALUES,
                 "n_mesh": OPTION_VALUES, "throw": st.sampled_from([True, False])}))
def test_hinf_policy_iteration(kw: dict[str, Any]) -> None:
    for name in ("max_outer", "n_eval", "n_mesh"):
        if isinstance(kw.get(name), (int, float)) and not isinstance(kw[name], bool) \
                and math.isfinite(kw[name]) and kw[name] > 40:
            kw[name] = 40
    kw.setdefault("n_mesh", 30)
    kw.setdefault("max_outer", 3)
    kw.setdefault("max_inner", 10)
    call(adpkit.hinf_policy_iteration, **kw)


# Found by the fuzz tests above in solver and learner files: each was a raw exception (the
# strategy above leaves these inputs out so that it keeps checking everything else); now each
# is a named InvalidParameterError, checked here.
HINF_FINDINGS = [
    pytest.param({"gamma": None}, id="gamma=None: float(gamma) TypeError"),
    pytest.param({"gamma": "abc"}, id="gamma='abc': float(gamma) ValueError"),
    pytest.param({"gamma": 5e-324}, id="gamma=5e-324: LinAlgError infs or NaNs"),
    pytest.param({"basis": None}, id="basis=None: AttributeError n_inputs"),
]


@pytest.mark.parametrize("bad", HINF_FINDINGS)
def test_hinf_policy_iteration_findings(bad: dict[str, Any]) -> None:
    kw = {"system": Oscillator(), "cost": COST, "basis": QuadraticBasis(2), "gamma": 5.0,
          "u0": K_CT, "rng": 0, "n_mesh": 30, "max_outer": 3, "max_inner": 10}
    with pytest.raises(InvalidParameterError, match=next(iter(bad))):
        adpkit.hinf_policy_iteration(**dict(kw, **bad))


SOLVER_FINDINGS = [
    pytest.param(lambda: adpkit.solve_finite_horizon(Oscillator(), COST, None, FH_MESH, 1.0),
                 "basis", id="solve_finite_horizon basis=None (was AttributeError)"),
    pytest.param(lambda: adpkit.CTSingleApproximator(CT_LIN, COST, None),
                 "basis", id="CTSingleApproximator basis=None (was AttributeError)"),
    pytest.param(lambda: adpkit.CTSingleApproximator(Oscillator(), COST, QuadraticBasis(2)).run(
        np.array([0.5, -0.5]), 0.5, n_samples=None), "n_samples",
        id="CTSingleApproximator.run n_samples=None (was TypeError)"),
    pytest.param(lambda: adpkit.CTSingleApproximator(Oscillator(), COST, QuadraticBasis(2)).run(
        np.array([0.5, -0.5]), 0.5, n_samples=math.inf), "n_samples",
        id="CTSingleApproximator.run n_samples=inf (was OverflowError)"),
    pytest.param(lambda: adpkit.hinf_policy_iteration(None, COST, QuadraticBasis(2), 5.0, K_CT,
                                                      rng=0),
                 "system", id="hinf_policy_iteration system=None (was AttributeError)"),
]


@pytest.mark.parametrize(("run", "names"), SOLVER_FINDINGS)
def test_solver_and_learner_findings(run: Callable[[], Any], names: str) -> None:
    with pytest.raises(InvalidParameterError, match=names):
        run()


REG_CRITIC, REG_ACTOR = QuadraticBasis(2), PolynomialBasis(2, (1,))


@pytest.fixture(scope="module", autouse=True)
def _compiled_paths() -> None:
    """numba's first compilation (a minute on a cold cache) is not a hang: the compiled paths
    the fuzzed calls reach (the regulator's kernel, the identifier's LMS loop) are compiled or
    loaded here, before any watchdog runs."""
    reg = adpkit.OnlineRegulator(DT_LIN, COST, REG_CRITIC, REG_ACTOR)
    reg.run(np.array([0.5, -0.5]), 20, 0, throw=False)
    ident = adpkit.NNIdentifier(PolynomialBasis(3, (1, 2)), 2, 1)
    ident.fit(np.ones((6, 2)), np.ones((6, 1)), np.ones((6, 2)), throw=False)


@FEW
@given(arg_sets({"x0": np.array([0.5, -0.5]), "n_steps": 20, "rng": 0},
                {"x0": maybe_bad(np.array([0.5, -0.5]), (2,)), "n_steps": bad_scalars(),
                 "rng": st.sampled_from([0, None, "s", [0, 1]]),
                 "W_c0": maybe_bad(np.zeros(3), (3,)), "W_A0": maybe_bad(np.zeros((2, 1)),
                                                                         (2, 1)),
                 "throw": st.sampled_from([True, False])}),
       st.dictionaries(st.sampled_from(["j", "alpha_a", "weight_bound", "reset_every"]),
                       OPTION_VALUES, max_size=2))
def test_online_regulator(kw: dict[str, Any], options: dict[str, Any]) -> None:
    if isinstance(kw["n_steps"], (int, float)) and not isinstance(kw["n_steps"], bool) \
            and math.isfinite(kw["n_steps"]):
        kw["n_steps"] = min(kw["n_steps"], 50)
    ok, learner = call(adpkit.OnlineRegulator, DT_LIN, COST, REG_CRITIC, REG_ACTOR, **options)
    if ok:
        call(learner.run, **kw)


@FEW
@given(arg_sets({"x0": np.array([0.5, -0.5]), "t_final": 0.5},
                {"x0": maybe_bad(np.array([0.5, -0.5]), (2,)),
                 "t_final": st.one_of(st.floats(-1, 1), junk()),
                 "W0": maybe_bad(np.zeros(3), (3,)), "n_samples": bad_scalars(),
                 "throw": st.sampled_from([True, False])}),
       st.dictionaries(st.sampled_from(["dt", "t_probe", "alpha"]), OPTION_VALUES, max_size=2))
def test_ct_single_approximator(kw: dict[str, Any], options: dict[str, Any]) -> None:
    ok, learner = call(adpkit.CTSingleApproximator, Oscillator(), COST, QuadraticBasis(2),
                       **options)
    if ok:
        call(learner.run, **kw)


@FEW
@given(arg_sets({"X": np.ones((6, 2)), "U": np.ones((6, 1)), "X_next": np.ones((6, 2))},
                {"X": maybe_bad(np.ones((6, 2)), (6, 2)), "U": maybe_bad(np.ones((6, 1)),
                                                                      (6, 1)),
                 "X_next": maybe_bad(np.ones((6, 2)), (6, 2)), "n_epochs": bad_scalars(),
                 "method": st.sampled_from(["lms", "lstsq", "nope", None]),
                 "throw": st.sampled_from([True, False])}),
       st.dictionaries(st.sampled_from(["alpha_s", "beta_s", "divergence_bound"]), OPTION_VALUES,
                       max_size=2))
def test_identifier(kw: dict[str, Any], options: dict[str, Any]) -> None:
    ok, ident = call(adpkit.NNIdentifier, PolynomialBasis(3, (1, 2)), 2, 1, **options)
    if ok:
        call(ident.fit, **kw)


@FEW
@given(st.sampled_from([DT_LIN, CT_LIN, Pendulum(), None]),
       st.sampled_from([COST, SAT, None, "c"]),
       st.sampled_from([REG_CRITIC, QuadraticBasis(3), None]),
       st.sampled_from([REG_ACTOR, PolynomialBasis(3, (1,)), None]))
def test_learner_constructors(system: Any, cost: Any, critic: Any, actor: Any) -> None:
    call(adpkit.OnlineRegulator, system, cost, critic, actor)
    if critic is not None:  # None: see test_solver_and_learner_findings
        call(adpkit.CTSingleApproximator, system, cost, critic)
    call(adpkit.OnlineTracker, system, cost, critic, actor, actor)
    call(adpkit.NNIdentifier, critic, 2, 1)


# ---------------------------------------------------------------------------------------------
# regression tests: each raw exception or hang the fuzz tests found, now a named AdpkitError
# ---------------------------------------------------------------------------------------------

from adpkit.errors import (  # noqa: E402 - grouped with the tests that use them
    InaccurateSolutionError,
    InvalidParameterError,
    ShapeError,
    UnknownOptionError,
)


def test_zero_size_matrices_are_shape_errors_naming_the_argument() -> None:
    with pytest.raises(ShapeError, match=r"Q must have at least one row .* got shape \(0, 0\)"):
        TanhSaturatedCost(np.zeros((0, 0)), 1.0, [1.0])
    with pytest.raises(ShapeError, match=r"B must have at least one row and at least one col"):
        DiscreteLinearSystem(np.eye(2), np.zeros((2, 0)))
    with pytest.raises(ShapeError, match="centers"):
        GaussianRBFBasis(np.zeros((0, 2)), 1.0)


@pytest.mark.parametrize(("value", "word"), [
    (np.array([[1 + 0j, 0], [0, 1]]), "dtype complex128"),  # imaginary part was dropped
    (np.eye(2, dtype=bool), "dtype bool"),
    ("1.0", "string"),
    ([[1.0, 2.0], [3.0]], "ragged"),
    (np.array([[1.0, {}], [{}, 1.0]], dtype=object), "not real numbers"),
])
def test_non_real_arrays_are_refused(value: Any, word: str) -> None:
    with pytest.raises(ShapeError, match=f"Q must be a real numeric array.*{word}"):
        QuadraticCost(value, 1.0)


def test_polynomial_basis_refuses_ragged_huge_and_non_integer_sizes() -> None:
    with pytest.raises(ShapeError, match="exponents .* ragged"):
        PolynomialBasis(2, exponents=[[1.0, 2.0], [3.0]])
    with pytest.raises(InvalidParameterError, match="n_inputs must be <= MAX_FEATURES"):
        PolynomialBasis(1e150, (2, 4))
    with pytest.raises(InvalidParameterError, match="more than MAX_FEATURES"):
        PolynomialBasis(3, (10**6,))
    with pytest.raises(InvalidParameterError, match="n_inputs must be an integer, got 2.5"):
        QuadraticBasis(2.5)
    with pytest.raises(InvalidParameterError, match="degrees must be an iterable"):
        PolynomialBasis(2, "24")


def test_basis_arguments_are_checked() -> None:
    with pytest.raises(ShapeError, match=r"widths must be a scalar or have shape \(3,\)"):
        GaussianRBFBasis(np.zeros((3, 2)), [1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="bias_unit must be a bool, got 'yes'"):
        SigmoidLayerBasis(np.ones((2, 3)), bias_unit="yes")
    with pytest.raises(ShapeError, match=r"W must have shape \(3,\)"):
        QuadraticBasis(2).value_gradient(np.ones(4), np.ones(2))
    with pytest.raises(ShapeError, match="x must be a real numeric array"):
        QuadraticBasis(2)(["a", "b"])


def test_options_refuse_an_int_beyond_float_range_and_an_array_for_a_literal() -> None:
    from adpkit.solvers.finite_horizon import FiniteHorizonOptions
    from adpkit.solvers.lqr import LQROptions

    with pytest.raises(InvalidParameterError, match="LQROptions.tol must be a finite real"):
        LQROptions(tol=10**400)
    with pytest.raises(InvalidParameterError, match="FiniteHorizonOptions.rhs must be one of"):
        FiniteHorizonOptions(rhs=np.zeros((0, 0)))
    with pytest.raises(UnknownOptionError, match="unknown method"):
        discretize(CT_LIN, 0.1, np.zeros((0, 0)))


def test_scalar_arguments_that_are_not_real_numbers() -> None:
    with pytest.raises(InvalidParameterError, match="t_final must be a real number, got None"):
        adpkit.simulate_ct(CT_LIN, adpkit.linear_policy(K_CT), np.ones(2), None)
    with pytest.raises(InvalidParameterError, match="t_final must be a real number, got None"):
        adpkit.CTSingleApproximator(Oscillator(), COST, QuadraticBasis(2)).run(np.ones(2), None)
    with pytest.raises(InvalidParameterError, match="gamma must be a real number, got 'a'"):
        oracles.game_care(AC, BC, EC, Q2, R1, "a")
    with pytest.raises(InvalidParameterError, match="dt must be a real number, got True"):
        discretize(CT_LIN, True)


def test_simulate_arguments_are_checked_before_the_run() -> None:
    pol = adpkit.linear_policy(K_DT)
    with pytest.raises(InvalidParameterError, match="n_steps must be an integer, got 2.7"):
        adpkit.simulate(DT_LIN, pol, np.ones(2), 2.7)
    with pytest.raises(InvalidParameterError, match="n_steps asks for a trajectory"):
        adpkit.simulate(DT_LIN, pol, np.ones(2), 1e300)
    with pytest.raises(InvalidParameterError, match="policy must be a callable"):
        adpkit.simulate(DT_LIN, "abc", np.ones(2), 3)
    with pytest.raises(InvalidParameterError, match="cost must have a method stage"):
        adpkit.simulate(DT_LIN, pol, np.ones(2), 3, cost="c")
    with pytest.raises(ShapeError, match="the policy must return a real numeric array"):
        adpkit.simulate(DT_LIN, lambda x, k: "u", np.ones(2), 3)
    with pytest.raises(InvalidParameterError, match="system must be a ContinuousTimeSystem"):
        adpkit.simulate_ct(DT_LIN, pol, np.ones(2), 1.0)
    with pytest.raises(InvalidParameterError, match="n_samples must be <= "):
        adpkit.simulate_ct(CT_LIN, adpkit.linear_policy(K_CT), np.ones(2), 1.0, n_samples=1e300)
    with pytest.raises(InvalidParameterError, match="rtol must be finite and > 0"):
        adpkit.simulate_ct(CT_LIN, adpkit.linear_policy(K_CT), np.ones(2), 1.0, rtol=-1.0)


def test_riccati_de_stiff_problem_stops_at_its_work_bound() -> None:
    # |A| = 1e8 over [0, 1] with the explicit DOP853: was a hang (minutes), now bounded
    with pytest.raises(InaccurateSolutionError, match="max_evaluations = 20000.*Radau"):
        oracles.riccati_de(AC * 1e8, BC, Q2, R1, 1.0, n_samples=5)
    # the implicit method the message names solves it
    sol = oracles.riccati_de(AC * 1e8, BC, Q2, R1, 1.0, n_samples=5, method="Radau",
                             rtol=1e-8, atol=1e-14)
    # P(0) is the stationary solution: |P| ~ 1e-8, so the quadratic term P B R^-1 B^T P is
    # ~1e-16 of Q and P(0) solves the Lyapunov equation A^T P + P A + Q = 0 (policy K = 0) to
    # the integration tolerance (rtol 1e-8)
    P_lyap = oracles.ct_policy_cost(AC * 1e8, BC, Q2, R1, np.zeros((1, 2)))
    np.testing.assert_allclose(sol.P[0], P_lyap, rtol=1e-6)


def test_riccati_de_stopping_before_the_first_sample_is_an_adpkit_error() -> None:
    # |A| = 1e20: the step underflows at once; sol.t was empty (raw IndexError before)
    with pytest.raises(AdpkitError, match="t = 1 "):
        oracles.riccati_de(AC * 1e20, BC, Q2, R1, 1.0, n_samples=5)


@pytest.mark.parametrize(("A", "B"), [
    (A2 * 1e300, B2),  # c^2 of the input rescaling overflowed: raw OverflowError
    (A2 * 1e8, B2 * 1e-300),  # B |A| / |B| overflowed to inf in the PBH test: raw LinAlgError
])
def test_dare_and_care_extreme_scales_are_adpkit_errors(A: np.ndarray, B: np.ndarray) -> None:
    for oracle in (oracles.dare, oracles.care):
        ok, out = call(oracle, A, B, Q2, R1)
        assert not ok and isinstance(out, AdpkitError), out
