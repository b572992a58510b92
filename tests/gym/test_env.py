"""adpkit.gym: the registered ids pass Gymnasium's checker, reward = -stage cost, the model
reproduces the env, the known optima are the oracles', plants written here go through make_env,
and bad input gets adpkit errors."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium (the 'gym' extra) is not installed")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import adpkit.gym  # noqa: E402
from adpkit import (  # noqa: E402
    ContinuousLinearSystem,
    ContinuousTimeSystem,
    DiscreteLinearSystem,
    DiscreteTimeSystem,
    QuadraticCost,
    TanhSaturatedCost,
)
from adpkit.errors import (  # noqa: E402
    AdpkitError,
    InvalidParameterError,
    NonFiniteError,
    NotAvailableError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.gym import (  # noqa: E402
    DEFAULT_ACTION_BOUND,
    ENV_IDS,
    KnownOptimum,
    ResetNeededError,
    UniformSampler,
    make_env,
)
from adpkit.oracles import dare, dare_residual  # noqa: E402
from adpkit.systems import as_state, discretize, numerical_jacobian  # noqa: E402
from adpkit.systems.jagannathan import offline_example1, online_example1  # noqa: E402

#: max |model.step(x, u) - env.step| (issue 11): the env calls the same code, so only the
#: copies between them could differ
REPRODUCE_TOL = 1e-12
#: Gymnasium recommends a normalized [-1, 1] action Box; adpkit's action is the physical input u
#: in its bounds (the issue's "Box action space from the input bounds"), so this one
#: recommendation is expected and every other warning fails the test
NORMALIZED_ACTIONS = ".*symmetric and normalized space"


@pytest.fixture
def strict_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=NORMALIZED_ACTIONS)
        yield


def _random_actions(env, rng, k):
    """Actions in and beyond the box (the env clips them)."""
    m = env.unwrapped.model
    return rng.uniform(1.5 * m.action_low, 1.5 * m.action_high, (k, m.n_inputs))


# ----------------------------------------------------------------------------- registry


def test_every_benchmark_system_is_registered():
    assert set(ENV_IDS) == {
        "adpkit/DierksOnlineExample1-v0", "adpkit/DierksOnlineExample2-v0",
        "adpkit/DierksOfflineExample1-v0", "adpkit/DierksOfflineExample2-v0",
        "adpkit/ConverseHJB-v0", "adpkit/RTAC-v0",
    }
    assert all(i in gymnasium.registry for i in ENV_IDS)
    adpkit.gym.register_envs()  # idempotent: no "Overriding environment" warning
    assert gymnasium.make("adpkit.gym:adpkit/RTAC-v0").unwrapped.model.n_states == 4


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_on_every_registered_id(env_id, strict_warnings):
    env = gymnasium.make(env_id)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_full_episode_through_gymnasium_make(env_id, strict_warnings):
    """The wrappers of gymnasium.make (PassiveEnvChecker, OrderEnforcing) see a whole episode;
    it is truncated at the horizon (known optimum or zero input where the plant stays bounded)."""
    env = gymnasium.make(env_id)
    model = env.unwrapped.model
    x, _ = env.reset(seed=3)
    steps, truncated = 0, False
    while not truncated:
        u = model.optimum.policy(x) if model.optimum is not None else np.zeros(model.n_inputs)
        x, _, terminated, truncated, info = env.step(u)
        steps += 1
        assert terminated is False
    if not info["escaped"]:
        assert steps == model.horizon
    with pytest.raises(ResetNeededError):
        env.unwrapped.step(np.zeros(model.n_inputs))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_minus_stage_cost(env_id):
    env = gymnasium.make(env_id).unwrapped
    model = env.model
    rng = np.random.default_rng(0)
    x, _ = env.reset(seed=0)
    for a in _random_actions(env, rng, 20):
        x_next, reward, _, truncated, info = env.step(a)
        u = np.clip(a, model.action_low, model.action_high)
        np.testing.assert_array_equal(info["u"], u)
        c = model.cost_scale * model.cost.stage(x, u)
        assert reward == -c == -info["stage_cost"] == -model.stage_cost(x, u)
        x = x_next
        if truncated:
            x, _ = env.reset()
    expected_scale = 1.0 if model.continuous_system is None else model.dt
    assert model.cost_scale == expected_scale


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_model_reproduces_env_step(env_id):
    env = gymnasium.make(env_id).unwrapped
    model = env.model
    rng = np.random.default_rng(1)
    x, _ = env.reset(seed=1)
    worst = 0.0
    for a in _random_actions(env, rng, 30):
        x_next, _, _, truncated, _ = env.step(a)
        worst = max(worst, float(np.max(np.abs(x_next - model.step(x, model.clip(a))))))
        if model.control_affine:  # x+ = f(x) + g(x) u exactly
            fg = model.f(x) + model.g(x) @ model.clip(a)
            np.testing.assert_allclose(fg, x_next, rtol=0, atol=REPRODUCE_TOL)
        x = env.reset()[0] if truncated else x_next
    assert worst <= REPRODUCE_TOL


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_model_jacobians_match_finite_differences(env_id):
    model = gymnasium.make(env_id).unwrapped.model
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.5, 0.5, (3, model.n_states))
    u = rng.uniform(-0.5, 0.5, (3, model.n_inputs))
    tol = dict(rtol=1e-6, atol=1e-6)  # central differences, step 1e-6: error ~1e-9
    np.testing.assert_allclose(model.f_jacobian(x), numerical_jacobian(model.f, x), **tol)
    np.testing.assert_allclose(model.g_jacobian(x), numerical_jacobian(model.g, x), **tol)
    A, B = model.dynamics_jacobian(x, u)
    np.testing.assert_allclose(A, numerical_jacobian(lambda z: model.step(z, u), x), **tol)
    np.testing.assert_allclose(B, numerical_jacobian(lambda v: model.step(x, v), u), **tol)
    assert model.f(x).shape == x.shape
    assert model.g(x).shape == (3, model.n_states, model.n_inputs)


# ----------------------------------------------------------------------------- known optima


@pytest.mark.parametrize(("env_id", "plant"), [
    ("adpkit/DierksOnlineExample1-v0", online_example1),
    ("adpkit/DierksOfflineExample1-v0", offline_example1),
])
def test_linear_examples_carry_the_dare(env_id, plant):
    model = gymnasium.make(env_id).unwrapped.model
    system = plant()
    ref = dare(system.A, system.B, np.eye(2), np.eye(1))
    np.testing.assert_array_equal(model.optimum.P, ref.P)
    np.testing.assert_array_equal(model.optimum.K, ref.K)
    assert dare_residual(system.A, system.B, np.eye(2), np.eye(1), model.optimum.P) < 1e-12
    np.testing.assert_array_equal(model.system.A, system.A)
    np.testing.assert_array_equal(model.system.B, system.B)


def test_example1_dare_is_the_seed_spec_value_and_the_env_optimum():
    model = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped.model
    # seed-spec S0-06: P = [[1.506329, 1.004913], [1.004913, 3.787880]], u = [0.632911, 1.256141] x
    np.testing.assert_allclose(model.optimum.P, [[1.506329, 1.004913], [1.004913, 3.787880]],
                               atol=1e-6)
    np.testing.assert_allclose(-model.optimum.K, [[0.632911, 1.256141]], atol=1e-6)
    x0 = np.random.default_rng(5).uniform(-1, 1, (50, 2))
    J = model.episode_cost(model.optimum.policy, x0)
    # 50 steps at closed-loop spectral radius 0.37: the tail x_H^T P x_H is below 1e-40
    np.testing.assert_allclose(J, model.optimum.value(x0), rtol=1e-12)
    for K in (model.optimum.K * 0.9, model.optimum.K * 1.1, model.optimum.K + [[0.05, -0.05]]):
        assert np.mean(model.episode_cost(lambda x, K=K: -x @ K.T, x0)) > np.mean(J)


@pytest.mark.parametrize("env_id", [i for i in ENV_IDS if "Example1" in i or "Converse" in i])
def test_optimal_inputs_stay_inside_the_action_box(env_id):
    """From the corners of the x0 box the optimal inputs never reach the action bounds, so the
    unconstrained optimum is the env's."""
    env = gymnasium.make(env_id).unwrapped
    model = env.model
    half = env.x0_sampler.high
    x = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * half
    for _ in range(model.horizon):
        u = model.optimum.policy(x)
        assert np.all(np.abs(u) < model.action_high)
        x = model.step(x, u)


