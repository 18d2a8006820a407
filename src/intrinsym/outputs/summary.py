"""A batch's summary: ``summary.csv``, ``summary.json`` and ``index.html`` beside the shapes' folders, and
the table printed at its end.

One row per input (shape, status, scales, symmetries, the time of every stage, the error); the
index links each shape's report (or its result.json) with its overview picture when the batch drew
figures. Each file is written to a temporary name and renamed.
"""

from __future__ import annotations

import csv
import html
import io
import json
import os
from dataclasses import asdict
from pathlib import Path

STATUSES = ("ok", "error", "skipped", "interrupted")
#: the stages in their pipeline order (a result's ``timings_s`` keys); others follow, sorted
STAGES = ("distances", "voting", "ssm", "scm", "maps", "compact", "enhance", "total")


def _stages(records) -> list[str]:
    seen = {k for r in records for k in r.timings}
    return [s for s in STAGES if s in seen] + sorted(seen - set(STAGES))


def summary_rows(run) -> list[dict]:
    """The summary's rows (CSV columns: name, input, status, kind, samples, scales, symmetries,
    ``<stage>_s`` per stage, seconds, worker, error)."""
    stages = _stages(run.records)
    rows = []
    for r in run.records:
        row = {"shape": r.name, "input": r.input, "status": r.status, "kind": r.kind, "samples": r.samples,
               "scales": r.scales, "symmetries": r.symmetries}
        row.update({f"{s}_s": (round(r.timings[s], 3) if s in r.timings else "") for s in stages})
        row.update(seconds=round(r.seconds, 3), worker=r.worker, error=r.error)
        rows.append(row)
    return rows


def _atomic_text(path: Path, text: str) -> None:
    # a name of its own (not mkstemp's): the file gets the umask's permissions, like the results
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8", newline="")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_summary(run, out) -> list[Path]:
    """``out/summary.csv``, ``out/summary.json`` and ``out/index.html`` of a :class:`~intrinsym.batch.BatchRun`."""
    out = Path(out)
    rows = summary_rows(run)
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    counts = {s: run.count(s) for s in STATUSES}
    doc = {"format": "intrinsym/batch@1", "seconds": run.seconds, "cluster": run.cluster, "counts": counts,
           "shapes": [{**asdict(r), "notes": list(r.notes)} for r in run.records]}
    written = [out / "summary.csv", out / "summary.json", out / "index.html"]
    _atomic_text(written[0], buf.getvalue())
    _atomic_text(written[1], json.dumps(doc, indent=1))
    _atomic_text(written[2], index_html(run, out))
    return written


def index_html(run, out: Path) -> str:
    """A page with one row per shape: its overview picture, status, counts, time and a link to its report."""
    e = html.escape
    cells = []
    for r in run.records:
        folder = out / r.name
        target = next((f"{r.name}/{n}" for n in ("report.html", "result.json") if (folder / n).is_file()), None)
        picture = (f'<img src="{e(r.name)}/figures/overview.png" alt="overview of {e(r.name)}">'
                   if (folder / "figures" / "overview.png").is_file() else "")
        name = f'<a href="{e(target)}">{e(r.name)}</a>' if target else e(r.name)
        what = e(r.error) if r.status == "error" else (f"{r.scales} scales, {r.symmetries} symmetries"
                                                       if r.status in ("ok", "skipped") else "")
        total = r.timings.get("total")
        cells.append(f'<tr class="{e(r.status)}"><td>{name}<br><small>{e(r.input)}</small></td>'
                     f"<td>{e(r.status)}</td><td>{what}</td>"
                     f"<td>{'' if total is None else f'{total:.1f} s'}</td><td>{picture}</td></tr>")
    counts = ", ".join(f"{run.count(s)} {s}" for s in STATUSES if run.count(s))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>intrinsym batch: {len(run.records)} shapes</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }} table {{ border-collapse: collapse; }}
td, th {{ border-bottom: 1px solid #ddd; padding: 0.4em 0.8em; text-align: left; vertical-align: top; }}
img {{ max-height: 160px; max-width: 720px; }} tr.error td:nth-child(2) {{ color: #b00; font-weight: bold; }}
tr.interrupted td:nth-child(2) {{ color: #a60; }} small {{ color: #777; }}
</style></head><body>
<h1>intrinsym batch</h1>
<p>{len(run.records)} shapes: {e(counts)}; {run.seconds:.1f} s{f' on {e(run.cluster)}' if run.cluster else ''}.
Rows: <a href="summary.csv">summary.csv</a>, <a href="summary.json">summary.json</a>.</p>
<table><tr><th>shape</th><th>status</th><th>result</th><th>detection</th><th>overview</th></tr>
{chr(10).join(cells)}
</table></body></html>
"""


def summary_text(run, folder) -> str:
    """The table printed at the end of a batch: a line per shape (errors only beyond 40 shapes), then the counts."""
    if not run.cluster:
        return f"nothing to do: all {len(run.records)} shapes in {folder} are complete (--overwrite redoes them)"
    shown = [r for r in run.records if len(run.records) <= 40 or r.status == "error"]
    width = max([len(r.name) for r in shown] + [5])
    lines = [f"{'shape':<{width}}  status       scales  symmetries  time"] if shown else []
    for r in shown:
        what = (f"{r.scales:>6}  {r.symmetries:>10}  {r.timings.get('total', r.seconds):.1f} s"
                if r.status in ("ok", "skipped") else r.error)
        lines.append(f"{r.name:<{width}}  {r.status:<11}  {what}")
    done = run.count("ok")
    rate = f" ({60 * done / run.seconds:.1f} shapes/min)" if done and run.seconds > 0 else ""
    counts = ", ".join(f"{run.count(s)} {s}" for s in STATUSES if run.count(s))
    lines.append(f"{len(run.records)} shapes: {counts} in {run.seconds:.1f} s{rate}")
    lines.append(f"wrote {folder}/<shape>/, {folder / 'summary.csv'}, summary.json, index.html")
    return "\n".join(lines)
