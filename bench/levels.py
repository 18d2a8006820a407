"""Every level of symmetry, on scenes and shapes no default was chosen on: the compact result against the raw.

The paper's point is the multi-scale structure (Fig. 1; Table 1: 2-5 scales
per shape): the scene's symmetry, each object's own at a smaller scale, then
limbs. Scenes (ground truth by construction):

- **2D Family**: three copies of an MPEG-7 silhouette made mirror-symmetric
  (its left half and that half mirrored), each on a stem from its lowest
  point to a common bar (``region_copies_on_base``), 500 samples. Each copy's
  own symmetry is its mirror about its own axis.
- **2D Ballet**: the generated Family figure (``figures_on_base``'s: one
  leg, torso, head, two two-segment arms) in three poses, its arms bent at
  the shoulders and elbows, on a thin arched base, 500 samples; each
  dancer's own symmetry swaps its arms (intrinsic, near-isometric: round
  joints). Two pose sets, A and B; a third, T, is the tuning set's.
- **3D Ballet**: three TOSCA poses of one class, each standing on a common
  bar (``mesh_copies_on_base``), 3,000 samples; each pose's own symmetry is
  its left-right mirror (near-isometric copies).
- **3D Family**: the same with three copies of one pose (exactly isometric
  copies).

Per run: *group* = best IoU of a symmetry with all copies together; *object*
= per copy, the best IoU with that copy among symmetries at a smaller scale
than the group's match that have a consistent map; *raw* is the same on the
raw scales (Sec. 5-6 as they come; there a map counts when the symmetry has
one). Single meshes: the number of scales and of symmetries, raw and
compact.

Protocol: the compact result's values were chosen looking at TUNING only
(2D Family of bell-1, crown-1, fork-1, Glas-1, key-1, octopus-1, pencil-1,
spoon-1 and tree-1, seeds 0, 4-8, and of ten more classes (Bone-1, hammer-1,
guitar-1, brick-01, watch-1, fountain-01, children-1, device0-1,
cellular_phone-1, shoe-1), seeds 0, 4; 2D Ballet poses T, seeds 0, 4-8; the
TOSCA cat 0, 1, 2 scene, seeds 0 and 4, and centaur 0, 1, 2, seeds 0 and 4;
centaur0, seeds 0 and 1); its thresholds on the maps are eps_d (not tuned).
fork-1 joined the tuning set after a first held-out run showed thin
silhouettes failing, the six other classes before the identity and split
rules were changed (docs/decisions.md). Every row below is held out: other
classes, other poses, other seeds. Sections of this page measured before this
one ran on the raw scales (the compact result did not exist).
"""

from __future__ import annotations

import numpy as np

from ._common import f2, progress, span, table

GOAL = 0.5
#: a copy whose mirror changes its distances to the rest of the scene by more than this (in h, the
#: diagnosis' *attachment*) hangs off its axis (tuning set: 0.3-0.4 h on the axis, fork-1 1.5, 2.4-19 off it)
ATTACHED = 1.0
TUNING = {"2D": ["bell-1", "crown-1", "fork-1", "Glas-1", "key-1", "octopus-1", "pencil-1", "spoon-1", "tree-1"],
          # added for the invariant parts (compact.py step 6), at seeds 0 and 4
          "2D more": ["Bone-1", "hammer-1", "guitar-1", "brick-01", "watch-1", "fountain-01", "children-1",
                      "device0-1", "cellular_phone-1", "shoe-1"],
          "2D Ballet": ["T"], "3D": [("cat", [0, 1, 2]), ("centaur", [0, 1, 2])], "single": ["3d/tosca/centaur0.off"],
          "seeds": [0, 4, 5, 6, 7, 8], "3D seeds": [0, 4], "single seeds": [0, 1]}
FAMILY = ["Heart-1", "apple-1", "bottle-01", "jar-1", "cup-1", "hat-1"]
BALLET = [("wolf", [0, 1, 2]), ("dog", [0, 1, 2])]
#: 3D Family: three copies of one pose (exactly isometric to each other)
FAMILY_3D = [("horse", [0, 0, 0])]
SINGLE = ["3d/tosca/david0.off", "3d/tosca/gorilla1.off", "3d/tosca/horse0.off", "3d/tosca/wolf0.off",
          "3d/tosca/michael0.off", "3d/psb_shrec07/121.off", "3d/scape/mesh000.off"]
#: overview figures (the tuning meshes among them are drawn, not counted)
FIGURES = ["3d/tosca/centaur0.off", "3d/tosca/michael0.off", "3d/tosca/cat0.off", "3d/psb_shrec07/121.off"]
SEEDS = [1, 2, 3]
#: the compact result's defaults whose +-10% change is measured (issue 17: a change that loses more than a
#: tenth of a headline number is a fragility)
FRAGILE = ["map_max_distortion", "map_max_involution", "repeat_iou", "level_ratio", "domain_near"]
FACTORS = (0.9, 1.1)