def test_converse_hjb_optimum_is_the_ct_value_to_order_dt():
    model = gymnasium.make("adpkit/ConverseHJB-v0").unwrapped.model
    x0 = np.random.default_rng(6).uniform(-1, 1, (40, 2))
    V = model.optimum.value(x0)
    np.testing.assert_allclose(V, 0.5 * x0[:, 0] ** 2 + x0[:, 1] ** 2)
    err = np.max(np.abs(model.episode_cost(model.optimum.policy, x0) / V - 1))
    # rectangle rule of the cost integral: first order in dt (0.052 measured at dt = 0.05)
    assert err < 0.06
    fine = adpkit.gym.registry.converse_hjb_env(horizon=800, dt=0.0125).model
    err_fine = np.max(np.abs(fine.episode_cost(fine.optimum.policy, x0) / V - 1))
    assert err_fine < 0.3 * err  # O(dt): a quarter of the step, about a quarter of the error


def test_nonlinear_examples_and_rtac_have_no_known_optimum():
    for env_id in ("adpkit/DierksOnlineExample2-v0", "adpkit/DierksOfflineExample2-v0",
                   "adpkit/RTAC-v0"):
        assert gymnasium.make(env_id).unwrapped.model.optimum is None


def test_rtac_box_is_the_cost_bound_and_ct_fields_are_set():
    model = gymnasium.make("adpkit/RTAC-v0").unwrapped.model
    np.testing.assert_array_equal(model.action_high, [2.0])
    assert model.dt == 0.1 and model.discretization == "rk4"
    assert model.continuous_system is not None and not model.control_affine


