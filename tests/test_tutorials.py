"""The three tutorials of the documentation site (docs/tutorials/*.py) run, and their numbers
agree with answers computed here independently of adpkit (scipy's Riccati solvers, plain numpy
loops, scipy's ODE integrator), with tolerances that say why (issue 11)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"


def run_tutorial(name: str, out: Path, monkeypatch: pytest.MonkeyPatch) -> dict:
    monkeypatch.setattr(sys, "argv", [str(TUTORIALS / f"{name}.py"), str(out)])
    return runpy.run_path(str(TUTORIALS / f"{name}.py"), run_name="__main__")


@pytest.fixture(scope="module")
def module_monkeypatch():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory, module_monkeypatch):
    return run_tutorial("pendulum_hdp", tmp_path_factory.mktemp("t1"), module_monkeypatch)


@pytest.fixture(scope="module")
def vanderpol(tmp_path_factory, module_monkeypatch):
    return run_tutorial("vanderpol_finite_horizon", tmp_path_factory.mktemp("t2"),
                        module_monkeypatch)


@pytest.fixture(scope="module")
def regulator(tmp_path_factory, module_monkeypatch):
    out = tmp_path_factory.mktemp("t3")
    ns = run_tutorial("online_regulator", out, module_monkeypatch)
    ns["_out"] = out
    return ns


def test_every_tutorial_has_a_page_and_a_test():
    scripts = {p.stem for p in TUTORIALS.glob("*.py")}
    assert scripts == {"pendulum_hdp", "vanderpol_finite_horizon", "online_regulator"}
    for name in scripts:
        page = (TUTORIALS / f"{name}.md").read_text()
        assert f"{name}.py" in page and f"_output/{name}.txt" in page


# ----------------------------------------------------------------- 1. damped pendulum through HDP
def test_pendulum_hdp_matches_the_lqr_of_its_linearization(pendulum):
    plant, cost, sol = pendulum["plant"], pendulum["cost"], pendulum["solution"]
    assert sol.status.name == "SUCCESS"
    dt, a, c = plant.dt, plant.g_over_l, plant.damping
    # the linearization by hand: d/dtheta of -a sin(theta) at 0 is -a
    A = np.array([[1.0, dt], [-dt * a, 1.0 - dt * c]])
    B = np.array([[0.0], [dt]])
    Q, R = np.eye(2), np.array([[0.1]])
    np.testing.assert_array_equal(cost.Q, Q)
    np.testing.assert_array_equal(cost.R, R)
    P = sla.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(pendulum["P"], P, rtol=1e-9)  # linearize + oracles.dare
    np.testing.assert_allclose(pendulum["K"], K, rtol=1e-9)
    # HDP learns V* of the nonlinear plant on [-0.5, 0.5]^2; its quadratic and linear parts are
    # the Taylor terms of V* and u*, which are the DARE's, up to what the least-squares fit on
    # the box moves into them from the truncated 6th-order terms (measured 4e-4, 2e-4)
    np.testing.assert_allclose(sol.W_V[:3], [P[0, 0], 2 * P[0, 1], P[1, 1]], rtol=2e-3)
    np.testing.assert_allclose(sol.W_A[:2, 0], -K[0], rtol=1e-3)


def test_pendulum_hdp_beats_the_lqr_on_the_nonlinear_plant(pendulum):
    plant, sol, x0 = pendulum["plant"], pendulum["solution"], pendulum["x0"]

    def rollout(policy, n=200):  # a plain loop, not adpkit.simulate
        x, J = x0.copy(), np.zeros(len(x0))
        for _ in range(n):
            u = policy(x)
            J += np.sum(x * x, axis=1) + 0.1 * np.sum(u * u, axis=1)
            x = np.stack([x[:, 0] + plant.dt * x[:, 1],
                          x[:, 1] + plant.dt * (-plant.g_over_l * np.sin(x[:, 0])
                                                - plant.damping * x[:, 1] + u[:, 0])], axis=1)
        return J

    J_hdp = rollout(lambda x: sol.policy(x))
    J_lqr = rollout(lambda x: -x @ pendulum["K"].T)
    np.testing.assert_allclose(pendulum["J_hdp"], J_hdp, rtol=1e-12)
    np.testing.assert_allclose(pendulum["J_lqr"], J_lqr, rtol=1e-12)
    # the LQR is optimal for the linearization only: HDP's controller costs less on the
    # nonlinear plant from every x0 (by 1.6e-4, 3.2e-6 and 4.0e-5 relative)
    assert np.all(J_hdp < J_lqr)
    # and the critic predicts the cost of its own closed loop (measured 8e-5 relative)
    np.testing.assert_allclose(sol.value(x0), J_hdp, rtol=1e-3)


# ------------------------------------------------- 2. Van der Pol, |u| <= 1, through the NN HJB
def tanh_cost_integrand(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Q(x) + W(u) with Q = I, R = 1, a = 1: W(u) = 2 (u atanh(u) + ln(1 - u^2) / 2)."""
    return np.sum(x * x, axis=0) + 2 * (u * np.arctanh(u) + 0.5 * np.log1p(-u * u))


