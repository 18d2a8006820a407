"""Fast marching on a copy coarsened to the sample count (``--method fmm-coarse``, issue 19) against
fast marching on the full mesh, both against exact MMP, timed in the same run.

The meshes, samples and reference rows of the distances section (:mod:`bench.distances`): n samples
(seed 0), 200 random complete rows of exact MMP (``tvb-gdist``) as the reference, errors in % of
the sample set's geodesic diameter L_X, full n x n matrices on 2 cores.
"""

from __future__ import annotations

from ._common import progress, table
from .distances import BAR, MESHES, _mesh


def run(ctx) -> dict:
    n, ref_rows = ctx.pick(3000, 300), ctx.pick(200, 20)
    res = {"samples": n, "ref_rows": ref_rows, "meshes": {}}
    for rel in ctx.pick(MESHES, ["tosca/cat0"]):
        path = ctx.path(f"3d/{rel}.off")
        if path.exists():
            progress(f"coarse: {rel}")
            res["meshes"][rel] = _mesh(path, n, ref_rows, methods=("fmm", "fmm-coarse"), workers_tried=(2,))
            res["meshes"][rel]["coarse_vertices"] = _copy_size(path, n)
    progress("coarse: the sphere's cut locus")
    res["sphere"] = _sphere(ctx.pick(6, 4), ctx.pick(1000, 200))
    return res


def _sphere(subdivisions, n):
    """Fast marching on a unit icosphere against great-circle arcs (issue 19: where fronts meet).

    Errors in % of L_X (pi); ``one_sided`` is the rows alone, before symmetrising."""
    import numpy as np
    import trimesh

    from intrinsym import Mesh, intrinsic_distances, sample_shape
    from intrinsym.distances.geodesic3d import GeodesicSolver

    ico = trimesh.creation.icosphere(subdivisions)
    mesh = Mesh.from_arrays(np.asarray(ico.vertices), np.asarray(ico.faces))
    s = sample_shape(mesh, n, rng=0)
    P = s.positions / np.linalg.norm(s.positions, axis=1, keepdims=True)
    arcs = np.arccos(np.clip(P @ P.T, -1.0, 1.0))
    out = {"vertices": int(len(mesh.vertices)), "samples": n}
    with GeodesicSolver(mesh, s, "fmm") as g:
        R = g.rows(np.arange(n))
    np.fill_diagonal(R, 0.0)
    for name, D in [("one_sided", R)] + [(m, intrinsic_distances(mesh, s, method=m, cache=False).matrix)
                                          for m in ("fmm", "fmm-coarse")]:
        err = np.abs(D - arcs) / np.pi
        out[name] = {"mean_pct": 100 * float(err.mean()), "max_pct": 100 * float(err.max())}
    return out


def _copy_size(path, n):
    """The coarse copy's vertices for the section's samples (None: the full mesh is marched)."""
    from intrinsym import load_shape, sample_shape
    from intrinsym.distances.coarse import coarse_mesh

    mesh = load_shape(path)
    copy = coarse_mesh(mesh, sample_shape(mesh, n, rng=0))
    return None if copy is None else int(len(copy[0].vertices))


def render(res: dict, ctx, figures) -> str:
    from intrinsym.distances.coarse import MIN_REDUCTION, VERTICES_PER_SAMPLE

    out = [f"{res['samples']:,} samples (seed 0) on the distances section's meshes; `fmm-coarse` marches on a copy "
           f"simplified to {VERTICES_PER_SAMPLE} vertices per sample by quadric edge collapse (only where the mesh "
           f"has {MIN_REDUCTION}x that many and the copy keeps its topology; `intrinsym/distances/coarse.py`); exact MMP "
           f"for {res['ref_rows']} random complete rows as the reference; full matrices on 2 cores, both methods in "
           "the same run. Errors are |D - D_exact| over those rows in % of L_X.", ""]
    rows = []
    for k, m in res["meshes"].items():
        for method in ("fmm", "fmm-coarse"):
            x = m[method]
            size = m.get("coarse_vertices") if method == "fmm-coarse" else m["vertices"]
            rows.append([k, f"{m['vertices']:,}", method, f"{size:,}" if size else "(full mesh)", f"{x['s_2']:.1f}", f"{m['fmm']['s_2'] / x['s_2']:.1f}x",
                         f"{x['mean_pct']:.3f}", f"{x['p99_pct']:.3f}", f"{x['max_pct']:.3f}"])
    out += [table(["mesh", "vertices", "method", "marched on", "2 cores (s)", "fmm / this", "mean err %",
                   "p99 err %", "max err %"], rows, "lllrrrrrr"), ""]
    sph = res.get("sphere")
    if sph:
        out += [f"The cut locus (issue 19): a unit icosphere of {sph['vertices']:,} vertices, {sph['samples']:,} samples "
                "(seed 0), against great-circle arcs, % of L_X = pi (the polyhedron's own distances differ from the "
                "arcs by about 0.02%): fast marching's rows one by one (one-sided) max "
                f"{sph['one_sided']['max_pct']:.2f}%; the matrix, the larger direction where the two differ by more "
                f"than a mean edge, `fmm` mean {sph['fmm']['mean_pct']:.3f}% / max {sph['fmm']['max_pct']:.2f}%, "
                f"`fmm-coarse` {sph['fmm-coarse']['mean_pct']:.3f}% / {sph['fmm-coarse']['max_pct']:.2f}% "
                f"(goal max <= {BAR['max_pct']}%: **{'met' if sph['fmm']['max_pct'] <= BAR['max_pct'] else 'not met'}**"
                " for `fmm`).", ""]
    coarse = [m["fmm-coarse"] for m in res["meshes"].values()]
    if coarse:
        ok = all(x["mean_pct"] <= BAR["mean_pct"] and x["max_pct"] <= BAR["max_pct"] for x in coarse)
        out.append(f"- `fmm-coarse`: mean {min(x['mean_pct'] for x in coarse):.2f}-"
                   f"{max(x['mean_pct'] for x in coarse):.2f}%, max {min(x['max_pct'] for x in coarse):.2f}-"
                   f"{max(x['max_pct'] for x in coarse):.2f}% of L_X: the distance accuracy bar (mean <= "
                   f"{BAR['mean_pct']}%, max <= {BAR['max_pct']}%) **{'met' if ok else 'not met'}**.")
        out.append("- Not yet the default: every quality section would move with it (issue 19), and they have not "
                   "been measured on it.")
    return "\n".join(out)
