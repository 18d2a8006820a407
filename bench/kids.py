"""Agreement of detected pairs with the KIDS dense symmetry map (an involution on every KIDS mesh's vertices).

A sample pair (i, j) agrees when sample j lies within ``TOLERANCE`` sample
spacings (over the mesh) of the map's image of sample i; scored for the
largest scale, the best scale (of at least 100 pairs), all of Phi and as
many random pairs.
"""

from __future__ import annotations

import numpy as np

from ._common import f2, progress, table

TOLERANCE = 2.0
MAP = "groundtruth/kids/kids_sym_0based.txt"


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect
    from intrinsym.evaluation import map_agreement

    if not ctx.has(MAP) or not ctx.has("3d/kids"):
        return {"rows": []}
    sym = np.loadtxt(ctx.path(MAP), dtype=np.int64)
    rows = []
    for path in ctx.pick(sorted(ctx.path("3d/kids").glob("*.off")), sorted(ctx.path("3d/kids").glob("*.off"))[:1]):
        progress(f"kids: {path.name}")
        mesh = load_shape(path)
        res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=ctx.seed, cache=False)
        phi = res.voting.pairs
        rand = np.random.default_rng(ctx.seed).integers(0, len(res.samples), size=(len(phi), 2))
        agree = [map_agreement(mesh, res, sym, sc.pairs, tolerance=TOLERANCE) for sc in res.scales]
        rows.append({"mesh": path.name, "scale_pairs": [len(sc.pairs) for sc in res.scales], "per_scale": agree,
                     "phi_pairs": len(phi), "phi": map_agreement(mesh, res, sym, phi, tolerance=TOLERANCE),
                     "random": map_agreement(mesh, res, sym, rand, tolerance=TOLERANCE)})
    return {"tolerance": TOLERANCE, "rows": rows}


def render(res: dict, ctx, figures) -> str:
    if not res["rows"]:
        return "Skipped: the KIDS meshes or their symmetry map are absent."
    body = []
    for r in res["rows"]:
        big = [k for k, m in enumerate(r["scale_pairs"]) if m >= 100]
        k = max(big, key=lambda k: r["per_scale"][k]) if big else -1
        body.append([r["mesh"], f"{r['scale_pairs'][0]:,}, {f2(r['per_scale'][0])}" if r["scale_pairs"] else "-",
                     f"{k}, {r['scale_pairs'][k]:,}, {f2(r['per_scale'][k])}" if k >= 0 else "-",
                     f"{r['phi_pairs']:,}, {f2(r['phi'])}", f2(r["random"]), len(r["scale_pairs"])])
    phi = [r["phi"] for r in res["rows"]]
    return "\n".join([
        f"A pair (i, j) agrees when sample j is within {res['tolerance']:g} h (over the mesh) of the map's image of "
        "sample i. Defaults, seed 0, 3,000 samples.", "",
        table(["mesh", "largest scale: pairs, agreement", "best scale (>= 100 pairs): index, pairs, agreement",
               "Phi: pairs, agreement", "random pairs", "scales"], body), "",
        f"- {min(phi):.2f}-{max(phi):.2f} of all voted pairs are the body's reflection (random pairs: "
        f"{max(r['random'] for r in res['rows']):.2f} at most); the rest are partial symmetries the global map does "
        "not name (limb to limb, end to end). Where the best scale agrees far more than the largest, the "
        "reflection is concentrated at one scale but not alone there."])
