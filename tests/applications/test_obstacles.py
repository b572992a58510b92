"""Obstacles, ray sensing and the avoidance behaviour of the wedge (applications/formation.py,
issue 14): closed-form ray ranges, clearance kept on a small scene, and the broken setting
(avoidance off) colliding on the same scene; the CBF safety filter: its decay condition on
random inputs, its QP against scipy, and safe vs colliding on a scene of its own."""

import numpy as np
import pytest
from scipy.optimize import nnls

from adpkit.applications.formation import (
    AvoidanceOptions,
    CBFOptions,
    CircularObstacles,
    NNStepper,
    SafetyFilter,
    TrackerStepper,
    avoidance_step,
    cbf_filter,
    cbf_margin,
    formation_tracker,
    qp_half_planes,
    ray_ranges,
    run_wedge_through_obstacles,
)
from adpkit.applications.unicycle import LookAheadUnicycle
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.learners.online_tracker import OnlineTrackerOptions


def test_ray_hits_a_circle_at_the_closed_form_distance():
    """A ray from the origin at angle a meets the circle |p - (D, 0)| = r at
    t = D cos a - sqrt(r^2 - D^2 sin^2 a); misses it when D |sin a| > r."""
    D, r = 1.0, 0.3
    obs = CircularObstacles(np.array([[D, 0.0]]), np.array([r]))
    angles = np.array([0.0, 0.2, -0.25, 0.5, np.pi])
    got = ray_ranges(np.array([0.0, 0.0, 0.0]), obs, angles, max_range=5.0)
    hit = np.abs(D * np.sin(angles)) <= r
    want = np.where(hit & (np.cos(angles) > 0),
                    D * np.cos(angles) - np.sqrt(np.maximum(r**2 - (D * np.sin(angles))**2, 0)),
                    5.0)
    np.testing.assert_allclose(got, want, atol=1e-14)
    assert got[0] == pytest.approx(D - r)


def test_ray_heading_range_cap_inside_and_nearest_of_two():
    """The heading rotates the rays; the range caps; inside a disc the reading is 0; of two
    discs on a ray the nearer one counts."""
    obs = CircularObstacles(np.array([[0.0, 2.0], [0.0, 1.0]]), np.array([0.5, 0.2]))
    up = np.array([0.0, 0.0, np.pi / 2])
    assert ray_ranges(up, obs, [0.0], 5.0)[0] == pytest.approx(0.8)
    assert ray_ranges(up, obs, [0.0], 0.5)[0] == 0.5
    assert ray_ranges(np.array([0.0, 1.05, 0.0]), obs, [0.0, 1.0], 5.0).tolist() == [0.0, 0.0]


def test_obstacles_validate_their_input():
    with pytest.raises(ShapeError):
        CircularObstacles(np.zeros((2, 2)), np.ones(3))
    with pytest.raises(InvalidParameterError):
        CircularObstacles(np.zeros((1, 2)), np.array([0.0]))
    with pytest.raises(InvalidParameterError):
        AvoidanceOptions(safety=0.4, influence=0.3)


def _scene(enabled: bool) -> tuple[np.ndarray, np.ndarray]:
    """A robot whose look-ahead point follows its target exactly (u = (p_d+ - p)/T) drives
    along +x at 0.2 m/s towards discs on and beside its path; returns the body clearance
    (T+1, N) and the centre poses (T+1, 3). The scene and the ideal tracking are written
    here, not taken from the experiment."""
    robot = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")
    obs = CircularObstacles(np.array([[[1.5, 0.02], [3.0, -0.05], [3.2, 0.6]]]),
                            np.array([[0.1, 0.08, 0.1]]))
    opts = AvoidanceOptions(influence=0.7, safety=0.12, speed=0.15, tangential=1.2,
                            decay=0.5, return_speed=0.3, enabled=enabled)
    n = 300
    p_nom = np.c_[0.15 + 0.02 * np.arange(n + 1), np.zeros(n + 1)]
    x = robot.from_pose(np.array([[0.0, 0.0, 0.0]]))
    delta, side = np.zeros((1, 2)), np.zeros(1)
    poses = [robot.to_pose(x)]
    for k in range(n):
        delta, side, _, _ = avoidance_step(delta, side, robot.to_pose(x), p_nom[k],
                                           p_nom[k + 1], obs, robot.T, opts)
        x = robot.step(x, (p_nom[k + 1] + delta - x[:, :2]) / robot.T)
        poses.append(robot.to_pose(x))
    P = np.concatenate(poses)
    return obs.clearance(P[:, None, :2], opts.body_radius)[:, 0], P


