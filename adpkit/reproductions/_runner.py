"""Run an experiment and write its folder atomically, without ever losing a file.

A run folder ``OUT/NAME`` holds ``config.json``, ``metrics.json`` (metrics, checks, notes, the
list ``files`` of everything the run wrote, and ``"complete": true``), ``arrays.npz`` and the
figures as PNG. The rules:

- The files are assembled in a hidden temporary folder ``.NAME.partial-*`` and moved into place
  with ``metrics.json`` last, so a killed process never leaves a folder that looks complete.
- adpkit never deletes a file it did not write. A folder that already holds a complete run is
  refused (:class:`~adpkit.errors.RunFolderError`) unless ``force``; with ``force`` only the
  files listed in the old run's ``files`` are replaced, and the user's own files stay.
- One writer at a time: a lock (``OUT/.NAME.lock``, ``flock``) is taken before anything is
  computed and held until the folder is written; a second writer is refused at once. The
  output location's writability is checked at the same moment, before any computation.
- Under the lock, stale ``.NAME.partial-*`` folders of killed runs are removed (adpkit wrote
  them, and no other writer can be using them).
- A folder is complete only when its ``metrics.json`` parses, has the expected keys, says
  ``complete`` and every file in ``files`` exists (:func:`inspect_run`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adpkit.errors import RunFolderBusyError, RunFolderError
from adpkit.reproductions.base import Check, CheckStatus, Experiment, Result

#: keys every metrics.json written by adpkit has
PAYLOAD_KEYS = ("experiment", "seed", "metrics", "checks", "passed", "notes", "seconds")
_HELD_LOCKS: dict[str, int] = {}


@dataclass(frozen=True)
class CheckOutcome:
    """A check's verdict. ``status`` is ``"pass"``, ``"fail"`` or ``"skipped"`` (``reason``
    says why it did not run); ``passed`` is True only for ``"pass"``. A ``pass_rate`` check
    judged over seeds has ``value`` = the fraction of ``seeds`` on which it held, ``reference``
    = the required fraction, and the metric's value on each seed in ``seed_values``."""

    metric: str
    value: float
    reference: float
    tolerance: str
    passed: bool
    source: str
    status: CheckStatus = "pass"
    basis: str = ""
    reason: str = ""
    pass_rate: float | None = None
    seeds: tuple[int, ...] = ()
    seed_values: tuple[float, ...] = ()
    seed_passed: tuple[bool, ...] = ()


@dataclass(frozen=True)
class RunRecord:
    """An experiment run and where it was written. ``passed``: no check failed (skipped
    checks do not fail a run; they are listed as skipped)."""

    name: str
    config: Any
    seed: int
    result: Result
    checks: list[CheckOutcome]
    seconds: float
    folder: Path | None
    about: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.status != "fail" for c in self.checks)

    @property
    def n_failed(self) -> int:
        return sum(c.status == "fail" for c in self.checks)

    @property
    def n_skipped(self) -> int:
        return sum(c.status == "skipped" for c in self.checks)

    @property
    def n_known_failures(self) -> int:
        return sum(c.status == "known_failure" for c in self.checks)


#: metrics of the other seeds of a run: [(seed, metrics), ...]; {} for a seed that raised
SeedMetrics = list[tuple[int, dict[str, float]]]


