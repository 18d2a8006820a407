"""Self-maps against ground truth nobody here wrote, beside a functional-map baseline and the identity.

Every map of every non-void symmetry (``Symmetry.maps``), on the mesh's vertices
(``intrinsym.outputs.dense_map``: a vertex goes where its nearest sample goes), is scored as
:mod:`bench.mapscore` scores any vertex map:

- **Feature orbits** (TOSCA, SCAPE, SHREC'07): the share of feature points whose image lies within
  ``t * sqrt(area)`` (t = 0.05, 0.1) of a symmetric mate, under the single best map and under the
  best map of each point ("best of"); the baseline is one global reflection from functional maps
  (:mod:`bench.fmap_baseline`, pyFM: the orientation-reversing self-map with ZoomOut), the identity
  the reference every map must beat (it scores the points on the symmetry axis). A second reference,
  *plane mirror* (:func:`bench.mapscore.plane_mirror`): the mesh reflected in the plane through its
  centroid that fits it best, each vertex to the vertex nearest its reflection. Where its residual is
  about zero (the mesh mirror symmetric vertex for vertex) it is the exact mirror, and its share is
  the most any mirror map can score against the hand-placed feature points: their ceiling.
- **KIDS dense map**: the mean geodesic error, in % of the diameter, of the map of the largest
  reflection (the map that carries the most vertices among those with involution error < 2% L_X).
- **Scenes of several objects**, where one global map cannot say what goes where: copy-to-copy
  (the share of the objects' points sent to a mate on another copy) and within-copy (per copy, the
  share sent to its own mirror mate in the same copy; the mean over copies), each under the single
  best map, with t in units of sqrt(area) of *one copy*. 2D: 2 and 3 generated figures on a base
  (mates by construction: the figure's mirror and the copies' translations). 3D: three TOSCA poses on
  a bar (``mesh_copies_on_base``), once the same pose three times (exactly isometric copies), once
  three poses (near-isometric), with each copy's TOSCA feature points.

Held out: the maps' own defaults (32 anchors, 4 maps, coverage 0.2, confidence 1/2) were chosen
looking at the generated 2D scenes (seed 0) and TOSCA centaur0 (seed 0); everything here runs
seed 1 (2D scenes: seeds 1-3; 3D scenes: seeds 1, 2). The baseline's defaults were chosen on the feature meshes it is scored
on (its module says which), which favours it.
"""

from __future__ import annotations

import time

import numpy as np

from ._common import f2, progress, table

THRESHOLDS = (0.05, 0.1)
#: a plane mirror whose reflected vertices lie this close to the mesh on average (sqrt(area)) is exact
EXACT = 0.001
SEED = 1
SCENE_SEEDS = [1, 2, 3]
#: the 3D scenes' seeds (each run is three TOSCA meshes' worth of distances)
SCENE_SEEDS_3D = [1, 2]
KIDS = ["3d/kids/0001.null.0.off", "3d/kids/0001.isometry.1.off", "3d/kids/0002.null.0.off"]
KIDS_TRUTH = "groundtruth/kids/kids_sym_0based.txt"
#: pose sets of the 3D scenes: the same pose three times, three poses
POSE_SCENES = [("cat", [0, 0, 0]), ("cat", [0, 1, 2]), ("centaur", [0, 1, 2])]


def vertex_maps(mesh, res):
    """Every map of every symmetry on the mesh's vertices, and their (scale, symmetry, map) keys."""
    from intrinsym.outputs import dense_map, shape_labels

    labels = shape_labels(mesh, res)
    keys, maps = [], []
    for k, sc in enumerate(res.scales):
        for j, sym in enumerate(sc.symmetries):
            for m, f in enumerate(sym.maps):
                keys.append((k, j, m, f))
                maps.append(dense_map(res, labels, f))
    return keys, maps


def _baseline(mesh):
    """The functional-map reflection (or None when pyFM is absent) and its time."""
    from . import fmap_baseline

    if not fmap_baseline.available():
        return None, float("nan")
    t = time.perf_counter()
    m = fmap_baseline.reflection_map(mesh)
    return m, time.perf_counter() - t


