"""Robustness to vertex noise (the paper's Fig. 11): pair recall on TOSCA feature points against the noise level.

Isotropic Gaussian vertex noise (``Mesh.with_noise``: mean displacement over
mean edge length), the defaults; recall as in the feature-point section.
"""

from __future__ import annotations

import numpy as np

from ._common import f2, progress, table

MESHES = ["cat0", "centaur0", "michael0"]
LEVELS = [0.0, 0.25, 0.5, 1.0]
SEEDS = [0, 1]


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect

    from .features import TOLERANCE, score, tosca_truth

    rows = []
    for name in ctx.pick(MESHES, MESHES[:1]):
        rel = f"3d/tosca/{name}.off"
        if not ctx.has(rel):
            continue
        vertices, gt = tosca_truth(ctx, name)
        clean = load_shape(ctx.path(rel))
        for level in ctx.pick(LEVELS, [0.0, 1.0]):
            for seed in ctx.pick(SEEDS, [0]):
                progress(f"noise: {name}, level {level}, seed {seed}")
                mesh = clean.with_noise(level, rng=seed) if level > 0 else clean
                res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=seed, cache=False)
                rec, per_scale, chance = score(mesh, res, vertices, gt, seed)
                rows.append({"mesh": name, "level": level, "seed": seed, "recall": rec,
                             "best_scale": float(np.nanmax(per_scale)) if per_scale else float("nan"),
                             "random": chance, "scales": len(res.scales)})
    return {"tolerance": TOLERANCE, "rows": rows}


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    if not rows:
        return "Skipped: the TOSCA meshes are absent."
    levels = sorted({r["level"] for r in rows})
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    seeds = sorted({r["seed"] for r in rows})

    def cell(m, lv, key):
        v = [r[key] for r in rows if r["mesh"] == m and r["level"] == lv]
        return f"{np.mean(v):.2f} ({' '.join(f2(x) for x in v)})" if v else "-"

    body = [[m, what] + [cell(m, lv, key) for lv in levels]
            for m in meshes for what, key in (("Phi", "recall"), ("best scale", "best_scale"), ("random", "random"))]
    means = {lv: np.mean([r["recall"] for r in rows if r["level"] == lv]) for lv in levels}
    return "\n".join([
        f"Pair recall (tolerance {res['tolerance']:g} h) against the noise level (mean vertex displacement over mean "
        f"edge length); defaults, seeds {', '.join(map(str, seeds))} (the seed draws both the noise and the "
        "detector); each cell the mean over seeds, then each seed's value.", "",
        table(["mesh", "pairs scored"] + [f"noise {lv:g}" for lv in levels], body, "ll" + "r" * len(levels)), "",
        "- Mean recall of Phi over meshes and seeds: " + ", ".join(f"{means[lv]:.2f} at {lv:g}" for lv in levels)
        + ". The paper shows its Fig. 11 at level 1.0 without a number."])