def evaluate_checks(
    checks: list[Check],
    metrics: dict[str, float],
    *,
    seed: int = 0,
    other_seeds: SeedMetrics | None = None,
) -> list[CheckOutcome]:
    """Compare each check with its metric (a missing metric fails; a check with ``skip`` is
    skipped). A ``pass_rate`` check is judged over ``seed`` and ``other_seeds``."""
    out = []
    runs = [(seed, metrics)] + list(other_seeds or [])
    for c in checks:
        value = float(metrics.get(c.metric, float("nan")))
        if c.skip:
            out.append(CheckOutcome(c.metric, float("nan"), float("nan"), "not run", False,
                                    c.source, "skipped", c.basis, c.skip))
            continue
        if c.pass_rate is None:
            ok = c.passed(value)
            status, reason = _verdict(c, ok)
            out.append(CheckOutcome(c.metric, value, float(c.reference), c.describe_tolerance(),
                                    ok, c.source, status, c.basis, reason))
            continue
        values = tuple(float(m.get(c.metric, float("nan"))) for _, m in runs)
        oks = tuple(c.passed(v) for v in values)
        rate = sum(oks) / len(oks)
        ok = rate >= c.pass_rate - 1e-12
        tol = (f"holds on ≥ {100 * c.pass_rate:g} % of {len(runs)} seeds "
               f"(per seed: {c.reference:.6g} {c.describe_tolerance()})")
        status, reason = _verdict(c, ok)
        out.append(CheckOutcome(
            c.metric, rate, float(c.pass_rate), tol, ok, c.source, status, c.basis, reason,
            pass_rate=c.pass_rate, seeds=tuple(s for s, _ in runs), seed_values=values,
            seed_passed=oks,
        ))
    return out


def _verdict(c: Check, ok: bool) -> tuple[CheckStatus, str]:
    """(status, reason) of a run check; a ``known_failure`` that passes fails (strict)."""
    if not c.known_failure:
        return ("pass" if ok else "fail"), ""
    if ok:
        return "fail", (f"listed as a known failure ({c.known_failure}) but it passes: the "
                        "expectation is out of date")
    return "known_failure", c.known_failure


def about(experiment: Experiment) -> dict[str, Any]:
    """The experiment's description for metrics.json and report.html."""
    return {
        "description": experiment.description,
        "source": experiment.source,
        "published": [dataclasses.asdict(p) for p in experiment.published],
        "gaps": [dataclasses.asdict(g) for g in experiment.gaps],
    }


def run_experiment(
    experiment: Experiment,
    config: Any,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    figures: bool = True,
    folder: str | os.PathLike[str] | None = None,
    *,
    force: bool = False,
    meta: dict[str, Any] | None = None,
    other_seeds: Callable[[], SeedMetrics] | None = None,
) -> RunRecord:
    """Run ``experiment`` with ``config`` and ``np.random.default_rng(seed)``.

    The run folder is ``out/<experiment name>`` (or ``folder`` when given); nothing is written
    when both are None. Before anything is computed the folder is locked and checked: a
    complete run there is refused unless ``force`` (module docstring). ``meta`` is stored in
    metrics.json (sweeps record their point there). ``other_seeds`` is called after the run
    (the folder still claimed) for the metrics of the other seeds the ``pass_rate`` checks are
    judged over; without it they are judged on this seed alone.
    """
    target = Path(folder) if folder is not None else None
    if target is None and out is not None:
        target = Path(out) / experiment.name
    with contextlib.ExitStack() as stack:
        if target is not None:
            stack.enter_context(claim_run_folder(target, force=force))
        t0 = time.perf_counter()
        result = experiment.run(config, np.random.default_rng(seed))
        seconds = time.perf_counter() - t0
        check_list = experiment.checks(config)
        seeds = other_seeds() if (other_seeds is not None
                                  and any(c.pass_rate is not None for c in check_list)) else []
        checks = evaluate_checks(check_list, result.metrics, seed=seed, other_seeds=seeds)
        info = about(experiment)
        written = None
        if target is not None:
            figs = (
                dict(experiment.plot(result)) if (figures and experiment.plot is not None) else {}
            )
            if figures and any(len(c.seeds) > 1 for c in checks):
                figs["pass_rates"] = pass_rate_figure(experiment.name, checks)
            written = write_run_folder(
                target, experiment.name, config, seed, result, checks, figs, seconds,
                force=force, meta=meta, about=info,
            )
    return RunRecord(experiment.name, config, seed, result, checks, seconds, written, info)