def _shares(acc):
    return {str(t): {"single": v["single_best"]["share"], "best_of": v["best_of"], "identity": v["identity"]}
            for t, v in acc["thresholds"].items()}


def features(ctx, detect, which=None):
    """Feature-orbit rows of the meshes ``which`` yields (``bench.features.cases``' tuples; default those)."""
    from intrinsym import load_shape

    from .features import cases, feature_vertices, orbits
    from .mapscore import MeshGeodesics, feature_orbit_accuracy, plane_mirror

    rows = []
    for name, cls, path, pid, sym in (cases(ctx) if which is None else which):
        if not (path.exists() and pid.exists() and sym.exists()):
            continue
        progress(f"maps: {name}")
        mesh = load_shape(path)
        fv, orb = feature_vertices(pid), orbits(sym)
        # 3,000 samples (the paper's), or one per vertex on a smaller mesh
        res = detect(mesh, n_samples=min(ctx.pick(3000, 400), mesh.sample_capacity()), rng=SEED, cache=False)
        keys, maps = vertex_maps(mesh, res)
        geo = MeshGeodesics(mesh)
        ours = feature_orbit_accuracy(mesh, maps, fv, orb, THRESHOLDS, geodesics=geo)
        base, t_base = _baseline(mesh)
        theirs = feature_orbit_accuracy(mesh, [base], fv, orb, THRESHOLDS, geodesics=geo) if base is not None \
            else None
        mirror, fit = plane_mirror(mesh)
        best = ours["thresholds"][THRESHOLDS[0]]["single_best"]["map"]
        rows.append({"mesh": name, "class": cls, "scales": len(res.scales), "maps": len(maps),
                     "points": ours["n_scored"], "ours": _shares(ours),
                     "baseline": _shares(theirs) if theirs else None,
                     "mirror": _shares(feature_orbit_accuracy(mesh, [mirror], fv, orb, THRESHOLDS, geodesics=geo)),
                     "mirror_residual": fit["residual_mean"],
                     "best_map": list(keys[best][:3]) if best >= 0 else None,
                     "best_map_samples": int(len(keys[best][3].source)) if best >= 0 else 0,
                     "best_map_reach": float(keys[best][3].reach) if best >= 0 else 0.0,
                     "best_map_distortion": [float(keys[best][3].distortion_mean),
                                             float(keys[best][3].distortion_p90)] if best >= 0 else None,
                     "t_maps": res.timings.get("maps", float("nan")), "t_after_distances":
                         res.timings["total"] - res.timings["distances"], "t_baseline": t_base})
    return rows


def _largest_reflection(keys, maps, max_involution=0.02):
    ok = [i for i, (_, _, _, f) in enumerate(keys) if f.involution_error < max_involution]
    if not ok:
        return None
    return max(ok, key=lambda i: int((maps[i] >= 0).sum()))


def kids(ctx, detect):
    from intrinsym import load_shape

    from .mapscore import MeshGeodesics, dense_map_error

    if not ctx.has(KIDS_TRUTH):
        return []
    truth = np.loadtxt(ctx.path(KIDS_TRUTH), dtype=np.int64)
    rows = []
    for rel in ctx.pick(KIDS, KIDS[:1]):
        if not ctx.has(rel):
            continue
        progress(f"maps: {rel}")
        mesh = load_shape(ctx.path(rel))
        res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=SEED, cache=False)
        keys, maps = vertex_maps(mesh, res)
        geo = MeshGeodesics(mesh)
        L = float(res.diameter)
        row = {"mesh": rel.split("/")[-1], "maps": len(maps), "diameter": L}
        i = _largest_reflection(keys, maps)
        if i is not None:
            e = dense_map_error(mesh, maps[i], truth, rng=SEED, diameter=L, geodesics=geo)
            row.update(largest=list(keys[i][:3]), largest_mapped=float(np.mean(maps[i] >= 0)),
                       largest_error=e["mean"], largest_median=e["median"], largest_p90=e["p90"])
        base, t_base = _baseline(mesh)
        if base is not None:
            row.update(baseline_error=dense_map_error(mesh, base, truth, rng=SEED, diameter=L,
                                                      geodesics=geo)["mean"], t_baseline=t_base)
        row["identity_error"] = dense_map_error(mesh, np.arange(len(mesh.vertices)), truth, rng=SEED, diameter=L,
                                                geodesics=geo)["mean"]
        rows.append(row)
    return rows


