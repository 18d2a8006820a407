"""The whole detector: shapes -> samples -> distances -> voting -> scales -> symmetries (Fig. 3)."""

from __future__ import annotations

import time

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from ._log import logger, progress
from ._resources import check_memory
from ._rng import as_generator
from .errors import InputError
from .results import DetectionResult, Scale, Symmetry

#: Defaults. The paper's values (Sec. 4-7) where they are marked "paper"; the
#: others were changed by measurement on the generated scenes (two and three
#: figures on a base, 500 samples in 2D, 3,000 in 3D;
#: the scenes section of ``python -m bench``; the history in docs/decisions.md): with every
#: paper value the best IoU with the figures together is <= 0.32 and with any
#: one figure <= 0.36. ``None`` marks a value that depends on the kind of
#: shape (:data:`KIND_DEFAULTS`). Figures marked "box scene" were measured on
#: the earlier scene of constant-width boxes on a rectangular base.
DEFAULTS = dict(
    eps_d=0.03,          # paper (Sec. 7)
    # Sampling makes a point's mirror image up to h/2 from the nearest sample, so
    # two distances of a truly symmetric pair of pairs differ by up to ~h; a purely
    # relative tolerance (eps_d * d) is below h for d < 33 h, and the short pairs of a
    # figure's own symmetry never pass. Measured (box scene): a figure's mirror set
    # had 4 own pairs at tol 0, 73 at tol 0.5 h.
    tol=0.5,             # absolute floor of criterion (1), in sample spacings h (paper: 0)
    # p_e: None = a set is kept when it has more than set_pairs_per_sample * n pairs.
    # A voted set reduced to a map has at most n/2 pairs, so a threshold that is
    # a fraction of N = n(n-1)/2 cannot fit both 2D and 3D: 0.01% of N (12 pairs
    # at n = 500, measured good in 2D) is 450 pairs at n = 3,000, where almost
    # no map passes and voting ran to max_rounds (> 3 min on TOSCA centaur0).
    # The paper's 0.003% is 3.7 pairs at n = 500: anything passes.
    p_e=None,
    set_pairs_per_sample=0.025,
    # p_t: None = pairs_per_sample * n pairs. The paper's 0.06-0.1% of N does not
    # fit its own Table 1 (2,294 pairs at n = 500 is 1.8% of N; 6,045 at n = 3,260
    # is 0.11%); pairs per sample is what stays steady there (3.5-4.6 in 2D,
    # about 1.9 in 3D), and N grows as n^2, so a fixed fraction explodes in 3D.
    p_t=None,
    pairs_per_sample=None,  # per kind (Table 1: 3.5-4.6 in 2D, about 1.9 in 3D)
    min_width=3.0,       # near-identity guard, in h (not in the paper)
    voting_scheme="two-pair",  # paper (Sec. 4); "one-pair" (Fig. 6c) for comparison
    # voting (Sec. 4): the paper draws alpha uniformly; uniform draws almost
    # never hit a figure's short pairs. "signature" (half of the draws: x' among
    # the points with the closest distance histogram, the rest width-stratified)
    # covered 0.43-0.61 of each figure with its own mirror pairs against
    # 0.00-0.54 for width-stratified draws alone (6 runs), and 2-3x more of the
    # pairs between figures. "sweep" (an option: points in farthest-point order,
    # each one's distinct twins over [0, L] and [0, L/4]) put every 3D figure's
    # own symmetry pairs into Phi in three of three runs at 4 pairs per sample
    # (the outer figures' mirror pairs: 0-58 of about 300 with "signature"),
    # but lost in 2D (each figure 19/28 scene runs against 25/28): per kind.
    alpha_sampling=None,
    fresh_alpha=True,    # alpha among pairs not yet in Phi
    beta_radius=(2.0, 6.0),  # beta within 2-6 h of alpha (pair-to-pair distance)
    # A set whose pairs reach the rest of the shape through one bottleneck (a
    # stem) is degenerate: (1) then only asks y, y' to be equidistant from it.
    # Measured (box scene): a voted set of 2,422 pairs held 75 of the 84 mirror
    # pairs of the three figures. Its consistent core (each pair agreeing with 90% of
    # the others), made one-to-one: 70 pairs, 36 of them mirror pairs of two
    # figures (the earlier greedy-matching-first reduction: 24 pairs, 13 true,
    # one figure).
    as_map=True,
    map_agreement=0.9,
    n_bins=10,           # l, paper (Sec. 5)
    # the pair signature the SSM compares: "idp" (paper, EMD-hat between
    # profiles) or Sec. 5's simpler alternatives, "mean-width" (the supporting
    # pairs' mean width) and "width" (d(p, q)), compared by |difference|
    profile="idp",
    # IDP weight width, relative to L_X (paper 0.2). With 0.2 a voted set's
    # pairs get IDPs that differ with where they lie, so the scale clusters cut
    # every set into width bands (a figure's arms apart from its waist; the
    # clustering always took k_max = 10). With 0.5 the pairs of one set look
    # alike and the scene's two levels come out: over six runs the figures
    # together 0.68-0.87 IoU (0.42-0.66 with 0.2), each figure 0.46-0.83.
    sigma_b=0.5,
    # ZP local scaling (K = 7), as the paper cites, with the K-th neighbour
    # counted outside the pair's own voted set: the pairs of one set share an
    # IDP, plain local scaling cut them off as components of their own and the
    # clustering stopped at k = 2 on a third of the runs (box scene; "local"
    # keeps ZP's).
    ssm_affinity="local-sets",
    ssm_neighbours=7,
    # 0: the SSM over all of Phi (paper). N > 0: over a random N of its pairs,
    # the others by nearest profile (see _scale_clusters). 3D scene (about
    # 9,000 pairs), seeds 0, 1, 2, 5: the same IoUs within 0.04 at 2,000,
    # 3,000 and 4,500 pairs; SSM stage 9-11 s (4,500) -> 2.2-2.7 s (3,000);
    # on TOSCA centaur0 4.0 s (3,000) -> 2.0 s (2,000). Per kind: 2D runs have
    # about 2,000 pairs at 500 samples, and cost 0.5 s with all of them.
    ssm_max_pairs=None,
    # 0: off. A second IDP width: the scales of both are returned together
    # (profiles and scale_labels in the result are sigma_b's). Per kind.
    sigma_b_local=None,
    scm_sigma=0.1,       # paper 0.01: nearly all-zero SCM (NOTES.md); 0.1 measured better
    # A representative enters the SCM of a scale when more than this share of
    # its set lies in the scale cluster (paper 0.9). The scale clusters split
    # voted sets by width (a figure's mirror pairs run from the waist to the
    # hands): at 0.9 almost no set qualified, the largest scales had no
    # symmetric links at all and came out as one cluster per figure. Group IoU
    # over six runs 0.42-0.69 at 0.3 against 0.19-0.63 at 0.9.
    scm_coverage=0.3,
    scm_knn=12,          # translation-bound neighbours (not in the paper)
    # far pairs whose bound enters S_max (0: neighbours only). With 200 and the
    # paper's scm_sigma = 0.01 the paper's kernel works (box scene: group IoU
    # 0.27-0.55, 3 of 6 runs >= 0.5; copies mean 0.29 vs 0.34): an option.
    scm_smax_samples=0,
    translation_bound=True,  # paper
    void_fraction=0.1,   # paper (Sec. 6)
    k_max_scales=10,
    # 0 = off. Setting aside tiny scale clusters and reclustering the rest (0.05)
    # removed the two-scale collapse but did not raise the mean copy IoU over six
    # runs (box scene: 0.32 vs 0.34). Per kind.
    scale_min_share=None,
    # A scale's points become several symmetries only when the best split
    # (k >= 2) reaches this rotation quality; otherwise they form one (not in
    # the paper: ZP's search starts at k = 2 and cut the figures-together
    # domain into pieces, best group IoU <= 0.37 on four of six scene runs).
    # Measured best qualities: 0.96-0.97 for the scene's one-domain scales,
    # 1.0 for its disconnected per-figure scale; 0.96-1.0 on MPEG-7 shapes.
    symmetry_split_quality=0.99,
    # Each symmetry found is split again (up to this many levels in all) when
    # its own best split reaches symmetry_split_quality: two figures joined
    # by a strip of base have a poor split among all of a scale's points
    # (Q 0.997 with k = 3 loses to Q 1.0 with k = 2, where the third figure
    # is a component of its own), and a clean one on their own. Each figure
    # at a smaller scale, 14 generated-scene runs: 14 (levels 2 or 3) against
    # 12 (1 level, ZP as such), figures together 14/14 either way; seeds
    # 7-13: 11/14 either way (docs/decisions.md).
    symmetry_split_levels=3,
    k_max_symmetries=10,
    # self-maps of each non-void symmetry (not in the paper, Sec. 8; symmetries/maps.py):
    # anchors of the extension and the confidence, maps per symmetry, the share of the
    # domain a map must reach with confidence
    self_maps=True,
    map_anchors=32,
    max_maps=4,
    map_min_coverage=0.2,
    map_reach="shape",  # each map also beyond its domain, where it stays consistent ("domain": not)
    # the compact result (not in the paper; symmetries/compact.py): maps kept when their distortion
    # p90 and involution error are within eps_d of L_X; repeats (IoU 0.8, maps agreeing) merged;
    # scales within 1.3x of each other's widths one level; domains where the maps hold, within 4
    # sample spacings of their clusters. Chosen on the tuning scenes (docs/decisions.md).
    compact=True,
    map_max_distortion=0.03,
    map_max_involution=0.03,
    repeat_iou=0.8,
    level_ratio=1.3,
    domain_near=4.0,
    # the segmentation enhancement (Sec. 7; segmentation/): a minima-rule over-segmentation and each
    # scale's per-vertex / per-pixel labels snapped to it where their boundary is within snap_reach
    # sample spacings of a segment's edge. Meshes: curvature over minima_radius sqrt(area), creases
    # where the concavity passes minima_depth, segments of at least minima_min_area of the area;
    # regions: the contour smoothed over minima_radius sqrt(area), cuts at concave points deeper than
    # contour_depth, segments of at least contour_min_area. Applied to the labels of the whole shape
    # (result.npz, figures); the raw labels are kept beside them. Chosen on PSB 2, 125, 182
    # (docs/decisions.md, "Crisp domains").
    enhance=True,
    minima_radius=0.02,
    minima_depth=0.7,
    minima_min_area=0.002,
    contour_depth=0.1,
    contour_min_area=0.01,
    snap_reach=3.0,
    max_rounds=20000,
)

