"""Offline HDP on the identified model (S0-05a/b): assertions specific to these experiments
(the generic quick-run checks are in test_all_experiments.py)."""

from dataclasses import fields

import pytest

from adpkit.errors import InsufficientExcitationError, InvalidParameterError
from adpkit.learners.identifier import IdentifierOptions
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment
from adpkit.solvers.hdp import HDPOptions


def test_linear_quick_meets_b3_with_margin(quick_run):
    """Tier B3 is +-0.02; with the paper's LMS rule the quick run lands within 0.002 (measured
    3.5e-4, seed 0), so the check does not pass by a thin margin."""
    m = quick_run("dierks2009_offline_hdp_linear").result.metrics
    assert m["K_error"] < 0.002, m["K_error"]
    assert m["cost_ratio"] < 1.001


@pytest.mark.parametrize("seed", [1, 2])
def test_linear_quick_b3_other_seeds(seed, tmp_path):
    exp = get_experiment("dierks2009_offline_hdp_linear")
    rec = run_experiment(exp, exp.make_config(quick=True), seed=seed, out=tmp_path,
                         figures=False)
    assert rec.passed, rec.checks
    assert rec.result.metrics["K_error"] < 0.005


def test_linear_lstsq_option_is_labelled(tmp_path):
    """The batch least squares needs full-rank features (the rule of adpkit._linalg): 30 units
    at scale 0.1 give them (measured K_error 2.7e-6, seed 0); the default 100 units at scale
    0.03 are numerically collinear and are refused instead of truncated."""
    exp = get_experiment("dierks2009_offline_hdp_linear")
    cfg = exp.make_config(quick=True, overrides={"identifier_method": "lstsq", "n_hidden": "30",
                                                 "input_scale": "0.1"})
    rec = run_experiment(exp, cfg, seed=0, out=tmp_path, figures=False)
    assert rec.result.metrics["K_error"] < 1e-3
    assert any("NOT the paper's rule" in n for n in rec.result.notes)
    cfg = exp.make_config(quick=True, overrides={"identifier_method": "lstsq"})
    with pytest.raises(InsufficientExcitationError, match=r"rank \d+ but there are 101 unknowns"):
        run_experiment(exp, cfg, seed=0, out=tmp_path / "collinear", figures=False)


def test_configs_nest_the_options():
    """The Configs hold the solver's and the identifier's Options (no copied fields), and
    --set reaches them by dotted keys."""
    for name in ("dierks2009_offline_hdp_linear", "dierks2009_offline_hdp_nonlinear"):
        exp = get_experiment(name)
        cfg = exp.make_config(quick=True, overrides={"hdp.max_iter": "7",
                                                     "identifier.alpha_s": "0.05"})
        assert cfg.hdp == HDPOptions(u_bounds=(-1.5, 1.5), max_iter=7)
        assert cfg.identifier == IdentifierOptions(alpha_s=0.05)
        assert not {"alpha_s", "max_iter", "u_bound"} & {f.name for f in fields(cfg)}
    exp = get_experiment("hdp_insufficient_iterations")
    assert exp.make_config().hdp == HDPOptions(u_bounds=(-1e4, 1e4))
    with pytest.raises(InvalidParameterError, match="HDPOptions.max_iter"):
        exp.make_config(overrides={"hdp.max_iter": "0"})