def _copy_shares(errors_within, errors_other, copy_of, n_copies, thresholds, symmetry_of):
    """Per threshold: copy to copy, the share of points some map of one symmetry sends to a mate on
    another copy (the best symmetry: its maps together are its permutation of the copies; one
    involution of three copies leaves one in place), and within copy, per copy the share the single
    best map sends to the point's own mate in that copy (errors: maps x points)."""
    out = {}
    symmetry_of = np.asarray(symmetry_of)
    for t in thresholds:
        hit = errors_other <= t
        other = np.array([hit[symmetry_of == g].any(axis=0).mean() for g in np.unique(symmetry_of)]) \
            if errors_other.size else np.zeros(0)
        within = np.array([[(errors_within[m, copy_of == c] <= t).mean() for c in range(n_copies)]
                           for m in range(len(errors_within))]).reshape(-1, n_copies)
        out[str(t)] = {"copy_to_copy": float(other.max()) if len(other) else 0.0,
                       "within_copy": float(within.max(axis=0).mean()) if len(within) else 0.0,
                       "within_copy_each": within.max(axis=0).tolist() if len(within) else [0.0] * n_copies}
    return out


def _scene_2d(X, images, owner, n_figures, unit, inside=None, spacing=24.0):
    """Errors of every map (``images``: each point's image index into ``X``, -1 none) at every figure
    point of ``X`` (the samples, or the pixels with the dense maps; ``inside``: which are the shape's)
    against its mates in another copy and in its own."""
    from intrinsym.shapes.generate import figure_index

    fig = figure_index(X, n_figures, spacing)
    pts = np.flatnonzero((fig > 0) & (True if inside is None else inside))
    centre = spacing * (fig[pts] - 0.5)
    mirror = np.c_[2 * centre - X[pts, 0], X[pts, 1]]
    within, other = [], []
    for image in images:
        img = image[pts]
        ok = img >= 0
        Y = X[np.maximum(img, 0)]
        e_in = np.where(ok & (fig[np.maximum(img, 0)] == fig[pts]), np.linalg.norm(Y - mirror, axis=1), np.inf)
        # another copy: the translated point or its mirror there
        shifts = [(a - fig[pts]) * spacing for a in range(1, n_figures + 1)]
        e_o = np.min([np.minimum(np.linalg.norm(Y - np.c_[X[pts, 0] + s, X[pts, 1]], axis=1),
                                 np.linalg.norm(Y - np.c_[mirror[:, 0] + s, mirror[:, 1]], axis=1))
                      for s in shifts], axis=0)
        e_o = np.where(ok & (fig[np.maximum(img, 0)] != fig[pts]) & (fig[np.maximum(img, 0)] > 0), e_o, np.inf)
        within.append(e_in / unit)
        other.append(e_o / unit)
    shape = (0, len(pts))
    return (np.array(within).reshape(-1, len(pts)) if within else np.zeros(shape),
            np.array(other).reshape(-1, len(pts)) if other else np.zeros(shape), fig[pts] - 1, owner)


def scenes_2d(ctx, detect):
    from intrinsym.outputs import dense_map, shape_labels
    from intrinsym.shapes.generate import figure_index, figures_on_base

    rows = []
    for k in ctx.pick((2, 3), (2,)):
        shape = figures_on_base(k)
        for seed in ctx.pick(SCENE_SEEDS, SCENE_SEEDS[:1]):
            progress(f"maps: 2D scene, {k} figures, seed {seed}")
            res = detect(shape, n_samples=ctx.pick(500, 300), rng=seed, cache=False)
            X = np.asarray(res.samples.positions)
            unit = np.sqrt(np.mean(figure_index(X, k) > 0) / k * res.shape["area"])  # sqrt(area) of one figure
            fs = [(1000 * a + j, f) for a, sc in enumerate(res.scales) for j, sym in enumerate(sc.symmetries)
                  for f in sym.maps]
            labels = shape_labels(shape, res)
            # the samples' own maps, and the dense maps on the label raster's pixels (what transfer() moves)
            inside = np.asarray(labels.nearest_sample) >= 0
            for points, P, images, where in (
                    ("samples", X, [f.image(len(X)) for _, f in fs], None),
                    ("pixels", labels.pixel_centres(), [dense_map(res, labels, f) for _, f in fs], inside)):
                within, other, copy_of, owner = _scene_2d(P, images, [o for o, _ in fs], k, unit, where)
                rows.append({"scene": f"2D, {k} figures on a base", "seed": seed, "maps": len(within),
                             "points": points, "spacing": res.samples.spacing / unit,
                             **_copy_shares(within, other, copy_of, k, THRESHOLDS, owner)})
    return rows


