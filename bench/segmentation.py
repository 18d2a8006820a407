"""Symmetry-driven hierarchical segmentation (Sec. 7, Fig. 16-17) on the Princeton Segmentation Benchmark.

Each SHREC'07 mesh with human segmentations in the shared data
(``groundtruth/psb_seg``, 6-16 annotators each) is detected once (defaults,
3,000 samples or one per vertex, seed 1) and cut from its hierarchy
(:func:`intrinsym.segmentation.segment.segment`) at each human
segmentation's own count; the baselines (:mod:`bench.segbaselines`) are cut
at the same counts, and so is an ablation (:data:`ABLATION`: the same minima-rule segments merged
the same way, with no symmetry). Every segmentation is scored against the human one of its
count with the benchmark's metrics (:mod:`bench.segscore`; Chen, Golovinskiy,
Funkhouser 2009): Rand index error, global and local consistency errors,
cut discrepancy; a mesh's figure is the mean over its annotators, a class's
the mean over its meshes.

Tuning: the segmentation's rules were written looking at PSB 1's cuts (a
human; the first picture made) and the boundaries section's tuning meshes
2, 125, 182; those four are marked. Nothing was tuned on the rest.
"""

from __future__ import annotations

import time

import numpy as np

from ._common import f2, table

from .boundaries import SEED  # one detection per mesh serves both sections (the distance cache)
TUNING = ["1", "2", "125", "182"]
#: PSB id -> class (the benchmark's 20-model classes, ids 1-20 human, 21-40 cup, ...)
CLASSES = ["human", "cup", "glasses", "airplane", "ant", "chair", "octopus", "table", "teddy", "hand", "plier",
           "fish", "bird", "spring", "armadillo", "bust", "mechanic", "bearing", "vase", "fourleg"]
METRICS = ["rand_index", "gce", "lce", "cut_discrepancy"]
#: the mesh whose hierarchy is drawn (a tuning one: it was looked at), and the count of its cut
FIGURE, FIGURE_COUNT = "1", 8
#: the ablation: our pipeline's minima-rule segments merged by NormCuts' objective, no symmetry at all
#: (what the merging below the finest cut does where the hierarchy removed no minima-rule boundary)
ABLATION = "minima + normalized cut"


