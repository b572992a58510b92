"""Online tracker (S0-07): bounded weights, RMS error below the initial controller's, the
learner protocol (init / pure update / run over B learners, on_divergence, throw), bad input."""

from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit import PolynomialBasis, QuadraticCost, Status
from adpkit.bases.neural import GaussianRBFBasis, SigmoidLayerBasis
from adpkit.costs import TanhSaturatedCost
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError, UnknownOptionError
from adpkit.learners.online_tracker import (
    OnlineTracker,
    OnlineTrackerOptions,
    OnlineTrackerResult,
    TrackerData,
    rotating_reference,
)
from adpkit.reproductions.paper_factories import dierks2009_tracker
from adpkit.systems.jagannathan import online_example1
from tests.contract.cases_online_tracker import DampedPendulumDT as ContractPendulum


@dataclass(frozen=True)
class DampedPendulumDT(ContractPendulum):
    """The contract cases' Euler-discretized damped pendulum, with a tracked output map."""

    def position(self, x):
        """A tracked output map y = h(x) (here all of x)."""
        return np.asarray(x, dtype=float)


PLANT = DampedPendulumDT()
XD = 0.5 * rotating_reference(200)


def pendulum_tracker(cost=None, **options) -> OnlineTracker:
    rng = np.random.default_rng(7)
    critic = SigmoidLayerBasis.random(2, 6, rng, bias_unit=True)
    actor = SigmoidLayerBasis.random(2, 5, rng)
    ff = GaussianRBFBasis.grid([-0.7, -0.7], [0.7, 0.7], 3)
    cost = QuadraticCost(np.eye(2), np.eye(2)) if cost is None else cost
    return OnlineTracker(PLANT, cost, critic, actor, ff, j=7, K0=-0.8, noise_variance=1e-4,
                         **options)