#: The values marked ``None`` in :data:`DEFAULTS`, by kind of shape.
#:
#: 2D (500 samples): proposals by distance signature, 4 pairs per sample, one
#: IDP width, the SSM of all pairs. Each figure at a smaller scale in 25 of 28
#: scene runs (seeds 0-13); the 3D values lose there (the sweep: 19/28) or
#: only add time (a second width and tiny-scale reclustering: 25/28, up to
#: 3.1 s end to end against the 3 s goal).
#:
#: 3D (3,000 samples): the sweep at 3 pairs per sample, a second IDP width
#: 0.2, tiny scale clusters (< 5% of the pairs) set aside, the SSM of a random
#: 2,000 pairs. On the 3D scene (flattened figures on a bar, docs/decisions.md)
#: the figures together in 6 of 6 seeds and each figure in 5 of 6 (0.58-0.74;
#: seed 5: 0.61/0.55/0.40); the 2D values found each figure in none of the
#: earlier scene's runs. On seeds 0-2 each piece was needed: the sweep with
#: one width 0/3 (the middle figure's symmetry stays in the figures-together
#: scale), with two widths 2/3, with tiny clusters set aside 3/3.
KIND_DEFAULTS = {
    "region2d": dict(alpha_sampling="signature", pairs_per_sample=4.0, sigma_b_local=0.0, scale_min_share=0.0,
                     ssm_max_pairs=0),
    "mesh": dict(alpha_sampling="sweep", pairs_per_sample=3.0, sigma_b_local=0.2, scale_min_share=0.05,
                 ssm_max_pairs=2000),
}

