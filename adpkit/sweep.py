"""Parameter sweeps over many runs of one experiment, resumable, serial or parallel.

A sweep is the Cartesian product of ``--grid key=v1,v2,...`` values and seeds. Values are parsed
by the Config field's type and de-duplicated (0.1, 0.10 and 1e-1 are one point, labelled by its
canonical JSON text); seeds are validated and de-duplicated. Each point is written as its own
complete run folder ``OUT/<experiment>/sweep/<key=value,...,seed=N>/`` (``sweep-quick`` for a
``--quick`` sweep, so quick points never stand in for full ones) by the atomic writer of
:mod:`adpkit.reproductions._runner`, which also records the point in its metrics.json.

- **Claims.** A point is claimed (the run folder's lock) before it runs and for as long as it
  runs, and is skipped if it is complete once claimed; a point whose lock another process holds
  (an orphaned worker of a killed sweep still finishing it) is skipped and reported as running
  elsewhere. So a resumed sweep never runs a point twice at the same time and never reruns a
  finished one.
- **Failures.** A point that raises is recorded (``OUT/<experiment>/sweep/errors/<label>.json``:
  the error and its message) and the sweep goes on; a resumed sweep retries it (and removes the
  record once it succeeds). :func:`run_sweep` returns the table; the CLI exits 1 when any point
  failed.
- **The table.** ``sweep.csv`` (one row per point: parameters, seed, status, error message,
  metrics, passed) is rebuilt atomically from every complete point in the store and every
  recorded error, not only this invocation's points.
- **Workers die with the parent.** Process-pool and LocalCluster workers are bound to the
  sweep's process (Linux ``PR_SET_PDEATHSIG``): a SIGKILLed sweep leaves no worker running.

Engines: ``"serial"``; ``"processes"`` (concurrent.futures on this machine); ``"dask"``
(dask.distributed: a ``LocalCluster`` by default, or a running scheduler at ``scheduler``),
which needs the ``distributed`` extra.
"""

from __future__ import annotations

import csv
import ctypes
import io
import itertools
import json
import os
import signal
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from adpkit._progress import progress
from adpkit._validation import check_option
from adpkit.errors import (
    InvalidParameterError,
    RunFolderBusyError,
    UnknownOptionError,
    missing_dependency,
)
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import (
    RunRecord,
    SeedMetrics,
    claim_run_folder,
    is_complete_run,
    run_experiment,
    write_text_atomic,
)
from adpkit.reproductions.base import parse_value

Engine = Literal["serial", "processes", "dask"]
ENGINES = ("serial", "processes", "dask")


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: ``--set`` overrides (canonical text) and a seed."""

    overrides: tuple[tuple[str, str], ...]
    seed: int

    @property
    def label(self) -> str:
        parts = [f"{k}={_safe(v)}" for k, v in self.overrides] + [f"seed={self.seed}"]
        return ",".join(parts)


@dataclass(frozen=True)
class SweepTable:
    """Where a sweep's table is, and how its points ended."""

    path: Path
    n_ok: int
    n_errors: int
    n_elsewhere: int


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-._" else "_" for c in text)


def sweep_points(grid: Mapping[str, Sequence[str]], seeds: Iterable[int]) -> list[SweepPoint]:
    """Cartesian product of the grid values (in key order) and the seeds."""
    keys = list(grid)
    combos = itertools.product(*(list(grid[k]) for k in keys)) if keys else [()]
    return [
        SweepPoint(tuple(zip(keys, combo, strict=True)), int(s))
        for combo in combos
        for s in seeds
    ]


def canonical_grid(name: str, grid: Mapping[str, Sequence[str]]) -> dict[str, list[str]]:
    """Each value parsed by its Config field type, as canonical JSON text, duplicates dropped.

    Unknown keys and ill-typed values raise :class:`UnknownOptionError`; an empty value list
    raises :class:`InvalidParameterError`.
    """
    exp = get_experiment(name)
    out: dict[str, list[str]] = {}
    for key, values in grid.items():
        if not values:
            raise InvalidParameterError(f"--grid {key}= has no values")
        canon: list[str] = []
        for text in values:
            value = parse_value(exp.config_type, key, text)
            c = value if isinstance(value, str) else json.dumps(
                list(value) if isinstance(value, tuple) else value
            )
            if c not in canon:
                canon.append(c)
        out[key] = canon
    return out


def _die_with_parent() -> None:
    """Ask the kernel to SIGKILL this worker when its parent dies (Linux; elsewhere a no-op)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return
    pr_set_pdeathsig = 1
    libc.prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() == 1:  # the parent died before the call took effect
        os._exit(1)


def store_name(quick: bool) -> str:
    """The folder below ``OUT/<experiment>/`` that holds a sweep's points."""
    return "sweep-quick" if quick else "sweep"


