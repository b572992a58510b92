"""Every registered experiment: quick mode passes its acceptance checks and writes a complete
run folder (default run); full mode passes its checks (marked slow)."""

import json
import math

import pytest

from adpkit.reproductions import get_experiment, registry
from adpkit.reproductions._runner import is_complete_run
from adpkit.sweep import run_with_seeds

NAMES = sorted(registry())


def test_every_issue_experiment_is_registered():
    expected = {
        "jagannathan_lqr_pi_vi",
        "dierks2009_offline_hdp_linear", "dierks2009_offline_hdp_nonlinear",
        "hdp_insufficient_iterations",
        "dierks2012_online_regulation_linear", "dierks2012_online_regulation_nonlinear",
        "dierks2009_online_tracking",
        "dierks2010_ct_single_approximator",
        "cheng2007_linear", "cheng2007_chained", "cheng2007_constrained_linear3",
        "cheng2007_constrained_chained", "cheng2007_rtac_hinf", "abukhalaf2006_hinf_pi",
    }
    assert expected <= set(NAMES), expected - set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_quick_mode_passes_checks_and_writes_folder(name, quick_run):
    rec = quick_run(name)
    assert rec.checks, f"{name} defines no acceptance checks"
    assert rec.passed, [c for c in rec.checks if c.status == "fail"]
    folder = rec.folder
    assert is_complete_run(folder)
    for f in ("config.json", "metrics.json", "arrays.npz"):
        assert (folder / f).is_file(), f
    assert list(folder.glob("*.png")), f"{name} wrote no figure"
    payload = json.loads((folder / "metrics.json").read_text())
    assert payload["experiment"] == name and payload["passed"] is True
    for key, value in rec.result.metrics.items():
        assert isinstance(value, (int, float, bool)), (key, type(value))
    for c in rec.checks:
        assert c.status == "skipped" or math.isfinite(c.value), c
    assert get_experiment(name).description


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_full_mode_passes_checks(name, tmp_path):
    """Full mode, with the pass-rate checks judged over the full seed count (>= 20)."""
    rec = run_with_seeds(name, quick=False, out=tmp_path, figures=False,
                         engine="processes", workers=2)
    assert rec.passed, [c for c in rec.checks if c.status == "fail"]
    for c in rec.checks:
        if c.pass_rate is not None:
            assert len(c.seeds) >= 20, c


#: experiments built on values the spec marks UNKNOWN or on substitutes must say so in their notes
DISCLOSES = {
    "cheng2007_linear": "UNKNOWN",
    "cheng2007_chained": "UNKNOWN",
    "cheng2007_constrained_linear3": "UNKNOWN",
    "cheng2007_constrained_chained": "UNKNOWN",
    "cheng2007_rtac_hinf": "UNKNOWN",
    "hdp_insufficient_iterations": "SUBSTITUTE",
    "vance2008_lean_engine": "UNVERIFIED",
    "shih2008_egr": "RECONSTRUCTION",
    "lewis1996_nn_robot_arm": "UNVERIFIED",
    "brenner2011_robot_formation": "UNVERIFIED",
    "dierks2012_online_regulation_nonlinear": "UNKNOWN",
}


@pytest.mark.parametrize("name, word", sorted(DISCLOSES.items()))
def test_substitutes_are_disclosed(name, word, quick_run):
    assert any(word in n for n in quick_run(name).result.notes)