#: The paper's literal reading, for comparison: ``detect(shape, **PAPER)``
#: (the same for every kind of shape).
PAPER = dict(DEFAULTS, tol=0.0, p_e=0.00003, p_t=0.001, pairs_per_sample=4.0, alpha_sampling="uniform",
             fresh_alpha=False, beta_radius=None, as_map=False, sigma_b=0.2, ssm_affinity="local",
             ssm_max_pairs=0, sigma_b_local=0.0, scale_min_share=0.0, scm_sigma=0.01, scm_coverage=0.9,
             symmetry_split_quality=0.0, symmetry_split_levels=1, compact=False)


def resolve_parameters(kind: str, **parameters) -> dict:
    """The parameters :func:`detect` runs with on a shape of this kind.

    :data:`DEFAULTS`, the kind's :data:`KIND_DEFAULTS` where a value is
    ``None``, then ``parameters`` (a ``None`` there also means the kind's
    default). Unknown names, and a kind with no defaults, are an :class:`InputError`.
    """
    unknown = sorted(set(parameters) - set(DEFAULTS))
    if unknown:
        raise InputError(f"unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(DEFAULTS)}")
    if kind not in KIND_DEFAULTS:
        raise InputError(f"unknown shape kind {kind!r}; expected one of {', '.join(map(repr, KIND_DEFAULTS))}")
    per_kind = KIND_DEFAULTS[kind]
    p = {**DEFAULTS, **{k: v for k, v in parameters.items() if v is not None or k in ("p_e", "p_t", "beta_radius")}}
    for name, value in per_kind.items():
        if p[name] is None:
            p[name] = value
    return p