def mirrored(mask):
    """The silhouette's left half and its mirror image: mirror-symmetric by construction."""
    r, c = np.nonzero(mask)
    m = np.asarray(mask, bool)[r.min():r.max() + 1, c.min():c.max() + 1]
    half = m[:, : (m.shape[1] + 1) // 2]
    return np.concatenate([half, half[:, ::-1][:, m.shape[1] % 2:]], axis=1)


def level_scores(scales, lab, n_copies, need_map=True):
    """(group IoU, [object IoU per copy]) of one list of scales against sample labels (0 = base)."""
    from intrinsym.evaluation import iou

    group = np.flatnonzero(lab > 0)
    syms = [(sc.scale, s) for sc in scales for s in sc.symmetries if not s.void]
    g = max(((iou(s.samples, group), w) for w, s in syms), default=(0.0, np.inf), key=lambda t: t[0])
    objects = []
    for c in range(1, n_copies + 1):
        truth = np.flatnonzero(lab == c)
        objects.append(max((iou(s.samples, truth) for w, s in syms if w < g[1] and (s.maps or not need_map)),
                           default=0.0))
    return g[0], objects


def diagnosis(res, truth_pairs, copy_of, lab, shape=None):
    """Stage by stage, per copy: the share of its ground-truth pairs in Phi (a voted pair within 2 h at both
    ends) and the raw scale most of them land in, and the best raw IoU with the copy at that scale.

    ``truth_pairs`` are (sample, sample) pairs of the copies' own mirrors, ``copy_of`` the copy of each,
    ``lab`` each sample's copy (0: the base). With ``shape`` (its distances read from the cache the
    detection filled), also each copy's *attachment*: the mean over its truth pairs (a, b) and the
    samples z off the copy of |d(a, z) - d(b, z)|, in h. About zero when the copy hangs from the rest on
    its mirror axis; where it does not, the copy's mirror keeps its own distances but not those to the
    rest of the scene (docs/decisions.md, issue 17, seventh session).
    """
    from intrinsym.evaluation import iou

    D = None
    if shape is not None:
        from intrinsym import intrinsic_distances

        D = np.asarray(intrinsic_distances(shape, res.samples, cache=True).matrix)
    pairs = res.voting.pairs
    X = np.asarray(res.samples.positions)
    h = res.samples.spacing
    scale_of = np.full(len(pairs), -1)
    for k, sc in enumerate(res.raw_scales):
        scale_of[sc.pair_indices] = k
    out = []
    for c in np.unique(copy_of):
        tp = truth_pairs[copy_of == c]
        hit, where = 0, []
        for a, b in tp:
            da, db = np.linalg.norm(X[pairs] - X[a], axis=2), np.linalg.norm(X[pairs] - X[b], axis=2)
            near = ((da[:, 0] < 2 * h) & (db[:, 1] < 2 * h)) | ((da[:, 1] < 2 * h) & (db[:, 0] < 2 * h))
            if near.any():
                hit += 1
                where.append(np.bincount(scale_of[near] + 1).argmax() - 1)
        k = int(np.bincount(np.array(where) + 1).argmax() - 1) if where else -1
        dom = np.flatnonzero(lab == c)
        best = max((iou(s.samples, dom) for s in res.raw_scales[k].symmetries if not s.void), default=0.0) \
            if k >= 0 else 0.0
        out.append({"pairs": int(len(tp)), "in_phi": hit / max(len(tp), 1), "scale": k,
                    "landed": float(np.mean(np.array(where) == k)) if where else 0.0, "cluster_iou": best,
                    "own_map": own_map(res.scales, tp, X, h)})
        if D is not None and len(tp):
            out[-1]["attachment"] = attachment(D, tp, np.flatnonzero(lab != c)) / h
    return out


def attachment(D, truth_pairs, off) -> float:
    """Mean over the pairs (a, b) and the samples z in ``off`` of |d(a, z) - d(b, z)| (distance units):
    how far a copy's mirror, given by its pairs, is from keeping the copy's distances to the rest."""
    a, b = truth_pairs[:, 0], truth_pairs[:, 1]
    return float(np.mean(np.abs(D[np.ix_(a, off)] - D[np.ix_(b, off)])))


def own_map(scales, truth_pairs, X, h) -> float:
    """The best share, over the reported maps, of a copy's ground-truth mirror pairs (a, b) that a map makes:
    a sent within 2 h (Euclidean) of b, and b of a, each direction counted. A symmetry is a map: a domain
    on the copy whose map sends it elsewhere (an arm onto the leg) does not count here."""
    if len(truth_pairs) == 0:
        return 0.0
    a, b = truth_pairs[:, 0], truth_pairs[:, 1]
    best = 0.0
    for sc in scales:
        for s in sc.symmetries:
            for f in s.maps:
                img = f.image(len(X))
                made = [(img[u] >= 0) & (np.linalg.norm(X[np.maximum(img[u], 0)] - X[v], axis=1) <= 2 * h)
                        for u, v in ((a, b), (b, a))]
                best = max(best, float(np.mean(np.concatenate(made))))
    return best


def _mirror_pairs_2d(res, image, lab, n_copies):
    """Each copy's own mirror as sample pairs: a sample and the sample nearest its mirror image."""
    from scipy.spatial import cKDTree

    X = np.asarray(res.samples.positions)
    tree = cKDTree(X)
    pairs, copy_of = [], []
    for c in range(1, n_copies + 1):
        cols = np.nonzero(image == c)[1]
        axis = (cols.min() + cols.max()) / 2
        idx = np.flatnonzero(lab == c)
        img = X[idx].copy()
        img[:, 0] = 2 * axis - img[:, 0]
        _, j = tree.query(img)
        far = np.linalg.norm(X[idx] - X[j], axis=1) > 2 * res.samples.spacing
        pairs += [(a, b) for a, b in zip(idx[far], j[far]) if a < b]
        copy_of += [c] * int(sum(a < b for a, b in zip(idx[far], j[far])))
    return np.array(pairs, np.int64).reshape(-1, 2), np.array(copy_of)


def _feature_pairs_3d(ctx, res, mesh, face_labels, cls, n_copies, n_pose_vertices, attach):
    """Each pose's own mirror as sample pairs: the samples nearest its TOSCA feature points' mirror pairs."""
    from scipy.spatial import cKDTree

    from .features import feature_vertices, orbits
    from .maps import _copy_vertices
    from .mapscore import orbit_mates

    ids = _copy_vertices(mesh, face_labels, n_copies, n_pose_vertices, attach)
    fv = feature_vertices(ctx.path(f"groundtruth/tosca/{cls}.pid"))
    mates = orbit_mates(orbits(ctx.path(f"groundtruth/tosca/{cls}.sym.info")), len(fv))
    _, near = cKDTree(np.asarray(res.samples.positions)).query(np.asarray(mesh.vertices))
    pairs, copy_of = [], []
    for c in range(n_copies):
        for p in range(len(fv)):
            for q in mates[p]:
                if q > p and ids[c, fv[p]] >= 0 and ids[c, fv[q]] >= 0:
                    pairs.append((near[ids[c, fv[p]]], near[ids[c, fv[q]]]))
                    copy_of.append(c + 1)
    return np.array(pairs, np.int64).reshape(-1, 2), np.array(copy_of)


def overview(ctx, shape, res, tag):
    """The overview figure of one result in the figures folder, and a caption per scale."""
    from intrinsym.outputs import shape_labels
    from intrinsym.render.figures import _overview

    path = ctx.figures / f"levels_{tag}.png"
    _overview(shape, shape_labels(shape, res), res, ctx.figures, "z").replace(path)
    caption = []
    for k, sc in enumerate(res.scales):
        held = "; ".join(f"{len(s.samples)} samples" + ("" if s.parent is None else f" in {s.parent[0]}.{s.parent[1]}")
                         for s in sc.symmetries)
        caption.append(f"{k} (width {sc.scale:.3g}): {held}")
    return {"figure": path.name, "caption": caption}


def _render_installed() -> bool:
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("matplotlib", "pyvista"))