# ----------------------------------------------------------------------------- episodes


def test_reset_seed_is_reproducible():
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0")
    a, _ = env.reset(seed=11)
    b, _ = env.reset()
    c, _ = env.reset(seed=11)
    d, _ = env.reset()
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(b, d)
    assert not np.array_equal(a, b)
    assert not np.array_equal(a, env.reset(seed=12)[0])
    assert np.all(np.abs(a) <= 1.0)


def test_reset_to_a_given_state_and_episode_cost_is_minus_the_return():
    env = gymnasium.make("adpkit/DierksOfflineExample2-v0").unwrapped
    model = env.model
    x0 = np.array([0.3, -0.4])
    x, _ = env.reset(options={"state": x0})
    np.testing.assert_array_equal(x, x0)
    policy = lambda x: -0.5 * x[..., :1]  # noqa: E731
    ret, truncated, steps = 0.0, False, 0
    while not truncated:
        x, r, _, truncated, _ = env.step(policy(x))
        ret += r
        steps += 1
    assert steps == model.horizon == env.elapsed_steps
    assert env.state is None
    np.testing.assert_allclose(model.episode_cost(policy, x0), -ret, rtol=1e-13)


def test_leaving_the_state_box_truncates_and_costs_inf_in_episode_cost():
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped
    env.reset(options={"state": [1.0, 1.0]})
    steps, truncated = 0, False
    while not truncated:  # zero input: the unstable mode (|lambda| = 1.31) escapes
        x, _, terminated, truncated, info = env.step(np.zeros(1))
        steps += 1
    assert info["escaped"] and not terminated and steps < env.model.horizon
    assert np.max(np.abs(x)) > env.model.state_bound
    assert env.model.episode_cost(lambda x: np.zeros((len(x), 1)), np.ones((1, 2)))[0] == np.inf


def test_step_before_reset_raises_both_error_kinds():
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped
    with pytest.raises(ResetNeededError, match="reset"):
        env.step(np.zeros(1))
    assert issubclass(ResetNeededError, gymnasium.error.ResetNeeded)
    assert issubclass(ResetNeededError, AdpkitError)


# ----------------------------------------------------------------------------- own plants


@dataclass(frozen=True)
class DampedPendulum(DiscreteTimeSystem):
    """A plant written here, not a seed system: Euler-sampled damped pendulum, h = 0.05."""

    n_states: int = 2
    n_inputs: int = 1
    h: float = 0.05

    def f(self, x):
        x = as_state(x)
        th, om = x[..., 0], x[..., 1]
        return np.stack([th + self.h * om, om + self.h * (-np.sin(th) - 0.2 * om)], axis=-1)

    def g(self, x):
        x = np.asarray(x)
        return np.broadcast_to(np.array([[0.0], [self.h]]), x.shape[:-1] + (2, 1))