def _copy_vertices(mesh, face_labels, n_copies, n_pose_vertices, attach):
    """Final vertex id of each copy's pose vertex u (-1 for the attachment vertex, removed)."""
    out = np.full((n_copies, n_pose_vertices), -1, np.int64)
    F = np.asarray(mesh.faces)
    for c in range(n_copies):
        ids = np.unique(F[face_labels == c + 1])
        if len(ids) != n_pose_vertices - 1:
            raise RuntimeError(f"copy {c} has {len(ids)} vertices, expected {n_pose_vertices - 1}")
        u = np.r_[np.arange(attach), np.arange(attach + 1, n_pose_vertices)]
        out[c, u] = ids  # the composite keeps each copy's vertex order (np.unique of the used vertices)
    return out


def _scene_3d_errors(geo, maps, points, mates_within, mates_other, unit):
    """(maps x points) errors against two kinds of mates (lists of vertex lists), in units of ``unit``."""
    err = {}
    for kind, mates in (("within", mates_within), ("other", mates_other)):
        e = np.full((len(maps), len(points)), np.inf)
        users: dict = {}
        for j, ms in enumerate(mates):
            for q in ms:
                users.setdefault(int(q), []).append(j)
        images = np.array([m[points] for m in maps]).reshape(len(maps), len(points))
        for target, cols in users.items():
            d = geo.from_vertex(target)
            cols = np.asarray(cols)
            sub = images[:, cols]
            e[:, cols] = np.minimum(e[:, cols], np.where(sub >= 0, d[np.maximum(sub, 0)], np.inf))
        err[kind] = e / unit
    return err["within"], err["other"]


def scenes_3d(ctx, detect):
    from intrinsym import load_shape
    from intrinsym.shapes.compose import mesh_copies_on_base

    from .features import feature_vertices, orbits
    from .mapscore import MeshGeodesics, orbit_mates

    rows = []
    for cls, poses in ctx.pick(POSE_SCENES, POSE_SCENES[:1]):
        rels = [f"3d/tosca/{cls}{k}.off" for k in poses]
        pid, sym = ctx.path(f"groundtruth/tosca/{cls}.pid"), ctx.path(f"groundtruth/tosca/{cls}.sym.info")
        if not (all(ctx.has(r) for r in rels) and pid.exists() and sym.exists()):
            continue
        meshes = [load_shape(ctx.path(r)) for r in rels]
        attach = int(np.argmin(meshes[0].vertices[:, 2]))
        mesh, face_labels = mesh_copies_on_base(meshes, attach, source=f"{cls} poses {poses} on a bar")
        n = len(meshes)
        ids = _copy_vertices(mesh, face_labels, n, len(meshes[0].vertices), attach)
        fv = feature_vertices(pid)
        mates = orbit_mates(orbits(sym), len(fv))
        points, copy_of, m_in, m_out = [], [], [], []
        for c in range(n):
            for p in range(len(fv)):
                if ids[c, fv[p]] < 0 or not mates[p]:
                    continue
                points.append(ids[c, fv[p]])
                copy_of.append(c)
                m_in.append([ids[c, fv[q]] for q in mates[p] if ids[c, fv[q]] >= 0])
                m_out.append([ids[d, fv[q]] for d in range(n) if d != c for q in mates[p] | {p}
                              if ids[d, fv[q]] >= 0])
        points, copy_of = np.array(points), np.array(copy_of)
        geo = MeshGeodesics(mesh)
        unit = np.sqrt(meshes[0].area)
        base, _ = _baseline(mesh)
        for seed in ctx.pick(SCENE_SEEDS_3D, SCENE_SEEDS_3D[:1]):
            progress(f"maps: {cls} poses {poses}, seed {seed}")
            res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=seed, cache=False)
            keys, maps = vertex_maps(mesh, res)
            within, other = _scene_3d_errors(geo, maps, points, m_in, m_out, unit)
            row = {"scene": f"3D, {cls} poses {', '.join(map(str, poses))} on a bar", "seed": seed,
                   "maps": len(maps), "points": len(points), "spacing": res.samples.spacing / unit,
                   **_copy_shares(within, other, copy_of, n, THRESHOLDS, [1000 * k + j for k, j, _, _ in keys])}
            if base is not None and seed == SCENE_SEEDS[0]:
                bw, bo = _scene_3d_errors(geo, [base], points, m_in, m_out, unit)
                row["baseline"] = _copy_shares(bw, bo, copy_of, n, THRESHOLDS, [0])
            rows.append(row)
    return rows


