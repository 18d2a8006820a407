"""Speed: per-stage times next to the paper's Table 1, the SSM against pyemd, scaling with the sample count.

- Table 1: the defaults, seed 0, distances computed (cache off) but, as in
  the paper's table, not counted in "after distances"; three runs per
  shape, the one of median time after the distances reported.
- The SSM against pyemd (1.1.0, the paper's EMD-hat of Pele & Werman) on the
  same profiles in one run: ours computes the full matrix, pyemd a random
  subset of its entries, timed and extrapolated; the two are compared on it.
- Scaling: one mesh at n = 500 ... 10,000 samples, each run in its own
  process for its peak memory; exponents fitted to log time vs log n.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from ._common import ROOT, f2, progress, span, table, warm_up

SHAPES = ["2d/mpeg7/beetle-2.gif", "2d/mpeg7/butterfly-1.gif", "3d/psb_shrec07/121.off", "3d/tosca/centaur0.off"]
#: Table 1 of the paper: model, #s, t_vote, #sp, t_ssm, #l, t_scm (seconds, 3.4 GHz Intel, 2012)
PAPER_TABLE_1 = [("Ballet", 3260, 59, 6045, 915, 5, 571), ("Family", 500, 7, 2294, 234, 4, 16),
                 ("Birds", 500, 5, 1760, 189, 4, 13), ("Children", 2933, 50, 5845, 852, 4, 417),
                 ("Octopus", 3045, 58, 6175, 939, 2, 273)]
SCALING_MESH = "3d/tosca/cat0.off"
SCALING_N = [500, 1000, 2000, 3000, 5000, 10000]
#: issue 5's goals
GOALS = dict(end_to_end_3000=60.0, after_distances_3d=15.0, end_to_end_2d=3.0, n10k_seconds=600.0, n10k_gb=8.0)
STAGES = ["distances", "voting", "ssm", "scm"]
#: runs per Table 1 shape (the median is reported)
REPEATS = 3


def _table1(ctx):
    from intrinsym import load_shape
    from intrinsym.pipeline import detect

    rows = {}
    warm_up()
    for rel in ctx.pick(SHAPES, ["2d/mpeg7/beetle-2.gif", "3d/tosca/cat0.off"]):
        if not ctx.has(rel):
            continue
        progress(f"speed, table 1: {rel}")
        shape = load_shape(ctx.path(rel), largest_blob=True)
        n = None if not ctx.quick else (300 if shape.kind == "mesh" else None)
        # REPEATS runs (the same result each time: same seed): this machine's
        # times vary by about 10% from run to run; the run of median time after
        # the distances is reported, and every run's time beside it
        runs = [detect(shape, n_samples=n, rng=ctx.seed, cache=False) for _ in range(ctx.pick(REPEATS, 1))]
        after = [_after_distances(r.timings) for r in runs]
        res = runs[int(np.argsort(after)[len(after) // 2])]
        rows[rel] = {"kind": shape.kind, "samples": len(res.samples), "pairs": len(res.voting.pairs),
                     "scales": len(res.scales), **{k: float(v) for k, v in res.timings.items()},
                     "after_distances_runs": [float(a) for a in after]}
    return rows


def _after_distances(t) -> float:
    return t["voting"] + t["ssm"] + t["scm"]


def _pyemd(ctx):
    try:
        import pyemd
    except ImportError:
        return None
    from intrinsym.pipeline import detect
    from intrinsym.scales.emd import emd_hat_matrix, ground_distance_matrix
    from intrinsym.shapes.generate import figures_on_base

    progress("speed: SSM against pyemd")
    res = detect(figures_on_base(3), n_samples=500, rng=0, cache=False)
    H = np.ascontiguousarray(res.profiles, np.float64)
    m = len(H)
    emd_hat_matrix(H[:10])  # compile outside the timing
    t = time.perf_counter()
    ssm = emd_hat_matrix(H)
    ours = time.perf_counter() - t
    G = ground_distance_matrix(H.shape[1])
    entries = ctx.pick(20000, 500)
    ij = np.random.default_rng(0).integers(m, size=(entries, 2))
    t = time.perf_counter()
    ref = np.array([pyemd.emd(H[i], H[j], G) for i, j in ij])
    per_entry = (time.perf_counter() - t) / entries
    return {"profiles": m, "ours_s": ours, "pyemd_entries": entries, "pyemd_per_entry_s": per_entry,
            "pyemd_full_s_est": per_entry * m * (m - 1) / 2,
            "max_abs_diff": float(np.abs(ref - ssm[ij[:, 0], ij[:, 1]]).max())}


def _scaling(ctx):
    if not ctx.has(SCALING_MESH):
        return None
    out = []
    for n in ctx.pick(SCALING_N, [200, 400]):
        progress(f"speed, scaling: n = {n}")
        proc = subprocess.run([sys.executable, "-m", "bench._scaling_one", str(ctx.path(SCALING_MESH)), str(n),
                               str(ctx.seed)], cwd=ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            out.append({"n": n, "error": (proc.stderr.strip().splitlines() or ["?"])[-1]})
            continue
        out.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return out


def run(ctx) -> dict:
    return {"table1": _table1(ctx), "pyemd": _pyemd(ctx), "scaling": _scaling(ctx), "scaling_mesh": SCALING_MESH}


def _fit(ns, ts):
    """Exponent b of t = a n^b by least squares on logs (points with t > 0)."""
    ns, ts = np.asarray(ns, float), np.asarray(ts, float)
    ok = ts > 0
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns[ok]), np.log(ts[ok]), 1)[0])


def _plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [r["n"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for st in STAGES + ["total"]:
        a.loglog(ns, [r["timings"][st] for r in rows], "o-", label=st, lw=2 if st == "total" else 1)
    a.set_xlabel("samples n")
    a.set_ylabel("seconds")
    a.set_title("time per stage")
    a.grid(True, which="both", alpha=0.3)
    a.legend()
    b.loglog(ns, [r["peak_gb"] for r in rows], "o-", color="k", label="peak resident memory")
    b.loglog(ns, [8e-9 * n * n for n in ns], "--", color="grey", label="one n x n float64 matrix")
    b.set_xlabel("samples n")
    b.set_ylabel("GB")
    b.set_title("peak memory")
    b.grid(True, which="both", alpha=0.3)
    b.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def render(res: dict, ctx, figures) -> str:
    out = []
    t1 = res["table1"]
    if t1:
        rows = [[f"paper: {m}", f"{s:,}", tv, f"{sp:,}", ts, nl, tc, tv + ts + tc, "", ""]
                for m, s, tv, sp, ts, nl, tc in PAPER_TABLE_1]
        for rel, r in t1.items():
            runs = r.get("after_distances_runs", [_after_distances(r)])
            rows.append([rel, f"{r['samples']:,}", f2(r["voting"]), f"{r['pairs']:,}", f2(r["ssm"]), r["scales"],
                         f2(r["scm"]), f2(_after_distances(r)), ", ".join(f2(a) for a in runs), f2(r["total"])])
        n_runs = max(len(r.get("after_distances_runs", [0])) for r in t1.values())
        out += ["**Stage times against the paper's Table 1** (defaults, seed 0; the paper's machine: 3.4 GHz Intel, "
                "2012; like the paper, \"after distances\" leaves the distances out; \"end to end\" has them). "
                f"Each shape ran {n_runs} time(s); the stages are those of the run with the median time after the "
                "distances, and the next column lists every run's:", "",
                table(["model", "#s", "t_vote s", "#sp", "t_ssm s", "#l", "t_scm s", "after distances s",
                       "every run s", "end to end s"], rows), ""]
        d2 = [r["total"] for r in t1.values() if r["kind"] == "region2d"]
        d3 = [_after_distances(r) for r in t1.values() if r["kind"] == "mesh"]
        d3_all = [a for r in t1.values() if r["kind"] == "mesh" for a in r.get("after_distances_runs", [])]
        if d2:
            out.append(f"- Goal 2D, 500 samples, end to end <= {GOALS['end_to_end_2d']:.0f} s: {span(d2)} s, **"
                       f"{'met' if max(d2) <= GOALS['end_to_end_2d'] else 'not met'}**.")
        if d3:
            out.append(f"- Goal 3D, stages after the distances <= {GOALS['after_distances_3d']:.0f} s: {span(d3)} s "
                       f"(medians), **{'met' if max(d3) <= GOALS['after_distances_3d'] else 'not met'}**"
                       + (f"; single runs {span(d3_all)} s, "
                          f"{sum(a <= GOALS['after_distances_3d'] for a in d3_all)} of {len(d3_all)} within it"
                          if len(d3_all) > len(d3) else "") + ".")
        out.append("- The paper reports that 85% of its SSM time was the EMD (Sec. 7); below, ours against pyemd.")
        out.append("")
    p = res["pyemd"]
    if p:
        out += ["**The SSM against pyemd**, one run (the IDPs of the generated three-figure scene, 500 samples, "
                f"seed 0; pyemd on a random {p['pyemd_entries']:,} of the entries):", "",
                table(["profiles M", "ours, full SSM (s)", "pyemd per entry (us)", "pyemd, full SSM (s, extrapolated)",
                       "ratio", "max abs diff"],
                      [[f"{p['profiles']:,}", f"{p['ours_s']:.3f}", f"{p['pyemd_per_entry_s'] * 1e6:.0f}",
                        f"{p['pyemd_full_s_est']:.0f}", f"{p['pyemd_full_s_est'] / p['ours_s']:.0f}x",
                        f"{p['max_abs_diff']:.1e}"]]), ""]
    sc = [r for r in (res["scaling"] or []) if "error" not in r]
    if res["scaling"]:
        png = ctx.figures / "scaling.png"
        if sc:
            _plot(sc, png)
        rows = []
        for r in res["scaling"]:
            if "error" in r:
                rows.append([f"{r['n']:,}", "failed: " + r["error"]] + [""] * 7)
                continue
            t = r["timings"]
            rows.append([f"{r['n']:,}"] + [f2(t[s], 1) for s in STAGES] + [f2(t["total"], 1), f"{r['pairs']:,}",
                                                                            r["scales"], f"{r['peak_gb']:.2f}"])
        out += [f"**Scaling** ({res['scaling_mesh']}, {sc[0]['vertices']:,} vertices, defaults, seed 0, cache off; "
                "each n in a fresh process; peak = the process's peak resident memory):" if sc else "**Scaling**:", "",
                table(["n", "distances s", "voting s", "ssm s", "scm s", "total s", "pairs", "scales", "peak GB"],
                      rows), ""]
        if len(sc) >= 3:
            big = [r for r in sc if r["n"] >= 1000] or sc
            fits = {s: _fit([r["n"] for r in big], [r["timings"][s] for r in big]) for s in STAGES + ["total"]}
            out.append("- Fitted exponents b of t ~ n^b (n >= 1,000): " +
                       ", ".join(f"{s} {v:.2f}" for s, v in fits.items()) +
                       f"; peak memory {_fit([r['n'] for r in big], [r['peak_gb'] for r in big]):.2f}.")
        if sc:
            out.append(f"![time and memory against n]({figures}/scaling.png)")
            by_n = {r["n"]: r for r in sc}
            if 3000 in by_n:
                r = by_n[3000]
                after = r["timings"]["voting"] + r["timings"]["ssm"] + r["timings"]["scm"]
                out.append(f"- Goal 3,000 samples on a 20-50K-vertex mesh end to end <= "
                           f"{GOALS['end_to_end_3000']:.0f} s: {r['timings']['total']:.1f} s ({after:.1f} s after "
                           f"the distances), **"
                           f"{'met' if r['timings']['total'] <= GOALS['end_to_end_3000'] else 'not met'}**.")
            big_n = max(by_n)
            if big_n >= 10000:
                r = by_n[big_n]
                ok = r["wall"] <= GOALS["n10k_seconds"] and r["peak_gb"] <= GOALS["n10k_gb"]
                out.append(f"- Goal n = 10,000 within {GOALS['n10k_seconds'] / 60:.0f} minutes and "
                           f"{GOALS['n10k_gb']:.0f} GB: {r['wall'] / 60:.1f} min, {r['peak_gb']:.2f} GB, "
                           f"**{'met' if ok else 'not met'}**.")
            elif not ctx.quick:
                out.append("- Goal n = 10,000: **not met**, the run failed (above).")
        out.append("")
    return "\n".join(out) if out else "Skipped: the shared data folder is absent."
