"""Run folders and summaries under bad and edge use (issue 9): adpkit never deletes a file it
did not write, refuses to overwrite a finished run without --force, locks against concurrent
writers, checks writability before computing, marks an interrupted reproduce, and names every
corrupt or incomplete folder in ``report``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from adpkit import cli
from adpkit.errors import RunFolderBusyError, RunFolderError
from adpkit.reproductions import base
from adpkit.reproductions._runner import claim_run_folder, is_complete_run, run_experiment
from adpkit.reproductions.base import Check, Experiment, Result

CALLS: list[str] = []


@dataclass(frozen=True)
class Cfg:
    n: int = 3
    interrupt: bool = False


def _run(config: Cfg, rng: np.random.Generator) -> Result:
    CALLS.append("run")
    if config.interrupt:
        raise KeyboardInterrupt
    return Result(metrics={"n": config.n}, arrays={"d": rng.standard_normal(config.n)})


def _plot(result: Result) -> dict:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot(result.arrays["d"])
    return {"draws": fig}


@pytest.fixture
def exp():
    CALLS.clear()
    e = Experiment(name="folder_toy", description="run-folder toy", config_type=Cfg, run=_run,
                   plot=_plot, checks=lambda c: [Check("n", c.n, 0, "abs", "closed form")])
    base.register(e)
    yield e
    base._REGISTRY.pop("folder_toy", None)
    base._REGISTRY.pop("folder_toy_2", None)


def test_user_files_survive_runs_and_forced_reruns(exp, tmp_path, capsys):
    folder = tmp_path / "folder_toy"
    folder.mkdir()
    (folder / "my_notes.txt").write_text("mine")
    (folder / "thesis.tex").write_text("also mine")
    assert cli.main(["run", "folder_toy", "--out", str(tmp_path)]) == 0
    assert is_complete_run(folder) and (folder / "draws.png").is_file()
    # a second run without --force is refused before computing, and nothing changes
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    CALLS.clear()
    assert cli.main(["run", "folder_toy", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err and CALLS == []
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == before
    # --force replaces only what the old run wrote: its figure goes (not written again)
    assert cli.main(["run", "folder_toy", "--out", str(tmp_path), "--force", "--no-plots",
                     "--seed", "4"]) == 0
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["arrays.npz", "config.json", "metrics.json", "my_notes.txt", "thesis.tex"]
    assert (folder / "my_notes.txt").read_text() == "mine"
    assert json.loads((folder / "config.json").read_text())["seed"] == 4


def test_a_file_where_the_folder_should_be_is_refused(exp, tmp_path):
    (tmp_path / "folder_toy").write_text("a file of the user")
    with pytest.raises(RunFolderError):
        run_experiment(exp, Cfg(), out=tmp_path, figures=False)
    assert (tmp_path / "folder_toy").read_text() == "a file of the user"


def test_unwritable_out_is_found_before_computing(exp, tmp_path, capsys):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    assert cli.main(["run", "folder_toy", "--out", str(blocker / "sub")]) == 2
    assert "cannot write results" in capsys.readouterr().err
    assert CALLS == []


def test_concurrent_writer_is_refused_at_once(exp, tmp_path):
    script = textwrap.dedent(f"""
        import time
        from adpkit.reproductions._runner import claim_run_folder
        with claim_run_folder({str(tmp_path / "folder_toy")!r}):
            print("locked", flush=True)
            time.sleep(30)
    """)
    holder = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        t0 = time.perf_counter()
        with pytest.raises(RunFolderBusyError, match=f"pid {holder.pid}"):
            run_experiment(exp, Cfg(), out=tmp_path, figures=False)
        assert time.perf_counter() - t0 < 5 and CALLS == []
    finally:
        holder.kill()
        holder.wait()
    # the lock dies with its holder: the next writer proceeds
    run_experiment(exp, Cfg(), out=tmp_path, figures=False)
    assert is_complete_run(tmp_path / "folder_toy")


def test_claims_are_reentrant_in_one_process(tmp_path):
    with claim_run_folder(tmp_path / "a"), claim_run_folder(tmp_path / "a"):
        pass


def test_stale_partial_folders_are_cleaned_on_the_next_run(exp, tmp_path):
    stale = tmp_path / ".folder_toy.partial-dead"
    stale.mkdir()
    (stale / "arrays.npz").write_text("half")
    other = tmp_path / ".something_else.partial-x"  # another run's: not touched
    other.mkdir()
    run_experiment(exp, Cfg(), out=tmp_path, figures=False)
    assert not stale.exists() and other.exists()


def test_interrupted_reproduce_leaves_an_incomplete_summary(exp, tmp_path, monkeypatch):
    base.register(Experiment(name="folder_toy_2", description="interrupts", config_type=Cfg,
                             run=lambda c, r: _run(Cfg(interrupt=True), r)))
    (tmp_path / "summary.md").write_text("an old summary that looked complete")
    with pytest.raises(KeyboardInterrupt):
        cli.main(["reproduce", "--only", "folder_toy", "folder_toy_2", "--out", str(tmp_path)])
    summary = (tmp_path / "summary.md").read_text()
    assert "**INCOMPLETE**: 1 of 2 experiments finished" in summary
    assert "folder_toy_2" in summary.split("INCOMPLETE")[1].splitlines()[0]
    assert "Runs covered: folder_toy (seed 0)." in summary
    page = (tmp_path / "report.html").read_text()  # the page says so too
    assert 'id="incomplete"' in page and "folder_toy_2" in page.split('id="incomplete"')[1]


def test_reproduce_refuses_existing_runs_without_force(exp, tmp_path, capsys):
    assert cli.main(["reproduce", "--only", "folder_toy", "--out", str(tmp_path)]) == 0
    summary = (tmp_path / "summary.md").read_text()
    assert "INCOMPLETE" not in summary and "Runs covered: folder_toy (seed 0)." in summary
    assert 'id="incomplete"' not in (tmp_path / "report.html").read_text()
    CALLS.clear()
    assert cli.main(["reproduce", "--only", "folder_toy", "--out", str(tmp_path)]) == 2
    assert "already holds complete runs of folder_toy" in capsys.readouterr().err
    assert CALLS == []
    assert cli.main(["reproduce", "--only", "folder_toy", "--out", str(tmp_path),
                     "--force"]) == 0


def _three_runs(exp, tmp_path) -> None:
    for name in ("good", "corrupt", "schema", "no_arrays"):
        run_experiment(exp, Cfg(), folder=tmp_path / name, figures=False)


def test_report_names_every_corrupt_or_incomplete_folder(exp, tmp_path, capsys):
    _three_runs(exp, tmp_path)
    (tmp_path / "corrupt" / "metrics.json").write_text("{not json")
    m = json.loads((tmp_path / "schema" / "metrics.json").read_text())
    del m["checks"]
    (tmp_path / "schema" / "metrics.json").write_text(json.dumps(m))
    (tmp_path / "no_arrays" / "arrays.npz").unlink()
    (tmp_path / "notes_only").mkdir()  # a user's folder: not a run, not a problem
    (tmp_path / "notes_only" / "x.txt").write_text("x")
    assert not is_complete_run(tmp_path / "no_arrays")
    assert cli.main(["report", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    for name, why in (("corrupt", "corrupt"), ("schema", "lacks checks"),
                      ("no_arrays", "arrays.npz")):
        assert f"{tmp_path / name}: " in err and why in err, name
    assert "notes_only" not in err
    summary = (tmp_path / "summary.md").read_text()
    assert "Run folders left out" in summary and "`corrupt`" in summary
    assert summary.count("| folder_toy | n |") == 1  # only the good run's row


def test_metrics_manifest_lists_what_the_run_wrote(exp, tmp_path):
    run_experiment(exp, Cfg(), out=tmp_path)
    m = json.loads((tmp_path / "folder_toy" / "metrics.json").read_text())
    assert m["files"] == ["arrays.npz", "config.json", "draws.png", "draws.svg", "metrics.json"]
    assert sorted(os.listdir(tmp_path / "folder_toy")) == m["files"]


def test_lock_file_is_the_only_trace_of_a_refused_run(exp, tmp_path):
    Path(tmp_path / "x").write_text("")
    with pytest.raises(RunFolderError):
        run_experiment(exp, Cfg(), folder=tmp_path / "x" / "y")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"]
