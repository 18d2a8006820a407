"""Speed as a user times it: whole ``intrinsym`` processes from a shell (issue 19).

Each row is one process, ``python -m intrinsym ...`` as the command line runs it, timed from outside
(wall clock, imports, compilation, the run, writing the result folder). Beside it: the stages' own
total from its result.json (``timings_s.total``: distances to the compact result), and the rest
(wall minus stages: imports, numba loading or compiling, the labels on the whole shape with the
segmentation enhancement, the dense maps, writing), with the enhancement's and the dense maps' own
seconds from the command's log.

- *first run*: numba's cache and the distance cache in fresh folders (``NUMBA_CACHE_DIR``,
  ``INTRINSYM_CACHE_DIR``), as after a fresh install: the run finds no compiled kernel and compiles
  what it reaches while a helper process compiles the kernel list from its end
  (:func:`intrinsym.warmup.compile_ahead`); the same with ``INTRINSYM_WARMUP=0`` (no helper: each
  kernel compiled by the run when it first calls it) in the same benchmark run, for the ratio;
- *warm*: the same cache again, the distance cache off (``--no-cache``), three runs, the median;
- *every MPEG-7 class*: one silhouette of each of the 70 classes (its lowest-numbered file), one
  warm run each, ``--largest-blob`` (some have specks); the distribution and the slowest five.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ._common import ROOT, f2, progress, table

SHAPES_2D = ["2d/mpeg7/apple-1.gif", "2d/mpeg7/bat-1.gif", "2d/mpeg7/camel-1.gif", "2d/mpeg7/horse-1.gif",
             "2d/mpeg7/octopus-1.gif"]
MESH_3D = "3d/tosca/michael0.off"
MPEG7 = "2d/mpeg7"
WARM_RUNS = 3
#: in the section's text when the run kept the modules' bytecode (runs before 2026-12-23 did not)
BYTECODE = ("Every process runs without ``PYTHONDONTWRITEBYTECODE`` (which some sandboxes set): Python "
            "keeps the modules' bytecode on a user's machine.")
GOALS = {"first demo": 20.0, "overhead": 0.7, "2D": 3.0, "3D": 20.0}
#: steps of the speed reference's loop (:func:`_reference`)
REFERENCE_STEPS = 3_000_000


def _reference() -> float:
    """Seconds of a fixed pure-Python loop, this process alone: the machine's speed beside the processes.
    It varies by up to half from hour to hour here (half on 2026-12-25 between 05:45 and 07:30), so two
    runs of this section compare by their figures' ratios to it, not by their seconds."""
    t = time.perf_counter()
    total = 0
    for i in range(REFERENCE_STEPS):
        total += i
    return time.perf_counter() - t


def _run(args, env) -> dict:
    out = Path(tempfile.mkdtemp(prefix="intrinsym-proc-")) / "r"
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "intrinsym", *args, "--out", str(out), "-v"], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        return {"args": args, "error": proc.stderr.strip().splitlines()[-1:] or ["?"]}
    stages = json.loads((out / "result.json").read_text())["timings_s"]["total"]
    m = re.search(r"segmentation enhancement: .*\(([\d.]+) s\)", proc.stderr)
    dm = re.search(r"dense maps: .*\(([\d.]+) s\)", proc.stderr)
    return {"args": args, "wall": wall, "stages": stages, "rest": wall - stages,
            "enhance": float(m.group(1)) if m else None, "dense": float(dm.group(1)) if dm else None}


