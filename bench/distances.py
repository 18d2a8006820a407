"""The distance stage: time (1 and 2 cores) and accuracy against exact MMP; what makes fast marching accurate.

2D: exact inner distance for 500 samples of MPEG-7 silhouettes, timed.
3D: n samples (seed 0) on real meshes; ``fmm`` (the default) and ``heat``,
full n x n matrices with 1 and 2 cores; exact MMP (Surazhsky et al. 2005
via ``tvb-gdist``, the paper's method) for random complete sample rows, the
reference for the errors, its full-matrix time the rows' time scaled to n
rows. Errors in % of the sample set's geodesic diameter L_X.
"""

from __future__ import annotations

import time

import numpy as np

from ._common import f2, progress, table

MESHES = ["psb_shrec07/61", "psb_shrec07/21", "tosca/centaur0", "psb_shrec07/281", "tosca/cat0", "tosca/michael0"]
ABLATION_MESHES = ["psb_shrec07/21", "psb_shrec07/1", "tosca/centaur0", "scape/mesh000"]
REGIONS = ["2d/mpeg7/beetle-2.gif", "2d/mpeg7/horse-1.gif"]
#: the foundation issue's bar for the default method
BAR = dict(mean_pct=0.5, max_pct=1.5, michael_seconds=45.0)


def _matrix(shape, samples, method, workers):
    from intrinsym import intrinsic_distances

    t = time.perf_counter()
    d = intrinsic_distances(shape, samples, method=method, workers=workers, cache=False)  # workers: its threads
    return d.matrix, time.perf_counter() - t


def _mesh(path, n, ref_rows, methods=("fmm", "heat"), workers_tried=(1, 2)):
    from intrinsym import load_shape, sample_shape
    from intrinsym.distances import make_solver

    mesh = load_shape(path)
    samples = sample_shape(mesh, n, rng=0)
    rows = np.sort(np.random.default_rng(0).choice(n, size=min(ref_rows, n), replace=False))
    solver = make_solver(mesh, samples, "exact", workers=2)
    t = time.perf_counter()
    exact_rows = solver.rows(rows)
    t_exact = time.perf_counter() - t
    solver.close()
    out = {"vertices": int(len(mesh.vertices)), "samples": n, "ref_rows": int(len(rows)),
           "exact_full_s_est": t_exact * n / len(rows)}
    diameter = None
    for method in methods:
        res = {}
        for workers in workers_tried:
            D, res[f"s_{workers}"] = _matrix(mesh, samples, method, workers)
        diameter = diameter or float(D.max())
        err = np.abs(D[rows] - exact_rows) / diameter
        res.update(mean_pct=100 * float(err.mean()), p99_pct=100 * float(np.quantile(err, 0.99)),
                   max_pct=100 * float(err.max()))
        out[method] = res
    return out


def _region(path, n):
    from intrinsym import intrinsic_distances, load_shape, sample_shape

    region = load_shape(path)
    samples = sample_shape(region, n, rng=0)
    intrinsic_distances(region, samples, cache=False)  # compile outside the timing
    res = {"polygon_vertices": int(len(region.outer)), "samples": n}
    for workers in (1, 2):
        res[f"s_{workers}"] = _matrix(region, samples, None, workers)[1]
    return res


