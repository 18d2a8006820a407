"""Regenerate BENCHMARKS.md: every table, figure and number in it, measured on this machine.

Usage (from the project's folder)::

    python -m bench [--data ../shared/data] [--quick] [--only SECTION ...] [--out BENCHMARKS.md] [--dir bench]

Each section measures, stores its raw results in ``DIR/results/SECTION.json``
(with its date and machine) and writes its plots to ``DIR/figures``; the page
is then assembled from the stored results of every section. ``--only``
measures the named sections again and keeps the others' stored results (each
section's header gives its own date). ``--quick`` runs every section small
(a few shapes, seeds and samples) into ``build/bench-quick`` unless told
otherwise: it checks that the benchmark code works, its numbers are not the
benchmark. Sections whose data is absent say so and are skipped.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ._common import DEFAULT_DATA, ROOT, Context, machine, progress

#: the page's sections, in order: (module, title)
SECTIONS = [
    ("distances", "Distances"),
    ("coarse", "Distances on a coarser mesh: fast marching at the samples' resolution"),
    ("speed", "Speed"),
    ("processes", "Speed as a user times it: whole processes"),
    ("batch", "Collections on Dask: throughput against a loop of processes"),
    ("scenes", "Quality on generated scenes"),
    ("features", "Against ground truth: symmetric feature points"),
    ("kids", "Against ground truth: the KIDS dense symmetry map"),
    ("composites", "Composite scenes from real shapes"),
    ("noise", "Vertex noise"),
    ("preprocessing", "Pre-processing of meshes: repair, fusing, voxelising"),
    ("maps", "Self-maps against ground truth, beside a functional-map baseline"),
    ("poses", "Self-maps on poses no choice was made on"),
    ("levels", "Every level of symmetry: the compact result on held-out scenes"),
    ("boundaries", "Crisp domains: the segmentation enhancement against human cuts"),
    ("segmentation", "Symmetry-driven hierarchical segmentation on the Princeton benchmark"),
    ("ablations", "Ablations"),
]
NAMES = [name for name, _ in SECTIONS]


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _commit() -> str | None:
    """The commit measured (with "+changes" when src/ or bench/ differ from it), or None outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src", "bench/*.py"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+changes" if dirty else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("INTRINSYM_DATA", str(DEFAULT_DATA)),
                    help="the shared data folder (default ../shared/data or $INTRINSYM_DATA)")
    ap.add_argument("--quick", action="store_true", help="every section small: checks the code, in minutes")
    ap.add_argument("--only", nargs="+", choices=NAMES, metavar="SECTION",
                    help=f"measure only these ({', '.join(NAMES)}); the others' stored results are kept")
    ap.add_argument("--out", help="the page (default BENCHMARKS.md; build/bench-quick/BENCHMARKS.md with --quick)")
    ap.add_argument("--dir", help="results and figures (default bench; build/bench-quick with --quick)")
    ap.add_argument("--assemble", action="store_true",
                    help="measure nothing: rebuild the page from the stored results")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    quick_dir = ROOT / "build" / "bench-quick"
    out = Path(args.out) if args.out else (quick_dir / "BENCHMARKS.md" if args.quick else ROOT / "BENCHMARKS.md")
    base = Path(args.dir) if args.dir else (quick_dir if args.quick else ROOT / "bench")
    results_dir, figures = base / "results", base / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    ctx = Context(data=Path(args.data), figures=figures, quick=args.quick, seed=args.seed)

    from intrinsym import _log

    _log.set_progress(False)
    command = " ".join(["python -m bench"] + list(sys.argv[1:] if argv is None else argv))
    todo = [] if args.assemble else (args.only or NAMES)
    # a cache of this run's own: nothing computed before it is reused
    cache = tempfile.TemporaryDirectory(prefix="intrinsym-bench-cache-")
    os.environ["INTRINSYM_CACHE_DIR"] = cache.name
    commit = _commit()
    t_all = time.perf_counter()
    for name in todo:
        progress(f"section {name}")
        t = time.perf_counter()
        mod = importlib.import_module(f"bench.{name}")
        res = mod.run(ctx)
        res["_meta"] = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine(),
                        "commit": commit,
                        "command": command, "seconds": round(time.perf_counter() - t, 1),
                        "quick": args.quick, "data_present": ctx.data.exists()}
        _write_atomic(results_dir / f"{name}.json", json.dumps(res, indent=1, default=_jsonable))
        progress(f"section {name}: {time.perf_counter() - t:.0f} s")
    cache.cleanup()
    page = _page(ctx, results_dir, out, time.perf_counter() - t_all, todo)
    _write_atomic(out, page)
    progress(f"wrote {out}")
    return 0


def _jsonable(x):
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON: {type(x).__name__}")


def _page(ctx: Context, results_dir: Path, out: Path, seconds: float, measured) -> str:
    lines = ["# Benchmarks", "",
             "Generated by `python -m bench` (this file is its output: edit `bench/`, not this page). "
             "Every number below was measured by that command on the machine named in its section's header; "
             "raw results are in `bench/results/*.json`, plots in `bench/figures/`. "
             "Times are wall-clock seconds with numba already compiled.", ""]
    if ctx.quick:
        lines += ["**Quick run** (`--quick`): every section shrunk to check the benchmark code; these numbers "
                  "are not the benchmark.", ""]
    if measured:
        lines += [f"Last run: sections {', '.join(measured)} in {seconds / 60:.1f} min.", ""]
    for name, title in SECTIONS:
        path = results_dir / f"{name}.json"
        lines += [f"## {title}", ""]
        if not path.exists():
            lines += ["Not measured yet.", ""]
            continue
        res = json.loads(path.read_text())
        meta = res.pop("_meta", {})
        at = f" at commit {meta['commit']}" if meta.get("commit") else ""
        lines += [f"*Measured {meta.get('date', '?')}{at} on {meta.get('machine', '?')}, by `{meta.get('command', '?')}` "
                  f"({meta.get('seconds', 0) / 60:.1f} min).*", ""]
        mod = importlib.import_module(f"bench.{name}")
        lines += [mod.render(res, ctx, Path(os.path.relpath(ctx.figures, out.parent))).rstrip(), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