def test_rotating_reference_is_the_rotation():
    xd = rotating_reference(50)
    c, s = np.cos(0.25), np.sin(0.25)
    Rot = np.array([[c, s], [-s, c]])
    np.testing.assert_allclose(xd[1:], xd[:-1] @ Rot.T, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_tracker_bounded_and_better_than_initial_controller(seed):
    xd = rotating_reference(2000)
    learned = dierks2009_tracker(np.random.default_rng(seed)).run(
        [0.0, 0.0], xd, np.random.default_rng(100 + seed))
    alone = dierks2009_tracker(np.random.default_rng(seed), learn=False).run(
        [0.0, 0.0], xd, np.random.default_rng(100 + seed))
    assert learned.status is Status.SUCCESS and learned.n_iter == 2000
    # same probing noise (same seed) for both runs
    np.testing.assert_array_equal(alone.errors[0], learned.errors[0])
    assert learned.rms_error() < 0.5 * alone.rms_error()
    # every weight stays bounded, and the feedforward weights settle (last quarter drift small
    # relative to their size)
    for hist in (learned.theta_hist, learned.W_ec_hist, learned.W_ea_hist):
        assert np.all(np.isfinite(hist)) and np.max(np.abs(hist)) < 100.0
    th = learned.theta_hist
    assert np.max(np.abs(th[-1] - th[-500])) < 0.5 * np.max(np.abs(th[-1]))


def test_initial_controller_alone_keeps_weights_at_zero():
    res = dierks2009_tracker(np.random.default_rng(0), learn=False).run(
        [0.0, 0.0], rotating_reference(100), np.random.default_rng(0))
    assert np.all(res.theta_hist == 0) and np.all(res.W_ea_hist == 0)
    # u = K0 e only (no feedforward): u_k = 0.1 e_k
    np.testing.assert_allclose(res.inputs, 0.1 * res.errors[:-1], atol=1e-15)


def test_own_plant_tracks_and_policy_replays_the_inputs():
    tr = pendulum_tracker()
    res = tr.run([0.3, -0.2], XD, 3)
    base = pendulum_tracker(learn=False).run([0.3, -0.2], XD, 3)
    assert isinstance(res, OnlineTrackerResult) and res.converged and "200 steps" in res.message
    assert res.rms_error() < 0.5 * base.rms_error()
    # the learned weights act: the final feedforward is not zero
    assert np.max(np.abs(res.theta)) > 1e-2
    # the policy is the controller with the run's reference; with frozen weights it is
    # exactly the controller that was applied at every step
    for k in (0, 57, 199):
        np.testing.assert_allclose(base.policy(base.states[k], k), base.inputs[k], atol=1e-15)
    # u_k of the learned run used theta_k, W_ea_k: the policy uses the final ones
    u_last = tr.control(res.states[-2], XD[-2], res.theta_hist[-2], res.W_ea_hist[-2])
    np.testing.assert_allclose(u_last, res.inputs[-1], rtol=1e-12, atol=1e-15)
    traj = adpkit.simulate(PLANT, res.policy, [0.3, -0.2], 200)
    assert np.sqrt(np.mean(np.sum((traj.states[150:] - XD[150:]) ** 2, axis=-1))) < 0.05


def test_policy_needs_the_time_index():
    res = pendulum_tracker().run([0.3, -0.2], XD[:20], 3)
    with pytest.raises(InvalidParameterError, match="time index"):
        res.policy([0.0, 0.0])
    with pytest.raises(InvalidParameterError, match=r"\[0, 19\]"):
        res.policy([0.0, 0.0], 20)
    with pytest.raises(InvalidParameterError, match="integer"):
        res.policy([0.0, 0.0], 2.5)


def test_rng_seed_equals_generator_and_none_is_refused():
    tr = pendulum_tracker()
    a = tr.run([0.3, -0.2], XD[:30], 11)
    b = tr.run([0.3, -0.2], XD[:30], np.random.default_rng(11))
    np.testing.assert_array_equal(a.states, b.states)
    with pytest.raises(InvalidParameterError, match="rng"):
        tr.run([0.3, -0.2], XD[:30], None)


def test_batch_equals_separate_runs():
    tr = pendulum_tracker()
    x0 = np.array([[0.3, -0.2], [0.0, 0.1], [-0.4, 0.4]])
    seeds = [5, 6, 7]
    batch = tr.run(x0, XD, [np.random.default_rng(s) for s in seeds])
    assert batch.states.shape == (201, 3, 2) and batch.W_ec_hist.shape == (201, 3, 7)
    assert batch.rms_error().shape == (3,)
    for b in range(3):
        one = tr.run(x0[b], XD, np.random.default_rng(seeds[b]))
        for name in ("states", "errors", "inputs", "theta_hist", "W_ec_hist", "W_ea_hist"):
            np.testing.assert_allclose(getattr(batch, name)[:, b], getattr(one, name),
                                       rtol=1e-12, atol=1e-14, err_msg=name)
        np.testing.assert_allclose(batch.policy(x0, 10)[b], one.policy(x0[b], 10), rtol=1e-12)
    # one generator for the batch: the learners' noises are drawn one after another
    gen = np.random.default_rng(9)
    shared = tr.run(x0, XD[:40], np.random.default_rng(9))
    for b in range(3):
        one = tr.run(x0[b], XD[:40], gen)
        np.testing.assert_allclose(shared.states[:, b], one.states, rtol=1e-12, atol=1e-14)


def test_update_is_pure_and_matches_run():
    tr = pendulum_tracker()
    st0 = tr.init([0.3, -0.2])
    snapshot = {f: np.copy(getattr(st0, f)) for f in ("x", "theta", "W_ec", "X")}
    data = TrackerData(XD[0], XD[1], np.array([0.01, -0.02]))
    a, b = tr.update(st0, data), tr.update(st0, data)
    np.testing.assert_array_equal(a.x, b.x)
    for f, v in snapshot.items():
        np.testing.assert_array_equal(getattr(st0, f), v)
    assert a.k == 1 and st0.k == 0
    np.testing.assert_allclose(a.x, PLANT.step(st0.x, a.u) + data.noise, rtol=1e-15)
    # the run is the same loop of update
    res = tr.run([0.3, -0.2], XD[:25], 4)
    w = np.random.default_rng(4).normal(0.0, 1e-2, size=(24, 2))
    st = st0
    for k in range(24):
        st = tr.update(st, TrackerData(XD[k], XD[k + 1], w[k]))
    np.testing.assert_array_equal(st.x, res.states[-1])
    np.testing.assert_array_equal(st.W_ec, res.W_ec)


def test_divergence_raise_and_freeze():
    x0 = np.array([[0.3, -0.2], [0.0, 0.1]])
    theta0 = np.zeros((2, 9, 2))
    # a huge feedforward learning rate blows the weights up
    wild = pendulum_tracker(alpha_d=1e4)
    with pytest.raises(DivergenceError, match="diverged at step"):
        wild.run(x0[0], XD, 1)
    res = wild.run(x0[0], XD, 1, throw=False)
    assert res.status is Status.DIVERGED and "diverged at step" in res.message
    assert res.states.shape[0] == res.n_iter + 1 < 201
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.theta))
    # freeze: learner 1 starts with feedforward weights that throw it past the state bound
    theta0[1] = 1e3
    frz = pendulum_tracker(on_divergence="freeze", state_bound=50.0)
    rngs = [np.random.default_rng(3), np.random.default_rng(4)]
    out = frz.run(x0, XD, rngs, theta0=theta0, throw=False)
    assert out.status is Status.DIVERGED and "1 of 2 learners" in out.message
    np.testing.assert_array_equal(out.diverged, [False, True])
    assert out.diverged_step[0] == -1 and out.diverged_step[1] == 1
    assert np.all(np.isnan(out.inputs[:, 1])) and np.all(out.states[:, 1] == x0[1])
    healthy = frz.run(x0[0], XD, np.random.default_rng(3), theta0=theta0[0])
    np.testing.assert_allclose(out.states[:, 0], healthy.states, rtol=1e-12, atol=1e-14)
    with pytest.raises(DivergenceError, match="1 of 2 learners"):
        frz.run(x0, XD, rngs, theta0=theta0)


