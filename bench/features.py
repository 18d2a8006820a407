"""Pair recall on ground-truth symmetric feature points (TOSCA, SCAPE, SHREC'07); defaults, no per-shape tuning.

The share of ground-truth symmetric feature pairs (reflection pairs and every
pair of a rotational orbit, ``../shared/README.md``) matched by a detected
pair with both ends within ``TOLERANCE`` sample spacings, measured over the
mesh; for all of Phi, for each scale's pairs, and for as many random sample
pairs as Phi (what chance gives).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import f2, progress, table

TOLERANCE = 2.0
TOSCA = ["cat0", "centaur0", "david0", "dog0", "gorilla1", "horse0", "michael0", "victoria0", "wolf0"]
PSB_CLASSES = {1: "human", 2: "cup", 3: "glasses", 4: "airplane", 5: "ant", 6: "chair", 7: "octopus", 9: "teddy",
               10: "hand", 11: "plier", 12: "fish", 13: "bird", 15: "armadillo", 20: "fourleg"}


def orbits(path: Path):
    return [line.split() for line in path.read_text().splitlines() if line.strip()]


def feature_vertices(path: Path) -> np.ndarray:
    return np.array([int(line.split()[0]) for line in path.read_text().splitlines() if line.strip()], np.int64)


def tosca_truth(ctx, name):
    """(feature vertices, symmetric feature pairs) of a TOSCA mesh's class."""
    from intrinsym.evaluation import symmetric_feature_pairs

    cls = name.rstrip("0123456789")
    gt = ctx.path("groundtruth/tosca")
    return feature_vertices(gt / f"{cls}.pid"), symmetric_feature_pairs(orbits(gt / f"{cls}.sym.info"))


def cases(ctx):
    """(name, class, mesh path, ground-truth files) of every mesh with feature points, present or not."""
    tosca = ctx.pick(TOSCA, TOSCA[:1])
    for name in tosca:
        cls = name.rstrip("0123456789")
        yield (f"tosca/{name}", cls, ctx.path(f"3d/tosca/{name}.off"), ctx.path(f"groundtruth/tosca/{cls}.pid"),
               ctx.path(f"groundtruth/tosca/{cls}.sym.info"))
    yield ("scape/mesh000", "human (scape)", ctx.path("3d/scape/mesh000.off"), ctx.path("groundtruth/scape/scape.pid"),
           ctx.path("groundtruth/scape/scape.sym.info"))
    shrec = ctx.path("groundtruth/shrec07_sym")
    vts = sorted(shrec.glob("*.vts"), key=lambda p: int(p.stem)) if shrec.exists() else []
    for v in ctx.pick(vts, vts[:1]):
        cls = (int(v.stem) - 1) // 20 + 1
        sym = shrec / f"class{cls:02d}_{PSB_CLASSES.get(cls, '?')}.sym.info"
        yield (f"psb/{v.stem}", PSB_CLASSES.get(cls, "?"), ctx.path(f"3d/psb_shrec07/{v.stem}.off"), v, sym)