def _median(runs) -> dict:
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return runs[0]
    k = int(np.argsort([r["wall"] for r in ok])[len(ok) // 2])
    return {**ok[k], "walls": [r["wall"] for r in ok]}


def run(ctx) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    # as on a user's machine, Python keeps the modules' bytecode: a sandbox that forbids it compiled all
    # 63 of intrinsym's modules from source in every process (0.14 s of a 2D run)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    small = ctx.pick([], ["-n", "200"])
    reference = [_reference()]
    rows = []
    if not ctx.quick:  # compiling everything takes minutes: not in the quick check of this code
        progress("processes: demo, first run without the warmup")
        serial = {**env, "NUMBA_CACHE_DIR": tempfile.mkdtemp(prefix="intrinsym-numba-"),
                  "INTRINSYM_CACHE_DIR": tempfile.mkdtemp(prefix="intrinsym-cache-"), "INTRINSYM_WARMUP": "0"}
        rows.append({"what": "intrinsym demo, first run, INTRINSYM_WARMUP=0 (compiling in the run)",
                     "kind": "first demo serial", **_run(["demo", *small], serial)})
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="intrinsym-numba-")
        env.pop("INTRINSYM_WARMUP", None)
        first = {**env, "INTRINSYM_CACHE_DIR": tempfile.mkdtemp(prefix="intrinsym-cache-")}
        progress("processes: demo, first run")
        rows.append({"what": "intrinsym demo, first run (fresh caches: compiling as it goes, a helper ahead)",
                     "kind": "first demo", **_run(["demo", *small], first)})
    progress("processes: demo, warm")
    rows.append({"what": "intrinsym demo", "kind": "demo",
                 **_median([_run(["demo", "--no-cache", *small], env) for _ in range(ctx.pick(WARM_RUNS, 1))])})
    for rel in ctx.pick(SHAPES_2D, []):
        if ctx.has(rel):
            progress(f"processes: {rel}")
            rows.append({"what": f"intrinsym detect {rel} -n 500", "kind": "2D",
                         **_median([_run(["detect", str(ctx.path(rel)), "-n", "500", "--no-cache"], env)
                                    for _ in range(WARM_RUNS)])})
    if not ctx.quick and ctx.has(MESH_3D):
        # the demo and the silhouettes are 2D: the first mesh compiles the 3D kernels
        for what, kind, extra in (("first 3D run", "first 3D", []), ("again", "3D", []),
                                  ("again, --method fmm-coarse", "3D coarse", ["--method", "fmm-coarse"])):
            progress(f"processes: {MESH_3D}, {what}")
            rows.append({"what": f"intrinsym detect {MESH_3D}, {what}", "kind": kind,
                         **_run(["detect", str(ctx.path(MESH_3D)), "--no-cache", *extra], env)})
    classes = []
    if ctx.has(MPEG7):
        first = {}  # each class's lowest-numbered file (some number theirs 01, 02, ...)
        for path in sorted(ctx.path(MPEG7).glob("*.gif"), key=lambda p: int(p.stem.rsplit("-", 1)[1])):
            first.setdefault(path.stem.rsplit("-", 1)[0], path)
        names = sorted(first)
        for name in ctx.pick(names, names[:2]):
            progress(f"processes: every class, {name}")
            classes.append({"class": name, "file": first[name].name,
                            **_run(["detect", str(first[name]), "-n", "500", "--no-cache", "--largest-blob"], env)})
    reference.append(_reference())
    return {"rows": rows, "goals": GOALS, "classes": classes, "bytecode": True, "reference": reference}


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    body = [[r["what"], f2(r.get("wall"), 1), " ".join(f2(w, 1) for w in r.get("walls", [])) or "-",
             f2(r.get("stages"), 1), f2(r.get("rest"), 1), f2(r.get("enhance"), 1), f2(r.get("dense"), 1),
             r.get("error", [""])[0]]
            for r in rows]
    out = [__doc__.split("\n\n", 1)[1].strip(), *([BYTECODE] if res.get("bytecode") else []), "",
           table(["process", "wall s", "warm runs s", "stages s", "rest s", "of it: enhancement s",
                  "of it: dense maps s", "error"], body, "lrrrrrrl"), ""]
    if res.get("reference"):
        a, b = res["reference"]
        out.append(f"- The machine's speed in this run: a {REFERENCE_STEPS:,}-step Python loop took {a:.2f} s before the "
                   f"processes and {b:.2f} s after them (compare two runs of this section by their ratios to it).")
    g = res["goals"]
    first = next((r for r in rows if r["kind"] == "first demo" and "wall" in r), None)
    serial_row = next((r for r in rows if r["kind"] == "first demo serial" and "wall" in r), None)
    if first:
        out.append(f"- First run after install, `intrinsym demo`: {first['wall']:.1f} s (goal <= {g['first demo']:.0f} "
                   f"s, issue 19): **{'met' if first['wall'] <= g['first demo'] else 'not met'}**"
                   + (f"; compiling in the run instead (INTRINSYM_WARMUP=0), in this benchmark run: "
                      f"{serial_row['wall']:.1f} s ({serial_row['wall'] / first['wall']:.2f}x)"
                      if serial_row else "") + ".")
    warm = [r for r in rows if not r["kind"].startswith("first") and "rest" in r]
    if warm:
        out.append(f"- A warm command's own time (wall minus the stages): {min(r['rest'] for r in warm):.1f}-"
                   f"{max(r['rest'] for r in warm):.1f} s (goal <= {g['overhead']} s, issue 19), the "
                   f"enhancement included: **{'met' if max(r['rest'] for r in warm) <= g['overhead'] else 'not met'}**.")
    two = [r["wall"] for r in rows if r["kind"] == "2D" and "wall" in r]
    if two:
        out.append(f"- 2D, 500 samples, as a process: {min(two):.1f}-{max(two):.1f} s on {len(two)} MPEG-7 shapes "
                   f"(goal <= {g['2D']:.0f} s).")
    for kind, how in (("3D", "the default fmm"), ("3D coarse", "fmm-coarse")):
        three = [r["wall"] for r in rows if r["kind"] == kind and "wall" in r]
        if three:
            out.append(f"- 3D, 3,000 samples on a 52K-vertex mesh, as a process, {how}: {three[0]:.1f} s (goal <= "
                       f"{g['3D']:.0f} s, issue 19): **{'met' if three[0] <= g['3D'] else 'not met'}**.")
    ok = [c for c in res.get("classes", []) if "wall" in c]
    if ok:
        walls = np.array([c["wall"] for c in ok])
        rests = np.array([c["rest"] for c in ok])
        slow = sorted(ok, key=lambda c: -c["wall"])[:5]
        failed = [c["class"] for c in res["classes"] if "wall" not in c]
        out.append(f"- 2D, 500 samples, one silhouette of each of {len(ok)} MPEG-7 classes, as a process: median "
                   f"{np.median(walls):.1f} s, 90th percentile {np.percentile(walls, 90):.1f} s, max {walls.max():.1f} s; "
                   f"{int((walls <= g['2D']).sum())} of {len(ok)} within the goal (<= {g['2D']:.0f} s, issue 19): "
                   f"**{'met' if walls.max() <= g['2D'] else 'not met'}**. The rest (wall minus stages): median "
                   f"{np.median(rests):.1f} s. Slowest five: "
                   + ", ".join(f"{c['class']} {c['wall']:.1f} s (stages {c['stages']:.1f})" for c in slow)
                   + (f". Failed: {', '.join(failed)}" if failed else "") + ".")
    return "\n".join(out) + "\n"