def test_saturated_cost_is_accepted_and_its_greedy_control_is_the_actor_target():
    cost = TanhSaturatedCost(np.eye(2), np.eye(2), [1.0, 1.0])
    tr = pendulum_tracker(cost=cost)
    res = tr.run([0.3, -0.2], XD, 3)
    assert res.converged and np.all(np.isfinite(res.W_ea_hist))
    # one actor step by hand: (30)-(31) with the saturated greedy control as the target
    st = tr.init([0.3, -0.2])
    for k in range(7):  # j = 7: the 7th step is the first critic and actor update
        before = st
        st = tr.update(st, TrackerData(XD[k], XD[k + 1]))
    e = before.x - XD[6]
    e_next = st.x - XD[7]
    sig = tr.sigma(e)
    u_e = -0.8 * e + sig @ before.W_ea
    target = cost.greedy_control(PLANT.g(before.x), tr.phi.jacobian(e_next).T @ st.W_ec)
    assert np.max(np.abs(target)) < 1.0  # inside the saturation box
    expected = before.W_ea - 0.1 * np.outer(sig, u_e - target) / (sig @ sig + 1.0)
    np.testing.assert_allclose(st.W_ea, expected, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(st.W_ea)) > 0


def test_options_keywords_or_object():
    tr = pendulum_tracker(rcond=0.2)
    assert tr.options.rcond == 0.2 and tr.options.j == 7
    opts = OnlineTrackerOptions(j=7, rcond=0.2)
    with pytest.raises(UnknownOptionError, match="rcondd"):
        OnlineTrackerOptions.replace(opts, rcondd=1.0)
    with pytest.raises(InvalidParameterError, match="mapping"):
        dierks2009_tracker(np.random.default_rng(0), {"rcond": 0.2})
    with pytest.raises(InvalidParameterError, match="alpha_ec"):
        OnlineTrackerOptions(alpha_ec=1.0)
    assert tr.with_options(rcond=0.3).options.rcond == 0.3


def test_bad_input():
    basis = PolynomialBasis(2, (1,))
    rbf = GaussianRBFBasis.grid([-1, -1], [1, 1], 3)
    with pytest.raises(ShapeError, match="square invertible"):
        OnlineTracker(online_example1(), QuadraticCost(np.eye(2), 1.0), basis, basis, rbf)
    with pytest.raises(InvalidParameterError, match="j >= L"):
        dierks2009_tracker(np.random.default_rng(0), OnlineTrackerOptions(j=5))
    with pytest.raises(ShapeError, match="desired"):
        dierks2009_tracker(np.random.default_rng(0)).run([0.0, 0.0], np.zeros((10, 3)),
                                                         np.random.default_rng(0))
    tr = pendulum_tracker()
    with pytest.raises(ShapeError, match="desired"):
        tr.run(np.zeros((3, 2)), np.zeros((10, 2, 2)), 0)
    with pytest.raises(ShapeError, match="x0"):
        tr.run(np.zeros((2, 3, 2)), XD, 0)
    with pytest.raises(ShapeError, match="theta0"):
        tr.run([0.0, 0.0], XD, 0, theta0=np.zeros(3))
    with pytest.raises(ShapeError, match="rng must be one"):
        tr.run(np.zeros((3, 2)), XD, [1, 2])
    with pytest.raises(ShapeError, match="cost"):
        OnlineTracker(PLANT, QuadraticCost(np.eye(3), np.eye(2)), tr.phi, tr.sigma, tr.psi)


def test_output_and_g_methods_are_kept_savable(tmp_path):
    base = pendulum_tracker()
    tr = OnlineTracker(PLANT, base.cost, base.phi, base.sigma, base.psi, g=PLANT.g,
                       output=PLANT.position, j=7, K0=-0.8, noise_variance=1e-4)
    res = tr.run([0.3, -0.2], XD[:30], 3)
    np.testing.assert_array_equal(res.states, base.run([0.3, -0.2], XD[:30], 3).states)
    res.save(tmp_path / "tracker.npz")
    again = adpkit.load(tmp_path / "tracker.npz", allow=(type(PLANT).__module__.split(".")[0],))
    x = np.array([[0.1, 0.2], [-0.3, 0.0]])
    np.testing.assert_array_equal(again.policy(x, 12), res.policy(x, 12))
    np.testing.assert_array_equal(again.value(x, 12), res.value(x, 12))