def _distances(shape, res) -> np.ndarray:
    from intrinsym.distances import intrinsic_distances

    return np.asarray(intrinsic_distances(shape, res.samples, cache=True).matrix)


def repeats(D, res, iou_min: float = 0.8, agree: float = 0.5) -> int:
    """Pairs of reported symmetries that repeat each other: domains at IoU >= ``iou_min`` and the maps of
    one making at least ``agree`` of the other's rows (either way; compact.py's own test of a repeat)."""
    from intrinsym.evaluation import iou
    from intrinsym.symmetries.compact import explained

    n, h = len(D), res.samples.spacing
    syms = [s for sc in res.scales for s in sc.symmetries if s.maps]
    count = 0
    for i, a in enumerate(syms):
        for b in syms[i + 1:]:
            if iou(a.samples, b.samples) < iou_min:
                continue
            ab = np.mean([explained(D, [g.image(n) for g in a.maps], m, h) for m in b.maps])
            ba = np.mean([explained(D, [g.image(n) for g in b.maps], m, h) for m in a.maps])
            count += int(max(ab, ba) >= agree)
    return count


def variants(shape, res, D=None, fragile=FRAGILE, factors=FACTORS) -> dict:
    """The compact scales again from the same raw scales with each of ``fragile`` scaled by each of ``factors``."""
    from intrinsym.symmetries.stage import reported_scales

    D = _distances(shape, res) if D is None else D
    p = res.parameters

    from intrinsym.pipeline import part_detector, part_voter

    def again(q):  # as the detector reports them: compacted (halves detected again), maps refined, repeats
        # merged, the parts' own maps (2D)
        q = {**p, **q}
        seed = res.diagnostics["part_seed"]
        within = part_detector(D, np.asarray(res.samples.positions), q, res.samples.spacing, seed)
        return reported_scales(D, res.raw_scales, q, h=res.samples.spacing, within=within, vote=part_voter(q, len(D), seed))

    same = again(p)  # the defaults again: the distances are the run's own
    assert [[s.samples.tolist() for s in sc.symmetries] for sc in same] == \
        [[s.samples.tolist() for s in sc.symmetries] for sc in res.scales]
    out = {}
    for name in fragile:
        for f in factors:
            q = {k: p[k] for k in FRAGILE}
            q[name] = min(q[name] * f, 1.0) if name == "repeat_iou" else max(q[name] * f, 1.0) \
                if name == "level_ratio" else q[name] * f
            out[f"{name} x{f}"] = again(q)
    return out


