"""``report.html``: one self-contained page for the runs of ``adpkit reproduce`` (or ``report``).

For each experiment the page shows its source (paper, slide or figure), what the seeds report
beside what adpkit computed, the gap to the exact optimum, every check as pass, fail, skipped or
known failure (a claim not reproduced) with its reason and basis, the notes (UNKNOWN and
substituted items labelled) and the figures.
Everything is inline: the CSS, and the figures as base64 PNG ``data:`` URIs (the SVG files lie
beside the PNGs in the run folder). No script, no external resource: the page opens from a
mail attachment as well as from the run folder.

Every number on the page is printed from the run's ``metrics.json``; check rows carry
``data-experiment``, ``data-metric`` and ``data-value`` (the full-precision value) so a test can
cross-check the page against the files.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from adpkit.reproductions._runner import check_cells, write_text_atomic

#: words in a note that mark an UNKNOWN or substituted item (shown as a label)
_LABELS = (
    ("UNKNOWN", "unknown"),
    ("RECONSTRUCT", "reconstructed"),
    ("SUBSTITUT", "substitute"),
    ("UNVERIFIED", "unverified"),
    ("DERIVED", "derived"),
    ("NOT reproducible", "not reproducible"),
    ("NOT built", "not built"),
)

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1100px;
padding:1em 2em;color:#1b1b1b;line-height:1.4}
h1{font-size:1.6em} h2{margin-top:2.2em;border-bottom:2px solid #ddd;padding-bottom:.2em}
h3{font-size:1.05em;margin:1.2em 0 .4em}
table{border-collapse:collapse;width:100%;font-size:.88em;margin:.4em 0}
th,td{border:1px solid #d5d5d5;padding:.25em .45em;vertical-align:top;text-align:left}
th{background:#f3f3f3} td.num{font-family:ui-monospace,monospace;white-space:nowrap}
.pass{background:#e3f5e1;color:#145214;font-weight:600}
.fail{background:#fde2e1;color:#8a1010;font-weight:700}
.skipped{background:#fff3cd;color:#6b4e00;font-weight:700}
.known{background:#f0e0f7;color:#5a1470;font-weight:700}
.banner{padding:.6em 1em;border-radius:4px;margin:.6em 0}
.label{display:inline-block;font-size:.75em;font-weight:700;padding:0 .4em;margin-right:.3em;
border-radius:3px;background:#6b4e00;color:#fff;text-transform:uppercase}
figure{display:inline-block;margin:.5em;max-width:min(100%,520px);vertical-align:top}
figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.8em;color:#555}
.toc td{border:none;padding:.1em .6em}
"""


