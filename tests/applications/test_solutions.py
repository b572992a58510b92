"""The Solution contract of the application controllers (issue 8), on plants written here.

ClosedLoopRun (engine), NNFormationResult and NNRobotResult are frozen adpkit.Solution
subclasses: status and message, save / adpkit.load and pickle round trips, throw=False ->
DIVERGED with the steps before the divergence, throw=True -> DivergenceError, explicit rng,
options as an Options object or as keywords. The formation and robot results have a policy
(the final learned law along the stored reference) that goes into simulate / simulate_ct as it
is; the engine controller is a dynamic output feedback and has none (NotAvailableError).
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import adpkit
from adpkit import Status, simulate, simulate_ct
from adpkit.applications.engine import DawEngine
from adpkit.applications.engine_controller import (
    ClosedLoopRun,
    EngineController,
    EngineControllerOptions,
    run_closed_loop,
)
from adpkit.applications.formation import (
    NNFormationController,
    NNFormationOptions,
    NNFormationResult,
)
from adpkit.applications.nn_robot_controller import (
    NNRobotController,
    NNRobotControllerOptions,
    NNRobotResult,
)
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.errors import (
    DivergenceError,
    InvalidParameterError,
    NotAvailableError,
    UnknownOptionError,
)
from tests.contract.cases_applications import DampedPendulumArm, TurningPointRobot

HERE = (__name__.split(".")[0],)  # this module, for adpkit.load(..., allow=HERE)


# ---- plants and references written here ---------------------------------------------------
def slow_sine(t):
    """q_d = 0.5 sin t (one joint) and its two derivatives, each (1,)."""
    return np.array([0.5 * np.sin(t)]), np.array([0.5 * np.cos(t)]), np.array([-0.5 * np.sin(t)])


def _assert_same_arrays(a, b):
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
    assert (a.status, a.message, a.n_iter) == (b.status, b.message, b.n_iter)


def _round_trips(sol, tmp_path):
    path = tmp_path / "sol.npz"
    sol.save(path)
    return adpkit.load(path, allow=HERE), pickle.loads(pickle.dumps(sol))


# ---- engine ---------------------------------------------------------------------------------
ENGINE = DawEngine(phi0=0.72, noise_AF=0.005, noise_MF=0.005)


def _engine_run(T=40, seed=3, throw=True, **options):
    xs = ENGINE.fixed_point()
    ctrl = EngineController(ENGINE, xs[0], xs[1], seed, **options)
    d = ENGINE.sample_noise(11, (T,))
    return ctrl, run_closed_loop(ENGINE, ctrl, xs, d, switch_on=10, throw=throw)


def test_engine_run_is_a_solution_that_saves_and_pickles(tmp_path):
    ctrl, run = _engine_run()
    assert isinstance(run, ClosedLoopRun) and run.status is Status.SUCCESS and run.converged
    assert run.message and run.n_iter == 40 and run.states.shape == (41, 2)
    assert run.stats["max_weight_norm"] == pytest.approx(run.weight_norms.max())
    for again in _round_trips(run, tmp_path):
        _assert_same_arrays(run, again)
        for f in dataclasses.fields(run.final_state):
            np.testing.assert_array_equal(getattr(again.final_state, f.name),
                                          getattr(run.final_state, f.name))
    with pytest.raises(NotAvailableError):
        run.policy(ENGINE.fixed_point())


def test_engine_final_state_continues_the_run():
    ctrl, long = _engine_run(T=40)
    _, short = _engine_run(T=30)
    np.testing.assert_array_equal(short.inputs, long.inputs[:30])
    state, u = ctrl.step(short.final_state, long.heat_release[30], active=True)
    assert u == long.inputs[30]
    np.testing.assert_array_equal(state.x_hat, long.estimates[31])


def test_engine_divergence_throw_false_returns_diverged():
    _, full = _engine_run()
    # the bound applies to every weight and to the estimate x^ (|x^| ~ 1.05 here): the first
    # cycle k whose update exceeds it ends the run, which keeps the k cycles before it
    bound = 1.06
    biggest = np.maximum(full.weight_norms.max(1), np.linalg.norm(full.estimates, axis=1))
    k = int(np.argmax(biggest[1:] > bound))
    assert 0 < k < 40 and biggest[k + 1] > bound
    _, run = _engine_run(throw=False, weight_bound=bound)
    assert run.status is Status.DIVERGED and not run.converged
    assert f"x_hat diverged at cycle {k}" in run.message
    assert run.n_iter == k and run.inputs.shape == (k,) and run.states.shape == (k + 1, 2)
    np.testing.assert_array_equal(run.states, full.states[:k + 1])
    np.testing.assert_array_equal(run.heat_release, full.heat_release[:k])
    with pytest.raises(DivergenceError, match="diverged"):
        _engine_run(throw=True, weight_bound=bound)


def test_engine_rng_and_options_forms():
    xs = ENGINE.fixed_point()
    a = EngineController(ENGINE, xs[0], xs[1], 5, alpha_1=0.01)
    b = EngineController(ENGINE, xs[0], xs[1], np.random.default_rng(5),
                         EngineControllerOptions(alpha_1=0.01))
    np.testing.assert_array_equal(a.V_2, b.V_2)
    assert a.options == b.options
    with pytest.raises(InvalidParameterError, match="rng"):
        EngineController(ENGINE, xs[0], xs[1], None)
    with pytest.raises(InvalidParameterError, match="mapping"):
        EngineController(ENGINE, xs[0], xs[1], 0, {"alpha_1": 0.01})
    with pytest.raises(UnknownOptionError, match="alpha_4"):
        EngineController(ENGINE, xs[0], xs[1], 0, alpha_4=0.01)
    with pytest.raises(InvalidParameterError, match="rng"):
        ENGINE.rollout(xs, 10)  # neither rng nor noise: nothing is seeded silently
    np.testing.assert_array_equal(ENGINE.rollout(xs, 10, 4).states,
                                  ENGINE.rollout(xs, 10, np.random.default_rng(4)).states)


# ---- formation NN controller ----------------------------------------------------------------
ROBOT = TurningPointRobot(w0=0.0)  # the contract cases' robot, its heading fixed
T_F = 30
P_D = np.stack([0.01 * np.arange(T_F + 1), 0.005 * np.arange(T_F + 1)], -1)
X0 = np.array([0.05, -0.04, 0.3])
SIGMA = SigmoidLayerBasis.random(4, 6, np.random.default_rng(2), bias_unit=True)


def test_formation_result_contract(tmp_path):
    res = NNFormationController(ROBOT, SIGMA, noise_variance=1e-6).run(X0, P_D, 1)
    assert isinstance(res, NNFormationResult) and res.status is Status.SUCCESS
    assert res.n_iter == T_F and res.message and res.W_hist.shape == (T_F + 1, 7, 2)
    xb = res.states[-4:]
    ub = res.policy(xb, 7)
    assert ub.shape == (4, 2)
    np.testing.assert_allclose(ub, [res.policy(x, 7) for x in xb], rtol=1e-13, atol=1e-15)
    for again in _round_trips(res, tmp_path):
        _assert_same_arrays(res, again)
        np.testing.assert_array_equal(again.policy(xb, 7), ub)
    traj = simulate(ROBOT, res.policy, X0, T_F)
    assert traj.states.shape == (T_F + 1, 3) and np.all(np.isfinite(traj.states))


def test_formation_policy_without_learning_reproduces_the_run():
    # alpha = Gamma = 0: W stays 0, so the final law is the law of every step
    res = NNFormationController(ROBOT, SIGMA, alpha=0.0, Gamma=0.0).run(X0, P_D, 0)
    np.testing.assert_array_equal(res.W_hist, 0.0)
    traj = simulate(ROBOT, res.policy, X0, T_F)
    np.testing.assert_allclose(traj.states, res.states, rtol=0, atol=1e-14)
    np.testing.assert_allclose(traj.inputs, res.inputs, rtol=0, atol=1e-12)


def test_formation_divergence_throw_false_and_bad_times():
    c = NNFormationController(ROBOT, SIGMA, NNFormationOptions(state_bound=0.2))
    far = np.array([0.5, 0.0, 0.0])  # |x| already beyond the bound after the first step
    res = c.run(far, P_D, 0, throw=False)
    assert res.status is Status.DIVERGED and "diverged at step 1" in res.message
    assert res.n_iter == 0 and res.states.shape == (1, 3) and res.inputs.shape == (0, 2)
    with pytest.raises(DivergenceError, match="diverged at step 1"):
        c.run(far, P_D, 0)
    ok = NNFormationController(ROBOT, SIGMA).run(X0, P_D, 0)
    for bad in (None, 2.5, -1, T_F + 1):
        with pytest.raises(InvalidParameterError, match="t"):
            ok.policy(X0, bad)


def test_formation_rng_forms():
    c = NNFormationController(ROBOT, SIGMA, noise_variance=1e-4)
    np.testing.assert_array_equal(c.run(X0, P_D, 9).states,
                                  c.run(X0, P_D, np.random.default_rng(9)).states)
    with pytest.raises(InvalidParameterError, match="rng"):
        c.run(X0, P_D, None)


# ---- NN robot controller --------------------------------------------------------------------
ARM = DampedPendulumArm(m=1.0, length=1.0, c=0.0)  # m l^2 qdd + m grav l cos q = tau


def _robot_run(mode="nn", throw=True, **options):
    c = NNRobotController(ARM, mode=mode, n_hidden=4, **options)
    return c.run(np.zeros(2), 2.0, 7, desired=slow_sine, n_samples=21, throw=throw)


def test_robot_result_contract_and_policy(tmp_path):
    res = _robot_run()
    assert isinstance(res, NNRobotResult) and res.status is Status.SUCCESS and res.message
    assert res.n_iter == res.stats["n_rhs_evaluations"] > 0
    assert res.W.shape == (4, 1) and res.V.shape == (6, 4)
    # the policy is the final law: at the last sample it gives the run's last torque
    np.testing.assert_allclose(res.policy(res.states[-1], res.t[-1]), res.tau[-1],
                               rtol=1e-13, atol=1e-13)
    xb = res.states[-5:]
    np.testing.assert_allclose(res.policy(xb, 1.5), [res.policy(x, 1.5) for x in xb],
                               rtol=1e-13, atol=1e-13)
    for again in _round_trips(res, tmp_path):
        _assert_same_arrays(res, again)
        np.testing.assert_array_equal(again.policy(xb, 1.5), res.policy(xb, 1.5))
    traj = simulate_ct(ARM, res.policy, np.zeros(2), 2.0, n_samples=21)
    assert np.all(np.isfinite(traj.states))
    with pytest.raises(InvalidParameterError, match="time t"):
        res.policy(xb)


def test_robot_pd_policy_is_the_pd_law():
    res = _robot_run(mode="pd")
    for i in range(0, 21, 5):
        r = (slow_sine(res.t[i])[1] - res.states[i, 1:]) + 5.0 * (slow_sine(res.t[i])[0]
                                                                  - res.states[i, :1])
        np.testing.assert_allclose(res.policy(res.states[i], res.t[i]), 20.0 * r, rtol=1e-13)
        np.testing.assert_allclose(res.tau[i], 20.0 * r, rtol=1e-13)


def test_robot_divergence_throw_false_returns_diverged():
    # q follows q_d = 0.5 sin t past the bound 0.3 on the states and weights
    res = _robot_run(throw=False, state_bound=0.3, V_scale=0.1)
    assert res.status is Status.DIVERGED and "failed at t" in res.message
    assert 0 < len(res.t) < 21 and res.t[-1] < 2.0
    assert np.max(np.abs(res.states)) <= 0.3
    with pytest.raises(DivergenceError, match="failed at t"):
        _robot_run(state_bound=0.3, V_scale=0.1)
    # a start already beyond the bound (no sign change for the event) is caught up front
    c = NNRobotController(ARM, n_hidden=4, state_bound=0.3, V_scale=0.1)
    res = c.run(np.array([0.5, 0.0]), 2.0, 7, desired=slow_sine, n_samples=21, throw=False)
    assert res.status is Status.DIVERGED and "initial state" in res.message
    assert res.t.shape == (1,) and res.n_iter == 0
    np.testing.assert_array_equal(res.states, [[0.5, 0.0]])


def test_robot_rng_and_options_forms():
    a = _robot_run()
    b = NNRobotController(ARM, NNRobotControllerOptions(n_hidden=4)).run(
        np.zeros(2), 2.0, np.random.default_rng(7), desired=slow_sine, n_samples=21)
    np.testing.assert_array_equal(a.V, b.V)
    with pytest.raises(InvalidParameterError, match="rng"):
        NNRobotController(ARM).run(np.zeros(2), 1.0, None)
    with pytest.raises(UnknownOptionError, match="kv"):
        NNRobotController(ARM, kv=3.0)
    with pytest.raises(InvalidParameterError, match="n_samples"):
        NNRobotController(ARM).run(np.zeros(2), 1.0, 0, n_samples=2.5)