def run(ctx) -> dict:
    from intrinsym.pipeline import detect

    from . import fmap_baseline

    return {"features": features(ctx, detect), "kids": kids(ctx, detect), "scenes_2d": scenes_2d(ctx, detect),
            "scenes_3d": scenes_3d(ctx, detect), "seed": SEED, "thresholds": list(THRESHOLDS),
            "baseline": {"available": fmap_baseline.available(), "options": dict(fmap_baseline.DEFAULTS)}}


def _residual(r) -> str:
    """The plane mirror's mean residual, and whether it is the exact mirror."""
    if r.get("mirror_residual") is None:
        return "-"
    return f"{r['mirror_residual']:.4f}" + (" (exact)" if r["mirror_residual"] <= EXACT else "")


def _pct(x):
    return "-" if x is None or x != x else f"{100 * x:.1f}%"


def feature_tables(feats: list, seed: int, t0: str, t1: str) -> list:
    """The feature-orbit table, the per-class table and their summary lines (markdown lines)."""
    out = []
    if not feats:
        return out
    body = []
    for r in feats:
        o, b = r["ours"], r["baseline"]
        mi = r.get("mirror")
        body.append([r["mesh"], r["class"], r["points"], r["maps"], f2(o[t0]["single"]), f2(o[t0]["best_of"]),
                     f2(b[t0]["single"]) if b else "-", f2(o[t0]["identity"]),
                     f2(mi[t0]["single"]) if mi else "-", _residual(r), f2(o[t1]["single"]),
                     f2(b[t1]["single"]) if b else "-", f2(o[t1]["identity"]),
                     "-" if r["best_map"] is None else "{}/{}/{}".format(*r["best_map"]),
                     f"{r['t_maps']:.1f}", f"{r['t_after_distances']:.1f}"])
    out += [f"Feature orbits: share of feature points sent within t sqrt(area) of a symmetric mate (seed "
            f"{seed}, 3,000 samples, defaults).", "",
            table(["mesh", "class", "points", "maps", f"single best map, {t0}", f"best of, {t0}",
                   f"baseline, {t0}", f"identity, {t0}", f"plane mirror, {t0}",
                   "its residual (sqrt(area))", f"single best, {t1}", f"baseline, {t1}",
                   f"identity, {t1}", "best map (scale/symmetry/map)", "maps stage (s)",
                   "stages after the distances (s)"], body), ""]
    by_class: dict = {}
    for r in feats:
        by_class.setdefault(r["class"], []).append(r)
    rows = []
    for cls, rs in by_class.items():
        ours = np.mean([r["ours"][t0]["single"] for r in rs])
        base = [r["baseline"][t0]["single"] for r in rs if r["baseline"]]
        exact = [r["mirror"][t0]["single"] for r in rs if r.get("mirror") and r["mirror_residual"] <= EXACT]
        rows.append([cls, len(rs), f2(ours), f2(np.mean(base)) if base else "-",
                     f2(np.mean(exact)) if len(exact) == len(rs) else "-",
                     # (a tie is a tie: means of k/n shares differ in the last bit, 0.667 vs 0.667)
                     ("yes" if ours >= np.mean(base) - 1e-9 else "no") if base else "-"])
    out += [f"Per class, at {t0} (mean over the class's meshes); *ceiling*: the plane mirror's share where "
            f"every mesh of the class is mirror symmetric vertex for vertex (residual <= {EXACT} sqrt(area)), "
            "the most a mirror map can score against these feature points:", "",
            table(["class", "meshes", "ours (single best map)", "baseline", "ceiling", "ours >= baseline"],
                  rows), ""]
    after = [r["t_after_distances"] for r in feats if r["points"] and r.get("t_after_distances")]
    big = [r["t_after_distances"] for r in feats if r["mesh"].startswith(("tosca", "scape"))]
    out += [f"- Ours >= the baseline in {sum(r[-1] == 'yes' for r in rows)} of {len(rows)} classes at {t0}; "
            f"mean single best map {np.mean([r['ours'][t0]['single'] for r in feats]):.2f} against "
            + (f"{np.mean([r['baseline'][t0]['single'] for r in feats if r['baseline']]):.2f}"
               if any(r["baseline"] for r in feats) else "-") + " for the baseline.",
            "- Times: stage times here are as this section's runs went (the baseline in the same process, "
            "the machine not always idle); the speed section is where the detector's are measured.",
            f"- Stages after the distances (this run, 3,000 samples or one per vertex, maps included): "
            f"{min(after):.1f}-{max(after):.1f} s; on the TOSCA and SCAPE meshes {min(big):.1f}-{max(big):.1f} s"
            if after and big else "", ""]
    return out