def test_vanderpol_solution_respects_the_bound_and_beats_a_saturated_lqr(vanderpol):
    res, x0, tf = vanderpol["result"], vanderpol["x0"], vanderpol["t_final"]
    assert res.status.name == "SUCCESS" and res.stats["hjb_residual_relative"] < 0.1
    # the bound holds along the closed loops, and it is active (the constraint matters)
    assert 0.95 < vanderpol["u_max"] < 1.0
    # the closed loops stay in the box the weights were fitted on (no extrapolation)
    assert vanderpol["excursion"].inside
    # the critic predicts the closed-loop cost (measured 0.2 %)
    np.testing.assert_allclose(vanderpol["V0"], vanderpol["J_nn"], rtol=1e-2)
    # an independent baseline: the CARE gain of the linearization (by hand, scipy) through the
    # same tanh saturation, u = -tanh(K x), integrated with scipy; the NN-HJB feedback
    # approximates the finite-horizon optimum, so it must cost less from every x0 (measured
    # 1.4145 against 1.4507 and 2.3079 against 2.4954)
    mu = vanderpol["plant"].mu
    A, B = np.array([[0.0, 1.0], [-1.0, mu]]), np.array([[0.0], [1.0]])
    K = np.linalg.solve(np.eye(1), B.T @ sla.solve_continuous_are(A, B, np.eye(2), np.eye(1)))

    def rhs(t, z):
        x = z[:2]
        u = -np.tanh(K @ x)
        return [x[1], -x[0] + mu * (1 - x[0] ** 2) * x[1] + u[0],
                float(tanh_cost_integrand(x, u[0]))]

    J_sat = np.array([solve_ivp(rhs, (0.0, tf), [*x, 0.0], rtol=1e-10, atol=1e-12).y[2, -1]
                      for x in x0])
    assert np.all(vanderpol["J_nn"] < J_sat)


def test_vanderpol_matches_the_nlp_optimum(vanderpol):
    pytest.importorskip("casadi", reason="CasADi (the 'bench' extra) is not installed: "
                        "the NLP comparison of tutorial 2 is skipped")
    J_nn, J_nlp = vanderpol["J_nn"], vanderpol["J_nlp"]
    assert J_nlp is not None
    gap = (J_nn - J_nlp) / J_nlp
    # the NLP (40 Radau intervals) is the optimum up to its transcription error, far below
    # 0.05 %; the NN feedback is within 0.5 % of it (measured 0.04 % and 0.005 %)
    assert np.all(gap > -5e-4) and np.all(gap < 5e-3)


# -------------------------------------------------------------- 3. the online regulator, learning
def test_online_regulator_learns_the_dare(regulator):
    run, plant = regulator["run"], regulator["plant"]
    assert run.status.name == "SUCCESS" and not np.any(run.diverged)
    A, B = plant.A, plant.B
    P = sla.solve_discrete_are(A, B, np.eye(2), np.array([[0.1]]))
    K = np.linalg.solve(0.1 + B.T @ P @ B, B.T @ P @ A)
    # the critic solve (26) is exact once the window spans the DARE's quadratic form
    # (measured 2e-10 relative after 300 steps); the actor's gradient law (31) converges
    # geometrically and is at 1e-5 (measured 1.1e-5 worst of 4 learners)
    np.testing.assert_allclose(run.W_c, np.tile([P[0, 0], 2 * P[0, 1], P[1, 1]], (4, 1)),
                               rtol=1e-8)
    np.testing.assert_allclose(run.W_A[..., 0], np.tile(-K, (4, 1)), rtol=1e-4)


def test_online_regulator_learning_curve(regulator):
    critic, actor = regulator["critic_error"], regulator["actor_error"]
    assert critic.shape == actor.shape == (301, 4)
    worst_c, worst_a = critic.max(axis=1), actor.max(axis=1)
    assert worst_c[0] == pytest.approx(1.0)  # W_c(0) = 0
    # the learning curve falls: each hundred steps cut the worst error by >= 10x (critic) and
    # >= 5x (actor); measured 1e-3 -> 3e-8 -> 2e-10 and 1e-2 -> 8e-5 -> 1e-5
    assert worst_c[300] < 0.1 * worst_c[200] < 0.01 * worst_c[100]
    assert worst_a[300] < 0.2 * worst_a[200] < 0.04 * worst_a[100]
    png = regulator["_out"] / "online_regulator_learning_curve.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
