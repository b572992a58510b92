"""Parameter sweeps over many runs of one experiment, resumable, serial or parallel.

A sweep is the Cartesian product of ``--grid key=v1,v2,...`` values and seeds. Each point is
written as its own complete run folder ``OUT/<experiment>/sweep/<key=value,...,seed=N>/`` by the
atomic writer of :mod:`adpkit.reproductions._runner`, so a killed sweep leaves only finished points
(and hidden partial folders), and a resumed sweep skips every point whose folder is complete.
The table ``sweep.csv`` (one row per finished point: parameters, seed, metrics, passed) is
rewritten atomically at the end.

Engines: ``"serial"``; ``"processes"`` (concurrent.futures on this machine); ``"dask"``
(dask.distributed: a ``LocalCluster`` by default, or a running scheduler at ``scheduler``),
which needs the ``distributed`` extra.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from adpkit._progress import progress
from adpkit._validation import check_option
from adpkit.errors import UnknownOptionError, missing_dependency
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import is_complete_run, run_experiment, write_text_atomic

Engine = Literal["serial", "processes", "dask"]
ENGINES = ("serial", "processes", "dask")


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: ``--set`` overrides (as text) and a seed."""

    overrides: tuple[tuple[str, str], ...]
    seed: int

    @property
    def label(self) -> str:
        parts = [f"{k}={_safe(v)}" for k, v in self.overrides] + [f"seed={self.seed}"]
        return ",".join(parts)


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


def _run_point(name: str, quick: bool, point: SweepPoint, folder: str, plots: bool) -> str:
    """Run one point in any process and write its folder; returns the folder path."""
    exp = get_experiment(name)
    config = exp.make_config(quick=quick, overrides=dict(point.overrides))
    run_experiment(exp, config, seed=point.seed, figures=plots, folder=folder)
    return folder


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
) -> Path:
    """Run (or resume) a sweep of experiment ``name``; returns the path of ``sweep.csv``.

    Points whose folder is already complete are skipped, never rerun. Invalid grid keys or values
    are refused before anything runs.
    """
    check_option("engine", engine, ENGINES)
    exp = get_experiment(name)
    points = sweep_points(grid, list(seeds))
    for p in points:  # validate every override up front
        exp.make_config(quick=quick, overrides=dict(p.overrides))
    root = Path(out) / name / "sweep"
    todo = [p for p in points if not is_complete_run(root / p.label)]
    say = log or (lambda msg: None)
    say(f"sweep {name}: {len(points)} points, {len(points) - len(todo)} already complete, "
        f"{len(todo)} to run on engine {engine!r}")

    def done(i: int, p: SweepPoint) -> None:
        say(f"[{i}/{len(todo)}] {p.label} done")

    args = [(name, quick, p, str(root / p.label), plots) for p in todo]
    if engine == "serial":
        pairs = zip(args, todo, strict=True)
        for i, (a, p) in enumerate(progress(pairs, total=len(todo), desc=name), 1):
            _run_point(*a)
            done(i, p)
    elif engine == "processes":
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(_run_point, *a): p for a, p in zip(args, todo, strict=True)}
            for i, f in enumerate(as_completed(futs), 1):
                f.result()
                done(i, futs[f])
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
            dask_futs = [client.submit(_run_point, *a, pure=False) for a in args]
            labels = {df.key: p for df, p in zip(dask_futs, todo, strict=True)}
            for i, df in enumerate(dask_completed(dask_futs), 1):
                df.result()
                done(i, labels[df.key])
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return _write_table(root, points)


def _write_table(root: Path, points: list[SweepPoint]) -> Path:
    rows: list[dict[str, Any]] = []
    for p in points:
        folder = root / p.label
        if not is_complete_run(folder):
            continue
        payload = json.loads((folder / "metrics.json").read_text())
        row: dict[str, Any] = dict(p.overrides)
        row["seed"] = p.seed
        row.update(payload["metrics"])
        row["passed"] = payload["passed"]
        rows.append(row)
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


def parse_grid(items: Sequence[str]) -> dict[str, list[str]]:
    """``["a=1,2", "b=x"]`` -> ``{"a": ["1", "2"], "b": ["x"]}`` (JSON lists use ';' between)."""
    grid: dict[str, list[str]] = {}
    for item in items:
        if "=" not in item:
            raise UnknownOptionError(f"--grid takes key=v1,v2,..., got {item!r}")
        key, values = item.split("=", 1)
        sep = ";" if values.strip().startswith("[") else ","
        grid[key.strip()] = [v for v in values.split(sep) if v != ""]
    return grid


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"1,5,9"`` -> [1, 5, 9]."""
    out: list[int] = []
    for part in text.split(","):
        if "-" in part.strip()[1:]:
            a, b = part.split("-", 1)
            out += list(range(int(a), int(b) + 1))
        elif part.strip():
            out.append(int(part))
    return out
