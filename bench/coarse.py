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
    return res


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