def render(res: dict, ctx, figures) -> str:
    t0, t1 = (str(t) for t in res["thresholds"])
    base = res.get("baseline", {})
    out = [f"Baseline: {'pyFM, options ' + str(base.get('options')) if base.get('available') else 'absent (pip install intrinsym[baseline])'}."
           , ""]
    out += feature_tables(res["features"], res["seed"], t0, t1)
    if res["kids"]:
        body = [[r["mesh"], r["maps"], "-" if "largest" not in r else "{}/{}/{}".format(*r["largest"]),
                 _pct(r.get("largest_mapped")), _pct(r.get("largest_error")), _pct(r.get("largest_median")),
                 _pct(r.get("baseline_error")), _pct(r["identity_error"])] for r in res["kids"]]
        out += ["KIDS: mean geodesic error against the dense symmetry map (% of L_X, over 1,000 random vertices "
                "the map reaches).", "",
                table(["mesh", "maps", "largest reflection (scale/symmetry/map)", "vertices it maps", "mean error",
                       "median error", "baseline mean error", "identity mean error"], body), ""]
    for key, title in (("scenes_2d", "2D scenes"), ("scenes_3d", "3D scenes")):
        rows = res[key]
        if not rows:
            continue
        body = []
        for r in rows:
            b = r.get("baseline")
            body.append([r["scene"], r["seed"], r["maps"], r.get("points", "samples") if key == "scenes_2d" else
                         "feature vertices", f2(r["spacing"]), f2(r[t0]["copy_to_copy"]),
                         f2(r[t0]["within_copy"]),
                         " ".join(f2(v) for v in r[t0]["within_copy_each"]),
                         f"{f2(b[t0]['copy_to_copy'])} / {f2(b[t0]['within_copy'])}" if b else "-",
                         f2(r[t1]["copy_to_copy"]), f2(r[t1]["within_copy"])])
        out += [f"{title}: copy to copy, the share of the objects' points that a map of one symmetry (the best) "
                "sends to a mate on another copy (its maps together are its permutation of the copies); within "
                "copy, per copy the share the single best map sends to the point's own mirror mate in that copy "
                "(the mean over copies); t in units of sqrt(area) of one copy, as the sample spacing h. Points: the "
                "samples (their own maps), the pixels inside the copies (the dense maps, fitted between "
                "the samples: what transfer() moves), or the feature vertices (the dense maps).", "",
                table(["scene", "seed", "maps", "points", "h", f"copy to copy, {t0}", f"within copy, {t0}", "each copy",
                       "baseline (copy / within)", f"copy to copy, {t1}", f"within copy, {t1}"], body), ""]
    return "\n".join(out)