def score(mesh, res, vertices, gt, seed):
    """Recall of Phi, of each scale, and of random pairs."""
    from intrinsym.evaluation import pair_recalls

    n = len(res.samples.positions)
    rand = np.random.default_rng(seed).integers(0, n, size=(len(res.voting.pairs), 2))
    sets = [res.voting.pairs] + [sc.pairs for sc in res.scales] + [rand[rand[:, 0] != rand[:, 1]]]
    scores = pair_recalls(mesh, res, vertices, gt, sets, tolerance=TOLERANCE)
    return scores[0], scores[1:-1], scores[-1]


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect
    from intrinsym.evaluation import symmetric_feature_pairs

    rows = []
    for name, cls, path, pid, sym in cases(ctx):
        if not (path.exists() and pid.exists() and sym.exists()):
            continue
        progress(f"features: {name}")
        mesh = load_shape(path)
        vertices = feature_vertices(pid)
        gt = symmetric_feature_pairs(orbits(sym))
        gt = gt[(gt < len(vertices)).all(axis=1)]
        # 3,000 samples (the paper's), or one per vertex on a smaller mesh
        n = min(ctx.pick(3000, 400), mesh.sample_capacity())
        res = detect(mesh, n_samples=n, rng=ctx.seed, cache=False)
        rec, per_scale, chance = score(mesh, res, vertices, gt, ctx.seed)
        rows.append({"shape": name, "class": cls, "samples": len(res.samples), "feature_pairs": int(len(gt)),
                     "recall": rec, "per_scale": per_scale, "scale_pairs": [len(sc.pairs) for sc in res.scales],
                     "random": chance, "pairs": len(res.voting.pairs), "scales": len(res.scales)})
    return {"tolerance": TOLERANCE, "rows": rows}


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    if not rows:
        return "Skipped: no mesh with feature points in the data folder."
    tol = res["tolerance"]
    out = [f"*Pair recall*: the share of ground-truth symmetric feature pairs (reflection pairs of `.sym.info`, and "
           f"every pair of a rotational orbit) for which some detected pair has its two ends within {tol:g} sample "
           "spacings h of the two feature points, distances over the mesh (Dijkstra over its edges). *Random*: as "
           "many uniformly random sample pairs as Phi. *Best scale*: the scale whose own pairs have the highest "
           "recall; *largest*: the largest scale's. Defaults, seed 0, 3,000 samples (one per vertex on a smaller "
           "mesh).", ""]
    body = []
    for r in rows:
        ps = r["per_scale"]
        k = int(np.nanargmax(ps)) if ps and not np.all(np.isnan(ps)) else -1
        body.append([r["shape"], r["class"], f"{r['samples']:,}", r["feature_pairs"], f2(r["recall"]),
                     f2(r["random"]), f"{f2(ps[k])} (scale {k}, {r['scale_pairs'][k]:,} pairs)" if k >= 0 else "-",
                     f2(ps[0]) if ps else "-", f"{r['pairs']:,}", r["scales"]])
    out += [table(["shape", "class", "samples", "feature pairs", "recall, Phi", "recall, random", "best scale",
                   "largest scale", "pairs", "scales"], body, "llrrrrlrrr"), ""]
    rec = np.array([r["recall"] for r in rows])
    rnd = np.array([r["random"] for r in rows])
    sets = {"TOSCA and SCAPE": [r for r in rows if not r["shape"].startswith("psb")],
            "SHREC'07": [r for r in rows if r["shape"].startswith("psb")]}
    for label, rs in sets.items():
        if rs:
            out.append(f"- {label}: mean recall {np.mean([r['recall'] for r in rs]):.2f} (random pairs "
                       f"{np.mean([r['random'] for r in rs]):.2f}) over {len(rs)} meshes; mean of the best scale "
                       f"{np.mean([np.nanmax(r['per_scale']) for r in rs if r['per_scale']]):.2f}.")
    classes: dict = {}
    for r in rows:
        classes.setdefault(r["class"], []).append(r)
    out += ["Per class (means over its meshes):", "",
            table(["class", "meshes", "recall, Phi", "recall, random", "best scale"],
                  [[c, len(rs), f2(np.mean([r["recall"] for r in rs])), f2(np.mean([r["random"] for r in rs])),
                    f2(np.mean([np.nanmax(r["per_scale"]) for r in rs if r["per_scale"]]))]
                   for c, rs in classes.items()]), ""]
    poor = [r for r in rows if r["recall"] < 0.75]
    if poor:
        out.append("- Poor (recall < 0.75): " + ", ".join(f"{r['shape']} ({r['class']}) {r['recall']:.2f} against "
                                                       f"random {r['random']:.2f}" for r in poor) + ".")
        classes = {r["class"] for r in poor}
        why = []
        if "octopus" in classes:
            why.append("the octopus's pairs are all pairs of its 8-fold orbits, and its curled arms change distances "
                       "by up to 45% (`../shared/README.md`), far beyond criterion (1)'s eps_d = 3%")
        if "hand" in classes:
            why.append("the hand is only roughly symmetric (thumb against little finger: 19-24% per the README)")
        unknown = sorted(classes - {"octopus", "hand"})
        if unknown:
            why.append(f"for {', '.join(unknown)}: not established")
        if any(r["samples"] < 3000 for r in poor):
            why.append("a mesh with fewer than 3,000 vertices gets fewer samples, so 2 h is a wider tolerance and "
                       "chance is higher")
        if why:
            out.append("- Likely causes: " + "; ".join(why) + ".")
    out.append(f"- Overall: mean recall {rec.mean():.2f} against {rnd.mean():.2f} for random pairs over {len(rows)} "
               "meshes. This scores the voted pairs and each scale's: it says that voting finds the intrinsic "
               "reflection's pairs and which scale holds most of them, not that a scale holds nothing else.")
    return "\n".join(out)
