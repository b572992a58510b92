"""lewis1996_nn_robot_arm (S1-01): the e-modification weight bounds behind the theory checks,
the fair baselines (PD alone, learning off), and pass rates over seeds."""

import numpy as np
import pytest

from adpkit.applications.nn_robot_controller import (
    NNRobotController,
    NNRobotControllerOptions,
)
from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import evaluate_checks
from tests.reproductions.seeds import over_seeds

NAME = "lewis1996_nn_robot_arm"


def test_tuning_laws_obey_the_emod_inequalities():
    """d/dt |W|^2/2 <= F |r| |W| (sqrt(L) + |V||x|/4 - kappa |W|) and
    d/dt |V|^2/2 <= G |r| |V| (|x||W|/4 - kappa |V|) for the implemented laws, at random
    states and weights (the bounds the checks evaluate along the run)."""
    rng = np.random.default_rng(0)
    o = NNRobotControllerOptions()
    c = NNRobotController(TwoLinkArm(), o)
    L, n, ni = c.L, c.n, c.n_in
    for _ in range(200):
        W = rng.normal(0, rng.uniform(0.1, 30), (L, n))
        V = rng.normal(0, rng.uniform(0.1, 5), (ni, L))
        r, z = rng.normal(0, 2, n), np.r_[1.0, rng.normal(0, 2, ni - 1)]
        s = 1 / (1 + np.exp(-(z @ V)))
        Wdot, Vdot = c.weight_rates(W, V, r, z, s, s * (1 - s))
        nW, nV, nr, nz = (np.linalg.norm(a) for a in (W, V, r, z))
        assert np.sum(W * Wdot) <= o.F * nr * nW * (np.sqrt(L) + nV * nz / 4 - o.kappa * nW) \
            + 1e-9
        assert np.sum(V * Vdot) <= o.G * nr * nV * (nz * nW / 4 - o.kappa * nV) + 1e-9


def test_weights_stay_under_their_bounds_and_the_nn_beats_both_baselines(quick_run):
    rec = quick_run(NAME)
    m, a = rec.result.metrics, rec.result.arrays
    assert np.all(a["norm_W"] <= a["W_bound"]) and np.all(a["norm_V"] <= a["V_bound"] + 1e-9)
    assert np.all(np.diff(a["W_bound"]) >= 0)  # a running sup
    # learning off (F = G = 0) is the PD loop plus the small robust term: within 2 % of PD
    assert m["rms_error_frozen_last_half"] == pytest.approx(m["rms_error_pd_last_half"],
                                                            rel=0.02)
    assert m["rms_ratio_vs_best_baseline"] < 0.5
    assert all(c.status == "pass" for c in rec.checks), rec.checks


def test_checks_state_their_basis():
    exp = get_experiment(NAME)
    checks = {c.metric: c for c in exp.checks(exp.make_config(quick=True))}
    assert checks["rms_ratio_vs_best_baseline"].pass_rate == 0.9
    assert checks["norm_W_over_emod_bound"].basis == "theory"
    assert checks["norm_V_over_emod_bound"].basis == "theory"
    # the loose constants of before (||W|| <= 1e3, growth <= 1.5) are no checks any more
    assert not {"max_norm_W", "max_norm_V", "norm_W_growth_last_half"} & set(checks)


@pytest.mark.slow
def test_a_tuning_law_without_its_damping_breaks_the_theory_check(monkeypatch):
    """Remove the kappa term from the W^ law (the bound still assumes kappa = 0.1) and speed
    up its learning (F = 1000): ||W|| leaves its e-modification bound (by ~2.7x on seed 1) and
    the theory check fails."""
    real = NNRobotController.weight_rates

    def undamped(self, W, V, r, z, s, ds):
        Wdot, Vdot = real(self, W, V, r, z, s, ds)
        return Wdot + self.options.F * self.options.kappa * np.linalg.norm(r) * W, Vdot

    monkeypatch.setattr(NNRobotController, "weight_rates", undamped)
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True, overrides={"controller.F": "1000"})
    metrics = exp.run(cfg, np.random.default_rng(1)).metrics
    out = {c.metric: c for c in evaluate_checks(exp.checks(cfg), metrics)}
    assert out["norm_W_over_emod_bound"].status == "fail", metrics["norm_W_over_emod_bound"]


@pytest.mark.slow
@pytest.mark.parametrize("quick", [True, False])
def test_pass_rates_over_seeds(quick):
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=quick)
    n = exp.n_seeds(quick)
    rec = over_seeds(exp, cfg, range(1, n))
    assert all(len(c.seeds) == n for c in rec.checks if c.pass_rate is not None)
    assert rec.passed, [(c.metric, c.value) for c in rec.checks if c.status != "pass"]
