"""Collections on Dask (``intrinsym batch``, issue 21): throughput against a shell loop of processes.

Two collections, each run three ways, every one a whole process timed from outside, the distance
cache off (``--no-cache``), numba's cache warm (compiled by the sections before, or by a first
untimed ``intrinsym warmup``), in one benchmark run:

- *loop*: ``intrinsym detect FILE`` once per shape, one after the other (a shell loop; each
  process uses both cores);
- *batch, 1 worker*: ``intrinsym batch FILES --workers 1`` (one worker process; each detection uses
  both cores);
- *batch, 2 workers*: ``--workers 2`` (two shapes at once; each detection one core).

The collections: one silhouette of each of the first 30 MPEG-7 classes (alphabetical; the class's
lowest-numbered file, ``--largest-blob``) at 500 samples, and the 19 SHREC'07 meshes here with the 3
SCAPE, 2 FAUST and the 8 largest of ``odedstein`` meshes (32) at 3,000 samples.

Beside them, Dask's own cost per task on a LocalCluster of 2 workers (the round trip of one empty
task, and 400 empty tasks at once), and for one large mesh whether splitting its distance rows
between two worker processes pays against one process running them on both cores.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ._common import ROOT, progress, table

MPEG7 = "2d/mpeg7"
N_CLASSES = 30
MESHES = ([f"3d/psb_shrec07/{k}.off" for k in (1, 2, 5, 21, 41, 61, 81, 101, 121, 125, 161, 181, 182, 201, 221,
                                                 241, 281, 381, 390)]
          + [f"3d/scape/mesh00{k}.off" for k in (0, 1, 2)] + [f"3d/faust/tr_reg_00{k}.ply" for k in (0, 1)]
          + [f"3d/odedstein/{m}.obj" for m in ("armadillo", "hand_closed", "human_man", "human_woman",
                                                "scorpion_low_resolution", "koala_low_resolution", "penguin",
                                                "goathead")])
LARGE = "3d/tosca/michael0.off"


def _mpeg7(ctx, count):
    first = {}
    for path in sorted(ctx.path(MPEG7).glob("*.gif"), key=lambda p: int(p.stem.rsplit("-", 1)[1])):
        first.setdefault(path.stem.rsplit("-", 1)[0], path)
    return [first[name] for name in sorted(first)[:count]]


def _timed(cmd, env) -> tuple[float, subprocess.CompletedProcess]:
    t = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    return time.perf_counter() - t, proc


def _loop(files, samples, env) -> dict:
    with tempfile.TemporaryDirectory(prefix="intrinsym-loop-") as tmp:
        return _loop_in(Path(tmp), files, samples, env)


def _loop_in(out, files, samples, env) -> dict:
    wall, ok, stages = 0.0, 0, []
    for k, f in enumerate(files):
        w, proc = _timed([sys.executable, "-m", "intrinsym", "detect", str(f), "--out", str(out / str(k)), "-n",
                          str(samples), "--no-cache", "--largest-blob", "-q"], env)
        wall += w
        if proc.returncode == 0:
            ok += 1
            stages.append(json.loads((out / str(k) / "result.json").read_text())["timings_s"]["total"])
    return {"wall": wall, "ok": ok, "stages": float(np.sum(stages))}


def _batch(files, samples, workers, env) -> dict:
    with tempfile.TemporaryDirectory(prefix="intrinsym-batch-") as tmp:
        return _batch_in(Path(tmp) / "b", files, samples, workers, env)


def _batch_in(out, files, samples, workers, env) -> dict:
    wall, proc = _timed([sys.executable, "-m", "intrinsym", "batch", *map(str, files), "--out", str(out), "-n",
                         str(samples), "--no-cache", "--largest-blob", "--workers", str(workers), "--dashboard",
                         "none", "-q"], env)
    summary = json.loads((out / "summary.json").read_text())
    rows = summary["shapes"]
    return {"wall": wall, "ok": summary["counts"]["ok"], "errors": [r["error"] for r in rows if r["error"]],
            "stages": float(sum(r["timings"].get("total", 0.0) for r in rows)),
            "tasks": float(sum(r["seconds"] for r in rows)), "returncode": proc.returncode}


def _noop(x):
    return x


def _scheduler_cost(repeats: int, burst: int) -> dict:
    """Dask's own cost per task on a LocalCluster of 2 single-thread workers (no intrinsym in it)."""
    import logging

    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        client.submit(_noop, -1, pure=False).result()
        trips = []
        for k in range(repeats):
            t = time.perf_counter()
            client.submit(_noop, k, pure=False).result()
            trips.append(time.perf_counter() - t)
        t = time.perf_counter()
        client.gather(client.map(_noop, range(burst), pure=False))
        many = time.perf_counter() - t
    return {"round_trip_ms": 1e3 * float(np.median(trips)), "burst": burst, "burst_per_task_ms": 1e3 * many / burst}


def _rows(path: str, n: int, lo: int, hi: int, threads: int):
    """Distance rows lo..hi of ``path``'s n samples (seed 0), fast marching, as a worker computes them."""
    from intrinsym import load_shape, sample_shape
    from intrinsym._threads import using_threads
    from intrinsym.distances import make_solver

    t = time.perf_counter()
    mesh = load_shape(path)
    samples = sample_shape(mesh, n, rng=0)
    with using_threads(threads):
        solver = make_solver(mesh, samples, "fmm", workers=threads)
        ready = time.perf_counter() - t
        return solver.rows(np.arange(lo, hi)), ready