def pass_rate_figure(name: str, checks: list[CheckOutcome]) -> Any:
    """Strip plot of each pass-rate check's metric over its seeds: one panel per check, a
    point per seed (filled: passed, open: failed), the per-seed limits dashed."""
    from adpkit.plots import pyplot

    plt = pyplot()
    rated = [c for c in checks if len(c.seeds) > 1]
    fig, axes = plt.subplots(1, len(rated), figsize=(3.2 * len(rated) + 0.8, 3.6),
                             squeeze=False)
    for ax, c in zip(axes[0], rated, strict=True):
        v = np.asarray(c.seed_values, float)
        ok = np.asarray(c.seed_passed, bool)
        jitter = 0.08 * np.sin(np.arange(v.size) * 2.399)  # deterministic spread
        ax.plot(jitter[ok], v[ok], "o", color="tab:blue", ms=5, label="passed")
        ax.plot(jitter[~ok], v[~ok], "o", mfc="none", color="tab:red", ms=6, label="failed")
        ax.boxplot(v[np.isfinite(v)], positions=[0.4], widths=0.2)
        ax.set_xlim(-0.4, 0.7)
        ax.set_xticks([])
        ax.set_xlabel(f"seeds {min(c.seeds)}-{max(c.seeds)} [{len(v)} runs]")
        ax.set_ylabel(f"{c.metric} [units of metrics.json]")
        ax.set_title(f"{100 * c.value:.0f} % pass (need {100 * c.reference:.0f} %)", fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: pass rates over seeds", fontsize=10)
    fig.tight_layout()
    return fig


@contextlib.contextmanager
def claim_run_folder(target: str | os.PathLike[str], *, force: bool = False) -> Iterator[Path]:
    """Lock ``target`` for this process and check it can be written (module docstring).

    Re-entrant within a process. Raises :class:`RunFolderError` when another process holds the
    lock, the location is not writable, or ``target`` holds a complete run and not ``force``.
    """
    target = Path(target).absolute()
    key = str(target)
    if key in _HELD_LOCKS:
        yield target
        return
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(target.parent / f".{target.name}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise RunFolderError(
            f"cannot write results to {target.parent}: {exc.strerror or exc}; choose another "
            "--out (nothing was computed)"
        ) from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            raise RunFolderBusyError(
                f"another adpkit process (pid {other}) is writing {target}; wait for it to "
                "finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        _check_writable(target.parent)
        if not force and is_complete_run(target):
            raise RunFolderError(
                f"{target} already holds a complete run; pass --force (force=True) to replace "
                "the files that run wrote (your own files in it are kept), or choose another "
                "--out"
            )
        _remove_stale_partials(target)
        _HELD_LOCKS[key] = fd
        try:
            yield target
        finally:
            del _HELD_LOCKS[key]
    finally:
        os.close(fd)  # releases the flock


def _check_writable(parent: Path) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=".adpkit-write-test-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise RunFolderError(
            f"cannot write results to {parent}: {exc.strerror or exc}; choose another --out "
            "(nothing was computed)"
        ) from exc


def _remove_stale_partials(target: Path) -> None:
    """Temporary folders of killed writers of ``target`` (only callable under its lock)."""
    for stale in target.parent.glob(f".{target.name}.partial-*"):
        shutil.rmtree(stale, ignore_errors=True)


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
        "n_failed": record.n_failed,
        "n_skipped": record.n_skipped,
        "n_known_failures": record.n_known_failures,
        "notes": list(record.result.notes),
        "about": _jsonable(record.about),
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
    *,
    force: bool = False,
    meta: dict[str, Any] | None = None,
    about: dict[str, Any] | None = None,
) -> Path:
    """Write the run folder in a temporary sibling, then move it into ``target``.

    Takes the folder's lock (re-entrant) and follows the rules of the module docstring.
    """
    target = Path(target)
    with claim_run_folder(target, force=force):
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
        try:
            (tmp / "config.json").write_text(
                json.dumps({"experiment": name, "seed": seed, "config": _jsonable(config)},
                           indent=2)
            )
            # allow_pickle is numpy's default, passed explicitly so that type checkers do not
            # match the **arrays mapping against that bool parameter
            np.savez_compressed(
                tmp / "arrays.npz",
                allow_pickle=True,
                **{k: np.asarray(v) for k, v in result.arrays.items()},
            )
            for fig_name, fig in figures.items():  # PNG for the report, SVG for papers
                fig.savefig(tmp / f"{fig_name}.png", dpi=150, bbox_inches="tight")
                fig.savefig(tmp / f"{fig_name}.svg", bbox_inches="tight")
                _close(fig)
            files = sorted(p.name for p in tmp.iterdir()) + ["metrics.json"]
            record = RunRecord(name, config, seed, result, checks, seconds, target, about or {})
            payload = metrics_payload(record) | {"files": files, "complete": True}
            if meta:
                payload["meta"] = _jsonable(meta)
            (tmp / "metrics.json").write_text(json.dumps(payload, indent=2))
            _install(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return target


def _close(fig: Any) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _files_written_by_adpkit(folder: Path) -> list[str]:
    """The files an earlier run wrote into ``folder``: its metrics.json ``files`` list, or the
    three fixed names for a folder whose metrics.json is unreadable or older."""
    fixed = ["config.json", "arrays.npz", "metrics.json"]
    try:
        listed = json.loads((folder / "metrics.json").read_text()).get("files")
    except (OSError, ValueError, AttributeError):
        return fixed
    if not isinstance(listed, list):
        return fixed
    safe = [f for f in listed if isinstance(f, str) and "/" not in f and not f.startswith(".")]
    return sorted(set(safe) | set(fixed))


def _install(src: Path, dst: Path) -> None:
    """Move the files of ``src`` into ``dst``, metrics.json last; remove ``src``.

    A new ``dst`` is one rename. Into an existing folder: the old metrics.json goes first (the
    folder stops looking complete), then the other files the old run wrote and the new run does
    not replace, then the new files, the new metrics.json last. Files adpkit did not write are
    never touched.
    """
    if not dst.exists():
        os.replace(src, dst)
        return
    if not dst.is_dir():
        raise RunFolderError(f"{dst} exists and is not a folder; choose another --out")
    new = {p.name for p in src.iterdir()}
    old_files = _files_written_by_adpkit(dst)
    (dst / "metrics.json").unlink(missing_ok=True)
    for old in old_files:
        if old not in new:
            (dst / old).unlink(missing_ok=True)
    for f in sorted(new - {"metrics.json"}):
        os.replace(src / f, dst / f)
    os.replace(src / "metrics.json", dst / "metrics.json")
    src.rmdir()


def inspect_run(folder: str | os.PathLike[str]) -> str | None:
    """None for a complete run folder, else what is wrong with it (in words)."""
    folder = Path(folder)
    p = folder / "metrics.json"
    if folder.name.startswith("."):
        return "a hidden temporary folder"
    if not p.is_file():
        return "no metrics.json (the run did not finish)"
    try:
        payload = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        return f"metrics.json is corrupt ({exc})"
    if not isinstance(payload, dict):
        return "metrics.json is not a JSON object"
    missing = [k for k in PAYLOAD_KEYS if k not in payload]
    if missing:
        return f"metrics.json lacks {', '.join(missing)}"
    if payload.get("complete") is not True:
        return "metrics.json does not say complete (the run did not finish)"
    absent = [f for f in payload.get("files", []) if not (folder / str(f)).is_file()]
    if absent:
        return f"files of the run are missing: {', '.join(map(str, absent))}"
    return None


def is_complete_run(folder: str | os.PathLike[str]) -> bool:
    """True only for a run folder written by a finished run and still whole."""
    return inspect_run(folder) is None


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def summary_markdown(
    payloads: list[dict[str, Any]],
    failures: dict[str, str],
    *,
    pending: list[str] | None = None,
    problems: dict[str, str] | None = None,
) -> str:
    """The ``summary.md`` report: which runs it covers, then one row per check.

    ``payloads`` are :func:`metrics_payload` objects (the contents of metrics.json files),
    ``failures`` experiments that raised, ``pending`` experiments not run yet (an unfinished
    ``reproduce``: the summary then says INCOMPLETE at the top), ``problems`` run folders that
    are corrupt or incomplete (:func:`scan_runs`).
    """
    pending = list(pending or [])
    problems = dict(problems or {})
    n_done = len(payloads) + len(failures)
    lines = ["# adpkit reproduction summary", ""]
    if pending:
        lines += [
            f"**INCOMPLETE**: {n_done} of {n_done + len(pending)} experiments finished; not run "
            f"(yet): {', '.join(pending)}. The run was interrupted or is still going.", "",
        ]
    if problems:
        lines += ["**Run folders left out** (corrupt or incomplete):", ""]
        lines += [f"- `{name}`: {why}" for name, why in problems.items()]
        lines.append("")
    covered = ", ".join(f"{p['experiment']} (seed {p['seed']})" for p in payloads)
    lines += [f"Runs covered: {covered or 'none'}.", ""]
    lines += [
        "| experiment | metric | value | reference | tolerance | status | basis | source |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in payloads:
        if not p["checks"]:
            lines.append(f"| {p['experiment']} | (no checks) | | | | ran | | |")
        for c in p["checks"]:
            cells = check_cells(c)
            lines.append(
                f"| {p['experiment']} | {c['metric']} | {cells['value']} | {cells['reference']} "
                f"| {c['tolerance']} | {cells['status']} | {c.get('basis', '')} | "
                f"{cells['source'].replace('|', chr(92) + '|')} |"
            )
    for name, why in failures.items():
        lines.append(f"| {name} | (error) | | | | FAIL | | {why} |")
    notes = [(p["experiment"], n) for p in payloads for n in p["notes"]]
    if notes:
        lines += ["", "## Substitutions and unknowns", ""]
        lines += [f"- **{name}**: {n}" for name, n in notes]
    times = ", ".join(f"{p['experiment']} {p['seconds']:.1f}s" for p in payloads)
    lines += ["", f"Run times: {times}", ""]
    return "\n".join(lines)


def check_cells(c: dict[str, Any]) -> dict[str, str]:
    """The printed value, reference, status and source of one check of a metrics.json (the
    summary and the report print checks alike)."""
    status = c.get("status") or ("pass" if c["passed"] else "fail")
    if status == "skipped":
        return {"value": "not run", "reference": "", "status": "SKIPPED",
                "source": f"not run: {c.get('reason', '')}; {c['source']}"}
    if c.get("pass_rate") is not None:
        n = len(c.get("seeds", []))
        value = f"{100 * float(c['value']):.0f} % of {n} seeds"
        reference = f"{100 * float(c['reference']):.0f} %"
    else:
        value, reference = f"{float(c['value']):.6g}", f"{float(c['reference']):.6g}"
    source = str(c["source"])
    if c.get("reason"):
        source = f"{c['reason']}; {source}"
    return {"value": value, "reference": reference,
            "status": {"pass": "pass", "known_failure": "KNOWN FAILURE"}.get(status, "FAIL"),
            "source": source}


def scan_runs(out: str | os.PathLike[str]) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """(payloads of the complete run folders directly below ``out``, by name; {folder: what is
    wrong} for every other folder that looks like a run: it has a metrics.json, a config.json
    or an arrays.npz). Hidden temporary folders and a sweep's ``sweep`` store are not runs."""
    root = Path(out)
    folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    payloads, problems = [], {}
    for f in folders:
        if f.name.startswith("."):
            continue
        why = inspect_run(f)
        if why is None:
            payloads.append(json.loads((f / "metrics.json").read_text()))
        elif any((f / name).exists() for name in ("metrics.json", "config.json", "arrays.npz")):
            problems[f.name] = why
    return payloads, problems