def _check_parameters(p: dict) -> None:
    if not (np.isfinite(p["sigma_b_local"]) and p["sigma_b_local"] >= 0):
        raise InputError(f"sigma_b_local must be 0 (off) or a positive number, got {p['sigma_b_local']!r}")
    for name in ("eps_d", "min_width", "sigma_b", "scm_sigma"):
        if not (np.isfinite(p[name]) and p[name] > 0) and not (name == "min_width" and p[name] == 0):
            raise InputError(f"{name} must be a positive number, got {p[name]!r}")
    for name in ("p_e", "p_t", "scm_coverage", "void_fraction"):
        if name in ("p_t", "p_e") and p[name] is None:
            continue
        if not (0 < p[name] <= 1):
            raise InputError(f"{name} must be a fraction in (0, 1], got {p[name]!r}")
    if not (np.isfinite(p["set_pairs_per_sample"]) and p["set_pairs_per_sample"] > 0):
        raise InputError(f"set_pairs_per_sample must be a positive number, got {p['set_pairs_per_sample']!r}")
    if not (0 <= p["scale_min_share"] < 1):
        raise InputError(f"scale_min_share must be in [0, 1), got {p['scale_min_share']!r}")
    if not (0 < p["map_agreement"] <= 1):
        raise InputError(f"map_agreement must be a fraction in (0, 1], got {p['map_agreement']!r}")
    if not (np.isfinite(p["pairs_per_sample"]) and p["pairs_per_sample"] > 0):  # resolved: never None here
        raise InputError(f"pairs_per_sample must be a positive number, got {p['pairs_per_sample']!r}")
    if p["tol"] < 0:
        raise InputError(f"tol must be >= 0, got {p['tol']!r}")
    if not (0 <= p["map_min_coverage"] <= 1):
        raise InputError(f"map_min_coverage must be a fraction in [0, 1], got {p['map_min_coverage']!r}")
    for name in ("scm_smax_samples", "ssm_max_pairs"):
        if int(p[name]) != p[name] or p[name] < 0:
            raise InputError(f"{name} must be a non-negative integer, got {p[name]!r}")
    if not (0 <= p["symmetry_split_quality"] <= 1):
        raise InputError(f"symmetry_split_quality must be in [0, 1], got {p['symmetry_split_quality']!r}")
    for name in ("n_bins", "ssm_neighbours", "scm_knn", "k_max_scales", "k_max_symmetries", "max_rounds",
                 "symmetry_split_levels", "map_anchors", "max_maps"):
        if int(p[name]) != p[name] or p[name] < 1:
            raise InputError(f"{name} must be a positive integer, got {p[name]!r}")
    if p["voting_scheme"] not in ("two-pair", "one-pair"):
        raise InputError(f"voting_scheme must be 'two-pair' or 'one-pair', got {p['voting_scheme']!r}")
    for name in ("map_max_distortion", "map_max_involution", "domain_near"):
        if not (np.isfinite(p[name]) and p[name] > 0):
            raise InputError(f"{name} must be a positive number, got {p[name]!r}")
    if not (0 < p["repeat_iou"] <= 1):
        raise InputError(f"repeat_iou must be a fraction in (0, 1], got {p['repeat_iou']!r}")
    if not (np.isfinite(p["level_ratio"]) and p["level_ratio"] >= 1):
        raise InputError(f"level_ratio must be a number >= 1, got {p['level_ratio']!r}")
    for name in ("minima_radius", "minima_depth", "contour_depth", "snap_reach"):
        if not (np.isfinite(p[name]) and p[name] > 0):
            raise InputError(f"{name} must be a positive number, got {p[name]!r}")
    for name in ("minima_min_area", "contour_min_area"):
        if not (0 < p[name] < 1):
            raise InputError(f"{name} must be a fraction in (0, 1), got {p[name]!r}")
    if p["compact"] and not p["self_maps"]:
        raise InputError("compact=True needs self_maps=True (the compact result is built from the maps)")
    if p["map_reach"] not in ("shape", "domain"):
        raise InputError(f"map_reach must be 'shape' or 'domain', got {p['map_reach']!r}")
    if p["profile"] not in ("idp", "mean-width", "width"):
        raise InputError(f"profile must be 'idp', 'mean-width' or 'width', got {p['profile']!r}")
    if p["ssm_affinity"] not in ("local", "local-sets", "global"):
        raise InputError(f"ssm_affinity must be 'local', 'local-sets' or 'global', got {p['ssm_affinity']!r}")


def _affinity(dist: np.ndarray, how: str, K: int, groups=None) -> np.ndarray:
    from .clustering import gaussian_affinity, local_scaling_affinity

    if how in ("local", "local-sets"):
        # the SSM is built for this call only: the affinity may take its memory
        return local_scaling_affinity(dist, K=min(K, len(dist) - 1), groups=groups if how == "local-sets" else None,
                                      overwrite_dist=True)
    off = dist[~np.eye(len(dist), dtype=bool)]
    return gaussian_affinity(dist, float(np.median(off)) if len(off) else 1.0)


