"""Ablations: what the paper argues for, and the defaults' choices, each changed alone on the same shapes.

The paper's own comparisons: one-pair against two-pair voting (Fig. 6), the
IDP against Sec. 5's simpler signatures (mean supporting width, the pair's
own width), the SCM with and without the translation upper bound (Sec. 6),
and the distance method (exact MMP, the paper's, against fast marching and
the heat method; exact MMP costs minutes to tens of minutes per
3,000-sample mesh here, so it runs on the first 3D scene seed and on
TOSCA centaur0 only, about 6 minutes each). The defaults' own choices: voting's stop (pairs per
sample, for p_t), its keep threshold (set pairs per sample, for p_e) and the
near-identity guard (min_width). Measured on the generated scenes (2D seeds
0-4, 3D seeds 0-2: figures together, each figure) and on TOSCA feature
points (pair recall of Phi and of the best scale), defaults otherwise.
"""

from __future__ import annotations

import numpy as np

from intrinsym.parameters import PerSample

from ._common import f2, progress, table

#: (label, parameter overrides, distance method or None, which shapes: "all", "3d", "2d" or
#: "3d-few" (the first 3D scene seed and the meshes of EXACT_MESHES))
VARIANTS = [
    ("defaults", {}, None, "all"),
    ("one-pair voting (Fig. 6c)", {"voting_scheme": "one-pair"}, None, "all"),
    ("signature: mean supporting width", {"profile": "mean-width"}, None, "all"),
    ("signature: pair width d(p, q)", {"profile": "width"}, None, "all"),
    ("no translation upper bound", {"translation_bound": False}, None, "all"),
    ("distances: heat method", {}, "heat", "3d"),
    ("distances: exact MMP (the paper's)", {}, "exact", "3d-few"),
    ("pairs per sample x 2/3 (p_t)", {"p_t": "x2/3"}, None, "all"),
    ("pairs per sample x 4/3 (p_t)", {"p_t": "x4/3"}, None, "all"),
    ("set pairs per sample 0.0125 (p_e)", {"p_e": PerSample(0.0125)}, None, "all"),
    ("set pairs per sample 0.05 (p_e)", {"p_e": PerSample(0.05)}, None, "all"),
    ("near-identity guard 1.5 h", {"min_width": 1.5}, None, "all"),
    ("near-identity guard 6 h", {"min_width": 6.0}, None, "all"),
]
FEATURE_MESHES = ["cat0", "centaur0"]
#: exact MMP's feature meshes: centaur0's 3,000 rows take about 6 minutes on 2 cores, cat0's about 22
EXACT_MESHES = ["centaur0"]
GOAL = 0.5


