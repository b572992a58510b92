"""Command-line program: ``adpkit list | run | reproduce | report | sweep``.

A thin layer over :mod:`adpkit.reproductions`; every number it prints comes from a run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from pathlib import Path

from adpkit.errors import AdpkitError


def _parse_sets(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        if "=" not in item:
            raise AdpkitError(f"--set takes key=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = value
    return out


def _cmd_list(args: argparse.Namespace) -> int:
    from adpkit.reproductions import registry

    reg = registry()
    width = max(len(n) for n in reg) if reg else 0
    for name, exp in reg.items():
        print(f"{name:<{width}}  {exp.description}")
    return 0


def _print_checks(record) -> None:  # type: ignore[no-untyped-def]
    for n in record.result.notes:
        print(f"  note: {n}")
    for c in record.checks:
        if c.status == "skipped":
            print(f"  SKIPPED  {c.metric}: not run: {c.reason}")
        elif c.status == "known_failure":
            value = (f"holds on {100 * c.value:.0f} % of {len(c.seeds)} seeds"
                     if c.pass_rate is not None else f"= {c.value:.6g}")
            print(f"  KNOWN FAILURE  {c.metric} {value}: {c.reason}")
        elif c.pass_rate is not None:
            print(f"  {c.status.upper() if c.status == 'fail' else c.status}  {c.metric}: "
                  f"holds on {100 * c.value:.0f} % of {len(c.seeds)} seeds ({c.tolerance})")
        else:
            status = "pass" if c.passed else "FAIL"
            print(f"  {status}  {c.metric} = {c.value:.6g}  "
                  f"(reference {c.reference:.6g} {c.tolerance})")


def _verdict(record) -> str:  # type: ignore[no-untyped-def]
    text = "all checks pass" if record.passed else f"{record.n_failed} CHECK(S) FAIL"
    if record.n_known_failures:
        text += f", {record.n_known_failures} KNOWN FAILURE(S)"
    if record.n_skipped:
        text += f", {record.n_skipped} SKIPPED"
    return text


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _cmd_run(args: argparse.Namespace) -> int:
    from adpkit.reproductions import get_experiment
    from adpkit.reproductions._runner import metrics_payload
    from adpkit.sweep import run_with_seeds

    exp = get_experiment(args.name)
    overrides = _parse_sets(args.set)
    exp.make_config(quick=args.quick, overrides=overrides)  # bad --set fails before any work
    out = None if args.no_write else Path(args.out)
    if not args.json:
        print(f"running {exp.name}{' (quick)' if args.quick else ''} ...", file=sys.stderr)
    record = run_with_seeds(exp.name, quick=args.quick, out=out, overrides=overrides,
                            seed=args.seed, force=args.force, engine=args.engine,
                            workers=args.workers, figures=not args.no_plots,
                            log=None if args.json else _log)
    if args.json:
        print(json.dumps(metrics_payload(record)))
    else:
        print(f"{exp.name}: {_verdict(record)} ({record.seconds:.1f}s)")
        _print_checks(record)
        for k, v in record.result.metrics.items():
            print(f"  {k} = {v}")
        if record.folder is not None:
            print(f"results written to {record.folder}")
    return 0 if record.passed or args.allow_failures else 1


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from adpkit.report import write_report
    from adpkit.reproductions import registry
    from adpkit.reproductions._runner import (
        RunRecord,
        is_complete_run,
        metrics_payload,
        summary_markdown,
        write_text_atomic,
    )
    from adpkit.sweep import run_with_seeds

    reg = registry()
    names = args.only or list(reg)
    for n in names:
        if n not in reg:
            print(f"error: unknown experiment {n!r}; registered: {', '.join(reg)}", file=sys.stderr)
            return 2
    overrides = _parse_sets(args.set)
    if overrides and len(names) != 1:
        print("error: --set applies to one experiment: name it with --only NAME",
              file=sys.stderr)
        return 2
    for n in names:
        reg[n].make_config(quick=args.quick, overrides=overrides)  # bad --set: before any work
    out = Path(args.out)
    existing = [n for n in names if is_complete_run(out / n)]
    if existing and not args.force:
        print(
            f"error: {out} already holds complete runs of {', '.join(existing)}; pass --force to "
            "replace the files those runs wrote (your own files are kept), or choose another "
            "--out. Nothing was computed.",
            file=sys.stderr,
        )
        return 2
    summary = out / "summary.md"
    records: list[RunRecord] = []
    failures: dict[str, str] = {}

    def write_summary(pending: list[str]) -> None:
        # the run folders' own metrics.json (with their file lists), as `adpkit report` reads
        payloads = [json.loads((r.folder / "metrics.json").read_text()) if r.folder
                    else metrics_payload(r) for r in records]
        write_text_atomic(summary, summary_markdown(payloads, failures, pending=pending))
        write_report(out, payloads, failures, pending=pending)

    write_summary(names)  # until the last experiment ends, the summary says INCOMPLETE
    t_all = time.perf_counter()
    for i, name in enumerate(names, 1):
        print(f"[{i}/{len(names)}] {name} ...", file=sys.stderr, flush=True)
        try:
            rec = run_with_seeds(name, quick=args.quick, out=out, seed=args.seed,
                                 overrides=overrides,
                                 force=args.force, engine=args.engine, workers=args.workers,
                                 figures=not args.no_plots, log=_log)
        except Exception as exc:  # one failing experiment must not lose the others' results
            failures[name] = f"{type(exc).__name__}: {exc}".replace("|", "/").replace("\n", " ")
            print(f"[{i}/{len(names)}] {name} FAILED: {failures[name]}", file=sys.stderr)
            if args.verbose:
                traceback.print_exc()
        else:
            records.append(rec)
            print(f"[{i}/{len(names)}] {name}: {_verdict(rec)} ({rec.seconds:.1f}s)",
                  file=sys.stderr, flush=True)
        write_summary(names[i:])
    n_fail = sum(not r.passed for r in records) + len(failures)
    n_skip = sum(r.n_skipped for r in records)
    n_known = sum(r.n_known_failures for r in records)
    print(
        f"{len(records) + len(failures)} experiments in {time.perf_counter() - t_all:.1f}s, "
        f"{n_fail} with failing checks or errors, {n_skip} checks skipped, {n_known} known "
        "failures (claims not reproduced: see report.html)"
    )
    print(f"results: {out.resolve()}/<experiment>/")
    print(f"summary: {summary.resolve()}")
    print(f"report:  {(out / 'report.html').resolve()}")
    return 1 if (n_fail and not args.allow_failures) else 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from adpkit.sweep import parse_grid, parse_seeds, run_sweep

    table = run_sweep(
        args.name,
        parse_grid(args.grid),
        parse_seeds(args.seeds),
        args.out,
        quick=args.quick,
        engine=args.engine,
        workers=args.workers,
        scheduler=args.scheduler,
        plots=args.plots,
        log=lambda msg: print(msg, file=sys.stderr, flush=True),
    )
    print(f"sweep table: {table.path.resolve()} ({table.n_ok} run, {table.n_errors} failed, "
          f"{table.n_elsewhere} running elsewhere)")
    return 1 if table.n_errors else 0


def _cmd_report(args: argparse.Namespace) -> int:
    from adpkit.report import write_report
    from adpkit.reproductions._runner import scan_runs, summary_markdown, write_text_atomic

    out = Path(args.out)
    payloads, problems = scan_runs(out)
    for name, why in problems.items():
        print(f"error: run folder {out / name}: {why}", file=sys.stderr)
    if not payloads:
        print(f"error: no complete run folders in {out}", file=sys.stderr)
        return 2
    summary = out / "summary.md"
    write_text_atomic(summary, summary_markdown(payloads, {}, problems=problems))
    report = write_report(out, payloads, {}, problems=problems)
    print(f"{len(payloads)} runs; summary: {summary.resolve()}  report: {report.resolve()}")
    if problems:
        print(f"{len(problems)} run folder(s) left out as corrupt or incomplete: "
              f"{', '.join(problems)}", file=sys.stderr)
        return 1
    return 0


def _exit_code_options(s: argparse.ArgumentParser) -> None:
    s.add_argument("--allow-failures", action="store_true",
                   help="exit 0 even when a check fails (the default exits 1)")
    # strict is the default; --strict is still accepted for old scripts
    s.add_argument("--strict", action="store_true", help=argparse.SUPPRESS)
    s.add_argument("--engine", default="serial", choices=["serial", "processes", "dask"],
                   help="how the extra seeds of pass-rate checks run")
    s.add_argument("--workers", type=int, default=2,
                   help="workers for --engine processes/dask")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="adpkit", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("list", help="registered experiments with one-line descriptions")
    s.set_defaults(func=_cmd_list)

    s = sub.add_parser("run", help="run one experiment and write its folder")
    s.add_argument("name")
    s.add_argument("--quick", action="store_true", help="short settings for a fast check")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", default="results")
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field (repeatable)",
    )
    s.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    s.add_argument("--no-write", action="store_true", help="do not write a run folder")
    s.add_argument("--no-plots", action="store_true", help="skip the figures")
    _exit_code_options(s)
    s.add_argument("--force", action="store_true",
                   help="replace an existing complete run (only the files it wrote)")
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser("reproduce", help="run every registered experiment and write summary.md")
    s.add_argument("--quick", action="store_true")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", default="results")
    s.add_argument("--only", nargs="+", metavar="NAME", help="run only these experiments")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field of the one experiment named by --only")
    s.add_argument("--no-plots", action="store_true")
    _exit_code_options(s)
    s.add_argument("--verbose", action="store_true", help="print tracebacks of failures")
    s.add_argument("--force", action="store_true",
                   help="replace existing complete runs (only the files they wrote)")
    s.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("report", help="rebuild summary.md from the complete run folders in --out")
    s.add_argument("--out", default="results")
    s.set_defaults(func=_cmd_report)

    s = sub.add_parser("sweep", help="run an experiment over a grid and seeds (resumable)")
    s.add_argument("name")
    s.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                   help="values of one config field (repeatable; product over keys)")
    s.add_argument("--seeds", default="0", help="e.g. 0-4 or 1,5,9")
    s.add_argument("--quick", action="store_true")
    s.add_argument("--out", default="results")
    s.add_argument("--engine", default="serial", choices=["serial", "processes", "dask"])
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    s.add_argument("--plots", action="store_true", help="write figures for every point")
    s.set_defaults(func=_cmd_sweep)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except AdpkitError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
