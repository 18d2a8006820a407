"""Pre-processing of meshes that are not one connected 2-manifold (paper Sec. 7): what it does, what it costs.

The shared meshes that need it (``intrinsym info`` on all of them): pyvista's
ant (15 parts) and airplane (7 parts, non-manifold), pymeshfix's Stanford
bunny (132 non-manifold edges) and SCAPE (one pinched vertex). For each:
what the pre-processing did and in how long, the distance matrix's time
with the bridge ends as extra sources, and a detection with the defaults.
On the one-part meshes (bunny, SCAPE) fast marching also runs on the mesh
as it is, so its matrix is compared with the repaired one. Then the ant
voxelised.
"""

from __future__ import annotations

import time

import numpy as np

from ._common import progress, table

MESHES = ["3d/pip/pyvista_ant.ply", "3d/pip/pyvista_airplane.ply", "3d/pip/pymeshfix_StanfordBunny.ply",
          "3d/scape/mesh000.off"]


def _timed(f):
    t = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t


def _row(ctx, rel: str, n: int, **prepare) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect
    from intrinsym.distances import _compute, _symmetric, intrinsic_distances, make_solver
    from intrinsym.sampling import sample_shape
    from intrinsym.shapes.prepare import prepare_mesh

    mesh = load_shape(ctx.path(rel))
    n = min(n, mesh.sample_capacity())  # the ant has 486 vertices
    prep, t_prep = _timed(lambda: prepare_mesh(mesh, **prepare))
    samples = sample_shape(mesh, n, rng=ctx.seed)
    dist, t_dist = _timed(lambda: intrinsic_distances(mesh, samples, cache=False, prepare=prep))
    row = {"mesh": rel, "n": n, "vertices": mesh.n_vertices, "prepare_s": t_prep, "distances_s": t_dist,
           "method": dist.method, **prep.describe(),
           "mean_edge": float(mesh.mean_edge_length),
           "voxels": int(prep.volume.solid.sum()) if prep.voxelize else None}
    if mesh.topology().n_components == 1 and not prep.voxelize:
        # one part: fast marching runs on the mesh as it is, without the repair's bridges
        raw, t_raw = _timed(lambda: _symmetric(_compute(make_solver(mesh, samples, "fmm"), n, "fmm"), "mean"))
        row.update(raw_s=t_raw, raw_max_diff=float(np.abs(raw - dist.matrix).max() / raw.max()),
                   raw_changed=int((np.abs(raw - dist.matrix) > 1e-12 * raw.max()).sum()))
    result, t_det = _timed(lambda: detect(mesh, n_samples=n, rng=ctx.seed, cache=False, prepare=prepare))
    row.update(detect_s=t_det, scales=len(result.scales),
               symmetries=sum(sum(not s.void for s in sc.symmetries) for sc in result.scales))
    return row


def run(ctx) -> dict:
    rows = []
    present = [m for m in MESHES if ctx.has(m)]
    for rel in ctx.pick(present, present[:1]):
        progress(f"preprocessing: {rel}")
        rows.append(_row(ctx, rel, ctx.pick(1000, 200)))
    if ctx.has(MESHES[0]):
        progress("preprocessing: the ant voxelised")
        rows.append(_row(ctx, MESHES[0], ctx.pick(1000, 200), voxelize="on"))
    return {"rows": rows}


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    if not rows:
        return "Skipped: none of the meshes that need pre-processing is present."
    body = []
    for r in rows:
        did = []
        if r["split_vertices"]:
            did.append(f"{r['nonmanifold_edges']} nm edges, {r['nonmanifold_vertices']} nm vertices: "
                       f"{r['split_vertices']} split")
        if r["voxelize"]:
            did.append(f"voxelised: {r['voxels']:,} voxels")
        elif r["parts"] > 1:
            did.append(f"{r['parts']} parts fused, widest gap {r['largest_gap'] / r['mean_edge']:.2f} mean edges")
        raw = (f"{r['raw_s']:.1f} s; {r['raw_changed']:,} entries differ, at most {r['raw_max_diff']:.1e} L_X"
               if "raw_s" in r else "refused before (not one part)" if r["parts"] > 1 and not r["voxelize"] else "-")
        body.append([r["mesh"].split("/")[-1], f"{r['vertices']:,}", f"{r['n']:,}", "; ".join(did) or "nothing",
                     r["bridges"], f"{r['prepare_s']:.2f}", f"{r['method']} {r['distances_s']:.1f}", raw,
                     f"{r['scales']} scales, {r['symmetries']} symmetries, {r['detect_s']:.1f} s"])
    return "\n".join([
        "Each mesh with its defaults (`--repair auto --fuse auto --voxelize auto`; the last row `--voxelize on`), "
        f"{ctx.pick(1000, 200):,} samples (or one per vertex), seed 0. Times in seconds; the distances include "
        "the bridge ends as extra sources.", "",
        table(["mesh", "vertices", "samples", "pre-processing", "bridges", "prepare (s)", "distances (s)",
               "fast marching on the mesh as it is", "detection (defaults)"], body), "",
        "- Before the pre-processing the ant and the airplane were refused (\"not connected\"), the bunny "
        "crashed the exact code (its worker process died) and SCAPE ran as it is. "
        "The repair's length-0 bridges keep a path through a pinched vertex (SCAPE); one across a "
        "non-manifold edge crosses at an end of the edge instead (the bunny), which is what the column "
        "measures; the contact bridges and the volume change distances by design (docs/decisions.md).",
        "- The detections are not scored: none of these meshes has symmetry ground truth here."])