def _ablation(path, n):
    """The fast-marching variants against the exact matrix (BENCHMARKS: why it is accurate)."""
    from intrinsym import intrinsic_distances, load_mesh, sample_shape
    from intrinsym.distances import _symmetric
    from intrinsym.distances.fmm import corner_incidence, fmm_distance_rows, free_vertices, opposite_edge_lengths2
    from intrinsym.distances.geodesic3d import insert_points
    from intrinsym.distances.intrinsic import intrinsic_delaunay

    mesh = load_mesh(path)
    s = sample_shape(mesh, n, rng=0)
    exact = intrinsic_distances(mesh, s, method="exact", cache=False).matrix
    V, F, pv = insert_points(mesh.vertices, mesh.faces, s.face, s.barycentric)
    len2 = opposite_edge_lengths2(V, F)
    free = free_vertices(V, F)
    Fd, Ld, _ = intrinsic_delaunay(F, np.sqrt(len2))
    out = []
    for name, faces, l2, reach in (("strict point source", F, len2, 0.0),
                                   ("+ reach 1 beside free vertices", F, len2, 1.0),
                                   ("+ intrinsic Delaunay (default)", Fd, Ld**2, 1.0)):
        D = fmm_distance_rows(*corner_incidence(faces, l2, len(V)), free, reach, pv, pv)
        variants = [("one-sided", D.copy()), ("averaged", 0.5 * (D + D.T))]
        if faces is Fd:  # the default's symmetrising: the larger direction where they differ by more than an edge
            variants.append(("averaged, the larger at cut loci", _symmetric(D, "mean", mesh.mean_edge_length)))
        for sym, M in variants:
            np.fill_diagonal(M, 0)
            err = np.abs(M - exact) / exact.max()
            out.append({"variant": f"{name}, {sym}", "mean_pct": 100 * float(err.mean()),
                        "max_pct": 100 * float(err.max())})
    return out


def run(ctx) -> dict:
    n, ref_rows = ctx.pick(3000, 300), ctx.pick(200, 20)
    res = {"samples": n, "ref_rows": ref_rows, "regions": {}, "meshes": {}, "ablation": {},
           "ablation_samples": ctx.pick(300, 100)}
    for rel in ctx.pick(REGIONS, REGIONS[:1]):
        if ctx.has(rel):
            progress(f"distances: {rel}")
            res["regions"][rel] = _region(ctx.path(rel), 500)
    for rel in ctx.pick(MESHES, ["tosca/cat0"]):
        path = ctx.path(f"3d/{rel}.off")
        if path.exists():
            progress(f"distances: {rel}")
            res["meshes"][rel] = _mesh(path, n, ref_rows)
    for rel in ctx.pick(ABLATION_MESHES, ["tosca/cat0"]):
        path = ctx.path(f"3d/{rel}.off")
        if path.exists():
            progress(f"distances, fmm ablation: {rel}")
            res["ablation"][rel] = _ablation(path, res["ablation_samples"])
    return res