def _family(ctx, name, seed):
    from intrinsym.pipeline import detect
    from intrinsym.shapes.compose import region_copies_on_base
    from intrinsym.shapes.region2d import image_mask

    from .composites import _labels_2d

    region, image = region_copies_on_base(mirrored(image_mask(ctx.path(f"2d/mpeg7/{name}.gif"))), 3,
                                          source=f"3 x mirrored {name}")
    res = detect(region, rng=seed, cache=True, n_samples=ctx.pick(500, 200))
    lab = _labels_2d(image, np.asarray(res.samples.positions))
    return region, res, lab, diagnosis(res, *_mirror_pairs_2d(res, image, lab, 3), lab, region)


#: 2D Ballet poses: (upper arm, forearm) directions in degrees from the horizontal, pointing outward, for
#: the left then the right arm of a figure; REST is the Family figure's (generate._figure)
REST = (-16.7, 68.2)
POSES = {"A": [(REST, REST), ((20.0, 90.0), (-45.0, -30.0)), ((5.0, 120.0), (-30.0, 40.0))],
         "B": [((-45.0, -30.0), (20.0, 90.0)), ((-30.0, 40.0), REST), ((20.0, 90.0), (5.0, 120.0))],
         # the tuning set's (issue 17's protocol): not in the benchmark's rows
         "T": [((5.0, 120.0), REST), ((-30.0, 40.0), (-45.0, -30.0)), (REST, (20.0, 90.0))]}
#: a dancer's axis to the next one's (its arms reach 12.6 at most)
DANCE = 28.0


def _arm(x0, y, side, pose):
    """A dancer's arm (shoulder, elbow, hand) for one side (-1 left, +1 right) and its (upper arm,
    forearm) directions; the Family figure's segment lengths (5.22 and 5.39)."""
    (a, b), s = np.radians(pose), float(side)
    shoulder = np.array([x0 + s * 2.0, y + 12.5])
    elbow = shoulder + 5.22 * np.array([s * np.cos(a), np.sin(a)])
    return shoulder, elbow, elbow + 5.39 * np.array([s * np.cos(b), np.sin(b)])


def dancers(poses):
    """A 2D Ballet scene: the Family figure (one leg, torso, head, two two-segment arms) in several poses
    on a thin arched base; each dancer's own symmetry swaps its arms (an intrinsic mirror, near-isometric:
    the arms bend at round joints). Returns the region and each dancer's arms (for its mirror pairs)."""
    import shapely
    from shapely.geometry import Point

    from intrinsym.shapes.generate import _base, _limb
    from intrinsym.shapes.region2d import Region2D

    y, parts, arms = 4.0, [], []
    width = DANCE * len(poses)
    for k, pose in enumerate(poses):
        x0 = DANCE * (k + 0.5)
        parts += [_limb((x0, y - 0.5), (x0, y + 6.5), 1.5, 1.0),
                  shapely.affinity.scale(Point(x0, y + 10.5).buffer(1.0, quad_segs=16), 3.0, 4.5),
                  Point(x0, y + 17.0).buffer(2.4, quad_segs=16)]
        arms.append([])
        for side, p in zip((-1, 1), pose):
            sh, el, ha = _arm(x0, y, side, p)
            parts += [_limb(sh, el, 1.2, 0.9), _limb(el, ha, 0.9, 0.6)]
            arms[-1].append((sh, el, ha))
    region = shapely.simplify(shapely.union_all([_base(width, y, 0.4, 0.8)] + parts), 1e-9)
    if region.geom_type != "Polygon" or len(region.interiors):
        raise ValueError("dancers touch each other or themselves")
    return Region2D.from_polygon(np.asarray(region.exterior.coords)[:-1], source=f"2D Ballet, poses {poses}"), arms


