"""dierks2012_online_regulation_linear: B1/B2 (generic checks: test_all_experiments.py)."""

import dataclasses

import pytest

from adpkit.errors import InvalidParameterError
from adpkit.learners.online_regulator import OnlineRegulatorOptions
from adpkit.reproductions.base import get_experiment


def test_quick_metrics(quick_run):
    rec = quick_run("dierks2012_online_regulation_linear")
    assert len(list(rec.folder.glob("*.png"))) == 3
    m = rec.result.metrics
    assert abs(m["Wc_1"] - 1.5063) < 0.01 and abs(m["WA_2"] - 1.2561) < 0.015


def test_config_nests_the_regulator_options():
    exp = get_experiment("dierks2012_online_regulation_linear")
    cfg = exp.make_config(overrides={"regulator.alpha_a": "0.2"})
    assert isinstance(cfg.regulator, OnlineRegulatorOptions)
    # the learner's own defaults, with the paper's window j = L = 15 and no conditioning
    # warning (cond(X_k) ~ 1e15 on example 1 by design) set explicitly
    assert cfg.regulator == OnlineRegulatorOptions(alpha_a=0.2, j=15, cond_warn=float("inf"))
    # no copied option fields beside the nested ones
    names = {f.name for f in dataclasses.fields(cfg)}
    assert not names & set(OnlineRegulatorOptions.field_names())
    with pytest.raises(InvalidParameterError, match="alpha_a"):
        exp.make_config(overrides={"regulator.alpha_a": "-1"})