def render(res: dict, ctx, figures) -> str:
    if not res["regions"] and not res["meshes"]:
        return "Skipped: the shared data folder is absent."
    out = [
        "2D: the exact inner distance (a visibility graph over the polygon and the samples, then Dijkstra) for "
        "500 samples, timed with 1 and 2 threads. Its accuracy is a test, not a benchmark: the tests check it to "
        "1e-9 against hand-computed paths and a brute-force visibility-graph reference.", "",
        table(["2D shape", "polygon vertices", "samples", "1 core (s)", "2 cores (s)"],
              [[k, v["polygon_vertices"], v["samples"], f2(v["s_1"]), f2(v["s_2"])]
               for k, v in res["regions"].items()]), "",
        f"3D: {res['samples']:,} samples (seed 0); `fmm` (the default) and `heat` (robust Laplacian, t = h^2), full "
        f"matrices; exact MMP (Surazhsky et al. 2005, the paper's method) for {res['ref_rows']} random complete rows "
        "as the reference; its full-matrix time is the rows' time scaled to all rows. Errors are |D - D_exact| "
        "over those rows in % of the geodesic diameter L_X.", ""]
    rows = []
    for k, m in res["meshes"].items():
        for method in ("fmm", "heat"):
            x = m[method]
            rows.append([k, f"{m['vertices']:,}", method, f"{x['s_1']:.1f}", f"{x['s_2']:.1f}",
                         f"{m['exact_full_s_est'] / x['s_2']:.0f}x", f"{x['mean_pct']:.3f}", f"{x['p99_pct']:.3f}",
                         f"{x['max_pct']:.3f}"])
        rows.append([k, f"{m['vertices']:,}", "exact (MMP)", "", f"{m['exact_full_s_est']:.0f} (est.)", "1x",
                     "reference", "", ""])
    out += [table(["mesh", "vertices", "method", "1 core (s)", "2 cores (s)", "exact / this (2 cores)",
                   "mean err %", "p99 err %", "max err %"], rows, "lllrrrrrr"), ""]
    if res["meshes"]:
        fmm = [m["fmm"] for m in res["meshes"].values()]
        heat = [m["heat"] for m in res["meshes"].values()]
        ok = all(x["mean_pct"] <= BAR["mean_pct"] and x["max_pct"] <= BAR["max_pct"] for x in fmm)
        heat_ok = all(x["mean_pct"] <= BAR["mean_pct"] and x["max_pct"] <= BAR["max_pct"] for x in heat)
        mich = res["meshes"].get("tosca/michael0")
        out.append(
            f"- The foundation issue's bar for the default method: mean error <= {BAR['mean_pct']}% and max <= "
            f"{BAR['max_pct']}% of L_X against exact MMP, and 3,000 x 3,000 on a ~50K-vertex TOSCA mesh in <= "
            f"{BAR['michael_seconds']:.0f} s on 2 cores. `fmm`: mean {min(x['mean_pct'] for x in fmm):.2f}-"
            f"{max(x['mean_pct'] for x in fmm):.2f}%, max {min(x['max_pct'] for x in fmm):.2f}-"
            f"{max(x['max_pct'] for x in fmm):.2f}%: accuracy bar **{'met' if ok else 'not met'}**"
            + (f"; michael0 ({mich['vertices']:,} vertices) in {mich['fmm']['s_2']:.1f} s on 2 cores "
               f"({mich['fmm']['s_1']:.1f} s on one): time bar **"
               f"{'met' if mich['fmm']['s_2'] <= BAR['michael_seconds'] else 'not met'}**" if mich else "") + ".")
        out.append(f"- `heat`: max error {min(x['max_pct'] for x in heat):.2f}-{max(x['max_pct'] for x in heat):.2f}%"
                   f", mean up to {max(x['mean_pct'] for x in heat):.2f}%: the accuracy bar is "
                   f"{'met' if heat_ok else 'not met'}; it is "
                   f"{'slower' if sum(x['s_2'] for x in heat) > sum(x['s_2'] for x in fmm) else 'faster'} than `fmm` "
                   "in total over these meshes. `fmm` is the default.")
        out.append("")
    if res["ablation"]:
        out += [f"**Why the fast-marching method is accurate** ({res['ablation_samples']} samples, full matrices "
                "against exact MMP, errors in % of L_X):", ""]
        out.append(table(["mesh", "variant", "mean err %", "max err %"],
                         [[k, r["variant"], f"{r['mean_pct']:.3f}", f"{r['max_pct']:.3f}"]
                          for k, rs in res["ablation"].items() for r in rs], "llrr"))
        out += ["", "- The point-source update (a vertex's distance from the virtual source its triangle's two known "
                "distances fix in the unfolded plane) is exact on a flat mesh (a test checks it on a prism).",
                "- Inserting the samples into their faces makes slivers; the intrinsic Delaunay triangulation (same "
                "metric, edge lengths by the law of cosines) removes them; passing beside vertices whose angle sum "
                "is at most 2 pi (reach 1) and averaging D and D^T help too: compare the rows above.",
                "- Where the front meets itself (the cut locus), a row of fast marching can come out short: the "
                "update joins the two sides' virtual sources into one nearer point. The row from the other end "
                "is right there, so where the two directions differ by more than a mean edge the matrix takes "
                "the larger (since 2026-12-24; the sphere in the next section: 1.73% -> 0.55% of L_X at most). "
                "The error also shrinks with refinement (a test, `tests/test_geodesic.py::test_prism_fmm_converges`). "
                "`--method exact` is there when it matters."]
    return "\n".join(out)
