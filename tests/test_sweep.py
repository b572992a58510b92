"""Sweeps: grid x seeds, resumable without redoing finished points, serial/processes/Dask."""

import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from adpkit import cli
from adpkit.errors import InvalidParameterError, UnknownOptionError
from adpkit.sweep import parse_grid, parse_seeds, run_sweep, sweep_points

TESTS = str(Path(__file__).parent)


@pytest.fixture
def toy_env(monkeypatch):
    monkeypatch.setenv("ADPKIT_EXPERIMENTS", "toy_experiments")
    monkeypatch.setenv("PYTHONPATH", TESTS + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.syspath_prepend(TESTS)


def _rows(table):
    with open(getattr(table, "path", table)) as fh:
        return list(csv.DictReader(fh))


def test_parsers():
    assert parse_seeds("0-2,7") == [0, 1, 2, 7]
    assert parse_grid(["n=3,4", "scale=0.5"]) == {"n": ["3", "4"], "scale": ["0.5"]}
    pts = sweep_points({"n": ["3", "4"]}, [0, 1])
    assert [p.label for p in pts] == ["n=3,seed=0", "n=3,seed=1", "n=4,seed=0", "n=4,seed=1"]


def test_serial_sweep_resumes_without_redoing_work(toy_env, tmp_path):
    grid = {"n": ["3", "4"], "scale": ["1.0", "2.0"]}
    table = run_sweep("sweep_toy", grid, [0, 1], tmp_path)
    rows = _rows(table)
    assert len(rows) == 8
    # each point used its own seed and overrides
    r = next(r for r in rows if r["n"] == "4" and r["scale"] == "2.0" and r["seed"] == "1")
    d = np.random.default_rng(1).standard_normal(4) * 2.0
    assert float(r["sum_sq"]) == pytest.approx(float(d @ d), rel=1e-12)
    # a resumed sweep skips complete points: their folders are untouched
    root = tmp_path / "sweep_toy" / "sweep"
    stamp = {p.name: (p / "metrics.json").stat().st_mtime_ns for p in root.iterdir() if p.is_dir()}
    # simulate a killed point: remove one folder, leave a hidden partial folder behind
    victim = root / "n=3,scale=1.0,seed=0"
    for f in victim.iterdir():
        f.unlink()
    victim.rmdir()
    (root / ".n=3,scale=1.0,seed=0.partial-x").mkdir()
    messages = []
    run_sweep("sweep_toy", grid, [0, 1], tmp_path, log=messages.append)
    assert "7 already complete, 1 to run" in messages[0]
    for p in root.iterdir():
        if p.is_dir() and not p.name.startswith(".") and p.name != victim.name:
            assert (p / "metrics.json").stat().st_mtime_ns == stamp[p.name]
    assert len(_rows(table)) == 8


def test_sweep_refuses_bad_keys_before_running(toy_env, tmp_path):
    with pytest.raises(UnknownOptionError, match="valid keys are: n, scale"):
        run_sweep("sweep_toy", {"bogus": ["1"]}, [0], tmp_path)
    with pytest.raises(UnknownOptionError, match="engine"):
        run_sweep("sweep_toy", {}, [0], tmp_path, engine="mpi")
    assert not (tmp_path / "sweep_toy").exists()


def test_process_pool_sweep_matches_serial(toy_env, tmp_path):
    a = _rows(run_sweep("sweep_toy", {"n": ["3", "5"]}, [0, 1], tmp_path / "a"))
    b = _rows(run_sweep("sweep_toy", {"n": ["3", "5"]}, [0, 1], tmp_path / "b",
                        engine="processes", workers=2))
    key = lambda r: (r["n"], r["seed"])  # noqa: E731
    assert sorted(a, key=key) == sorted(b, key=key)


def test_dask_sweep_on_a_local_cluster(toy_env, tmp_path):
    pytest.importorskip("distributed", reason="dask.distributed not installed")
    rows = _rows(run_sweep("sweep_toy", {"n": ["3", "4"]}, [2], tmp_path, engine="dask",
                           workers=2))
    assert sorted(r["n"] for r in rows) == ["3", "4"]
    assert all(r["passed"] == "True" for r in rows)


def test_cli_sweep(toy_env, tmp_path, capsys):
    rc = cli.main(["sweep", "sweep_toy", "--grid", "n=3,4", "--seeds", "0-1", "--quick",
                   "--out", str(tmp_path)])
    assert rc == 0
    assert "sweep table:" in capsys.readouterr().out
    payload = json.loads((tmp_path / "sweep_toy" / "sweep-quick" / "n=4,seed=1" /
                          "metrics.json").read_text())
    assert payload["complete"] is True and payload["metrics"]["n"] == 4
    assert sys.modules.get("toy_experiments") is not None


def test_quick_points_never_stand_in_for_full_ones(toy_env, tmp_path):
    quick = run_sweep("sweep_toy", {"n": ["3"]}, [0], tmp_path, quick=True)
    full = run_sweep("sweep_toy", {"n": ["3"]}, [0], tmp_path, quick=False)
    assert (quick.n_ok, full.n_ok) == (1, 1)  # the full point ran although a quick one exists
    assert quick.path.parent.name == "sweep-quick" and full.path.parent.name == "sweep"
    again = run_sweep("sweep_toy", {"n": ["3"]}, [0], tmp_path, quick=False)
    assert again.n_ok == 0  # resumed: nothing redone
    forced = run_sweep("sweep_toy", {"n": ["3"]}, [0], tmp_path, quick=False, force=True)
    assert forced.n_ok == 1


# --------------------------------------------------------------------------- issue 9: sweeps
def test_a_failing_point_is_recorded_and_the_sweep_goes_on(toy_env, tmp_path, capsys):
    grid = {"fail": ["false", "true"], "n": ["3"]}
    table = run_sweep("sweep_toy", grid, [0, 1], tmp_path)
    assert (table.n_ok, table.n_errors) == (2, 2)
    rows = _rows(table)
    assert sorted(r["status"] for r in rows) == ["error", "error", "ok", "ok"]
    err = next(r for r in rows if r["status"] == "error")
    assert "RuntimeError: toy failure for n=3" in err["error"]
    # the CLI exits 1; a resume retries only the failed points (and they fail again)
    rc = cli.main(["sweep", "sweep_toy", "--grid", "fail=false,true", "--grid", "n=3",
                   "--seeds", "0-1", "--out", str(tmp_path)])
    assert rc == 1
    err_text = capsys.readouterr().err
    assert "2 already complete, 2 to run" in err_text


def test_table_is_rebuilt_from_every_point_in_the_store(toy_env, tmp_path):
    run_sweep("sweep_toy", {"n": ["3"]}, [0, 1], tmp_path)
    rows = _rows(run_sweep("sweep_toy", {"n": ["4"]}, [0], tmp_path))
    assert sorted((r["n"], r["seed"]) for r in rows) == [("3", "0"), ("3", "1"), ("4", "0")]


def test_seeds_and_grids_are_validated_and_deduplicated(toy_env, tmp_path):
    assert parse_seeds("1,1,0-2,2") == [1, 0, 2]
    for bad in ("5-2", "x", "-1", "", "1.5"):
        with pytest.raises(InvalidParameterError):
            parse_seeds(bad)
    with pytest.raises(InvalidParameterError, match="twice"):
        parse_grid(["n=3", "n=4"])
    rows = _rows(run_sweep("sweep_toy", {"scale": ["0.1", "0.10", "1e-1"]}, [0, 0], tmp_path))
    assert len(rows) == 1 and float(rows[0]["scale"]) == 0.1
    with pytest.raises(InvalidParameterError, match="no values"):
        run_sweep("sweep_toy", {"n": []}, [0], tmp_path)


@pytest.mark.parametrize("engine", ["processes", "dask"])
@pytest.mark.parametrize("workers", [0, -1, 1.5, True])
def test_workers_are_validated(toy_env, tmp_path, engine, workers):
    with pytest.raises(InvalidParameterError, match="workers"):
        run_sweep("sweep_toy", {"n": ["3"]}, [0], tmp_path, engine=engine, workers=workers)


def _live(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        try:  # a zombie is dead
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().split()[2] == "Z":
                    continue
        except OSError:
            continue
        alive.add(pid)
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux")
def test_sigkill_of_the_sweep_kills_its_workers_and_resume_runs_each_point_once(toy_env,
                                                                                 tmp_path):
    import signal
    import subprocess
    import time

    log = tmp_path / "runs.log"
    args = ["sweep", "sweep_toy", "--grid", "n=3,4,5,6", "--grid", "sleep=1.5",
            "--grid", f"log={log}", "--seeds", "0", "--engine", "processes", "--workers", "2",
            "--out", str(tmp_path)]
    parent = subprocess.Popen([sys.executable, "-m", "adpkit", *args],
                              stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and (not log.exists() or
                                      log.read_text().count("start") < 2):
        time.sleep(0.05)
    workers = {int(line.split()[1]) for line in log.read_text().splitlines()}
    assert workers and parent.pid not in workers
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline and _live(workers):
        time.sleep(0.05)
    assert not _live(workers), "process-pool workers outlived the killed sweep"
    assert cli.main(args) == 0
    ends = [line.split()[2] for line in log.read_text().splitlines() if line.startswith("end")]
    assert sorted(ends) == ["3", "4", "5", "6"]  # every point finished exactly once
    rows = _rows(tmp_path / "sweep_toy" / "sweep" / "sweep.csv")
    assert sorted(r["n"] for r in rows) == ["3", "4", "5", "6"]


def test_a_point_held_by_another_process_is_skipped_not_rerun(toy_env, tmp_path):
    import subprocess
    import textwrap

    folder = tmp_path / "sweep_toy" / "sweep" / "n=3,seed=0"
    script = textwrap.dedent(f"""
        import time
        from adpkit.reproductions._runner import claim_run_folder
        with claim_run_folder({str(folder)!r}):
            print("locked", flush=True)
            time.sleep(30)
    """)
    holder = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        table = run_sweep("sweep_toy", {"n": ["3", "4"]}, [0], tmp_path)
        assert (table.n_ok, table.n_elsewhere, table.n_errors) == (1, 1, 0)
    finally:
        holder.kill()
        holder.wait()