def _run_point(name: str, quick: bool, point: SweepPoint, folder: str, plots: bool,
               rerun: bool = False) -> str:
    """Claim, run and write one point in any process: "ok", "complete" (finished meanwhile),
    "elsewhere" (another process holds it) or "error: <type>: <message>". ``rerun``: replace
    a complete point (``--force``) instead of keeping it."""
    exp = get_experiment(name)
    errors = Path(folder).parent / "errors"
    try:
        with claim_run_folder(folder, force=True):  # force: a finished point is skipped below
            if is_complete_run(folder) and not rerun:
                return "complete"
            config = exp.make_config(quick=quick, overrides=dict(point.overrides))
            meta = {"sweep_point": {"overrides": dict(point.overrides), "seed": point.seed}}
            run_experiment(exp, config, seed=point.seed, figures=plots, folder=folder, meta=meta)
    except RunFolderBusyError:
        return "elsewhere"
    except Exception as exc:  # a failing point is recorded; the sweep goes on
        return _record_error(errors, point, exc)
    (errors / f"{point.label}.json").unlink(missing_ok=True)  # adpkit wrote it: retried fine
    return "ok"


def _record_error(errors: Path, point: SweepPoint, exc: BaseException) -> str:
    message = f"{type(exc).__name__}: {exc}"
    write_text_atomic(errors / f"{point.label}.json", json.dumps({
        "overrides": dict(point.overrides), "seed": point.seed, "error": message,
    }))
    return f"error: {message}"


def run_sweep(
    name: str,
    grid: Mapping[str, Sequence[str]],
    seeds: Iterable[int],
    out: str | Path,
    *,
    quick: bool = False,
    engine: Engine = "serial",
    workers: int = 2,
    scheduler: str | None = None,
    plots: bool = False,
    log: Any = None,
    force: bool = False,
) -> SweepTable:
    """Run (or resume) a sweep of experiment ``name``; returns its :class:`SweepTable`.

    Points whose folder is already complete are skipped, never rerun, unless ``force`` (then
    every point is run again and replaces its folder). Invalid grid keys or values, seeds and
    worker counts are refused before anything runs.
    """
    check_option("engine", engine, ENGINES)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidParameterError(f"workers must be an integer >= 1, got {workers!r}")
    seed_list = _unique_seeds(seeds)
    exp = get_experiment(name)
    points = sweep_points(canonical_grid(name, grid), seed_list)
    for p in points:  # validate every override up front
        exp.make_config(quick=quick, overrides=dict(p.overrides))
    root = Path(out) / name / store_name(quick)
    todo = [p for p in points if force or not is_complete_run(root / p.label)]
    say = log or (lambda msg: None)
    say(f"sweep {name}: {len(points)} points, {len(points) - len(todo)} already complete, "
        f"{len(todo)} to run on engine {engine!r}")
    outcome: dict[str, str] = {}

    def done(i: int, p: SweepPoint, status: str) -> None:
        outcome[p.label] = status
        say(f"[{i}/{len(todo)}] {p.label} {status}")

    args = [(name, quick, p, str(root / p.label), plots, force) for p in todo]
    if engine == "serial":
        pairs = zip(args, todo, strict=True)
        for i, (a, p) in enumerate(progress(pairs, total=len(todo), desc=name), 1):
            done(i, p, _run_point(*a))
    elif engine == "processes":
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, initializer=_die_with_parent) as pool:
            futs = {pool.submit(_run_point, *a): p for a, p in zip(args, todo, strict=True)}
            for i, f in enumerate(as_completed(futs), 1):
                done(i, futs[f], f.result())
    else:
        try:
            from dask.distributed import Client, LocalCluster
            from dask.distributed import as_completed as dask_completed
        except ImportError as exc:
            raise missing_dependency("dask[distributed]", "distributed") from exc
        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        client = Client(scheduler or cluster)
        try:
            if cluster is not None:
                client.run(_die_with_parent)
            dask_futs = [client.submit(_run_point, *a, pure=False) for a in args]
            labels = {df.key: p for df, p in zip(dask_futs, todo, strict=True)}
            for i, df in enumerate(dask_completed(dask_futs), 1):
                done(i, labels[df.key], df.result())
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    path = _write_table(root)
    n_err = sum(s.startswith("error") for s in outcome.values())
    n_else = sum(s == "elsewhere" for s in outcome.values())
    return SweepTable(path, len(outcome) - n_err - n_else, n_err, n_else)