def _cluster(affinity: np.ndarray, k_max: int, gen, split_quality: float | None = None) -> np.ndarray:
    """Self-tuning spectral clustering; with ``split_quality``, one cluster unless a split aligns that well.

    ZP's search starts at k = 2. A scale whose points form one domain (the
    figures together, linked by their symmetric pairs) still gets cut in two
    or more there. With ``split_quality`` the best k >= 2 is kept only when
    its rotation quality Q reaches that value; otherwise all points form one
    cluster (ZP's own rule with k = 1 allowed is the case 1 - 1e-3, since Q_1 = 1).
    """
    from .clustering import self_tuning_spectral_clustering

    m = len(affinity)
    if m < 3:
        return np.zeros(m, np.int64)
    # the affinities are built here for this call only (no private copy needed),
    # finite, non-negative and symmetric by construction (no scan needed)
    res = self_tuning_spectral_clustering(affinity, k_max=min(k_max, m - 1), rng=gen, overwrite_affinity=True,
                                          check_affinity=False)
    # no qualities: every point isolated (an all-zero affinity), no split to weigh
    if split_quality is not None and max(res.qualities.values(), default=0.0) < split_quality:
        return np.zeros(m, np.int64)
    return res.labels


def _cluster_nested(affinity: np.ndarray, k_max: int, gen, split_quality: float, levels: int) -> np.ndarray:
    """:func:`_cluster`, then each cluster again on its own, ``levels`` deep in all.

    Recursive splitting in the spirit of Shi & Malik's recursive two-way cut (2000).
    """
    # the top call may let _cluster overwrite the affinity only when no sub-block is read afterwards
    labels = _cluster(affinity if levels <= 1 else affinity.copy(), k_max, gen, split_quality)
    if levels <= 1 or labels.max() == 0:
        return labels
    out = np.zeros_like(labels)
    offset = 0
    for c in range(int(labels.max()) + 1):
        idx = np.flatnonzero(labels == c)
        sub = _cluster_nested(affinity[np.ix_(idx, idx)], k_max, gen, split_quality, levels - 1)
        out[idx] = sub + offset
        offset += int(sub.max()) + 1
    return out


def _cluster_peeling(affinity: np.ndarray, k_max: int, gen, min_share: float, rounds: int = 6) -> np.ndarray:
    """Self-tuning clustering that sets aside tiny clusters and clusters the rest again.

    A nearly disconnected handful of points (the pairs of one voted set, with
    identical profiles) reaches rotation quality 1 at k = 2, and the search
    then stops at two clusters: the tiny one and everything else (measured: 2
    "scales" on a third of the generated-scene runs, each with no figure
    found). Clusters below ``min_share`` of the points are kept as they are and
    the remaining points are clustered again, up to ``rounds`` times.
    """
    m = len(affinity)
    if min_share <= 0:
        return _cluster(affinity, k_max, gen)
    labels = np.full(m, -1, np.int64)
    todo = np.arange(m)
    next_label = 0
    for _ in range(rounds):
        sub = _cluster(affinity[np.ix_(todo, todo)], k_max, gen)
        sizes = np.bincount(sub)
        tiny = sizes < min_share * m
        if not tiny.any() or tiny.all():
            break
        for c in np.flatnonzero(tiny):
            labels[todo[sub == c]] = next_label
            next_label += 1
        todo = todo[~tiny[sub]]
        if len(todo) < 3:
            break
    else:
        sub = None
    if len(todo):
        if sub is None or len(sub) != len(todo):
            sub = _cluster(affinity[np.ix_(todo, todo)], k_max, gen)
        labels[todo] = sub + next_label
    return labels


def _scale_clusters(profiles: np.ndarray, support: np.ndarray, p: dict, gen) -> np.ndarray:
    """Sec. 5: the SSM (EMD-hat between profiles) and its self-tuning clustering into scales.

    With ``ssm_max_pairs`` > 0 and more pairs than that, only a random
    sample of that many pairs is clustered, and every other pair joins the
    scale of the sampled pair with the nearest profile (EMD-hat): the SSM and
    its eigenvectors cost M^2 (13 s of a 23 s run at 9,000 pairs in 3D).
    """
    from .scales.emd import emd_hat_matrix, emd_hat_nearest

    m = len(profiles)
    cap = int(p["ssm_max_pairs"])
    sample = np.arange(m) if not cap or m <= cap else np.sort(gen.choice(m, cap, replace=False))
    # a one-number signature (Sec. 5's alternatives) is compared by |difference|:
    # EMD-hat of one-bin histograms is blind to their values
    scalar = profiles.shape[1] == 1
    ssm = np.abs(profiles[sample] - profiles[sample].T) if scalar else emd_hat_matrix(profiles[sample])
    labels = _cluster_peeling(_affinity(ssm, p["ssm_affinity"], p["ssm_neighbours"], support[sample]),
                              p["k_max_scales"], gen, p["scale_min_share"])
    if len(sample) == m:
        return labels
    out = np.empty(m, np.int64)
    out[sample] = labels
    rest = np.setdiff1d(np.arange(m), sample)
    if scalar:
        near = np.abs(profiles[rest] - profiles[sample].T).argmin(axis=1)
    else:
        near = emd_hat_nearest(profiles[rest], profiles[sample])[0]
    out[rest] = labels[near]
    return out


