"""Self-maps on TOSCA poses that no choice was made on, beside the functional-map baseline.

The maps section's TOSCA meshes are each class's first pose (pose 0; gorilla1), where most classes
are mirror symmetric vertex for vertex. The maps' and the compaction's defaults were chosen on
generated scenes, centaur0, and the cat and centaur scenes of poses 0-2 (docs/decisions.md); ZoomOut's
measurements (an option, off) used cat1, centaur1, dog1, gorilla5, michael1, victoria1, horse5 and
wolf1. The poses here (cat2, cat3, centaur2-4, dog2, horse6, michael2, wolf2) were only used to
compare two ZoomOut factors, with the option on; no default was chosen on them.

Scored as the maps section scores feature orbits (:func:`bench.maps.features`: seed 1, 3,000
samples, the same baseline). One more column says how far the pose is from intrinsically symmetric:
*the truth's distortion*, the mean and 90th percentile of |d(u, v) - d(s(u), s(v))| / L_X over pairs
of 100 random vertices, where s is pose 0's vertex mirror (exact there: plane-mirror residual <=
0.001 sqrt(area)) carried to the pose by the shared vertex numbering, and d the mesh's geodesics
(heat method); L_X the largest of those distances. The compaction keeps a map whose 90th percentile
is within ``map_max_distortion`` (0.03) of L_X.
"""

from __future__ import annotations

import numpy as np

from ._common import f2, progress, table
from .maps import EXACT, SEED, THRESHOLDS, feature_tables

#: TOSCA poses no default was chosen on
POSES = ["cat2", "cat3", "centaur2", "centaur3", "centaur4", "dog2", "horse6", "michael2", "wolf2"]
#: random vertices of the truth's distortion
N_VERTICES = 100


def _cases(ctx):
    for name in ctx.pick(POSES, POSES[:1]):
        cls = name.rstrip("0123456789")
        yield (f"tosca/{name}", cls, ctx.path(f"3d/tosca/{name}.off"), ctx.path(f"groundtruth/tosca/{cls}.pid"),
               ctx.path(f"groundtruth/tosca/{cls}.sym.info"))


def truth_distortion(pose, mirror, geo, n: int = N_VERTICES, seed: int = 0):
    """Mean and 90th percentile of |d(u, v) - d(s(u), s(v))| / L over pairs of ``n`` random vertices of
    ``pose`` (``mirror``: s as a (V,) vertex map; ``geo``: its :class:`~bench.mapscore.MeshGeodesics`)."""
    used = np.unique(np.asarray(pose.faces))
    U = np.random.default_rng(seed).choice(used, size=min(n, len(used)), replace=False)
    S = mirror[U]
    du = np.array([geo.from_vertex(int(u))[U] for u in U])
    ds = np.array([geo.from_vertex(int(s))[S] for s in S])
    L = float(max(du[np.isfinite(du)].max(), ds[np.isfinite(ds)].max()))
    iu = np.triu_indices(len(U), 1)
    e = np.abs(du - ds)[iu] / L
    e = e[np.isfinite(e)]
    return float(e.mean()), float(np.percentile(e, 90))


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect

    from .maps import features
    from .mapscore import MeshGeodesics, plane_mirror

    rows = features(ctx, detect, list(c for c in _cases(ctx) if all(p.exists() for p in c[2:])))
    for r in rows:
        cls = r["class"]
        progress(f"poses: the truth's distortion on {r['mesh']}")
        ref_path = ctx.path(f"3d/tosca/{cls}0.off")
        r["truth_distortion"] = None
        if not ref_path.exists():
            continue
        ref, pose = load_shape(ref_path), load_shape(ctx.path(f"3d/{r['mesh']}.off"))
        mirror, fit = plane_mirror(ref)
        if fit["residual_mean"] > EXACT or len(ref.vertices) != len(pose.vertices):
            continue
        r["truth_distortion"] = list(truth_distortion(pose, mirror, MeshGeodesics(pose)))
    return {"features": rows, "seed": SEED, "thresholds": list(THRESHOLDS)}


def render(res: dict, ctx, figures) -> str:
    t0, t1 = (str(t) for t in res["thresholds"])
    feats = res["features"]
    out = feature_tables(feats, res["seed"], t0, t1)
    body = []
    for r in feats:
        td, bd = r.get("truth_distortion"), r.get("best_map_distortion")
        body.append([r["mesh"], f2(r["ours"][t0]["single"]), f2(r["baseline"][t0]["single"]) if r["baseline"] else "-",
                     f"{r.get('best_map_reach', float('nan')):.2f}",
                     f"{bd[0]:.4f} / {bd[1]:.4f}" if bd else "-",
                     f"{td[0]:.4f} / {td[1]:.4f}" if td else "- (pose 0 not an exact mirror)"])
    out += ["Why: the single best map's reach (the share of the samples it maps) and distortion (mean / p90, "
            "L_X), beside the truth's distortion (module text):", "",
            table(["mesh", f"ours, {t0}", f"baseline, {t0}", "best map's reach", "best map's distortion",
                   "the truth's distortion"], body), ""]
    over = [r for r in feats if r.get("truth_distortion") and r["truth_distortion"][1] > 0.03]
    known = [r for r in feats if r.get("truth_distortion")]
    if known:
        out += [f"- The truth's 90th-percentile distortion is above the compaction's 0.03 L_X on {len(over)} of "
                f"{len(known)} poses: there the pose's left-right map is not a near-isometry by the detector's "
                "own measure, and the maps it keeps are of the parts that still are.", ""]
    return "\n".join(out)