def _write_table(root: Path) -> Path:
    """sweep.csv from every complete point below ``root`` and every recorded error."""
    rows: list[dict[str, Any]] = []
    folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    for folder in folders:
        if not is_complete_run(folder):
            continue
        payload = json.loads((folder / "metrics.json").read_text())
        point = payload.get("meta", {}).get("sweep_point")
        if point is None:
            continue
        row: dict[str, Any] = dict(point["overrides"])
        row.update(seed=point["seed"], status="ok", error="")
        row.update(payload["metrics"])
        row["passed"] = payload["passed"]
        rows.append(row)
    errors = root / "errors"
    for rec in sorted(errors.glob("*.json")) if errors.is_dir() else []:
        try:
            err = json.loads(rec.read_text())
        except (OSError, ValueError):
            continue
        if is_complete_run(root / rec.stem):
            continue
        rows.append(dict(err["overrides"]) | {"seed": err["seed"], "status": "error",
                                              "error": err["error"]})
    columns: list[str] = []
    for r in rows:
        columns += [c for c in r if c not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    path = root / "sweep.csv"
    write_text_atomic(path, buf.getvalue())
    return path


def run_with_seeds(
    name: str,
    *,
    quick: bool,
    out: str | Path | None,
    overrides: Mapping[str, str] | None = None,
    seed: int = 0,
    force: bool = False,
    engine: Engine = "serial",
    workers: int = 1,
    figures: bool = True,
    log: Any = None,
) -> RunRecord:
    """Run experiment ``name`` at ``seed`` into ``out/<name>`` and judge its ``pass_rate``
    checks over ``exp.n_seeds(quick)`` seeds: ``seed`` and the next ones.

    The other seeds run as a sweep (same ``overrides``; store ``out/<name>/sweep[-quick]/``), so
    an interrupted run resumes them without redoing finished seeds; ``force`` reruns them. A
    seed that raised counts as failing its checks. With ``out=None`` nothing is written and the
    other seeds run in memory. An experiment without pass-rate checks runs once.
    """
    exp = get_experiment(name)
    config = exp.make_config(quick=quick, overrides=overrides)
    seeds = list(range(seed + 1, seed + exp.n_seeds(quick)))

    def other_seeds() -> SeedMetrics:
        if not seeds:
            return []
        if out is None:
            return [(s, _metrics_or_empty(exp, config, s)) for s in seeds]
        grid = {k: [v] for k, v in (overrides or {}).items()}
        run_sweep(name, grid, seeds, out, quick=quick, engine=engine, workers=workers,
                  force=force, log=log)
        root = Path(out) / name / store_name(quick)
        result: SeedMetrics = []
        for p in sweep_points(canonical_grid(name, grid), seeds):
            folder = root / p.label
            metrics = (json.loads((folder / "metrics.json").read_text())["metrics"]
                       if is_complete_run(folder) else {})
            result.append((p.seed, metrics))
        return result

    return run_experiment(exp, config, seed=seed, out=out, figures=figures, force=force,
                          other_seeds=other_seeds)


def _metrics_or_empty(exp: Any, config: Any, seed: int) -> dict[str, float]:
    import numpy as np

    try:
        return dict(exp.run(config, np.random.default_rng(seed)).metrics)
    except Exception:  # a seed that raises fails its checks (missing metrics)
        return {}


def parse_grid(items: Sequence[str]) -> dict[str, list[str]]:
    """``["a=1,2", "b=x"]`` -> ``{"a": ["1", "2"], "b": ["x"]}`` (JSON lists use ';' between).

    A key given twice is refused.
    """
    grid: dict[str, list[str]] = {}
    for item in items:
        if "=" not in item:
            raise UnknownOptionError(f"--grid takes key=v1,v2,..., got {item!r}")
        key, values = item.split("=", 1)
        key = key.strip()
        if key in grid:
            raise InvalidParameterError(f"--grid {key} is given twice; list its values once")
        sep = ";" if values.strip().startswith("[") else ","
        grid[key] = [v for v in values.split(sep) if v != ""]
    return grid


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"1,5,9"`` -> [1, 5, 9]; duplicates dropped.

    An empty or reversed range (``5-2``), a negative or non-integer seed is refused.
    """
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part[1:]:
                a, b = (int(v) for v in part.split("-", 1))
                if b < a:
                    raise InvalidParameterError(
                        f"--seeds range {part!r} is empty (the end is below the start)"
                    )
                out += list(range(a, b + 1))
            else:
                out.append(int(part))
        except ValueError as exc:
            raise InvalidParameterError(f"--seeds takes integers and ranges, got {part!r}") \
                from exc
    return _unique_seeds(out)


def _unique_seeds(seeds: Iterable[int]) -> list[int]:
    out: list[int] = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise InvalidParameterError(f"seeds must be integers >= 0, got {s!r}")
        if s not in out:
            out.append(s)
    if not out:
        raise InvalidParameterError("no seeds given")
    return out