def _dancer_pairs(res, arms, lab):
    """Each dancer's own mirror as sample pairs: a sample and the sample nearest its image (the other arm's
    point at the same place along the segment and across it, mirrored; on the body, the mirror about the
    dancer's axis)."""
    from scipy.spatial import cKDTree

    X = np.asarray(res.samples.positions)
    tree = cKDTree(X)
    pairs, copy_of = [], []
    for k, sides in enumerate(arms):
        x0 = DANCE * (k + 0.5)
        idx = np.flatnonzero(lab == k + 1)
        img = X[idx].copy()
        img[:, 0] = 2 * x0 - img[:, 0]
        near = np.full(len(idx), np.inf)
        for s, other in ((0, 1), (1, 0)):
            for seg in (0, 1):
                a, b = sides[s][seg], sides[s][seg + 1]
                u = (b - a) / np.linalg.norm(b - a)
                n = np.array([-u[1], u[0]])
                t, q = (X[idx] - a) @ u, (X[idx] - a) @ n
                d = np.hypot(np.clip(t, 0, np.linalg.norm(b - a)) - t, q)
                c, e = sides[other][seg], sides[other][seg + 1]
                v = (e - c) / np.linalg.norm(e - c)
                m = np.array([-v[1], v[0]])
                on = (d < near) & (d < 1.3) & (np.hypot(X[idx, 0] - x0, X[idx, 1] - 14.5) > 3.2)
                img[on] = c + t[on, None] * v - q[on, None] * m  # the mirror reverses the side across
                near[on] = d[on]
        _, j = tree.query(img)
        far = np.linalg.norm(X[idx] - X[j], axis=1) > 2 * res.samples.spacing
        keep = [(a, b) for a, b in zip(idx[far], j[far]) if a < b]
        pairs += keep
        copy_of += [k + 1] * len(keep)
    return np.array(pairs, np.int64).reshape(-1, 2), np.array(copy_of)


def _ballet_2d(ctx, name, seed):
    from intrinsym.pipeline import detect
    from intrinsym.shapes.generate import figure_index

    region, arms = dancers(POSES[name])
    res = detect(region, rng=seed, cache=True, n_samples=ctx.pick(500, 200))
    lab = figure_index(np.asarray(res.samples.positions), len(arms), DANCE)
    return region, res, lab, diagnosis(res, *_dancer_pairs(res, arms, lab), lab, region)


def _row(scene, kind, seed, shape, res, lab, n, diag, fragile):
    g, obj = level_scores(res.scales, lab, n)
    rg, robj = level_scores(res.raw_scales, lab, n)
    var = {k: dict(zip(("group", "objects"), level_scores(v, lab, n)))
           for k, v in variants(shape, res, None, *fragile).items()}
    return {"scene": scene, "kind": kind, "seed": seed, "group": g, "objects": obj, "raw_group": rg, "variants": var,
            "raw_objects": robj, "scales": len(res.scales), "raw_scales": len(res.raw_scales),
            "symmetries": sum(len(sc.symmetries) for sc in res.scales),
            "raw_symmetries": sum(not s.void for sc in res.raw_scales for s in sc.symmetries),
            "compact_s": res.timings.get("compact", 0.0), "total_s": res.timings["total"], "diagnosis": diag}


def run(ctx) -> dict:
    from intrinsym import load_shape
    from intrinsym.pipeline import detect
    from intrinsym.shapes.compose import mesh_copies_on_base

    rows, figures = [], []
    # --quick: one default at one factor (the compactions again are half of the section's quick time)
    fragile = ctx.pick((FRAGILE, FACTORS), (FRAGILE[:1], FACTORS[:1]))
    for name in ctx.pick(FAMILY, ["beetle-2"]):
        if not ctx.has(f"2d/mpeg7/{name}.gif"):
            continue
        for seed in ctx.pick(SEEDS, SEEDS[:1]):
            progress(f"levels: 2D Family {name}, seed {seed}")
            region, res, lab, diag = _family(ctx, name, seed)
            rows.append(_row(f"2D Family, 3 x {name}", "2D Family", seed, region, res, lab, 3, diag, fragile))
            if not figures and _render_installed():
                figures.append({"shape": f"2D Family, 3 x {name}, seed {seed}",
                                **overview(ctx, region, res, "family")})
    for name in ctx.pick([p for p in POSES if p not in TUNING["2D Ballet"]], ["A"]):
        for seed in ctx.pick(SEEDS, SEEDS[:1]):
            progress(f"levels: 2D Ballet {name}, seed {seed}")
            region, res, lab, diag = _ballet_2d(ctx, name, seed)
            rows.append(_row(f"2D Ballet, poses {name}", "2D Ballet", seed, region, res, lab, len(POSES[name]),
                             diag, fragile))
            if len(figures) == 1 and _render_installed():
                figures.append({"shape": f"2D Ballet, poses {name}, seed {seed}",
                                **overview(ctx, region, res, "ballet")})
    scenes3d = [("3D Ballet", c, p) for c, p in BALLET] + [("3D Family", c, p) for c, p in FAMILY_3D]
    for title, cls, poses in ctx.pick(scenes3d, [("3D Ballet", "cat", [0, 1, 2])]):
        rels = [f"3d/tosca/{cls}{k}.off" for k in poses]
        if not all(ctx.has(r) for r in rels):
            continue
        meshes = [load_shape(ctx.path(r)) for r in rels]
        attach = int(np.argmin(meshes[0].vertices[:, 2]))
        mesh, face_labels = mesh_copies_on_base(meshes, attach, source=f"{cls} poses {poses} on a bar")
        truth = ctx.has(f"groundtruth/tosca/{cls}.pid") and ctx.has(f"groundtruth/tosca/{cls}.sym.info")
        for seed in ctx.pick(SEEDS, SEEDS[:1]):
            progress(f"levels: {title} {cls} {poses}, seed {seed}")
            res = detect(mesh, n_samples=ctx.pick(3000, 400), rng=seed, cache=True)
            lab = face_labels[np.asarray(res.samples.face)]
            diag = diagnosis(res, *_feature_pairs_3d(ctx, res, mesh, face_labels, cls, len(meshes),
                                                     len(meshes[0].vertices), attach), lab, mesh) if truth else []
            rows.append(_row(f"{title}, {cls} poses {', '.join(map(str, poses))}", title, seed, mesh, res, lab,
                             len(meshes), diag, fragile))
    single = []
    drawn = ctx.pick(FIGURES, []) if _render_installed() else []
    for rel in ctx.pick(list(dict.fromkeys(SINGLE + FIGURES)), ["3d/psb_shrec07/1.off"]):
        if not ctx.has(rel):
            continue
        progress(f"levels: {rel}")
        mesh = load_shape(ctx.path(rel))
        res = detect(mesh, n_samples=ctx.pick(3000, 300), rng=SEEDS[0], cache=True)
        if rel in drawn:
            figures.append({"shape": f"{rel}, seed {SEEDS[0]}" + (" (tuning)" if rel in TUNING["single"] else ""),
                            **overview(ctx, mesh, res, rel.split("/")[-1].split(".")[0])})
        if rel not in SINGLE and not ctx.quick:
            continue
        D = _distances(mesh, res)
        single.append({"mesh": rel, "scales": len(res.scales), "raw_scales": len(res.raw_scales),
                       "symmetries": sum(len(sc.symmetries) for sc in res.scales),
                       "raw_symmetries": sum(not s.void for sc in res.raw_scales for s in sc.symmetries),
                       "compact_s": res.timings.get("compact", 0.0), "repeats": repeats(D, res),
                       "variants": {k: len(v) for k, v in variants(mesh, res, D, *fragile).items()}})
    return {"rows": rows, "single": single, "figures": figures, "tuning": TUNING, "goal": GOAL,
            "fragile": fragile[0], "factors": fragile[1]}