def test_avoidance_keeps_clearance_and_returns_to_the_path():
    c, P = _scene(enabled=True)
    assert c.min() > 0.0
    # the discs on the path were approached within the sphere of influence: it acted
    assert np.all(c.min(axis=0)[:2] < 0.7)
    # and the robot is back on its nominal line y = 0 afterwards (decay lambda = 0.5 1/s)
    assert abs(P[-1, 1]) < 0.05


def test_avoidance_off_collides_on_the_same_scene():
    """The broken setting: without avoidance the nominal path runs through the discs."""
    c, _ = _scene(enabled=False)
    assert c.min() < 0.0
    assert np.sum(c.min(axis=0) < 0) >= 2


# ----------------------------------------------------------------------------- the CBF filter

def _random_discs(rng, B, N):
    """B scenes of N discs and a point outside every margin (h_i >= 0)."""
    c = rng.uniform(-1.0, 1.0, size=(B, N, 2))
    r = rng.uniform(0.05, 0.2, size=(B, N))
    return CircularObstacles(c, r)


def test_cbf_filter_keeps_the_barrier_decay_on_random_inputs():
    """h_i(p + T nu) >= (1 - gamma) h_i(p) for every detected disc (h computed here from the
    discs' geometry), on random scenes and random nominal inputs; nu = nu_nom where nu_nom
    already satisfies every half-plane."""
    rng = np.random.default_rng(0)
    T, opts = 0.1, CBFOptions(gamma=0.3, margin=0.1, sensing_range=0.8)
    obs = _random_discs(rng, 4000, 3)
    p = rng.uniform(-1.5, 1.5, size=(4000, 2))
    dist = np.linalg.norm(p[:, None] - obs.centers, axis=-1)
    h = dist - obs.radii - opts.margin
    keep = np.all(h >= 0, axis=-1)  # the invariant set
    p, obs, h = p[keep], CircularObstacles(obs.centers[keep], obs.radii[keep]), h[keep]
    nu_nom = rng.normal(0.0, 2.0, size=p.shape)
    s = cbf_filter(p, nu_nom, obs, T, opts)
    assert np.all(s.feasible)
    h_next = (np.linalg.norm(p[:, None] + T * s.nu[:, None] - obs.centers, axis=-1)
              - obs.radii - opts.margin)
    det = dist[keep] - obs.radii <= opts.sensing_range
    np.testing.assert_array_equal(s.detected, det)
    assert np.all(h_next[det] >= (1 - opts.gamma) * h[det] - 1e-12)
    # the filter acted on some inputs and left the others untouched
    n = (p[:, None] - obs.centers) / dist[keep][..., None]
    ok = np.all(~det | (np.einsum("bnk,bk->bn", n, nu_nom) >= -opts.gamma * h / T), -1)
    assert 0 < np.sum(~ok) < len(ok)
    np.testing.assert_array_equal(s.nu[ok], nu_nom[ok])
    assert np.all(s.changed == ~ok)
    off = cbf_filter(p, nu_nom, obs, T, CBFOptions(enabled=False))
    np.testing.assert_array_equal(off.nu, nu_nom)


