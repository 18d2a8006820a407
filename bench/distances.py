"""Benchmark of the distance stage: time (1 and 2 cores) and accuracy against exact MMP.

Usage::

    python bench/distances.py [--data ../shared/data] [--out bench/results/distances.json]
                              [--samples 3000] [--ref-rows 200] [--meshes tosca/michael0 ...]

For each mesh: n samples (seed 0); the full n x n matrix by ``fmm`` and ``heat``
with 1 and 2 cores (timed, cache off); exact MMP for ``--ref-rows`` random
sample rows (full rows, all n targets), used as the reference for the error
of every method on those rows (errors in % of the sample set's geodesic
diameter L_X from the fmm matrix); the exact full-matrix time is that of the
rows, scaled to n rows. For the 2D region: 500 samples of an MPEG-7 shape,
exact inner distance timed with 1 and 2 threads.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from intrinsym import _log, intrinsic_distances, load_shape, sample_shape  # noqa: E402
from intrinsym.distances import make_solver  # noqa: E402

DEFAULT_MESHES = ["psb_shrec07/61", "psb_shrec07/21", "tosca/centaur0", "psb_shrec07/281", "tosca/cat0",
                  "tosca/michael0"]


def machine() -> str:
    cpu = "unknown cpu"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def timed_matrix(shape, samples, method, workers):
    import numba

    numba.set_num_threads(workers)
    t = time.perf_counter()
    d = intrinsic_distances(shape, samples, method=method, workers=workers, cache=False)
    return d.matrix, time.perf_counter() - t


def bench_mesh(path: Path, n: int, ref_rows: int) -> dict:
    mesh = load_shape(path)
    samples = sample_shape(mesh, n, rng=0)
    rows = np.sort(np.random.default_rng(0).choice(n, size=min(ref_rows, n), replace=False))
    solver = make_solver(mesh, samples, "exact", workers=2)
    t = time.perf_counter()
    exact_rows = solver.rows(rows)
    t_exact = time.perf_counter() - t
    solver.close()
    out = {"mesh": str(path.relative_to(path.parents[2])), "vertices": int(len(mesh.vertices)),
           "samples": n, "ref_rows": int(len(rows)),
           "exact": {"seconds_rows_2cores": t_exact, "seconds_full_2cores_est": t_exact * n / len(rows)}}
    diameter = None
    for method in ("fmm", "heat"):
        res = {}
        for workers in (1, 2):
            D, sec = timed_matrix(mesh, samples, method, workers)
            res[f"seconds_{workers}core"] = sec
        diameter = diameter or float(D.max())
        err = np.abs(D[rows] - exact_rows) / diameter
        res["mean_err_pct"] = 100 * float(err.mean())
        res["max_err_pct"] = 100 * float(err.max())
        res["p99_err_pct"] = 100 * float(np.quantile(err, 0.99))
        out[method] = res
        print(f"  {method}: {res}", flush=True)
    out["diameter"] = diameter
    return out


def bench_region(path: Path, n: int) -> dict:
    import numba

    region = load_shape(path)
    samples = sample_shape(region, n, rng=0)
    intrinsic_distances(region, samples, cache=False)  # compile
    res = {"shape": str(path.relative_to(path.parents[2])), "polygon_vertices": int(len(region.outer)),
           "holes": len(region.holes), "samples": n}
    for workers in (1, 2):
        numba.set_num_threads(workers)
        t = time.perf_counter()
        intrinsic_distances(region, samples, cache=False)
        res[f"seconds_{workers}core"] = time.perf_counter() - t
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("INTRINSYM_DATA", str(ROOT.parent / "shared" / "data")))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "distances.json"))
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--ref-rows", type=int, default=200)
    ap.add_argument("--meshes", nargs="*", default=DEFAULT_MESHES)
    ap.add_argument("--regions", nargs="*", default=["2d/mpeg7/beetle-2.gif", "2d/mpeg7/horse-1.gif"])
    ap.add_argument("--render", action="store_true", help="only rewrite the .md from an existing --out JSON")
    args = ap.parse_args()
    if args.render:
        Path(args.out).with_suffix(".md").write_text(markdown(json.loads(Path(args.out).read_text())))
        return
    _log.set_progress(False)
    data = Path(args.data)
    if not data.exists():
        sys.exit(f"data folder {data} not found (set --data or INTRINSYM_DATA)")
    results = {"date": time.strftime("%Y-%m-%d"), "machine": machine(),
               "command": "python " + " ".join(sys.argv),
               "regions": [], "meshes": []}
    for rel in args.regions:
        print(rel, flush=True)
        results["regions"].append(bench_region(data / rel, 500))
        print(" ", results["regions"][-1], flush=True)
    for rel in args.meshes:
        print(rel, flush=True)
        results["meshes"].append(bench_mesh(data / "3d" / f"{rel}.off", args.samples, args.ref_rows))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2))
    md = Path(args.out).with_suffix(".md")
    md.write_text(markdown(results))
    print("wrote", args.out, "and", md)


def markdown(r: dict) -> str:
    """The tables of BENCHMARKS.md's distance section."""
    lines = [f"Measured {r['date']} on {r['machine']}.", "", f"Command: `{r['command']}`", "",
             "| 2D shape | polygon vertices | samples | 1 core (s) | 2 cores (s) |",
             "|---|---:|---:|---:|---:|"]
    for g in r["regions"]:
        lines.append(f"| {g['shape']} | {g['polygon_vertices']} | {g['samples']} | "
                     f"{g['seconds_1core']:.2f} | {g['seconds_2core']:.2f} |")
    lines += ["", "| mesh | vertices | samples | method | 1 core (s) | 2 cores (s) | exact / this (2 cores) "
              "| mean err % | p99 err % | max err % |", "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for m in r["meshes"]:
        e = m["exact"]
        for method in ("fmm", "heat"):
            x = m[method]
            ratio = e["seconds_full_2cores_est"] / x["seconds_2core"]
            lines.append(f"| {m['mesh']} | {m['vertices']} | {m['samples']} | {method} | "
                         f"{x['seconds_1core']:.1f} | {x['seconds_2core']:.1f} | {ratio:.0f}x | "
                         f"{x['mean_err_pct']:.3f} | {x['p99_err_pct']:.3f} | {x['max_err_pct']:.3f} |")
        lines.append(f"| {m['mesh']} | {m['vertices']} | {m['samples']} | exact (MMP) | | "
                     f"{e['seconds_full_2cores_est']:.0f} (est.) | 1x | reference | | |")
    lines.append("")
    lines.append("Errors are |D - D_exact| over the exact rows, in % of the sample set's geodesic diameter L_X. "
                 "The exact full-matrix time is the time of its rows scaled to all n rows.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