def _by_attachment(diag) -> str:
    """Own maps made among copies attached on their axis and off it ("k/n at most 1.0 h, k/n above");
    copies with no attachment measured (none of their truth pairs) are in neither."""
    on = [d["own_map"] for d in diag if "attachment" in d and d["attachment"] <= ATTACHED]
    off = [d["own_map"] for d in diag if "attachment" in d and d["attachment"] > ATTACHED]
    return ", ".join(f"{_reached(v)} {what}" for v, what in ((on, f"at most {ATTACHED} h"), (off, "above")) if v)


def _reached(vals):
    """How many of ``vals`` reach the goal, as "k/n" ("-" for none)."""
    return f"{sum(v >= GOAL for v in vals)}/{len(vals)}" if vals else "-"


def _share(rows, key):
    return _reached([o for r in rows for o in r[key]])


#: What each scale of the overview figures holds, written by looking at them (larger views, three
#: directions, of the same runs: seed 1, 3,000 samples, enhanced labels): (date, the automatic captions'
#: digest then, captions). A figure whose result has changed since shows only its automatic captions.
LOOKED = {
    "levels_family.png": ("2026-12-25", "19ba4e5f5a", [
        "0: the scene's mirror: the three hearts, their stems and the bar (all 500 samples)",
        "1: each heart's own mirror, one colour a heart, each with a stretch of the bar below it: the right "
        "one (172 samples, blue), the left (165, orange), the middle (137, green)",
    ]),
    "levels_ballet.png": ("2026-12-24", "be675125c3", [
        "0: the outer dancers and the base (379 samples): the scene's mirror swapping them; the middle "
        "dancer is left out",
        "1: the base and the three dancers' bodies, some arms missing (443): a dancer-to-dancer map",
        "2: the middle dancer's torso, head and leg, no arms (84): its own mirror on the body; and a piece "
        "of the right dancer's leg and arm (49)",
        "3: each dancer's own mirror: the left one whole with its leg (135, orange), the middle one without "
        "its leg (115, green), the right one (136, blue: its raised arm, leg and the base to its right, "
        "with its head, torso and other arm as a nested symmetry of 72, red); the four pieces of leg and "
        "base of before are gone",
    ]),
    "levels_michael0.png": ("2026-12-25", "6bbbef5a5f", [
        "0: limb maps, each arm and lower leg a colour (five symmetries, 442-1,146 samples), the torso bare",
        "1: head, the torso's sides, each arm and leg a colour, the middle of the torso bare: limb-to-limb "
        "maps (eight)",
        "2: the whole body (2,949), and nested in it the torso with the head (1,654) and an arm and leg (880)",
        "3: the whole body but a hand (2,627)",
        "4: the body without one arm and one leg (1,276): one-sided",
        "the whole body but a hand and a foot (2,422) of before is gone: its map, grown again after the "
        "refinement, repeats scale 2's whole body and is merged into it",
    ]),
    "levels_cat0.png": ("2026-12-24", "5b9e0fec9e", [
        "0: head, shoulders, a paw and the tail in patches (1,009 samples): limb maps",
        "1: head and back, the four paws, an orange patch: limb-to-limb maps",
        "2: the whole cat in two symmetries whose patches interleave over head, back and tail (2,416 and 1,924)",
        "3: the whole cat (2,215) with the paws and part of the tail apart (1,789): the body's mirror found twice",
        "4: the body without the head and the tail's tip (2,470): the body's mirror",
        "5: the tail (268)",
    ]),
    "levels_121.png": ("2026-12-25", "5b4ff9741a", [
        "0: single arms and pairs of arms, seven symmetries, the head bare: arm-to-arm maps",
        "1: arm-to-arm maps (the eight arms' rotations and reflections), each arm a colour",
        "2: eleven symmetries over arms and a patchy head (one of 2,124 samples of before is gone, merged "
        "as a repeat once the maps were grown again)",
        "3: the whole octopus, arms and head: the global symmetry, and a bit of arm apart",
        "4: the whole octopus and inside it two symmetries over the arms and the head (2,400 and 2,075 "
        "samples)",
    ]),
    "levels_centaur0.png": ("2026-12-24", "1e9a104049", [
        "0: a patchwork of limb maps: arms, head, the horse's legs, each a colour; torso and back in patches",
        "1: pieces again: the human trunk with an arm, the horse's flank, legs and tail",
        "2: the whole centaur (2,886 of 3,000 samples): the global map",
        "3: the whole centaur but a hand (2,643)",
        "4: the human trunk and arms (534), the front legs (348), the hind quarters (343): part maps",
        "5: the trunk, the horse's shoulder and the front of its back (1,208): one-sided",
        "6: the human trunk and head with the horse's chest and a front leg (1,801)",
        "7: the hind quarters with the tail (536) and a small patch",
    ]),
}