@dataclass(frozen=True)
class VanDerPol(ContinuousTimeSystem):
    """A CT plant written here: xdot = [x2, (1 - x1^2) x2 - x1 + u]."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = as_state(x)
        return np.stack([x[..., 1], (1 - x[..., 0] ** 2) * x[..., 1] - x[..., 0]], axis=-1)

    def g(self, x):
        x = np.asarray(x)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))


def test_own_dt_plant_through_make_env(strict_warnings):
    env = make_env(DampedPendulum(), QuadraticCost(np.diag([1.0, 0.1]), 0.01),
                   UniformSampler([-1.0, -1.0], [1.0, 1.0]), 100)
    check_env(env, skip_render_check=True)
    model = env.model
    np.testing.assert_array_equal(model.action_high, [DEFAULT_ACTION_BOUND])
    assert model.optimum is None and model.dt == 1.0 and model.continuous_system is None
    x, _ = env.reset(seed=0)
    for a in _random_actions(env, np.random.default_rng(0), 10):
        xn, r, _, _, _ = env.step(a)
        u = model.clip(a)
        np.testing.assert_allclose(xn, model.f(x) + model.g(x) @ u, rtol=0, atol=REPRODUCE_TOL)
        assert r == -QuadraticCost(np.diag([1.0, 0.1]), 0.01).stage(x, u)
        x = xn


def test_own_ct_plant_with_bounded_input_through_discretize(strict_warnings):
    cost = TanhSaturatedCost(np.eye(2), 1.0, [1.0])
    env = make_env(VanDerPol(), cost, UniformSampler([-1.0, -1.0], [1.0, 1.0]), 60,
                   dt=0.05, method="rk4")
    check_env(env, skip_render_check=True)
    model = env.model
    np.testing.assert_array_equal(model.action_high, [1.0])  # from the cost's bound
    ref = discretize(VanDerPol(), 0.05, "rk4")
    x, _ = env.reset(seed=4)
    for a in _random_actions(env, np.random.default_rng(4), 10):
        xn, r, _, _, _ = env.step(a)
        u = model.clip(a)
        np.testing.assert_allclose(xn, ref.step(x, u), rtol=0, atol=REPRODUCE_TOL)
        np.testing.assert_allclose(r, -0.05 * cost.stage(x, u), rtol=1e-15)
        x = xn


def test_own_linear_ct_plant_gets_the_sampled_dare():
    sys = ContinuousLinearSystem([[0.0, 1.0], [2.0, -1.0]], [[0.0], [1.0]])
    Q, R, dt = np.diag([2.0, 1.0]), np.eye(1), 0.1
    env = make_env(sys, QuadraticCost(Q, R), UniformSampler([-1, -1], [1, 1]), 200, dt=dt)
    d = discretize(sys, dt)  # zoh: exact matrix exponential
    ref = dare(d.A, d.B, dt * Q, dt * R)
    np.testing.assert_allclose(env.model.optimum.P, ref.P, rtol=1e-14)
    np.testing.assert_allclose(env.model.optimum.K, ref.K, rtol=1e-14)
    x0 = np.array([[0.5, -0.5], [1.0, 1.0]])
    np.testing.assert_allclose(env.model.episode_cost(env.model.optimum.policy, x0),
                               env.model.optimum.value(x0), rtol=1e-9)


def test_optimum_can_be_given_or_switched_off():
    sys, cost = online_example1(), QuadraticCost(np.eye(2), 1.0)
    box = UniformSampler([-1, -1], [1, 1])
    assert make_env(sys, cost, box, 10, optimum=None).model.optimum is None
    mine = KnownOptimum(lambda x: np.zeros(x.shape[:-1]), lambda x: np.zeros(x.shape[:-1] + (1,)),
                        "a stated optimum")
    assert make_env(sys, cost, box, 10, optimum=mine).model.optimum is mine
    not_stabilizable = DiscreteLinearSystem([[2.0, 0.0], [0.0, 0.5]], [[0.0], [1.0]])
    assert make_env(not_stabilizable, cost, box, 10).model.optimum is None


# ----------------------------------------------------------------------------- bad input


def _ok():
    return online_example1(), QuadraticCost(np.eye(2), 1.0), UniformSampler([-1, -1], [1, 1])


@pytest.mark.parametrize(("change", "error", "match"), [
    (dict(system="plant"), InvalidParameterError, "system must be"),
    (dict(cost=QuadraticCost(np.eye(3), 1.0)), ShapeError, "cost must have"),
    (dict(cost=lambda x, u: 0.0), InvalidParameterError, "cost must be"),
    (dict(system=VanDerPol()), InvalidParameterError, "dt is required"),
    (dict(system=VanDerPol(), dt=0.1, method="rk45"), UnknownOptionError, "rk45"),
    (dict(horizon=0), InvalidParameterError, "horizon"),
    (dict(horizon=2.5), InvalidParameterError, "horizon"),
    (dict(horizon=True), InvalidParameterError, "horizon"),
    (dict(dt=-1.0), InvalidParameterError, "dt"),
    (dict(action_bound=-1.0), InvalidParameterError, "action_bound"),
    (dict(action_bound=[1.0, 2.0]), ShapeError, "action_bound"),
    (dict(action_bound=np.nan), NonFiniteError, "action_bound"),
    (dict(state_bound=0.0), InvalidParameterError, "state_bound"),
    (dict(x0_sampler=lambda rng: np.zeros(3)), ShapeError, "x0_sampler"),
    (dict(x0_sampler=lambda rng: np.array([np.nan, 0.0])), NonFiniteError, "x0_sampler"),
    (dict(x0_sampler=lambda rng: np.array([1e4, 0.0])), InvalidParameterError, "state box"),
    (dict(x0_sampler=[0.0, 0.0]), InvalidParameterError, "callable"),
    (dict(optimum="best"), UnknownOptionError, "auto"),
    (dict(optimum=3), InvalidParameterError, "KnownOptimum"),
])
def test_make_env_refuses_bad_input(change, error, match):
    system, cost, sampler = _ok()
    kwargs = dict(system=system, cost=cost, x0_sampler=sampler, horizon=10) | change
    with pytest.raises(error, match=match):
        make_env(**kwargs)


def test_a_bounded_cost_refuses_a_wider_action_box():
    cost = TanhSaturatedCost(np.eye(2), 1.0, [1.0])
    with pytest.raises(InvalidParameterError, match="exceeds the bounds"):
        make_env(VanDerPol(), cost, UniformSampler([-1, -1], [1, 1]), 10, dt=0.1,
                 action_bound=2.0)


@pytest.mark.parametrize(("action", "error"), [
    (np.zeros(2), ShapeError),
    (np.zeros((1, 1)), ShapeError),
    (np.array([np.nan]), NonFiniteError),
    (np.array([np.inf]), NonFiniteError),
    ("1.0", ShapeError),
])
def test_step_refuses_bad_actions(action, error):
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(error, match="action"):
        env.step(action)


@pytest.mark.parametrize(("options", "error", "match"), [
    ({"x0": [0.0, 0.0]}, UnknownOptionError, "'state'"),
    ({"state": [0.0, 0.0, 0.0]}, ShapeError, "shape"),
    ({"state": [np.nan, 0.0]}, NonFiniteError, "NaN"),
    ({"state": [100.0, 0.0]}, InvalidParameterError, "state box"),
    ("state", InvalidParameterError, "dict"),
])
def test_reset_refuses_bad_options(options, error, match):
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped
    with pytest.raises(error, match=match):
        env.reset(options=options)


def test_registered_ids_do_not_render_and_refuse_unknown_arguments():
    # stable-baselines3's make_vec_env passes render_mode="rgb_array": accepted, unused
    env = gymnasium.make("adpkit/DierksOnlineExample1-v0", render_mode="rgb_array")
    assert env.unwrapped.render_mode is None
    with pytest.raises(NotAvailableError, match="do not render"):
        env.unwrapped.render()
    with pytest.raises(TypeError):
        gymnasium.make("adpkit/DierksOnlineExample1-v0", horizn=10)
    assert gymnasium.make("adpkit/ConverseHJB-v0", horizon=7).unwrapped.model.horizon == 7


def test_uniform_sampler_validates_its_box():
    with pytest.raises(ShapeError):
        UniformSampler([0.0, 0.0], [1.0])
    with pytest.raises(InvalidParameterError, match="low must be <= high"):
        UniformSampler([1.0], [0.0])


def test_model_refuses_states_of_the_wrong_size():
    model = gymnasium.make("adpkit/DierksOnlineExample1-v0").unwrapped.model
    with pytest.raises(ShapeError, match=r"x must have shape \(\.\.\., 2\)"):
        model.step(np.zeros(3), np.zeros(1))
    with pytest.raises(ShapeError, match=r"u must have shape \(\.\.\., 1\)"):
        model.stage_cost(np.zeros(2), np.zeros(2))
