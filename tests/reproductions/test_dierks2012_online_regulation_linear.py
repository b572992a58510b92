"""dierks2012_online_regulation_linear: B1/B2 (generic checks: test_all_experiments.py)."""


def test_quick_metrics(quick_run):
    rec = quick_run("dierks2012_online_regulation_linear")
    assert len(list(rec.folder.glob("*.png"))) == 3
    m = rec.result.metrics
    assert abs(m["Wc_1"] - 1.5063) < 0.01 and abs(m["WA_2"] - 1.2561) < 0.015