@pytest.mark.parametrize("seed", range(3))
def test_qp_enumeration_is_the_kkt_optimum(seed):
    """The enumerated optimum on random 2-D QPs with N <= 4 half-planes (b <= 0, so nu = 0 is
    feasible as in the CBF filter) carries a KKT certificate (sufficient: the QP is strictly
    convex): feasible, and 2 (nu - u0) = A_act^T lam with lam >= 0 on the active set, lam from
    scipy's NNLS; and against a brute-force grid. (scipy's SLSQP, the first oracle here, stops
    with "Positive directional derivative" on some of these at ftol 1e-14 with scipy 1.17.1.)"""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        N = int(rng.integers(1, 5))
        A = rng.normal(size=(N, 2))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        b = -rng.uniform(0.0, 1.0, size=N)
        u0 = rng.normal(0.0, 2.0, size=2)
        nu, feasible = qp_half_planes(u0, A, b)
        assert feasible
        slack = A @ nu - b
        assert np.all(slack >= -1e-9)
        act = slack <= 1e-9
        grad = 2 * (nu - u0)  # stationarity: grad = A_act^T lam, lam >= 0
        if act.any():
            lam, resid = nnls(A[act].T, grad)
            assert resid <= 1e-9 * max(1.0, np.linalg.norm(grad))
        else:
            np.testing.assert_allclose(nu, u0, atol=1e-12)
    # a grid: no feasible grid point is closer to nu_nom than the enumerated optimum
    A = np.array([[1.0, 0.0], [0.6, 0.8], [-0.8, 0.6]])
    b = np.array([-0.2, -0.1, -0.3])
    u0 = np.array([-1.0, -0.7])
    nu, _ = qp_half_planes(u0, A, b)
    g = np.stack(np.meshgrid(*[np.linspace(-1.5, 1.5, 601)] * 2), -1).reshape(-1, 2)
    g = g[np.all(g @ A.T - b >= 0, -1)]
    best = np.min(np.sum((g - u0)**2, -1))
    assert np.sum((nu - u0)**2) <= best + 1e-12
    assert np.sum((nu - u0)**2) >= best - 2 * 3 / 600 * 2.0  # within the grid's resolution


def test_qp_batched_and_infeasible():
    """A batch gives the same answers as one-by-one; contradictory half-planes are flagged."""
    rng = np.random.default_rng(5)
    A = rng.normal(size=(50, 3, 2))
    b = -rng.uniform(0, 1, size=(50, 3))
    u0 = rng.normal(size=(50, 2))
    nu, f = qp_half_planes(u0, A, b)
    for i in range(50):
        np.testing.assert_allclose(nu[i], qp_half_planes(u0[i], A[i], b[i])[0], atol=1e-14)
    assert np.all(f)
    _, f = qp_half_planes(np.zeros(2), np.array([[1.0, 0.0], [-1.0, 0.0]]),
                          np.array([1.0, 1.0]))  # x >= 1 and -x >= 1
    assert not f


def _cbf_scene(enabled: bool, noise: str) -> tuple[np.ndarray, SafetyFilter]:
    """A robot whose look-ahead point heads straight at discs on its path (u = (p_nom+ - p)/T,
    no avoidance schema); the noise is zero, or worst case: |w| = w_bar toward the nearest
    disc at every step. Returns the body clearance (T+1, N) and the filter."""
    robot = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")
    obs = CircularObstacles(np.array([[[1.0, 0.03], [2.2, -0.04], [2.3, 0.4]]]),
                            np.array([[0.1, 0.08, 0.12]]))
    body, gamma, w_bar = 0.06, 0.2, 0.005
    opts = CBFOptions(gamma=gamma, margin=cbf_margin(robot.d, body, w_bar, gamma),
                      enabled=enabled)
    flt = SafetyFilter(obs, robot.T, opts)
    n = 250
    p_nom = np.c_[0.15 + 0.02 * np.arange(n + 1), np.zeros(n + 1)]
    x = robot.from_pose(np.array([[0.0, 0.0, 0.0]]))
    poses = [robot.to_pose(x)]
    for k in range(n):
        nu = flt(x[:, :2], (p_nom[k + 1] - x[:, :2]) / robot.T)
        x = robot.step(x, nu)
        if noise == "worst":
            rel = x[:, None, :2] - obs.centers
            dist = np.linalg.norm(rel, axis=-1)
            i = np.argmin(dist - obs.radii, axis=-1)[0]
            x[:, :2] -= w_bar * rel[:, i] / dist[:, i, None]
        poses.append(robot.to_pose(x))
    P = np.concatenate(poses)
    return obs.clearance(P[:, None, :2], body)[:, 0], flt


