"""Sweeps: grid x seeds, resumable without redoing finished points, serial/processes/Dask."""

import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from adpkit import cli
from adpkit.errors import UnknownOptionError
from adpkit.sweep import parse_grid, parse_seeds, run_sweep, sweep_points

TESTS = str(Path(__file__).parent)


@pytest.fixture
def toy_env(monkeypatch):
    monkeypatch.setenv("ADPKIT_EXPERIMENTS", "toy_experiments")
    monkeypatch.setenv("PYTHONPATH", TESTS + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.syspath_prepend(TESTS)


def _rows(path):
    with open(path) as fh:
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
    payload = json.loads((tmp_path / "sweep_toy" / "sweep" / "n=4,seed=1" / "metrics.json")
                         .read_text())
    assert payload["complete"] is True and payload["metrics"]["n"] == 4
    assert sys.modules.get("toy_experiments") is not None
