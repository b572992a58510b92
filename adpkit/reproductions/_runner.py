"""Run an experiment and write its folder atomically.

A run folder ``OUT/NAME`` holds ``config.json``, ``metrics.json`` (metrics, checks, notes and
``"complete": true``), ``arrays.npz`` and the figures as PNG. It is assembled in a hidden
temporary folder and renamed into place only when everything is written, so a killed process
never leaves a folder named ``NAME`` that looks complete.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adpkit.reproductions.base import Check, Experiment, Result


@dataclass(frozen=True)
class CheckOutcome:
    metric: str
    value: float
    reference: float
    tolerance: str
    passed: bool
    source: str


@dataclass(frozen=True)
class RunRecord:
    """An experiment run and where it was written."""

    name: str
    config: Any
    seed: int
    result: Result
    checks: list[CheckOutcome]
    seconds: float
    folder: Path | None

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def evaluate_checks(checks: list[Check], metrics: dict[str, float]) -> list[CheckOutcome]:
    """Compare each check with its metric (a missing metric fails)."""
    out = []
    for c in checks:
        value = float(metrics.get(c.metric, float("nan")))
        out.append(
            CheckOutcome(
                c.metric,
                value,
                float(c.reference),
                c.describe_tolerance(),
                c.passed(value),
                c.source,
            )
        )
    return out


def run_experiment(
    experiment: Experiment,
    config: Any,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    figures: bool = True,
    folder: str | os.PathLike[str] | None = None,
) -> RunRecord:
    """Run ``experiment`` with ``config`` and ``np.random.default_rng(seed)``.

    The run folder is ``out/<experiment name>`` (or ``folder`` when given); nothing is written
    when both are None.
    """
    t0 = time.perf_counter()
    result = experiment.run(config, np.random.default_rng(seed))
    seconds = time.perf_counter() - t0
    checks = evaluate_checks(experiment.checks(config), result.metrics)
    target = Path(folder) if folder is not None else None
    if target is None and out is not None:
        target = Path(out) / experiment.name
    written = None
    if target is not None:
        figs = dict(experiment.plot(result)) if (figures and experiment.plot is not None) else {}
        written = write_run_folder(
            target, experiment.name, config, seed, result, checks, figs, seconds
        )
    return RunRecord(experiment.name, config, seed, result, checks, seconds, written)


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    return obj


def metrics_payload(record: RunRecord) -> dict[str, Any]:
    """The JSON object printed by ``--json`` and stored in metrics.json."""
    return {
        "experiment": record.name,
        "seed": record.seed,
        "metrics": _jsonable(record.result.metrics),
        "checks": [_jsonable(c) for c in record.checks],
        "passed": record.passed,
        "notes": list(record.result.notes),
        "seconds": round(record.seconds, 3),
    }


def write_run_folder(
    target: Path,
    name: str,
    config: Any,
    seed: int,
    result: Result,
    checks: list[CheckOutcome],
    figures: dict[str, Any],
    seconds: float,
) -> Path:
    """Write the run folder in a temporary sibling, then rename it onto ``target``."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        (tmp / "config.json").write_text(
            json.dumps({"experiment": name, "seed": seed, "config": _jsonable(config)}, indent=2)
        )
        # allow_pickle is numpy's default, passed explicitly so that type checkers do not match
        # the **arrays mapping against that bool parameter
        np.savez_compressed(
            tmp / "arrays.npz",
            allow_pickle=True,
            **{k: np.asarray(v) for k, v in result.arrays.items()},
        )
        for fig_name, fig in figures.items():
            fig.savefig(tmp / f"{fig_name}.png", dpi=110, bbox_inches="tight")
            _close(fig)
        record = RunRecord(name, config, seed, result, checks, seconds, target)
        payload = metrics_payload(record) | {"complete": True}
        (tmp / "metrics.json").write_text(json.dumps(payload, indent=2))
        _replace_dir(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def _close(fig: Any) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _replace_dir(src: Path, dst: Path) -> None:
    """Rename ``src`` onto ``dst``; an existing ``dst`` is moved aside first, then removed."""
    old = None
    if dst.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{dst.name}.old-", dir=dst.parent))
        os.replace(dst, old / dst.name)
    os.replace(src, dst)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def is_complete_run(folder: str | os.PathLike[str]) -> bool:
    """True only for a run folder whose metrics.json was written by a finished run."""
    p = Path(folder) / "metrics.json"
    if Path(folder).name.startswith(".") or not p.is_file():
        return False
    try:
        return bool(json.loads(p.read_text()).get("complete"))
    except (OSError, ValueError):
        return False


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def summary_markdown(payloads: list[dict[str, Any]], failures: dict[str, str]) -> str:
    """The ``summary.md`` table: experiment, metric, value, reference, tolerance, pass/fail.

    ``payloads`` are :func:`metrics_payload` objects (the contents of metrics.json files).
    """
    lines = [
        "# adpkit reproduction summary",
        "",
        "| experiment | metric | value | reference | tolerance | pass/fail | source |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in payloads:
        if not p["checks"]:
            lines.append(f"| {p['experiment']} | (no checks) | | | | ran | |")
        for c in p["checks"]:
            lines.append(
                f"| {p['experiment']} | {c['metric']} | {float(c['value']):.6g} | "
                f"{float(c['reference']):.6g} | {c['tolerance']} | "
                f"{'pass' if c['passed'] else 'FAIL'} | {c['source']} |"
            )
    for name, why in failures.items():
        lines.append(f"| {name} | (error) | | | | FAIL | {why} |")
    notes = [(p["experiment"], n) for p in payloads for n in p["notes"]]
    if notes:
        lines += ["", "## Substitutions and unknowns", ""]
        lines += [f"- **{name}**: {n}" for name, n in notes]
    times = ", ".join(f"{p['experiment']} {p['seconds']:.1f}s" for p in payloads)
    lines += ["", f"Run times: {times}", ""]
    return "\n".join(lines)


def load_completed_runs(out: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """metrics.json payloads of every complete run folder directly below ``out``, by name."""
    root = Path(out)
    folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    return [json.loads((f / "metrics.json").read_text()) for f in folders if is_complete_run(f)]