@pytest.mark.parametrize("noise", ["none", "worst"])
def test_cbf_filter_off_collides_on_it_never(noise):
    """Filter off: the straight path runs through the discs. On, with the margin
    d + rho + w_bar / gamma: the body never touches a disc, even with the noise pushing toward
    the nearest disc by w_bar at every step (the bound h >= -w_bar / gamma)."""
    off, _ = _cbf_scene(False, noise)
    assert off.min() < 0 and np.sum(off.min(axis=0) < 0) >= 2
    on, flt = _cbf_scene(True, noise)
    assert on.min() > 0.0
    assert flt.n_infeasible == 0 and flt.n_changed > 0
    # the point reached the barrier (the filter had to act) and, under the worst-case noise,
    # h_k >= -w_bar / gamma = -0.025 m
    assert flt.min_h < 0.01
    assert flt.min_h >= -0.005 / 0.2 - 1e-12
    if noise == "none":
        assert flt.min_h >= -1e-12  # noise-free: h >= 0 is forward invariant


def test_steppers_with_far_discs_match_the_unfiltered_ones():
    """Discs out of sensing range: the filter is inactive and both steppers give the same
    states as without it (the old no-obstacle runs are unchanged)."""
    robot = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")
    far = CircularObstacles(np.full((2, 1, 2), 50.0), np.full((2, 1), 0.1))
    x0 = robot.from_pose(np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]]))
    pd = np.c_[0.15 + 0.02 * np.arange(31), 0.05 * np.ones(31)]
    rng = np.random.default_rng(1)
    w = rng.normal(0, 1e-3, size=(30, 2, 3))
    basis = SigmoidLayerBasis.random(4, 5, rng, bias_unit=True)
    tracker = formation_tracker(robot, pd, 1.3, OnlineTrackerOptions(noise_variance=1e-6))
    runs = []
    for safety in (None, SafetyFilter(far, robot.T)):
        ts = TrackerStepper(tracker, x0, safety=safety)
        ns = NNStepper(robot, basis, x0, -0.7, 0.05, 0.01, safety=safety)
        xs = [(ts(np.tile(pd[k], (2, 1)), np.tile(pd[k + 1], (2, 1)), w[k]),
               ns(np.tile(pd[k], (2, 1)), np.tile(pd[k + 1], (2, 1)), w[k])) for k in range(30)]
        runs.append(np.array(xs))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_projected_target_slides_round_the_discs_and_returns():
    """run_wedge_through_obstacles with the projected-target slide and ideal robots (each
    look-ahead point steps exactly onto its target): no target ever lies inside a circle
    r_i + m_t, the targets are the nominal points again after the field, and without the
    slide (targets = nominal points) the same wedge collides."""
    robot = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")
    n, m_t = 300, 0.3
    t = robot.T * np.arange(n + 1)
    p_nom = np.c_[0.2 * t + robot.d, np.zeros(n + 1)]
    obs = CircularObstacles(np.array([[[1.5, 0.02], [2.0, 0.72], [2.6, -0.66]]]),
                            np.array([[0.08, 0.06, 0.1]]))
    q0 = np.array([[0.0, 0.0, 0.0], [-0.4, 0.69, 0.0], [-0.4, -0.69, 0.0]])
    x0 = robot.from_pose(q0)[None]

    def ideal():
        x = [x0[0].copy()]

        def step(desired, desired_next, noise):
            x[0] = robot.step(x[0], (desired_next[0] - x[0][:, :2]) / robot.T)
            return x[0][None]
        return step

    opts = AvoidanceOptions(enabled=False)
    kw = dict(separation=0.8, bearings=(2 * np.pi / 3, -2 * np.pi / 3), avoidance=opts)
    run = run_wedge_through_obstacles(robot, p_nom, x0, ideal(), obs, np.zeros((n, 1, 3, 3)),
                                      target_margin=m_t, target_speed=0.4, **kw)
    gap = (np.linalg.norm(run.desired[..., None, :] - obs.centers[:, None], axis=-1)
           - obs.radii[:, None] - m_t)
    assert gap.min() >= -1e-9
    assert run.beta.max() == 1.0 and np.all(run.beta[-50:] == 0)  # deflected, then not
    np.testing.assert_allclose(run.desired[-1], run.nominal[-1], atol=1e-12)
    assert run.clearance.min() > 0
    plain = run_wedge_through_obstacles(robot, p_nom, x0, ideal(), obs,
                                        np.zeros((n, 1, 3, 3)), **kw)
    assert plain.clearance.min() < 0