def _profiles(D, voting, L, p, width):
    """Each symmetric pair's signature (Sec. 5): its IDP at IDP width ``width``, or a simpler alternative."""
    from .scales.idp import intrinsic_distance_profiles, mean_width_signature, width_signature

    members = voting.pairs[voting.set_members]
    if p["profile"] == "width":
        return width_signature(D, voting.pairs)
    if p["profile"] == "mean-width":
        return mean_width_signature(D, voting.pairs, voting.support, voting.set_ptr, members)
    return intrinsic_distance_profiles(D, voting.pairs, voting.support, voting.set_ptr, members, L=L,
                                       n_bins=p["n_bins"], sigma_b=width)


def scales_and_symmetries(D, positions, voting, p, gen, timings, h):
    """Sec. 5 and 6 on arrays: profiles, SSM, scale clusters, then an SCM per scale; each symmetry's maps."""
    from .symmetries import set_deviations

    L = float(D.max())
    t = time.perf_counter()
    # the scale clusters of each IDP width (in 3D a second, local width: the widths
    # trade the scene's two levels against each other there, docs/decisions.md)
    per_width = []
    # (a one-number signature has no width: one clustering)
    widths_b = [p["sigma_b"]] + ([p["sigma_b_local"]] if p["sigma_b_local"] and p["profile"] == "idp" else [])
    with progress(len(widths_b), "scales (SSM)", unit="width") as bar:
        for width in widths_b:
            profiles_w = _profiles(D, voting, L, p, width)
            per_width.append((profiles_w, _scale_clusters(profiles_w, voting.support, p, gen)))
            bar.update(1)
    profiles, scale_labels = per_width[0]  # the result's are sigma_b's
    found = [np.flatnonzero(labels == c) for _, labels in per_width for c in np.unique(labels)]
    timings["ssm"] = time.perf_counter() - t
    t = time.perf_counter()
    widths = D[voting.pairs[:, 0], voting.pairs[:, 1]]
    deviation = set_deviations(D, voting)  # the same for every scale
    n = len(D)
    threads = numba.get_num_threads()  # numba's thread count is per thread: the second one gets ours

    def scm_of(members):
        numba.set_num_threads(threads)
        return _scm_of_scale(D, positions, voting, members, deviation, p, gen)

    # The next scale's SCM is built in a second thread while this one's is
    # clustered: the clustering is mostly serial (ARPACK, the rotations), the
    # SCM's kernels are numba-parallel, so together they fill the cores.
    # Without random far pairs (scm_smax_samples = 0, the default) the SCM
    # draws nothing from gen, so the clustering's draws come in the same order
    # and the result is the same bit for bit (tests/test_detect.py).
    ahead = p["scm_smax_samples"] == 0 and threads > 1 and _threadsafe_numba()
    scales = []
    with progress(len(found), "symmetries (SCM)", unit="scale") as bar:
        for members, scm in zip(found, _one_ahead(scm_of, found, ahead)):
            scales.append(_symmetries_of_scale(scm, n, voting, members, widths, p, gen))
            bar.update(1)
    scales.sort(key=lambda s: -s.scale)
    timings["scm"] = time.perf_counter() - t
    if p["self_maps"]:
        t = time.perf_counter()
        from .symmetries.maps import neighbours

        known = []  # maps extended beyond their domains so far: an isometry found again is extended once
        nbr = neighbours(D) if p["map_reach"] == "shape" else None
        scales = [_with_maps(D, sc, p, L, h, known, nbr) for sc in scales]
        timings["maps"] = time.perf_counter() - t
    return profiles, scale_labels, tuple(scales)


def _with_maps(D, scale, p, L, h, known=None, nbr=None):
    """The scale with a self-map for each non-void symmetry (symmetries/maps.py)."""
    from dataclasses import replace

    from .symmetries.maps import symmetry_maps

    syms = []
    in_dom = np.zeros(len(D), bool)
    for sym in scale.symmetries:
        if sym.void:
            syms.append(sym)
            continue
        in_dom[:] = False
        in_dom[sym.samples] = True
        pairs = scale.pairs[in_dom[scale.pairs[:, 0]] | in_dom[scale.pairs[:, 1]]]
        maps = symmetry_maps(D, pairs, sym.samples, scale.points, eps_d=p["eps_d"], tol=p["tol"] * h, h=h, L=L,
                             agreement=p["map_agreement"], n_anchors=p["map_anchors"], max_maps=p["max_maps"],
                             min_coverage=p["map_min_coverage"], reach=p["map_reach"], known=known, nbr=nbr)
        syms.append(replace(sym, maps=maps))
    return replace(scale, symmetries=tuple(syms))


