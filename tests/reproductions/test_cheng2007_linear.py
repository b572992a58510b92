"""cheng2007_linear: tier C2 and the printed S1-03 weights (generic checks:
test_all_experiments.py)."""


def test_quick_metrics(quick_run):
    rec = quick_run("cheng2007_linear")
    assert any("UNKNOWN" in n for n in rec.result.notes)
    m = rec.result.metrics
    assert m["weight_error_max"] < 1e-8  # tier C2
    assert m["printed_error_t0"] < 6e-5