def _digest(f) -> str:
    """A figure's automatic captions, hashed: what was looked at is shown only for the same result."""
    import hashlib

    return hashlib.sha1("\n".join(f["caption"]).encode()).hexdigest()[:10]


def _looked(f) -> list[str]:
    seen = LOOKED.get(f["figure"])
    if seen is None or seen[1] != _digest(f):
        return []
    return [f"Looked at ({seen[0]}):", "", *[f"- {c}" for c in seen[2]], "", "<details><summary>automatic "
            "captions (samples per symmetry; its parent as scale.symmetry)</summary>", ""]


def _headline(rows, single, key=None):
    """(objects found share, group found share, median single-mesh scales) of the defaults or a variant."""
    pick = (lambda r: r) if key is None else (lambda r: r["variants"][key])
    objs = [o for r in rows for o in pick(r)["objects"]]
    groups = [pick(r)["group"] for r in rows]
    scales = [s["scales"] if key is None else s["variants"][key] for s in single]
    return (np.mean([o >= GOAL for o in objs]) if objs else None, np.mean([g >= GOAL for g in groups])
            if groups else None, float(np.median(scales)) if scales else None)


def _fragility(res) -> list[str]:
    rows, single = res["rows"], res["single"]
    if not all("variants" in r for r in rows + single) or not (rows or single):
        return []
    base = _headline(rows, single)
    body, fragile = [], []
    for name in res["fragile"]:
        for f in res["factors"]:
            key = f"{name} x{f}"
            o, g, m = _headline(rows, single, key)
            lost = [what for what, b, v, worse in (("objects", base[0], o, lambda b, v: v < 0.9 * b),
                                                   ("group", base[1], g, lambda b, v: v < 0.9 * b),
                                                   ("scales", base[2], m, lambda b, v: v > 1.1 * b))
                    if b is not None and v is not None and worse(b, v)]
            fragile += [f"{key} ({', '.join(lost)})"] if lost else []
            body.append([key, f2(o), f2(g), f2(m, 1), ", ".join(lost) or "-"])
    return ["**Fragility** (issue 17): the compact result's defaults scaled by 0.9 and 1.1 one at a time, the same "
            "raw scales compacted again; headline numbers over the held-out runs above (objects found share, "
            f"group found share, median scales of the single meshes). Defaults: {f2(base[0])}, {f2(base[1])}, "
            f"{f2(base[2], 1)}. A change that loses more than a tenth of one is a fragility.", "",
            table(["default x factor", "objects found", "group found", "median scales", "loses a tenth of"], body,
                  "lrrrl"), "",
            f"- Fragile: {'; '.join(fragile)}." if fragile else "- No default is fragile by this measure.", ""]


