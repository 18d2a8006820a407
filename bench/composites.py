"""Composite scenes built from real shapes (the paper's Ballet, Family, Birds): region metrics.

2D: three identical copies of an MPEG-7 silhouette, each on a stem from its
lowest point to a common bar (``region_copies_on_base``). 3D: three TOSCA
poses of one class (near-isometric, shared vertex numbering), each standing
on a common bar at the same vertex, joined to it by a short tube
(``mesh_copies_on_base``). The regions (each copy; all copies = the group)
are known by construction.

Metrics per run: best IoU (over samples) of a non-void symmetry with the
group and with each copy; recall at IoU 0.5 over the regions (group and
copies); precision = share of non-void symmetries with IoU >= 0.5 against
some region; and whether the group and the copies come out at different
scales (the group's best match at a larger scale than every copy's).
"""

from __future__ import annotations

import numpy as np

from ._common import f2, progress, span, table

SILHOUETTES = ["beetle-2", "butterfly-1", "horse-1", "elephant-1"]
POSES = [("cat", [0, 1, 2]), ("centaur", [0, 1, 2])]
COPIES = 3
GOAL = 0.5


def region_scores(res, sample_labels, n_copies):
    """The region metrics of one detection against sample labels (1..n_copies a copy, 0 the base)."""
    from intrinsym.evaluation import best_match, iou

    group = np.flatnonzero(sample_labels > 0)
    regions = [group] + [np.flatnonzero(sample_labels == k) for k in range(1, n_copies + 1)]
    g = best_match(res, group)
    copies = [best_match(res, r) for r in regions[1:]]
    syms = [s for sc in res.scales for s in sc.symmetries if not s.void]
    precise = sum(max(iou(s.samples, r) for r in regions) >= GOAL for s in syms)
    scales = [res.scales[k].scale if k >= 0 else np.nan for _, k, _ in copies]
    return {"group": g[0], "copies": [c[0] for c in copies], "recall": float(np.mean(
                [g[0] >= GOAL] + [c[0] >= GOAL for c in copies])),
            "precision": precise / len(syms) if syms else float("nan"), "symmetries": len(syms),
            "separate_scales": bool(g[1] >= 0 and all(k >= 0 for _, k, _ in copies)
                                    and all(s < res.scales[g[1]].scale for s in scales)),
            "scales": len(res.scales), "base_samples": float(np.mean(sample_labels == 0)),
            "base_pairs": float(np.mean((sample_labels[res.voting.pairs] == 0).any(axis=1)))}


