"""Issue 9, "the finite-horizon solver reports what it can know": the sign, HJB-residual and
projection checks (status INACCURATE), the closed-loop box check (ExtrapolationWarning),
box_excursion and suggest_mesh, on plants written here."""

import sys
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit import Status
from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import (
    ExtrapolationWarning,
    InaccurateSolutionError,
    InvalidParameterError,
    MissingDependencyError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.mesh import MeshSuggestion, box_excursion, grid_mesh, suggest_mesh
from adpkit.simulate import simulate_ct
from adpkit.solvers.finite_horizon import (
    FiniteHorizonOptions,
    TerminalProjectionWarning,
    solve_finite_horizon,
)
from adpkit.systems.base import ContinuousTimeSystem, as_state
from adpkit.systems.linear import ContinuousLinearSystem


@dataclass(frozen=True)
class VanDerPol(ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = -x1 + mu (1 - x1^2) x2 + u, with slices and operators only, so that
    the NLP oracle traces it into CasADi."""

    mu: float = 1.0
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = as_state(x)
        x1, x2 = x[..., 0:1], x[..., 1:2]
        return np.concatenate([x2, -x1 + self.mu * (1 - x1**2) * x2], axis=-1)

    def g(self, x):
        x1 = as_state(x)[..., 0:1]
        return np.concatenate([0.0 * x1, 1.0 + 0.0 * x1], axis=-1)[..., None]


BOUNDED = TanhSaturatedCost(np.eye(2), np.eye(1), [1.0])  # |u| <= 1, as in the issue
EVEN8 = PolynomialBasis(2, (2, 4, 6, 8))
X0_INSIDE = np.array([[0.6, -0.4], [-0.5, 0.7], [0.3, 0.5]])  # inside [-0.8, 0.8]^2


# ----------------------------------------------------------------------------- the cases
def test_vdp_degree8_negative_value_and_residual_1e3_are_inaccurate():
    """Issue 9: Van der Pol with a degree-8 even basis on [-2, 2]^2, |u| <= 1 returned
    hjb_residual_relative 1.5e3 and V(x0, 0) = -12659 with no warning. Here (mu = 1, 9^2 grid,
    tf = 5) it gives the same kind of answer, and it is INACCURATE."""
    res = solve_finite_horizon(VanDerPol(1.0), BOUNDED, EVEN8, grid_mesh(-2, 2, 9, 2), 5.0,
                               throw=False)
    assert res.status is Status.INACCURATE and not res.converged
    assert res.stats["sign_check"] == "failed"
    assert res.stats["value_min"] < -1e3 and res.value(np.array([1.0, 1.0]), 0.0) < 0
    assert res.stats["hjb_residual_relative"] > 1e2
    assert "negative" in res.message and "hjb_residual_tol" in res.message
    # the default throw=True raises (tf = 3: the same failure, faster)
    with pytest.raises(InaccurateSolutionError, match="the value is negative on the mesh"):
        solve_finite_horizon(VanDerPol(1.0), BOUNDED, EVEN8, grid_mesh(-2, 2, 9, 2), 3.0)
    # each check can be disabled by its tolerance; both off, the status is SUCCESS again
    off = solve_finite_horizon(VanDerPol(1.0), BOUNDED, EVEN8, grid_mesh(-2, 2, 9, 2), 3.0,
                               negative_value_tol=np.inf, hjb_residual_tol=np.inf)
    assert off.status is Status.SUCCESS and off.stats["value_min"] < 0


def test_vdp_suggested_box_closes_the_nlp_gap():
    """Issue 9: no guidance on the mesh box; on [-2, 2]^2 the NLP gaps were 29, 8 and 14 %,
    on [-0.8, 0.8]^2 0.02-0.3 %. suggest_mesh from the NLP trajectories of the states to be
    served gives a box where the gap is small; [-2, 2]^2 stays large."""
    pytest.importorskip("casadi")
    from adpkit.oracles.nlp import solve_ocp_nlp

    system, tf, basis = VanDerPol(1.0), 5.0, PolynomialBasis(2, (2, 4, 6))
    J_nlp = np.array([solve_ocp_nlp(system, BOUNDED, x0, tf, n_intervals=40).cost
                      for x0 in X0_INSIDE])
    box = suggest_mesh(system, BOUNDED, tf, X0_INSIDE, method="nlp", margin=0.1,
                       symmetric=True)
    assert isinstance(box, MeshSuggestion) and box.method == "nlp"
    assert np.all(box.contains(box.states)) and np.all(box.high < 2.0)

    def gap(mesh):
        res = solve_finite_horizon(system, BOUNDED, basis, mesh, tf)
        J, _ = res.closed_loop_cost(X0_INSIDE)
        return 100 * (J - J_nlp) / J_nlp

    suggested, wide = gap(box.grid(9)), gap(grid_mesh(-2, 2, 9, 2))
    # issue 15's target for states inside the suggested region is 0.5 %; the issue's [-2, 2]^2
    # gaps were 8-29 % (measured here: max 0.15 % against 27 %)
    assert np.max(suggested) < 0.5
    assert np.max(wide) > 10.0
    assert np.all(suggested > -0.05)  # the NLP is the optimum, up to its transcription


def test_closed_loop_leaving_the_box_warns():
    """Issue 9: nothing told the user that the closed loop left the box the weights were
    fitted on. With x0 given the solver simulates the feedback and warns."""
    system, cost = VanDerPol(0.5), QuadraticCost(np.eye(2), np.eye(1))
    mesh = grid_mesh(-0.5, 0.5, 7, 2)
    with pytest.warns(ExtrapolationWarning, match="leave the box"):
        res = solve_finite_horizon(system, cost, PolynomialBasis(2, (2, 4)), mesh, 3.0,
                                   x0=[[0.9, 0.4], [0.1, 0.1]])
    assert res.status is Status.SUCCESS  # a warning, not a status (module docstring)
    assert 0 < res.stats["closed_loop_outside_fraction"] <= 1
    assert res.stats["closed_loop_max_excess"] >= 0.4 * (1 - 1e-9)  # x0 itself is 0.4 out
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inside: no warning
        inside = solve_finite_horizon(system, cost, PolynomialBasis(2, (2, 4)), mesh, 3.0,
                                      x0=[0.1, 0.1])
    assert inside.stats["closed_loop_outside_fraction"] == 0.0
    # the same check on the solution, from a Trajectory or from states
    traj = simulate_ct(system, res.policy, np.array([0.9, 0.4]), 3.0, n_samples=101)
    with pytest.warns(ExtrapolationWarning):
        report = res.check_trajectory(traj)
    assert report.first_exit_time[0] == 0.0 and report.fraction_outside[0] > 0
    np.testing.assert_array_equal(res.check_trajectory(traj.states, warn=False).max_excess,
                                  report.max_excess)
    with pytest.warns(ExtrapolationWarning):
        again = res.check_closed_loop([0.9, 0.4], n_samples=101)
    np.testing.assert_allclose(again.fraction_outside, report.fraction_outside, atol=0.02)
    low, high = res.box
    np.testing.assert_array_equal(low, [-0.5, -0.5])
    np.testing.assert_array_equal(high, [0.5, 0.5])
    with pytest.raises(ShapeError):
        solve_finite_horizon(system, cost, PolynomialBasis(2, (2, 4)), mesh, 3.0, x0=[0.1])


# ----------------------------------------------------------------------------- the other checks
A3 = np.array([[2.0, 1.0, 1.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
B3 = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])


def test_hjb_residual_above_one_is_inaccurate():
    """|u1| <= 5, |u2| <= 20 on an open-loop unstable linear plant: saturation is active over
    most of [-0.5, 0.5]^3 and a quadratic V cannot fit it (residual above the state cost); on
    [-0.2, 0.2]^3 it fits (below 1) and the status is SUCCESS. The sign holds in both."""
    system = ContinuousLinearSystem(A3, B3)
    cost = TanhSaturatedCost(np.eye(3), np.eye(2), [5.0, 20.0])
    basis = QuadraticBasis(3)
    wide = solve_finite_horizon(system, cost, basis, grid_mesh(-0.5, 0.5, 5, 3), 10.0,
                                throw=False)
    assert wide.status is Status.INACCURATE and wide.stats["sign_check"] == "passed"
    assert wide.stats["hjb_residual_relative"] > 1.0
    assert "hjb_residual_tol 1" in wide.message and "negative" not in wide.message
    with pytest.raises(InaccurateSolutionError, match="relative HJB residual"):
        solve_finite_horizon(system, cost, basis, grid_mesh(-0.5, 0.5, 5, 3), 10.0)
    rel = wide.stats["hjb_residual_relative"]
    assert solve_finite_horizon(system, cost, basis, grid_mesh(-0.5, 0.5, 5, 3), 10.0,
                                hjb_residual_tol=1.01 * rel).status is Status.SUCCESS
    tight = solve_finite_horizon(system, cost, basis, grid_mesh(-0.2, 0.2, 5, 3), 10.0)
    assert tight.status is Status.SUCCESS and tight.stats["hjb_residual_relative"] < 1.0
    # no held-out states, no residual check (NaN never fails it)
    skip = solve_finite_horizon(system, cost, basis, grid_mesh(-0.5, 0.5, 5, 3), 10.0,
                                n_validation=0)
    assert skip.status is Status.SUCCESS and np.isnan(skip.stats["hjb_residual_relative"])


def test_terminal_projection_can_be_a_status():
    """phi = x1^2 + x1^6 is not in the span of the quartic basis: a warning by default, the
    status INACCURATE with on_unrepresentable='inaccurate' (no warning then)."""
    system, cost = VanDerPol(0.5), QuadraticCost(np.eye(2), np.eye(1))
    mesh, basis = grid_mesh(-1, 1, 9, 2), PolynomialBasis(2, (2, 4))

    def phi(x):
        return x[:, 0] ** 2 + x[:, 0] ** 6

    with pytest.warns(TerminalProjectionWarning):
        res = solve_finite_horizon(system, cost, basis, mesh, 2.0, terminal_cost=phi)
    assert res.status is Status.SUCCESS and res.stats["projection_residual"] > 1e-6
    with warnings.catch_warnings():
        warnings.simplefilter("error", TerminalProjectionWarning)
        res = solve_finite_horizon(system, cost, basis, mesh, 2.0, terminal_cost=phi,
                                   on_unrepresentable="inaccurate", throw=False)
    assert res.status is Status.INACCURATE and "not representable" in res.message
    with pytest.raises(InaccurateSolutionError, match="not representable"):
        solve_finite_horizon(system, cost, basis, mesh, 2.0, terminal_cost=phi,
                             on_unrepresentable="inaccurate")


def test_sign_check_needs_a_nonnegative_terminal_cost():
    """With an indefinite terminal matrix V may be negative: the check is skipped, not failed;
    with phi = x^T x it runs and passes on a well-posed problem."""
    system, cost = VanDerPol(0.5), QuadraticCost(np.eye(2), np.eye(1))
    mesh, basis = grid_mesh(-1, 1, 7, 2), PolynomialBasis(2, (2, 4))
    res = solve_finite_horizon(system, cost, basis, mesh, 1.0, terminal_cost=np.diag([1.0, -1]))
    assert res.status is Status.SUCCESS and res.stats["sign_check"].startswith("skipped")
    assert res.stats["value_min"] < 0  # V really is negative somewhere: x2 dominates
    res = solve_finite_horizon(system, cost, basis, mesh, 1.0, terminal_cost=np.eye(2))
    assert res.stats["sign_check"] == "passed" and res.stats["value_min"] >= 0


def test_new_options_are_validated():
    for bad in ({"hjb_residual_tol": 0.0}, {"negative_value_tol": -1.0},
                {"outside_fraction_tol": 1.0}, {"on_unrepresentable": "ignore"}):
        with pytest.raises(InvalidParameterError, match=next(iter(bad))):
            FiniteHorizonOptions(**bad)
    FiniteHorizonOptions(hjb_residual_tol=np.inf, negative_value_tol=np.inf)


# ----------------------------------------------------------------------------- box_excursion
def test_box_excursion_by_hand():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    x = np.array([[0.0], [2.0], [0.0], [0.0], [-1.0]])  # out at t = 1 only (-1 is the face)
    rep = box_excursion(x, [-1.0], [1.0], t)
    np.testing.assert_allclose(rep.fraction_outside, [0.25])  # trapezoid weight 1 of span 4
    np.testing.assert_allclose(rep.max_excess, [1.0])
    np.testing.assert_array_equal(rep.first_exit_time, [1.0])
    assert not rep.inside and "1 of 1 trajectories" in rep.describe()
    batch = box_excursion(np.stack([x, 0 * x], axis=1), [-1.0], [1.0], t)
    np.testing.assert_allclose(batch.fraction_outside, [0.25, 0.0])
    assert np.isnan(batch.first_exit_time[1])
    assert box_excursion(0 * x, [-1.0], [1.0]).inside
    with pytest.raises(ShapeError):
        box_excursion(np.zeros((5, 2)), [-1.0], [1.0])
    with pytest.raises(ShapeError):
        box_excursion(x, [-1.0], [1.0], t[:3])
    with pytest.raises(InvalidParameterError, match="increasing"):
        box_excursion(x, [-1.0], [1.0], t[::-1])
    with pytest.raises(InvalidParameterError, match="high > low"):
        box_excursion(x, [1.0], [-1.0])


# ----------------------------------------------------------------------------- suggest_mesh
def test_suggest_mesh_closed_loop_covers_the_trajectories():
    """Default: the saturated LQ feedback of the linearization, simulated from x0; the box is
    the extent widened by margin x width per axis, and contains every trajectory."""
    system = VanDerPol(1.0)
    box = suggest_mesh(system, BOUNDED, 5.0, X0_INSIDE, margin=0.25)
    assert box.method == "closed_loop" and box.states.shape == (201, 3, 2)
    np.testing.assert_array_equal(box.extent_low, box.states.min(axis=(0, 1)))
    np.testing.assert_array_equal(box.extent_high, box.states.max(axis=(0, 1)))
    width = box.extent_high - box.extent_low
    np.testing.assert_allclose(box.low, box.extent_low - 0.25 * width)
    np.testing.assert_allclose(box.high, box.extent_high + 0.25 * width)
    assert np.all(box.contains(box.states)) and np.all(box.contains(X0_INSIDE))
    assert box.grid(5).shape == (25, 2) and box.halton(7).shape == (7, 2)
    assert np.all(box.contains(box.random(20, np.random.default_rng(1))))
    sym = suggest_mesh(system, BOUNDED, 5.0, X0_INSIDE, margin=0.25, symmetric=True)
    np.testing.assert_allclose(sym.low, -sym.high)
    np.testing.assert_allclose(sym.high, np.maximum(np.abs(box.low), np.abs(box.high)))
    # a given policy (here: u = 0) is simulated instead; the solver on the box succeeds
    free = suggest_mesh(system, BOUNDED, 5.0, X0_INSIDE, policy=_zero_input)
    np.testing.assert_allclose(free.states[:, 0], simulate_ct(
        system, _zero_input, X0_INSIDE[0], 5.0).states, rtol=1e-6, atol=1e-8)
    res = solve_finite_horizon(system, BOUNDED, PolynomialBasis(2, (2, 4, 6)), box.grid(9), 5.0,
                               x0=X0_INSIDE)
    assert res.status is Status.SUCCESS and res.stats["closed_loop_outside_fraction"] == 0.0
    assert adpkit.suggest_mesh is suggest_mesh


def _zero_input(x, t):
    return np.zeros(np.shape(x)[:-1] + (1,))


def test_suggest_mesh_degenerate_axis_and_bad_input():
    # x2 never moves for a plant with x2dot = 0 and x2(0) = 0: the box still has width
    system = ContinuousLinearSystem([[-1.0, 0.0], [0.0, 0.0]], [[1.0], [0.0]])
    cost = QuadraticCost(np.eye(2), np.eye(1))
    box = suggest_mesh(system, cost, 1.0, [[1.0, 0.0]], margin=0.0)
    assert box.extent_high[1] == box.extent_low[1] == 0.0
    assert box.high[1] - box.low[1] == pytest.approx(box.high[0] - box.low[0])
    with pytest.raises(InvalidParameterError, match="margin"):
        suggest_mesh(system, cost, 1.0, [[1.0, 0.0]], margin=-0.1)
    with pytest.raises(UnknownOptionError, match="method"):
        suggest_mesh(system, cost, 1.0, [[1.0, 0.0]], method="grid")
    with pytest.raises(ShapeError):
        suggest_mesh(system, cost, 1.0, [[1.0, 0.0, 2.0]])
    with pytest.raises(InvalidParameterError, match="t_final"):
        suggest_mesh(system, cost, 0.0, [[1.0, 0.0]])
    with pytest.raises(InvalidParameterError, match="ContinuousTimeSystem"):
        suggest_mesh(object(), cost, 1.0, [[1.0, 0.0]])
    with pytest.raises(InvalidParameterError, match="cost"):
        suggest_mesh(system, "x'Qx", 1.0, [[1.0, 0.0]])
    with pytest.raises(ShapeError, match="terminal_cost"):  # a matrix S, not a callable
        suggest_mesh(system, cost, 1.0, [[1.0, 0.0]], terminal_cost=_zero_input)
    # a PSD terminal weight enters the Riccati DE of the default feedback: a tighter box
    heavy = suggest_mesh(system, cost, 1.0, [[1.0, 0.0]], terminal_cost=100 * np.eye(2))
    assert heavy.extent_low[0] < box.extent_low[0]  # x1 is driven nearer to 0


def test_suggest_mesh_nlp_without_casadi_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi -> ImportError
    with pytest.raises(MissingDependencyError, match="bench"):
        suggest_mesh(VanDerPol(1.0), BOUNDED, 5.0, X0_INSIDE, method="nlp")


@dataclass(frozen=True)
class _Blowup(ContinuousTimeSystem):
    """xdot = x^2 + u: with |u| <= 1, from x0 = 3 the state escapes in finite time."""

    n_states: int = 1
    n_inputs: int = 1

    def f(self, x):
        return as_state(x) ** 2

    def g(self, x):
        return 1.0 + 0.0 * as_state(x)[..., None]


def test_closed_loop_divergence_and_outside_fraction_tol():
    cost = TanhSaturatedCost(np.eye(1), np.eye(1), [1.0])
    mesh = grid_mesh(-0.5, 0.5, 9, 1)
    basis = PolynomialBasis(1, (2, 3, 4))
    with pytest.warns(ExtrapolationWarning, match="diverges"):
        res = solve_finite_horizon(_Blowup(), cost, basis, mesh, 2.0, x0=[3.0])
    assert res.stats["closed_loop_outside_fraction"] == 1.0
    assert res.stats["closed_loop_max_excess"] == np.inf
    # x0 = 0.6 starts 0.1 outside and is pulled in: a short excursion, tolerated by the option
    with pytest.warns(ExtrapolationWarning):
        short = solve_finite_horizon(_Blowup(), cost, basis, mesh, 2.0, x0=[0.6])
    frac = short.stats["closed_loop_outside_fraction"]
    assert 0 < frac < 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrapolationWarning)
        solve_finite_horizon(_Blowup(), cost, basis, mesh, 2.0, x0=[0.6],
                             outside_fraction_tol=min(2 * frac, 0.99))