def _split_rows(path: Path, n: int) -> dict:
    """One large mesh's n x n fast-marching rows: one process on both cores, or half the rows in each of
    two single-thread worker processes of a LocalCluster (each loads the mesh and builds its solver)."""
    import logging

    import distributed

    t = time.perf_counter()
    whole, ready = _rows(str(path), n, 0, n, 2)
    one = time.perf_counter() - t
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        client.gather(client.map(_noop, range(2), pure=False))  # workers up
        t = time.perf_counter()
        parts = client.gather([client.submit(_rows, str(path), n, lo, hi, 1, pure=False)
                               for lo, hi in ((0, n // 2), (n // 2, n))])
        split = time.perf_counter() - t
    same = bool(np.array_equal(np.concatenate([p[0] for p in parts]), whole))
    return {"mesh": str(path.name), "samples": n, "one_process_s": one, "one_ready_s": ready, "split_s": split,
            "split_ready_s": [p[1] for p in parts], "same_rows": same, "matrix_mb": whole.nbytes / 1e6}


def run(ctx) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "INTRINSYM_WARMUP": "1"}
    res = {"collections": {}}
    subprocess.run([sys.executable, "-m", "intrinsym", "warmup", "-q"], cwd=ROOT, env=env, check=True)
    sets = []
    if ctx.has(MPEG7):
        sets.append(("MPEG-7, 500 samples", _mpeg7(ctx, ctx.pick(N_CLASSES, 4)), ctx.pick(500, 200)))
    meshes = [ctx.path(m) for m in ctx.pick(MESHES, MESHES[:3]) if ctx.has(m)]
    if meshes:
        sets.append(("meshes, 3,000 samples", meshes, ctx.pick(3000, 300)))
    # --quick: one collection (the same code for both; each batch run starts a cluster, ~10 s)
    for title, files, samples in ctx.pick(sets, sets[:1]):
        progress(f"batch: {title}, loop of {len(files)} processes")
        got = {"shapes": len(files), "samples": samples, "loop": _loop(files, samples, env)}
        for workers in (1, 2):
            progress(f"batch: {title}, {workers} worker(s)")
            got[f"batch{workers}"] = _batch(files, samples, workers, env)
        res["collections"][title] = got
    progress("batch: scheduler cost per task")
    res["scheduler"] = _scheduler_cost(ctx.pick(50, 5), ctx.pick(400, 40))
    if ctx.has(LARGE):
        progress(f"batch: split rows of {LARGE}")
        res["split"] = _split_rows(ctx.path(LARGE), ctx.pick(3000, 300))
    return res


def render(res: dict, ctx, figures) -> str:
    out = [__doc__.split("\n\n", 1)[1].strip(), ""]
    rows = []
    for title, c in res["collections"].items():
        base = c["loop"]["wall"]
        for key, what in (("loop", "loop of `intrinsym detect` processes"), ("batch1", "`intrinsym batch --workers 1`"),
                          ("batch2", "`intrinsym batch --workers 2`")):
            r = c[key]
            rows.append([title, what, f"{r['ok']} of {c['shapes']}", f"{r['wall']:.0f}",
                         f"{60 * r['ok'] / r['wall']:.1f}", f"{base / r['wall']:.2f}x", f"{r['stages']:.0f}"])
    out += [table(["collection", "run", "ok", "wall s", "shapes / min", "speed-up on the loop", "stages s (sum)"],
                  rows, "llrrrrr"), ""]
    for title, c in res["collections"].items():
        errors = sorted(set(e for k in ("batch1", "batch2") for e in c[k]["errors"]))
        if errors:
            out.append(f"- {title}: failed shapes (the same in every run): " + "; ".join(errors) + ".")
    s = res.get("scheduler")
    if s:
        out.append(f"- Dask's cost per task (LocalCluster, 2 workers): a round trip of one empty task "
                   f"{s['round_trip_ms']:.1f} ms (median), {s['burst']} empty tasks at once "
                   f"{s['burst_per_task_ms']:.2f} ms each: nothing against seconds per shape. What a batch adds is "
                   "starting its cluster and its workers' imports, once (the `batch --workers 1` row against the "
                   "loop's sum of stages).")
    sp = res.get("split")
    if sp:
        out.append(f"- One large mesh ({sp['mesh']}, {sp['samples']:,} samples, fast marching): its rows in one "
                   f"process on both cores {sp['one_process_s']:.1f} s; half the rows in each of two single-thread "
                   f"worker processes {sp['split_s']:.1f} s ({sp['one_process_s'] / sp['split_s']:.2f}x; rows "
                   f"{'identical' if sp['same_rows'] else 'DIFFERENT'}; each worker loads the mesh and builds its "
                   f"solver, {min(sp['split_ready_s']):.1f}-{max(sp['split_ready_s']):.1f} s, and sends "
                   f"{sp['matrix_mb'] / 2:.0f} MB back). On one machine the threads already use every core, so "
                   "splitting a shape's rows across workers does not pay here; it pays only across machines, "
                   "for a shape whose distances dominate its run, and `intrinsym batch` keeps one task per shape.")
    return "\n".join(out) + "\n"