def pose_isometry(pose_a, pose_b, eps_d, n_points=300, rng=0):
    """How near-isometric two poses (one vertex numbering; the triangulations may differ) are: at
    ``n_points`` random vertices, the same body points on both, the share of point pairs (longer
    than 10% of the diameter) whose geodesic distance changes by more than ``eps_d`` of the larger
    from one pose to the other (such pairs fail criterion (1) under the true map), and the median
    relative change."""
    from intrinsym.distances import intrinsic_distances
    from intrinsym.sampling.samples import Samples

    verts = np.sort(np.random.default_rng(rng).choice(len(pose_a.vertices), n_points, replace=False))
    mats = []
    for pose in (pose_a, pose_b):
        V, F = np.asarray(pose.vertices), np.asarray(pose.faces)
        # each vertex as a point of its first face, a hair inside it (samples lie strictly inside faces)
        first_face = np.full(len(V), len(F), np.int64)
        np.minimum.at(first_face, F.ravel(), np.arange(F.size) // 3)
        face = first_face[verts]
        bary = np.where(F[face] == verts[:, None], 0.998, 0.001)
        s = Samples(positions=np.einsum("ij,ijk->ik", bary, V[F[face]]),
                    spacing=float(np.sqrt(pose.area / n_points)), face=face, barycentric=bary, vertex=verts)
        mats.append(np.asarray(intrinsic_distances(pose, s, cache=False).matrix))
    A, B = mats
    use = np.triu(np.maximum(A, B) > 0.1 * max(A.max(), B.max()), 1)
    rel = np.abs(A - B)[use] / np.maximum(A, B)[use]
    return float(np.mean(rel > eps_d)), float(np.median(rel))


def _labels_2d(image, points):
    """Each sample's region label from the construction's label image (nearest labelled pixel)."""
    from scipy.ndimage import distance_transform_edt

    inside = image >= 0
    _, (ri, ci) = distance_transform_edt(~inside, return_indices=True)
    r = np.clip(np.rint(points[:, 1]).astype(int), 0, image.shape[0] - 1)
    c = np.clip(np.rint(points[:, 0]).astype(int), 0, image.shape[1] - 1)
    return image[ri[r, c], ci[r, c]]


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect
    from intrinsym.shapes.compose import mesh_copies_on_base, region_copies_on_base
    from intrinsym.shapes.region2d import image_mask

    from intrinsym.pipeline import DEFAULTS

    rows = []
    for name in ctx.pick(SILHOUETTES, SILHOUETTES[:1]):
        rel = f"2d/mpeg7/{name}.gif"
        if not ctx.has(rel):
            continue
        region, image = region_copies_on_base(image_mask(ctx.path(rel)), COPIES, source=f"{COPIES} x {rel}")
        for seed in ctx.pick([0, 1, 2], [0]):
            progress(f"composites: {name}, seed {seed}")
            res = detect(region, rng=seed, cache=False)
            lab = _labels_2d(image, np.asarray(res.samples.positions))
            rows.append({"scene": f"{COPIES} x {name}", "kind": "2D", "seed": seed, "samples": len(res.samples),
                         **region_scores(res, lab, COPIES)})
    for cls, poses in ctx.pick(POSES, POSES[:1]):
        rels = [f"3d/tosca/{cls}{k}.off" for k in poses[:COPIES]]
        if not all(ctx.has(r) for r in rels):
            continue
        meshes = [load_shape(ctx.path(r)) for r in rels]
        vertex = int(np.argmin(meshes[0].vertices[:, 2]))  # the lowest point of the first pose: a paw or hoof
        fail, med = pose_isometry(meshes[1], meshes[2], DEFAULTS["eps_d"])
        progress(f"composites: building {cls} x {len(rels)}")
        mesh, face_labels = mesh_copies_on_base(meshes, vertex, source=f"{cls} poses {poses} on a bar")
        for seed in ctx.pick([0, 1, 2], [0]):
            progress(f"composites: {cls}, seed {seed}")
            res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=seed, cache=False)
            lab = face_labels[np.asarray(res.samples.face)]
            rows.append({"scene": f"{cls} poses {', '.join(map(str, poses))}", "kind": "3D", "seed": seed,
                         "samples": len(res.samples), "vertex": vertex, "vertices": int(len(mesh.vertices)),
                         "pose_pairs_failing": fail, "pose_median_change": med, "pose_eps_d": DEFAULTS["eps_d"],
                         **region_scores(res, lab, len(rels))})
    return {"rows": rows, "goal": GOAL}


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    if not rows:
        return "Skipped: the MPEG-7 and TOSCA shapes are absent."
    body = [[r["scene"], r["kind"], r["seed"], f"{r['samples']:,}",
             f"{r.get('base_samples', float('nan')):.0%}, {r.get('base_pairs', float('nan')):.0%}", r["scales"],
             f2(r["group"]),
             " ".join(f2(c) for c in r["copies"]), f2(r["recall"]), f"{f2(r['precision'])} of {r['symmetries']}",
             "yes" if r["separate_scales"] else "no"] for r in rows]
    out = ["Three copies of one shape on a common base, attached at the same local point: MPEG-7 silhouettes on "
           "stems from their lowest point to a bar (`intrinsym.shapes.compose.region_copies_on_base`, 500 samples), "
           "and TOSCA poses of one class standing on a bar at the same vertex, the lowest of the first pose, joined "
           "by a short tube (`mesh_copies_on_base`, 3,000 samples). The poses may cross the bar in space; only "
           "the surface's intrinsic geometry matters. Defaults, no per-shape tuning. *Group*: best IoU of a "
           "non-void symmetry with all copies; *copies*: with each copy (any scale); *recall*: share of the four "
           f"regions matched at IoU >= {res['goal']}; *precision*: share of non-void symmetries matching some region "
           f"at IoU >= {res['goal']}; *separate scales*: the group's match is at a larger scale than each copy's; "
           "*on the base*: the share of the samples on the base (bar or stems, tubes), and of the symmetric pairs Phi "
           "with an end there.", "",
           table(["scene", "kind", "seed", "samples", "on the base: samples, pairs", "scales", "group IoU",
                  "copy IoUs", "recall", "precision", "separate scales"], body, "llrrrrrlrlr"), ""]
    for kind in ("2D", "3D"):
        rs = [r for r in rows if r["kind"] == kind]
        if rs:
            out.append(f"- {kind}: group found (>= {res['goal']}) in {sum(r['group'] >= res['goal'] for r in rs)} of "
                       f"{len(rs)} runs, every copy in {sum(min(r['copies']) >= res['goal'] for r in rs)}; recall "
                       f"{span([r['recall'] for r in rs])}, precision {span([r['precision'] for r in rs])}; group and "
                       f"copies at separate scales in {sum(r['separate_scales'] for r in rs)} of {len(rs)}.")
    r3 = {r["scene"]: r for r in rows if r["kind"] == "3D" and "pose_pairs_failing" in r}
    if r3:
        out.append("- How near-isometric the poses are (poses 1 and 2, geodesic distances between 300 random "
                   "vertices, the same body points on both; pairs longer than 10% of the diameter): " +
                   "; ".join(f"{name}: {r['pose_pairs_failing']:.0%} of the pairs change by more than eps_d = "
                             f"{r['pose_eps_d']} (median change {r['pose_median_change']:.1%})"
                             for name, r in r3.items()) +
                   ". Such pairs cannot satisfy criterion (1) under the map between the copies, so the symmetry "
                   "between copies is only partly there to be voted for.")
    out.append("- Precision counts every symmetry that is not a copy or the group as a miss, although each copy's own "
               "reflection and its limbs are genuine partial symmetries: it is a lower bound on correctness, not a "
               "false-positive rate.")
    return "\n".join(out)