def psb_class(mid: str) -> str:
    return CLASSES[(int(mid) - 1) // 20]


def _methods():
    from . import segbaselines

    return {"normalized cut": segbaselines.normalized_cut, "spectral cut": segbaselines.normalized_cut_spectral,
            "k-means": segbaselines.kmeans_segmentation}


def run(ctx) -> dict:
    from intrinsym.outputs import shape_labels
    from intrinsym.outputs.labels import face_labels
    from intrinsym.segmentation.normcut import face_graph, merge_segments
    from intrinsym.segmentation.segment import segment

    from .boundaries import psb_detections
    from .segscore import read_seg, score

    from .levels import _render_installed

    rows, figure = [], None
    for mid, mesh, segs, res in psb_detections(ctx, "segmentation"):
        V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        humans = [read_seg(s) for s in segs]
        lab = shape_labels(mesh, res)
        scores = {name: [] for name in ["ours", *_methods(), ABLATION]}
        times = {name: 0.0 for name in scores}
        reached = []
        minima = np.asarray(lab.segments)
        minima = face_labels(F, np.where(minima >= 0, minima, minima.max(initial=-1) + 1))
        minima = np.unique(minima, return_inverse=True)[1].ravel()
        graph = face_graph(V, F)
        for h in humans:
            k = len(np.unique(h))
            t = time.perf_counter()
            sg = segment(mesh, res, k, labels=lab)
            times["ours"] += time.perf_counter() - t
            reached.append(sg.n_segments)
            scores["ours"].append(score(V, F, sg.face_labels, [h]))
            # (at counts above the minima-rule segments', all of them: short of the count, as ours can be)
            merged = merge_segments(minima, graph, k)[minima] if k <= minima.max() else minima
            scores[ABLATION].append(score(V, F, merged, [h]))
            for name, method in _methods().items():
                t = time.perf_counter()
                out = method(V, F, k, rng=SEED)
                times[name] += time.perf_counter() - t
                scores[name].append(score(V, F, out, [h]))
        rows.append({"mesh": mid, "class": psb_class(mid), "tuning": mid in TUNING, "faces": len(F),
                     "annotators": len(humans), "counts": [int(len(np.unique(h))) for h in humans],
                     "reached": reached, "nodes": len(sg.hierarchy.nodes),
                     "levels": int(sg.hierarchy.level.max()) + 1,
                     "scores": {n: {m: float(np.mean([s[m] for s in v])) for m in METRICS} for n, v in scores.items()},
                     "seconds": {n: t / len(humans) for n, t in times.items()}})
        if mid == FIGURE and _render_installed():
            from intrinsym.render.hierarchy import hierarchy_figure

            seg = segment(mesh, res, FIGURE_COUNT, labels=lab)
            figure = {"figure": hierarchy_figure(mesh, seg, lab, ctx.figures).name, "mesh": mid,
                      "count": FIGURE_COUNT, "nodes": len(seg.hierarchy.nodes)}
            (ctx.figures / figure["figure"]).rename(ctx.figures / "segmentation_hierarchy.png")
            figure["figure"] = "segmentation_hierarchy.png"
    return {"rows": rows, "tuning": TUNING, "seed": SEED, "methods": ["ours", *_methods(), ABLATION],
            "figure": figure}


def _mean(rows, method, metric):
    return float(np.mean([r["scores"][method][metric] for r in rows])) if rows else float("nan")


def render(res: dict, ctx, figures) -> str:
    rows = res["rows"]
    if not rows:
        return "The Princeton meshes or their human segmentations are absent; not measured.\n"
    methods = res["methods"]
    out = [f"Each mesh detected once (defaults, 3,000 samples or one per vertex, seed {res['seed']}) and cut from "
           f"its symmetry hierarchy (`intrinsym.segmentation`) at each human segmentation's own count; the "
           f"baselines (`bench/segbaselines.py`, over the dual graph: normalized cut as the benchmark's NormCuts, "
           f"Golovinskiy & Funkhouser 2008, bottom-up merging by area-normalised cut cost with their dihedral "
           f"weights; the k-way spectral relaxation of the same cut, Ng, Jordan & Weiss 2002; k-means, Shlafman, "
           f"Tal & Katz 2002, with Katz & Tal 2003's distances) at the same counts. Metrics of Chen, Golovinskiy & Funkhouser 2009 (`bench/segscore.py`), lower is better: "
           f"Rand index error, GCE, LCE, cut discrepancy; per mesh the mean over its annotators. Tuning (looked "
           f"at while writing the rules): PSB {', '.join(res['tuning'])}. For orientation, that paper reports "
           f"Rand index errors of about 0.10 for people against each other, 0.15 for randomized cuts, 0.17 for "
           f"normalized cuts and shape diameter, 0.21 for fitting primitives (over its 19 classes).", ""]
    held = [r for r in rows if not r["tuning"]]
    for title, part in (("held out", held), ("all", rows)):
        if not part:
            continue
        out.append(f"- **{title}** ({len(part)} meshes), mean Rand index error / GCE / LCE / CD: " + "; ".join(
            f"{m} {f2(_mean(part, m, 'rand_index'), 3)} / {f2(_mean(part, m, 'gce'), 3)} / "
            f"{f2(_mean(part, m, 'lce'), 3)} / {f2(_mean(part, m, 'cut_discrepancy'), 3)}" for m in methods))
    if ABLATION in methods and held:
        lower = sum(r["scores"]["ours"]["rand_index"] < r["scores"][ABLATION]["rand_index"] - 1e-9 for r in held)
        same = sum(abs(r["scores"]["ours"]["rand_index"] - r["scores"][ABLATION]["rand_index"]) <= 1e-9
                   for r in held)
        out.append(f"- *{ABLATION}* is an ablation, not a baseline: the pipeline's own minima-rule segments "
                   f"(Sec. 7's over-segmentation) merged by NormCuts' objective, no symmetry. Against it, held "
                   f"out, ours is lower on {lower}, the same on {same} and higher on {len(held) - lower - same} "
                   f"of {len(held)} meshes: the symmetries' share of the result.")
    out.append("")
    classes = sorted({r["class"] for r in rows}, key=lambda c: CLASSES.index(c))
    body = []
    for c in classes:
        part = [r for r in rows if r["class"] == c]
        body.append([c, len(part)] + [f2(_mean(part, m, "rand_index"), 3) for m in methods]
                    + [("yes" if _mean(part, "ours", "rand_index") < min(_mean(part, m, "rand_index")
                                                                           for m in methods[1:] if m != ABLATION)
                        else "no")])
    out.append("Per class, Rand index error (mean over the class's meshes):")
    out.append("")
    out.append(table(["class", "meshes"] + methods + ["ours lowest (baselines)"], body))
    out.append("")
    body = [[r["mesh"] + (" (tuning)" if r["tuning"] else ""), r["class"], r["faces"], r["annotators"],
             f"{min(r['counts'])}-{max(r['counts'])}", sum(a == b for a, b in zip(r["reached"], r["counts"])),
             r["nodes"], r["levels"]]
            + [f2(r["scores"][m][k], 3) for m in methods for k in ("rand_index", "gce", "cut_discrepancy")]
            + [f2(r["seconds"]["ours"], 2)] for r in rows]
    head = ["mesh", "class", "faces", "annotators", "counts", "counts reached", "nodes", "levels"]
    head += [f"{m}: {k}" for m in methods for k in ("RI", "GCE", "CD")] + ["ours s"]
    out.append("<details><summary>every mesh</summary>")
    out.append("")
    out.append(table(head, body))
    out.append("")
    out.append("</details>")
    if res.get("figure"):
        f = res["figure"]
        out += ["", f"![the hierarchy of PSB {f['mesh']}]({figures}/{f['figure']})", "",
                f"PSB {f['mesh']} (tuning): the hierarchy (the paper's Fig. 16), {f['nodes']} nodes, the largest of each "
                f"level drawn, each a connected piece of one symmetry's domain (scale.symmetry, share of the area)."]
    return "\n".join(out) + "\n"