def _params(overrides, kind):
    from intrinsym.pipeline import KIND_DEFAULTS

    out = {}
    for k, v in overrides.items():
        if isinstance(v, str) and v.startswith("x"):
            num, den = v[1:].split("/")
            v = PerSample(KIND_DEFAULTS[kind][k].pairs * float(num) / float(den))  # the kind's pairs per sample
        out[k] = v
    return out


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect
    from intrinsym.shapes.generate import figures_on_base, figures_on_base_mesh

    from .features import score, tosca_truth
    from .scenes import scene_run

    variants = ctx.pick(VARIANTS, [v for v in VARIANTS if v[0] in ("defaults", "one-pair voting (Fig. 6c)",
                                                                   "signature: pair width d(p, q)",
                                                                   "distances: heat method",
                                                                   "distances: exact MMP (the paper's)")])
    scenes = [("2D, 2 figures", figures_on_base(2), 2, None, None, ctx.pick([0, 1, 2, 3, 4], [0])),
              ("2D, 3 figures", figures_on_base(3), 3, None, None, ctx.pick([0, 1, 2, 3, 4], [])),
              ("3D, 3 figures", figures_on_base_mesh(3, voxel=ctx.pick(0.6, 1.2)), 3, ctx.pick(0.6, 1.2),
               ctx.pick(3000, 300), ctx.pick([0, 1, 2], [0]))]
    meshes = [(m, load_shape(ctx.path(f"3d/tosca/{m}.off")), tosca_truth(ctx, m))
              for m in ctx.pick(FEATURE_MESHES, FEATURE_MESHES[:1]) if ctx.has(f"3d/tosca/{m}.off")]
    rows = []
    for label, overrides, method, where in variants:
        for name, shape, k, voxel, n, seeds in scenes:
            if where in ("3d", "3d-few") and shape.kind != "mesh" or where == "2d" and shape.kind == "mesh":
                continue
            for seed in (seeds[:1] if where == "3d-few" else seeds):
                progress(f"ablations: {label}, {name}, seed {seed}")
                p = dict(_params(overrides, shape.kind), distance_method=method)
                res, g, copies = scene_run(shape, k, seed, p, voxel, n, cache=True)  # the variants share distances
                rows.append({"variant": label, "shape": name, "seed": seed, "group": g, "copies": copies,
                             "after_distances": res.timings["total"] - res.timings["distances"],
                             "distances": res.timings["distances"]})
        for name, mesh, (vertices, gt) in meshes:
            if where == "2d" or where == "3d-few" and name not in EXACT_MESHES:
                continue
            progress(f"ablations: {label}, {name}")
            res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=ctx.seed, distance_method=method,
                         **_params(overrides, "mesh"))
            rec, per_scale, _ = score(mesh, res, vertices, gt, ctx.seed)
            rows.append({"variant": label, "shape": f"tosca/{name}", "seed": ctx.seed, "recall": rec,
                         "best_scale": float(np.nanmax(per_scale)) if per_scale else float("nan"),
                         "after_distances": res.timings["total"] - res.timings["distances"],
                         "distances": res.timings["distances"]})
    return {"rows": rows, "goal": GOAL}


def summary(rows, goal):
    """Per variant: scene tallies and feature recalls, in the variants' order."""
    out = {}
    for r in rows:
        v = out.setdefault(r["variant"], {"scenes": {}, "features": {}, "times": []})
        v["times"].append(r["after_distances"])
        if "group" in r:
            t = v["scenes"].setdefault(r["shape"], [0, 0, 0])
            t[0] += r["group"] >= goal
            t[1] += min(r["copies"]) >= goal
            t[2] += 1
        else:
            v["features"][r["shape"]] = (r["recall"], r["best_scale"])
    return out


def _beats(v, base) -> bool:
    pairs = [(v["scenes"][n][k], base["scenes"][n][k]) for n in v["scenes"] if n in base["scenes"] for k in (0, 1)]
    pairs += [(v["features"][n][0], base["features"][n][0]) for n in v["features"] if n in base["features"]]
    return bool(pairs) and all(a >= b for a, b in pairs) and any(a > b for a, b in pairs)


#: the defaults' own choices and the variants that test them
FAMILIES = [("voting's stop, p_t (pairs per sample: 4 in 2D, 3 in 3D)", "pairs per sample"),
            ("voting's keep threshold, p_e (0.025 pairs per sample per set)", "set pairs per sample"),
            ("the near-identity guard (min_width 3 h)", "near-identity guard"),
            ("the distance method (fmm)", "distances:")]


def _score(rows, label, keys):
    """Over the runs ``keys`` ((shape, seed) pairs): scene runs with each figure found, with the figures
    together found, and the mean recall of Phi on the feature meshes (higher is better)."""
    mine = [r for r in rows if r["variant"] == label and (r["shape"], r["seed"]) in keys]
    scenes = [r for r in mine if "group" in r]
    rec = [r["recall"] for r in mine if "recall" in r]
    return (sum(min(r["copies"]) >= GOAL for r in scenes), sum(r["group"] >= GOAL for r in scenes),
            float(np.mean(rec)) if rec else float("nan"))