def render(res: dict, ctx, figures) -> str:
    rows, single = res["rows"], res["single"]
    if not rows and not single:
        return "Skipped: the MPEG-7 and TOSCA shapes are absent."
    out = [__doc__.split("\n\n", 1)[1].strip(), ""]
    summary = []
    for kind in ("2D", "2D Family", "2D Ballet", "3D", "3D Ballet", "3D Family"):
        rs = [r for r in rows if r["kind"] == kind]
        if not rs:
            continue
        summary.append([kind, len(rs), f"{sum(r['group'] >= GOAL for r in rs)}/{len(rs)}",
                        f"{sum(r['raw_group'] >= GOAL for r in rs)}/{len(rs)}", _share(rs, "objects"),
                        _share(rs, "raw_objects"),
                        _reached([d["own_map"] for r in rs for d in r.get("diagnosis", [])]), span([r["scales"] for r in rs], 0),
                        span([r["raw_scales"] for r in rs], 0)])
    out += [table(["scenes", "runs", "group found", "group found (raw)", "objects found", "objects found (raw)",
                   "own map made", "scales", "raw scales"], summary, "lrrrrrrrr"), "",
            "- *Own map made*: objects of which a reported map sends at least half of the ground-truth mirror "
            "pairs (below) within 2 h of their mates: the object's symmetry found as a map, not only as a "
            "domain.", "",
            "<details><summary>every run</summary>", "",
            table(["scene", "seed", "group", "objects", "raw group", "raw objects", "scales (raw)",
                   "symmetries (raw)", "compaction s"],
                  [[r["scene"], r["seed"], f2(r["group"]), " ".join(f2(o) for o in r["objects"]), f2(r["raw_group"]),
                    " ".join(f2(o) for o in r["raw_objects"]), f"{r['scales']} ({r['raw_scales']})",
                    f"{r['symmetries']} ({r['raw_symmetries']})", f2(r["compact_s"])] for r in rows],
                  "lrrlrlrrr"), "", "</details>", ""]
    diag = [(r, c, d) for r in rows for c, d in enumerate(r.get("diagnosis", []))]
    if diag:
        out += ["**Where each object's own symmetry is lost** (raw pipeline, stage by stage; per copy): its "
                "ground-truth mirror pairs (2D: each sample and the sample nearest its mirror image; 3D: the "
                "samples nearest the pose's TOSCA feature-point mirror pairs), the share with a voted pair "
                "within 2 h at both ends (*in Phi*), the raw scale most of those land in and the share that "
                "does (*landed*), the best IoU of that scale's SCM clusters with the copy "
                "(*cluster IoU*, does the SCM separate it), then the compact result's IoU with the copy.", "",
                "<details><summary>per copy</summary>", "",
                table(["scene", "seed", "copy", "truth pairs", "in Phi", "raw scale", "landed", "cluster IoU",
                       "raw IoU", "compact IoU", "own map", "attachment (h)"],
                      [[r["scene"], r["seed"], c + 1, d["pairs"], f2(d["in_phi"]), d["scale"], f2(d["landed"]),
                        f2(d["cluster_iou"]), f2(r["raw_objects"][c]), f2(r["objects"][c]), f2(d["own_map"]),
                        f2(d["attachment"], 1) if "attachment" in d else "-"]
                       for r, c, d in diag],
                      "lrrrrrrrrrrr"), "", "</details>", "",
                "- *Attachment*: the mean over the copy's truth pairs (a, b) and the samples z off the copy of "
                "|d(a, z) - d(b, z)|, in h: about zero where the copy hangs from the rest on its mirror axis. "
                "Where it does not (the stem under one of two lowest points, a hat's brim, a key's bit), the "
                "copy's mirror keeps the copy's own distances but not its distances to the rest, which the "
                "voting's signature proposals compare (docs/decisions.md). Own map made, by attachment: "
                + "; ".join(f"{kind} {_by_attachment([d for r, _, d in diag if r['kind'] == kind])}"
                            for kind in sorted({r["kind"] for r, _, _ in diag})) + ".", "",
                f"- Mean over copies: in Phi {np.mean([d['in_phi'] for _, _, d in diag]):.2f}, landed in one "
                f"scale {np.mean([d['landed'] for _, _, d in diag]):.2f}, cluster IoU "
                f"{np.mean([d['cluster_iou'] for _, _, d in diag]):.2f}, own map (the best reported map's share "
                f"of the pairs, *own map*) {np.mean([d['own_map'] for _, _, d in diag]):.2f}.", ""]
    if single:
        out += ["Single meshes (seed 1, 3,000 samples):", "",
                table(["mesh", "scales", "raw scales", "symmetries", "raw symmetries", "repeats", "compaction s"],
                      [[s["mesh"], s["scales"], s["raw_scales"], s["symmetries"], s["raw_symmetries"],
                        s.get("repeats", "-"), f2(s["compact_s"])] for s in single], "lrrrrrr"), "",
                "- *Repeats*: pairs of reported symmetries whose domains overlap at IoU >= 0.8 and whose maps "
                "agree on half the rows or more (the issue's test; the compaction merges such pairs when it "
                "meets them in its order, scale by scale).",
                f"- Median scales: {np.median([s['scales'] for s in single]):.0f} compact, "
                f"{np.median([s['raw_scales'] for s in single]):.0f} raw (goal: <= 6).", ""]
    out += _fragility(res)
    for f in res.get("figures", []):
        looked = _looked(f)
        out += [f"**{f['shape']}**, the compact scales (largest first; a symmetry's parent as scale.symmetry):",
                "", f"![overview]({figures}/{f['figure']})", "", *looked, *[f"- {c}" for c in f["caption"]], ""]
        out += ["</details>", ""] if looked else []
    return "\n".join(out)
