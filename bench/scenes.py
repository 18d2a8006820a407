"""Detection on generated scenes with known symmetries: the paper's literal values against the defaults.

Scenes: 2 and 3 identical mirror-symmetric figures on a thin base (2D, 500
samples) and 3 flattened figures on a bar (3D, 3,000 samples). Per run: the
best IoU over samples of a non-void detected symmetry with all figures
together ("group") and with each figure at a smaller scale than the group's
match ("copies"). Issue 3's criterion: IoU >= 0.5.
"""

from __future__ import annotations

import numpy as np

from ._common import f2, progress, span, table

GOAL = 0.5


def scene_run(shape, n_figures, seed, params, voxel=None, n_samples=None, cache=False):
    """One detection; (result, group IoU, [IoU per figure])."""
    from intrinsym.pipeline import detect
    from intrinsym.evaluation import best_match
    from intrinsym.shapes.generate import figure_index

    res = detect(shape, n_samples=n_samples, rng=seed, cache=cache, **params)
    lab = figure_index(res.samples.positions, n_figures=n_figures, voxel=voxel)
    g = best_match(res, np.flatnonzero(lab > 0))
    below = res.scales[g[1]].scale if g[1] >= 0 else None
    copies = [best_match(res, np.flatnonzero(lab == f), max_scale=below)[0] for f in range(1, n_figures + 1)]
    return res, g[0], copies


def run(ctx) -> dict:
    from intrinsym.pipeline import PAPER
    from intrinsym.shapes.generate import figures_on_base, figures_on_base_mesh

    seeds2 = ctx.pick(list(range(14)), [0])
    seeds3 = ctx.pick(list(range(6)), [0])
    scenes = [(f"2D, {k} figures", lambda k=k: figures_on_base(k), k, None, None, seeds2) for k in (2, 3)]
    vox = ctx.pick(0.6, 1.2)  # --quick: a coarser mesh of the same scene
    scenes.append(("3D, 3 figures", lambda: figures_on_base_mesh(3, voxel=vox), 3, vox, ctx.pick(3000, 300), seeds3))
    runs = []
    for name, make, k, voxel, n, seeds in scenes:
        shape = make()
        for label, params in (("paper", PAPER), ("defaults", {})):
            for seed in (seeds if label == "defaults" else seeds[:3]):
                progress(f"scenes: {name}, {label}, seed {seed}")
                res, g, copies = scene_run(shape, k, seed, params, voxel, n)
                t = res.timings
                runs.append({"scene": name, "parameters": label, "seed": seed, "scales": len(res.scales),
                             "group": g, "copies": copies, "voting": t["voting"], "ssm": t["ssm"], "scm": t["scm"],
                             "total": t["total"], "distances": t["distances"]})
    return {"runs": runs}


def render(res: dict, ctx, figures) -> str:
    groups: dict = {}
    for r in res["runs"]:
        groups.setdefault((r["scene"], r["parameters"]), []).append(r)
    rows = []
    for (scene, label), rs in groups.items():
        rows.append([scene, label, f"{min(r['seed'] for r in rs)}-{max(r['seed'] for r in rs)}",
                     f"{sum(r['group'] >= GOAL for r in rs)}/{len(rs)}",
                     f"{sum(min(r['copies']) >= GOAL for r in rs)}/{len(rs)}",
                     span([r["group"] for r in rs]), span([min(r["copies"]) for r in rs]),
                     span([r["scales"] for r in rs], 0), span([r["total"] - r["distances"] for r in rs], 1)])
    out = ["Scenes (`intrinsym.shapes.generate`): 2 or 3 identical mirror-symmetric figures on a thin base (2D, 500 "
           "samples) and 3 figures flattened front to back on a bar of flattened section (3D, 3,000 samples; "
           "flattened so that no part is a surface of revolution with a symmetry for every rotation). Per run: "
           "*group* = best IoU over samples of a non-void symmetry with all figures together; *each figure* = the "
           "worst over the figures of the best IoU with that figure at a smaller scale than the group's match. "
           f"A run meets the criterion at IoU >= {GOAL}. The paper's literal values (`intrinsym.pipeline.PAPER`) run "
           "on the first three seeds.", "",
           table(["scene", "parameters", "seeds", "figures together", "each figure", "group IoU", "worst figure IoU",
                  "scales", "after distances s"], rows, "lllrrrrrr"), "",
           "<details><summary>every run</summary>", "",
           table(["scene", "parameters", "seed", "scales", "group IoU", "figure IoUs", "voting s", "ssm s", "scm s",
                  "total s"],
                 [[r["scene"], r["parameters"], r["seed"], r["scales"], f2(r["group"]),
                   " ".join(f2(c) for c in r["copies"]), f2(r["voting"]), f2(r["ssm"]), f2(r["scm"]), f2(r["total"])]
                  for r in res["runs"]], "llrrrlrrrr"), "", "</details>", ""]
    misses = [r for r in res["runs"] if r["parameters"] == "defaults" and min(r["copies"]) < GOAL]
    if misses:
        out.append("- Defaults, runs where some figure is not found on its own: " + "; ".join(
            f"{r['scene']} seed {r['seed']} ({' / '.join(f2(c) for c in r['copies'])})" for r in misses) + ".")
    paper = [r for r in res["runs"] if r["parameters"] == "paper"]
    if paper:
        out.append(f"- The paper's literal values: best figure IoU {max(max(r['copies']) for r in paper):.2f}, group "
                   f"{span([r['group'] for r in paper])}: with tol = 0, fractions p_e/p_t of N and sigma = 0.01, "
                   "voting "
                   "keeps few short pairs and the SCM is nearly all zero (the defaults' comments in "
                   "`src/intrinsym/pipeline.py` give each change and what it bought).")
    return "\n".join(out)