def _esc(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _num(value: Any) -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return _esc(value)
    if isinstance(value, bool):
        return str(value).lower()
    return f"{v:.6g}" if math.isfinite(v) else _esc(str(v))


def _labelled(note: str) -> str:
    tags = [label for word, label in _LABELS if word in note]
    spans = "".join(f'<span class="label">{_esc(t)}</span>' for t in tags)
    return spans + _esc(note)


def _image(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{_esc(path.stem)}">'
            f"<figcaption>{_esc(path.stem)} (vector: {_esc(path.stem)}.svg in the run folder)"
            "</figcaption></figure>")


def _status_of(payload: Mapping[str, Any]) -> str:
    checks = payload.get("checks", [])
    if any((c.get("status") or ("pass" if c["passed"] else "fail")) == "fail" for c in checks):
        return "fail"
    if any(c.get("status") == "known_failure" for c in checks):
        return "known"
    if any(c.get("status") == "skipped" for c in checks):
        return "skipped"
    return "pass"


def _experiment_section(out: Path, p: Mapping[str, Any]) -> str:
    name = str(p["experiment"])
    about = p.get("about") or {}
    metrics = p.get("metrics", {})
    status = _status_of(p)
    n_fail = sum(check_cells(c)["status"] == "FAIL" for c in p["checks"])
    n_skip = sum(check_cells(c)["status"] == "SKIPPED" for c in p["checks"])
    n_known = sum(check_cells(c)["status"] == "KNOWN FAILURE" for c in p["checks"])
    verdict = f"{n_fail} check(s) FAIL" if n_fail else "all other checks pass"
    if not (n_fail or n_known):
        verdict = "all checks pass"
    if n_known:
        verdict += f", {n_known} KNOWN FAILURE(S): a claim not reproduced"
    if n_skip:
        verdict += f", {n_skip} SKIPPED"
    parts = [f'<section id="{_esc(name)}" data-experiment="{_esc(name)}">',
             f'<h2>{_esc(name)} <span class="{status}" data-status="{status}">'
             f"{_esc(verdict)}</span></h2>",
             f"<p>{_esc(about.get('description', ''))}</p>",
             f"<p><b>Source:</b> {_esc(about.get('source') or 'not stated')}. "
             f"Seed {_esc(p['seed'])}, {float(p['seconds']):.1f} s.</p>"]
    published = about.get("published") or []
    if published:
        parts.append("<h3>What the seeds report, and what adpkit computed</h3><table>"
                     "<tr><th>quantity</th><th>where</th><th>seeds report</th>"
                     "<th>adpkit computed</th></tr>")
        for q in published:
            metric = q.get("metric") or ""
            ours = (f'{_num(metrics[metric])} <small>({_esc(metric)})</small>'
                    if metric in metrics else "no counterpart (see the notes)")
            parts.append(f"<tr><td>{_esc(q['quantity'])}</td><td>{_esc(q.get('where', ''))}"
                         f"</td><td class=num>{_esc(q['value'])}</td><td class=num>{ours}</td>"
                         "</tr>")
        parts.append("</table>")
    gaps = about.get("gaps") or []
    if gaps:
        parts.append("<h3>Gap to the exact optimum</h3><table><tr><th>metric</th>"
                     "<th>exact optimum</th><th>value</th></tr>")
        for g in gaps:
            value = _num(metrics[g["metric"]]) if g["metric"] in metrics else "missing"
            parts.append(f"<tr><td>{_esc(g['metric'])}</td><td>{_esc(g['optimum'])}</td>"
                         f'<td class=num data-gap="{_esc(g["metric"])}">{value}</td></tr>')
        parts.append("</table>")
    parts.append("<h3>Checks</h3><table><tr><th>metric</th><th>value</th><th>reference</th>"
                 "<th>tolerance</th><th>status</th><th>basis</th><th>source / reason</th></tr>")
    if not p["checks"]:
        parts.append('<tr><td colspan=7>this experiment defines no checks</td></tr>')
    for c in p["checks"]:
        cells = check_cells(c)
        css = {"pass": "pass", "FAIL": "fail", "SKIPPED": "skipped",
               "KNOWN FAILURE": "known"}[cells["status"]]
        parts.append(
            f'<tr class="check" data-experiment="{_esc(name)}" data-metric="{_esc(c["metric"])}"'
            f' data-value="{_esc(c["value"])}" data-status="{css}">'
            f"<td>{_esc(c['metric'])}</td><td class=num>{_esc(cells['value'])}</td>"
            f"<td class=num>{_esc(cells['reference'])}</td><td>{_esc(c['tolerance'])}</td>"
            f'<td class="{css}">{_esc(cells["status"])}</td><td>{_esc(c.get("basis", ""))}</td>'
            f"<td>{_esc(cells['source'])}</td></tr>")
    parts.append("</table>")
    notes = p.get("notes") or []
    if notes:
        parts.append("<h3>Notes: substitutions and unknowns</h3><ul>")
        parts += [f"<li>{_labelled(str(n))}</li>" for n in notes]
        parts.append("</ul>")
    pngs = [out / name / f for f in p.get("files", []) if str(f).endswith(".png")]
    pngs = [f for f in pngs if f.is_file()]
    if pngs:
        parts.append("<h3>Figures</h3>")
        parts += [_image(f) for f in pngs]
    with_metrics = "".join(f"<tr><td>{_esc(k)}</td><td class=num>{_num(v)}</td></tr>"
                           for k, v in metrics.items())
    parts.append(f"<details><summary>all metrics ({len(metrics)})</summary><table>"
                 f"{with_metrics}</table></details></section>")
    return "\n".join(parts)


def report_html(
    out: str | Path,
    payloads: Sequence[Mapping[str, Any]],
    failures: Mapping[str, str],
    *,
    pending: Sequence[str] = (),
    problems: Mapping[str, str] | None = None,
) -> str:
    """The page for ``payloads`` (metrics.json objects of the run folders below ``out``),
    ``failures`` (experiments that raised), ``pending`` (not run yet) and ``problems``
    (corrupt or incomplete folders)."""
    out = Path(out)
    problems = dict(problems or {})
    statuses = {str(p["experiment"]): _status_of(p) for p in payloads}
    n_fail = sum(s == "fail" for s in statuses.values()) + len(failures)
    n_skip = sum(check_cells(c)["status"] == "SKIPPED" for p in payloads for c in p["checks"])
    n_known = sum(check_cells(c)["status"] == "KNOWN FAILURE" for p in payloads
                  for c in p["checks"])
    head = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            "<title>adpkit reproduction report</title>", f"<style>{_CSS}</style></head><body>",
            "<h1>adpkit reproduction report</h1>"]
    if pending:
        head.append(f'<div class="banner fail" id="incomplete"><b>INCOMPLETE</b>: not run (yet): '
                    f"{_esc(', '.join(pending))}. The run was interrupted or is still going."
                    "</div>")
    verdict_css = "fail" if n_fail else ("skipped" if n_skip else "pass")
    head.append(f'<div class="banner {verdict_css}" id="verdict">{len(payloads)} experiments '
                f"run, {n_fail} with failing checks or errors, {n_skip} checks skipped, "
                f"{n_known} known failures (claims of the sources that adpkit does not "
                "reproduce; each row says why).</div>")
    for name, why in failures.items():
        head.append(f'<div class="banner fail" data-error="{_esc(name)}"><b>{_esc(name)}</b> '
                    f"raised: {_esc(why)}</div>")
    for name, why in problems.items():
        head.append(f'<div class="banner skipped"><b>{_esc(name)}</b>: run folder left out '
                    f"({_esc(why)})</div>")
    head.append('<table class="toc">')
    for name, st in statuses.items():
        head.append(f'<tr><td><a href="#{_esc(name)}">{_esc(name)}</a></td>'
                    f'<td class="{st}">{st}</td></tr>')
    head.append("</table>")
    body = [_experiment_section(out, p) for p in payloads]
    return "\n".join(head + body + ["</body></html>", ""])


def write_report(
    out: str | Path,
    payloads: Sequence[Mapping[str, Any]],
    failures: Mapping[str, str],
    *,
    pending: Sequence[str] = (),
    problems: Mapping[str, str] | None = None,
) -> Path:
    """Write ``out/report.html`` atomically (see :func:`report_html`); returns its path."""
    path = Path(out) / "report.html"
    write_text_atomic(path, report_html(out, payloads, failures, pending=pending,
                                        problems=problems))
    return path


def page_text(page: str) -> str:
    """The visible text of a report page, tags removed (for tests and plain-text previews)."""
    return html.unescape(re.sub(r"<[^>]+>", " ", page))