def _threadsafe_numba() -> bool:
    """Whether numba's parallel kernels may run from two threads at once (not its workqueue layer)."""
    try:
        return numba.threading_layer() != "workqueue"
    except ValueError:  # no parallel kernel has run yet: no layer chosen
        return False


def _one_ahead(fn, items, ahead: bool):
    """``fn(item)`` for each item in order; with ``ahead``, the next one computed in a thread meanwhile.

    One ahead only: an SCM holds two m x m matrices (144 MB at m = 3,000),
    so at most two are alive at once.
    """
    if not ahead or len(items) < 2:
        yield from map(fn, items)
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        nxt = pool.submit(fn, items[0])
        for k in range(len(items)):
            cur = nxt.result()
            nxt = pool.submit(fn, items[k + 1]) if k + 1 < len(items) else None
            yield cur


def _scm_of_scale(D, positions, voting, members, deviation, p, gen):
    """Sec. 6 for one scale cluster: its SCM."""
    from .symmetries import symmetry_correspondence

    return symmetry_correspondence(D, positions, voting, members, sigma=p["scm_sigma"], coverage=p["scm_coverage"],
                                   knn=p["scm_knn"], translation_bound=p["translation_bound"],
                                   s_max_samples=p["scm_smax_samples"], rng=gen, set_deviation=deviation)


def _symmetries_of_scale(scm, n, voting, members, widths, p, gen) -> Scale:
    """Sec. 6 for one scale cluster after its SCM (of ``n`` samples): the nested clustering, void clusters."""
    labels = _cluster_nested(scm.affinity, p["k_max_symmetries"], gen, p["symmetry_split_quality"],
                             p["symmetry_split_levels"])
    pairs = voting.pairs[members]
    local = np.full(n, -1, np.int64)
    local[scm.points] = np.arange(len(scm.points))
    la, lb = labels[local[pairs[:, 0]]], labels[local[pairs[:, 1]]]
    syms = []
    for k in np.unique(labels):
        # pairs touching the cluster: an inter-object symmetry (figure 1 <-> figure 3)
        # may be split into one cluster per object, each still covered by the pairs
        cov = int(np.sum((la == k) | (lb == k)))
        syms.append(Symmetry(samples=scm.points[labels == k], void=cov < p["void_fraction"] * len(scm.points),
                             coverage=cov))
    syms.sort(key=lambda s: (s.void, -len(s.samples)))
    return Scale(scale=float(np.median(widths[members])), pair_indices=members, pairs=pairs, points=scm.points,
                 labels=labels, symmetries=tuple(syms))