def _choices(rows):
    lines = []
    for what, prefix in FAMILIES:
        labels = list(dict.fromkeys(r["variant"] for r in rows if r["variant"].startswith(prefix)))
        if not labels:
            continue
        parts, better, worse = [], [], []
        for la in labels:
            keys = {(r["shape"], r["seed"]) for r in rows if r["variant"] == la}
            a, b = _score(rows, la, keys), _score(rows, "defaults", keys)  # the defaults on the same runs
            parts.append(f"{la}: {a[0]} each / {a[1]} together / recall {f2(a[2])} against the defaults' "
                         f"{b[0]} / {b[1]} / {f2(b[2])} on the same {len(keys)} runs")
            if (a[0], a[1]) > (b[0], b[1]) and not a[2] < b[2] - 0.05:
                better.append(la)
            elif (a[0], a[1]) < (b[0], b[1]) or a[2] < b[2] - 0.05:
                worse.append(la)
        verdict = (f"**{', '.join(better)} scored higher here**: a candidate, to be confirmed on more seeds" if better
                   else "the default stands: " + ("every alternative tried scores lower on some measure"
                                                  if len(worse) == len(labels) else
                                                  "no alternative tried scores higher on the scenes without losing "
                                                  "recall"))
        lines.append(f"- {what}: " + "; ".join(parts) + f". {verdict[0].upper()}{verdict[1:]}.")
    return lines


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    if not rows:
        return "Not run."
    s = summary(rows, res["goal"])
    scene_names = list(dict.fromkeys(r["shape"] for r in rows if "group" in r))
    mesh_names = list(dict.fromkeys(r["shape"] for r in rows if "group" not in r))
    body = []
    for label, v in s.items():
        cells = [f"{v['scenes'][n][0]}/{v['scenes'][n][2]}, {v['scenes'][n][1]}/{v['scenes'][n][2]}"
                 if n in v["scenes"] else "" for n in scene_names]
        cells += [f"{f2(v['features'][n][0])}, {f2(v['features'][n][1])}" if n in v["features"] else ""
                  for n in mesh_names]
        body.append([label] + cells + [f2(float(np.mean(v["times"])), 1)])
    out = [f"Each row changes one thing from the defaults. Scenes: runs with the figures together found (IoU >= "
           f"{res['goal']}), then runs with each figure found; feature meshes: pair recall of Phi, then of the best "
           "scale (tolerance 2 h); the mean time after the distances over the row's runs. Exact MMP (the paper's "
           "distances) runs on the first 3D scene seed and on TOSCA centaur0 only: minutes to tens of minutes per "
           "3,000-sample mesh (the distance section's estimates); the comparison of the distance methods below "
           "counts the defaults on the same runs.", "",
           table(["variant"] + [f"{n}: together, each" for n in scene_names] +
                 [f"{n}: Phi, best scale" for n in mesh_names] + ["after distances s"], body), ""]
    base = s.get("defaults")
    if base:
        notes = []
        for label, v in s.items():
            if label == "defaults":
                continue
            # against the defaults on this variant's own runs (some variants run on fewer shapes)
            keys = {(r["shape"], r["seed"]) for r in rows if r["variant"] == label}
            a, b = _score(rows, label, keys), _score(rows, "defaults", keys)
            notes.append(f"{label}: figures together {a[1] - b[1]:+d} runs, each figure {a[0] - b[0]:+d}"
                         + (f", recall of Phi {a[2] - b[2]:+.2f}" if a[2] == a[2] else "") + f" ({len(keys)} runs)")
        out.append("- Against the defaults on the same runs: " + "; ".join(notes) + ".")
        out += _choices(rows)
        better = [label for label, v in s.items() if label != "defaults" and _beats(v, base)]
        out.append("- One-change variants at least as good as the defaults on every scene tally and every recall, "
                   "and better on one: " + (", ".join(better) if better else "none") + ".")
    return "\n".join(out)
