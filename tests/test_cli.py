"""CLI and run folders: listing, --set parsing, refusals, atomic run folders, summary.md."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pytest

from adpkit import cli
from adpkit.errors import UnknownOptionError
from adpkit.reproductions import base
from adpkit.reproductions._runner import is_complete_run, run_experiment, write_run_folder
from adpkit.reproductions.base import Check, Experiment, Result


@dataclass(frozen=True)
class ToyConfig:
    n: int = 10
    scale: float = 1.0
    mode: Literal["a", "b"] = "a"
    x0: tuple[float, float] = (1.0, 2.0)
    flag: bool = False


def _toy_run(config: ToyConfig, rng: np.random.Generator) -> Result:
    draws = rng.standard_normal(config.n) * config.scale
    return Result(
        metrics={"mean_abs": float(np.mean(np.abs(draws))), "n": config.n},
        arrays={"draws": draws},
        notes=["toy note"],
    )


def _toy_plot(result: Result) -> dict:
    from adpkit.plots import lines_with_references

    d = result.arrays["draws"]
    return {"draws": lines_with_references(np.arange(d.size), d, ["draws"], [0.0])}


@pytest.fixture
def toy():
    exp = Experiment(
        name="toy_experiment",
        description="a toy for the CLI tests",
        config_type=ToyConfig,
        run=_toy_run,
        plot=_toy_plot,
        checks=lambda c: [Check("n", c.n, 0, "abs", "closed form"),
                          Check("mean_abs", 0.0, 5.0, "le", "loose bound")],
        quick={"n": 3},
    )
    base.register(exp)
    yield exp
    base._REGISTRY.pop("toy_experiment", None)


def test_set_parsing_types(toy):
    c = toy.make_config(quick=True, overrides={"scale": "2.5", "mode": "b", "x0": "[0.5, -1]",
                                               "flag": "true"})
    assert c == ToyConfig(n=3, scale=2.5, mode="b", x0=(0.5, -1.0), flag=True)
    assert toy.make_config(overrides={"x0": "3,4"}).x0 == (3.0, 4.0)


@pytest.mark.parametrize(
    "key, value, match",
    [("nope", "1", "valid keys are: n, scale, mode, x0, flag"),
     ("n", "1.5", "expected int"),
     ("scale", "abc", "expected float"),
     ("mode", "c", "must be one of 'a', 'b'"),
     ("x0", "[1, 2, 3]", "needs 2 entries"),
     ("flag", "maybe", "true or false")],
)
def test_set_refuses_unknown_keys_and_ill_typed_values(toy, key, value, match):
    with pytest.raises(UnknownOptionError, match=match):
        toy.make_config(overrides={key: value})


def test_cli_list_run_json_and_folder(toy, tmp_path, capsys):
    assert cli.main(["list"]) == 0
    listing = capsys.readouterr().out
    assert re.search(r"^toy_experiment +a toy for the CLI tests$", listing, re.M)
    assert "jagannathan_lqr_pi_vi" in listing
    rc = cli.main(["run", "toy_experiment", "--quick", "--seed", "3", "--json", "--out",
                   str(tmp_path), "--set", "scale=0.5"])
    assert rc == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["metrics"]["n"] == 3 and payload["passed"] is True
    folder = tmp_path / "toy_experiment"
    assert is_complete_run(folder)
    for f in ("config.json", "metrics.json", "arrays.npz", "draws.png"):
        assert (folder / f).is_file(), f
    cfg = json.loads((folder / "config.json").read_text())
    assert cfg["seed"] == 3 and cfg["config"]["scale"] == 0.5
    draws = np.load(folder / "arrays.npz")["draws"]
    expected = np.random.default_rng(3).standard_normal(3) * 0.5
    np.testing.assert_array_equal(draws, expected)


def test_cli_refusals_exit_nonzero_with_help(toy, capsys):
    assert cli.main(["run", "no_such_experiment"]) == 2
    err = capsys.readouterr().err
    assert "unknown experiment 'no_such_experiment'" in err and "toy_experiment" in err
    assert cli.main(["run", "toy_experiment", "--no-write", "--set", "bogus=1"]) == 2
    assert "valid keys are" in capsys.readouterr().err
    assert cli.main(["run", "toy_experiment", "--no-write", "--set", "n"]) == 2


def test_reproduce_writes_summary_table(toy, tmp_path, capsys):
    rc = cli.main(["reproduce", "--quick", "--only", "toy_experiment", "--out", str(tmp_path)])
    assert rc == 0
    summary = (tmp_path / "summary.md").read_text()
    assert ("| experiment | metric | value | reference | tolerance | status | basis | source |"
            in summary)
    assert "| toy_experiment | n | 3 | 3 | ±0 | pass |  | closed form |" in summary
    assert "toy note" in summary
    assert "report:" in capsys.readouterr().out


def test_same_seed_gives_identical_arrays(toy):
    a = run_experiment(toy, toy.make_config(), seed=7).result.arrays["draws"]
    b = run_experiment(toy, toy.make_config(), seed=7).result.arrays["draws"]
    np.testing.assert_array_equal(a, b)


def test_failed_write_leaves_no_folder(tmp_path):
    class Boom:
        def savefig(self, *a, **k):
            raise KeyboardInterrupt

    res = Result(metrics={"a": 1.0}, arrays={"x": np.zeros(3)})
    with pytest.raises(KeyboardInterrupt):
        write_run_folder(tmp_path / "exp", "exp", ToyConfig(), 0, res, [], {"fig": Boom()}, 0.0)
    assert [p.name for p in tmp_path.iterdir()] == [".exp.lock"]  # only the writers' lock file


def test_killed_process_never_leaves_a_complete_looking_folder(tmp_path):
    script = textwrap.dedent(
        f"""
        import time, numpy as np
        from pathlib import Path
        from adpkit.reproductions._runner import write_run_folder
        from adpkit.reproductions.base import Result
        class Slow:
            def savefig(self, path, **kw):
                Path(path).write_text("half")
                time.sleep(60)
        write_run_folder(Path({str(tmp_path)!r}) / "exp", "exp", {{}}, 0,
                         Result(metrics={{"a": 1.0}}), [], {{"fig": Slow()}}, 0.0)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.time() + 30
    while time.time() < deadline and not any(
        (p / "fig.png").exists() for p in tmp_path.glob(".exp.partial-*")
    ):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "exp").exists()
    partial = list(tmp_path.glob(".exp.partial-*"))
    assert partial and not is_complete_run(partial[0])


def test_report_rebuilds_summary_from_complete_folders_only(toy, tmp_path, capsys):
    assert cli.main(["run", "toy_experiment", "--quick", "--out", str(tmp_path)]) == 0
    (tmp_path / ".other.partial-123").mkdir()  # a killed run: never reported
    (tmp_path / "summary.md").unlink(missing_ok=True)
    assert cli.main(["report", "--out", str(tmp_path)]) == 0
    summary = (tmp_path / "summary.md").read_text()
    assert "| toy_experiment | n | 3 | 3 | ±0 | pass |  | closed form |" in summary
    assert "other" not in summary
    assert (tmp_path / "report.html").is_file()
    assert cli.main(["report", "--out", str(tmp_path / "empty")]) == 2