def detect(shape, *, n_samples: int | None = None, rng=None, distance_method: str | None = None,
           workers: int | None = None, cache: bool = True, prepare: dict | None = None,
           **parameters) -> DetectionResult:
    """Multi-scale partial intrinsic symmetries of ``shape`` (Xu et al. 2012, Fig. 3).

    Parameters
    ----------
    shape : a Mesh or Region2D.
    n_samples : samples (default 500 in 2D, 3000 in 3D, as in Sec. 7).
    rng : Generator, seed or None; the only source of randomness.
    distance_method : 3D geodesic method (default ``fmm``).
    workers : processes for the distances (default: the machine's cores).
    cache : keep and reuse distance matrices on disk (keyed by the shape, the samples and the method).
    prepare : meshes: pre-processing options (repair, fuse, voxelize, ...;
        :data:`~intrinsym.shapes.prepare.PREPARE_DEFAULTS`), checked before sampling.
    parameters : any of :data:`DEFAULTS` (eps_d, p_e, p_t, min_width [h],
        tol [h], n_bins (l), sigma_b, ssm_affinity, scm_sigma, scm_coverage,
        scm_knn, translation_bound, void_fraction, k_max_scales, ...).
        ``detect(shape, **PAPER)`` is the paper's literal reading.

    Defaults that differ from the paper, each measured (see the comments at
    :data:`DEFAULTS`, :data:`KIND_DEFAULTS`, BENCHMARKS.md, docs/decisions.md): ``tol``
    0.5 h (paper 0); ``p_e``/``p_t`` as pairs per sample (0.025 n per set;
    4 n in 2D, 3 n in 3D) instead of fractions of N; ``min_width`` 3 h (no
    guard in the paper); alpha drawn by distance signature or width in 2D,
    by a farthest-point sweep of each point's distance-histogram twins in 3D
    (paper: uniform), near beta, among unexplained pairs; voted sets reduced
    to their consistent one-to-one core; ``sigma_b`` 0.5 (0.2), in 3D with a
    second width 0.2 whose scales are returned too; local scaling outside
    each pair's own set; in 3D the SSM of at most 2,000 pairs, the rest by
    nearest profile, and scale clusters under 5% of the pairs set aside and
    the rest clustered again; ``scm_sigma`` 0.1 (0.01); ``scm_coverage`` 0.3
    (0.9); one symmetry per scale unless a split reaches rotation quality
    0.99 (ZP: always k >= 2), and each symmetry split again on its own, up
    to 3 levels (ZP: one). :func:`resolve_parameters` gives the values a
    shape gets.
    """
    from .distances import intrinsic_distances
    from .sampling import sample_shape

    p = resolve_parameters(shape.kind, **parameters)
    _check_parameters(p)
    gen = as_generator(rng)
    n = n_samples if n_samples is not None else (3000 if shape.kind == "mesh" else 500)
    check_memory(n, 3, "detection")
    timings = {}
    t0 = time.perf_counter()
    if shape.kind == "mesh":
        # refuse a mesh the pre-processing cannot use before sampling it
        from .shapes.prepare import prepare_mesh

        prepare = prepare_mesh(shape, **(prepare or {}))
    samples = sample_shape(shape, n, rng=gen)
    dist = intrinsic_distances(shape, samples, method=distance_method, workers=workers, cache=cache,
                               prepare=prepare)
    timings["distances"] = time.perf_counter() - t0
    # One BLAS thread from here on: the stages' own loops are numba's, on every
    # core, and their BLAS calls are small (ARPACK's, the rotations'), where
    # OpenBLAS's waiting threads only took cores from them (TOSCA centaur0,
    # 3,000 samples: SCM stage 10.4 -> 8.6 s, the same result bit for bit)
    with threadpool_limits(limits=1, user_api="blas"):
        return _detect_on_distances(shape, n, samples, dist, p, gen, timings, t0)


def _detect_on_distances(shape, n, samples, dist, p, gen, timings, t0):
    """:func:`detect` after the distances: voting, scales, symmetries."""
    from .voting import vote

    D = np.asarray(dist.matrix)
    h = samples.spacing
    t = time.perf_counter()
    N = n * (n - 1) / 2
    p_t = p["p_t"] if p["p_t"] is not None else min(1.0, p["pairs_per_sample"] * n / N)
    p_e = p["p_e"] if p["p_e"] is not None else min(1.0, p["set_pairs_per_sample"] * n / N)
    voting = vote(D, eps_d=p["eps_d"], p_e=p_e, p_t=p_t, min_width=p["min_width"] * h,
                  tol=p["tol"] * h, scheme=p["voting_scheme"], max_rounds=p["max_rounds"],
                  alpha_sampling=p["alpha_sampling"],
                  fresh_alpha=p["fresh_alpha"],
                  beta_radius=None if p["beta_radius"] is None else (p["beta_radius"][0] * h, p["beta_radius"][1] * h),
                  as_map=p["as_map"], map_agreement=p["map_agreement"],
                  sweep=dict(spread=2.0 * h) if p["alpha_sampling"] == "sweep" else None, rng=gen)
    timings["voting"] = time.perf_counter() - t
    if len(voting.pairs) < 3:
        raise InputError(f"voting found {len(voting.pairs)} symmetric pairs; nothing to cluster "
                         "(the shape may have no partial symmetry at these tolerances)")
    profiles, scale_labels, scales = scales_and_symmetries(D, np.asarray(samples.positions), voting, p, gen,
                                                           timings, h=h)
    raw = scales
    if p["compact"]:
        from .symmetries.compact import compact_scales

        t = time.perf_counter()
        scales = compact_scales(D, raw, h=h, max_distortion=p["map_max_distortion"],
                                max_involution=p["map_max_involution"], repeat_iou=p["repeat_iou"],
                                level_ratio=p["level_ratio"], near=p["domain_near"])
        timings["compact"] = time.perf_counter() - t
        if not scales:
            logger.warning("no symmetry has a consistent map: the compact result is empty (raw_scales has %d "
                           "scales; compact=False reports them)", len(raw))
    timings["total"] = time.perf_counter() - t0
    logger.info("detected %d scales", len(scales))
    return DetectionResult(shape=shape.describe(), samples=samples, diameter=float(dist.diameter),
                           voting=voting, profiles=profiles, scale_labels=scale_labels, scales=scales,
                           timings=timings, parameters={"n_samples": n, "distance_method": dist.method, **p},
                           raw_scales=raw,
                           diagnostics={"voting_rounds": voting.rounds, "sets_kept": voting.kept,
                                        "symmetric_pairs": len(voting.pairs),
                                        **({"preparation": dist.preparation} if dist.preparation else {})})
