"""report.html and the exit codes of ``run`` / ``reproduce`` (issue 10).

The page is opened in headless Chromium (Debian's ``chromium`` and ``chromedriver``, which
``.ci/run`` installs; without them the browser test is reported as skipped, never dropped): it
loads with no console errors, every image decodes, a screenshot is written, and the numbers on
the page equal those of each run's metrics.json.
"""

import json
import os
import shutil
import sys
from pathlib import Path

import pytest

from adpkit import cli
from adpkit.report import page_text

TESTS = os.path.dirname(os.path.abspath(__file__))
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


@pytest.fixture
def toy_env(monkeypatch):
    monkeypatch.setenv("ADPKIT_EXPERIMENTS", "toy_experiments")
    monkeypatch.setenv("PYTHONPATH", TESTS + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.syspath_prepend(TESTS)


def _payload(folder: Path) -> dict:
    return json.loads((folder / "metrics.json").read_text())


# ------------------------------------------------------------------ checks, rates, exit codes
def test_pass_rate_skipped_and_theory_rows(toy_env, tmp_path, capsys):
    rc = cli.main(["reproduce", "--quick", "--only", "report_toy", "--out", str(tmp_path)])
    assert rc == 0  # a skipped check does not fail the run, it is listed
    out = capsys.readouterr().out
    assert "1 checks skipped" in out and "report.html" in out
    payload = _payload(tmp_path / "report_toy")
    by = {c["metric"]: c for c in payload["checks"]}
    rate = by["abs_mean"]
    assert rate["seeds"] == [0, 1, 2, 3] and len(rate["seed_values"]) == 4
    assert rate["value"] == sum(rate["seed_passed"]) / 4 and rate["status"] == "pass"
    # each other seed is a complete sweep point; its metric is the one in the rate
    for s, v in zip(rate["seeds"][1:], rate["seed_values"][1:], strict=True):
        seed_run = _payload(tmp_path / "report_toy" / "sweep-quick" / f"seed={s}")
        assert seed_run["metrics"]["abs_mean"] == v
    assert by["x_final_error"]["status"] == "skipped"
    assert by["x_final_error"]["reason"] == "the toy oracle is not installed"
    summary = (tmp_path / "summary.md").read_text()
    assert "| report_toy | x_final_error | not run |" in summary and "SKIPPED" in summary
    assert "| report_toy | abs_mean | 100 % of 4 seeds | 60 % |" in summary
    page = (tmp_path / "report.html").read_text()
    assert 'data-metric="x_final_error" data-value="nan" data-status="skipped"' in page
    assert "the toy oracle is not installed" in page_text(page)
    assert {"pass_rates.png", "pass_rates.svg", "decay.png", "decay.svg"} <= set(
        payload["files"])


def test_a_failing_check_exits_nonzero_unless_allowed(toy_env, tmp_path, capsys):
    args = ["--quick", "--out", str(tmp_path), "--set", "bound=0.01", "--no-plots"]  # fails
    assert cli.main(["run", "report_toy", *args]) == 1
    assert "1 CHECK(S) FAIL" in capsys.readouterr().out
    assert cli.main(["run", "report_toy", *args, "--force", "--allow-failures"]) == 0
    rc = cli.main(["reproduce", "--only", "report_toy", *args, "--force"])
    assert rc == 1
    summary = (tmp_path / "summary.md").read_text()
    assert "| report_toy | abs_mean | 0 % of 4 seeds | 60 % |" in summary
    assert "| FAIL | pass_rate |" in summary
    page = (tmp_path / "report.html").read_text()
    assert 'data-metric="abs_mean" data-value="0.0" data-status="fail"' in page
    assert cli.main(["reproduce", "--only", "report_toy", *args, "--force",
                     "--allow-failures"]) == 0


def test_a_real_experiment_broken_by_set_fails_everywhere(tmp_path, capsys):
    """Two policy/value-iteration steps cannot reach the DARE solution: the A6 checks fail,
    the exit code says so, and the failing rows are in summary.md and report.html."""
    name = "jagannathan_lqr_pi_vi"
    args = ["--quick", "--out", str(tmp_path), "--set", "lqr.max_iter=2", "--no-plots"]
    assert cli.main(["run", name, *args]) == 1
    assert "CHECK(S) FAIL" in capsys.readouterr().out
    assert cli.main(["reproduce", "--only", name, *args, "--force"]) == 1
    failing = [c for c in _payload(tmp_path / name)["checks"] if c["status"] == "fail"]
    assert failing
    summary = (tmp_path / "summary.md").read_text()
    page = (tmp_path / "report.html").read_text()
    for c in failing:
        assert f"| {name} | {c['metric']} |" in summary
        row = [r for r in summary.splitlines() if r.startswith(f"| {name} | {c['metric']} |")]
        assert "| FAIL |" in row[0]
        assert (f'data-experiment="{name}" data-metric="{c["metric"]}" '
                f'data-value="{c["value"]}" data-status="fail"') in page


def test_known_failures_are_shown_and_strict():
    """A claim not reproduced is reported as a known failure and does not fail the run; if it
    starts to pass, the run fails (the expectation is out of date)."""
    from adpkit.reproductions._runner import evaluate_checks
    from adpkit.reproductions.base import Check

    known = Check("gap", 0.0, 0.1, "le", basis="baseline", source="baseline",
                  known_failure="the reconstruction loses to the baseline")
    (fails,) = evaluate_checks([known], {"gap": 0.5})
    assert fails.status == "known_failure" and fails.reason.startswith("the reconstruction")
    (passes,) = evaluate_checks([known], {"gap": 0.05})
    assert passes.status == "fail" and "expectation is out of date" in passes.reason
    rated = Check("gap", 0.0, 0.1, "le", pass_rate=0.9, source="rate", known_failure="loses")
    (r,) = evaluate_checks([rated], {"gap": 0.5}, other_seeds=[(1, {"gap": 0.05})])
    assert r.status == "known_failure" and r.value == 0.5


def test_reproduce_set_needs_one_experiment(toy_env, tmp_path, capsys):
    rc = cli.main(["reproduce", "--quick", "--only", "report_toy", "sweep_toy", "--set",
                   "n=3", "--out", str(tmp_path)])
    assert rc == 2
    assert "--set applies to one experiment" in capsys.readouterr().err


def test_resumed_seeds_are_not_rerun(toy_env, tmp_path):
    from adpkit.sweep import run_with_seeds

    first = run_with_seeds("report_toy", quick=True, out=tmp_path)
    store = tmp_path / "report_toy" / "sweep-quick"
    stamps = {p.name: (p / "metrics.json").stat().st_mtime_ns for p in store.iterdir()
              if p.is_dir()}
    (tmp_path / "report_toy" / "metrics.json").unlink()  # the main run was killed
    again = run_with_seeds("report_toy", quick=True, out=tmp_path)
    assert {p.name: (p / "metrics.json").stat().st_mtime_ns for p in store.iterdir()
            if p.is_dir()} == stamps
    assert first.checks[:2] == again.checks[:2]  # (the skipped row holds NaN)


# ------------------------------------------------------------------ the page in Chromium
def _browser():
    if not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)):
        pytest.skip("Debian's chromium and chromium-driver are not installed "
                    "(apt-get install chromium chromium-driver; .ci/run does)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--window-size=1280,2000",
                 "--disable-dev-shm-usage"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """A real reproduce run: two cheap experiments plus the toy (pass-rate and skipped rows)."""
    out = tmp_path_factory.mktemp("report_run")
    mp = pytest.MonkeyPatch()
    mp.setenv("ADPKIT_EXPERIMENTS", "toy_experiments")
    mp.syspath_prepend(TESTS)
    try:
        rc = cli.main(["reproduce", "--quick", "--out", str(out), "--only", "report_toy",
                       "jagannathan_lqr_pi_vi", "cheng2007_linear"])
    finally:
        mp.undo()
    assert rc == 0
    return out


def test_report_in_headless_chromium(reproduced):
    page = reproduced / "report.html"
    driver = _browser()
    try:
        driver.get(page.as_uri())
        assert driver.title == "adpkit reproduction report"
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth])")
        assert len(images) >= 3
        assert all(ok and width > 0 for _, ok, width in images), images
        rows = driver.execute_script(
            "return Array.from(document.querySelectorAll('tr.check')).map(r => "
            "[r.dataset.experiment, r.dataset.metric, r.dataset.value, r.dataset.status,"
            " r.cells[1].innerText])")
        shot = reproduced / "report.png"
        assert driver.save_screenshot(str(shot))
    finally:
        driver.quit()
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
    # the page's numbers are those of each run's metrics.json, row for row
    expected = []
    for name in ("report_toy", "jagannathan_lqr_pi_vi", "cheng2007_linear"):
        for c in _payload(reproduced / name)["checks"]:
            expected.append((name, c["metric"], c["value"], c["status"]))
    seen = [(e, m, v, s) for e, m, v, s, _ in rows]
    assert sorted((e, m, s) for e, m, _, s in seen) == sorted(
        (e, m, {"pass": "pass", "fail": "fail", "skipped": "skipped"}[s])
        for e, m, _, s in expected)
    values = {(e, m): v for e, m, v, _ in seen}
    for e, m, v, _ in expected:
        shown = values[(e, m)]
        assert shown == str(v) or float(shown) == float(v), (e, m, shown, v)
    # and the printed cell of an ordinary check is the metric to 6 significant digits
    for e, m, v, s, text in rows:
        if s != "skipped" and "seeds" not in text:
            assert float(text) == pytest.approx(float(v), rel=1e-5), (e, m, text, v)


def test_report_labels_unknowns_and_shows_sources(reproduced):
    text = page_text((reproduced / "report.html").read_text())
    assert "toy source, figure 1" in text  # the source
    assert "What the seeds report, and what adpkit computed" in text
    assert "Gap to the exact optimum" in text
    page = (reproduced / "report.html").read_text()
    assert '<span class="label">unknown</span>' in page
    assert "<script" not in page and "<link" not in page and 'src="http' not in page


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
