"""Sec. 6 as the detector runs it, per scale cluster: the SCM, its nested clustering into symmetries
(void ones marked), and each symmetry's self-maps. Moved here from ``pipeline.py`` (issue 20), unchanged."""

from __future__ import annotations

import numpy as np

from .._log import logger
from ..clustering.policy import cluster_nested
from ..results import Scale, Symmetry

__all__ = ["reported_scales", "scm_of_scale", "symmetries_of_scale", "with_maps"]


def scm_of_scale(D, positions, voting, members, deviation, p, gen):
    """Sec. 6 for one scale cluster: its SCM."""
    from . import symmetry_correspondence

    return symmetry_correspondence(D, positions, voting, members, sigma=p["scm_sigma"], coverage=p["scm_coverage"],
                                   knn=p["scm_knn"], translation_bound=p["translation_bound"],
                                   s_max_samples=p["scm_smax_samples"], rng=gen, set_deviation=deviation)


def symmetries_of_scale(scm, n, voting, members, widths, p, gen) -> Scale:
    """Sec. 6 for one scale cluster after its SCM (of ``n`` samples): the nested clustering, void clusters."""
    labels = cluster_nested(scm.affinity, p["k_max_symmetries"], gen, p["symmetry_split_quality"],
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




def with_maps(D, scale, p, L, h, known=None, nbr=None):
    """The scale with a self-map for each non-void symmetry (symmetries/maps.py)."""
    from dataclasses import replace

    from .maps import symmetry_maps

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


def reported_scales(D, raw, p, *, h: float, timings: dict | None = None, within=None, vote=None,
                    nbr=None) -> tuple:
    """The scales a detection reports from its raw ones (Sec. 5-6 with maps): the compact result
    (``compact``), each reported map refined (``map_refine_radius``), the repeats the refined maps
    show merged (the compaction's own test again), and each part's first map searched again on the
    part's own distances (``own_map_margin``, symmetries/own.py). ``timings`` gains "compact", "refine"
    and "own". ``within``: the compaction's detection on a half (its step 4b; None: off); ``vote``:
    Sec. 4 on a matrix, ``vote(DS, hs)``, for that last step (None: off); ``nbr``: the maps stage's
    :func:`~.maps.neighbours` of ``D``, for the regrowth (None: computed when needed)."""
    import time

    timings = {} if timings is None else timings
    scales = raw
    L = float(D.max())
    if p["compact"]:
        from .compact import compact_scales

        t = time.perf_counter()
        scales = compact_scales(D, raw, h=h, max_distortion=p["map_max_distortion"],
                                max_involution=p["map_max_involution"], repeat_iou=p["repeat_iou"],
                                level_ratio=p["level_ratio"], near=p["domain_near"],
                                redetect=within)
        timings["compact"] = time.perf_counter() - t
        if not scales:
            logger.warning("no symmetry has a consistent map: the compact result is empty (raw_scales has %d "
                           "scales; compact=False reports them)", len(raw))
    if p["self_maps"] and p["map_refine_radius"] > 0:
        from .refine import REGROW, refine_scales

        # the reported maps only: the compaction chose them on the maps as found (raw_scales keep those)
        t = time.perf_counter()
        scales = refine_scales(D, scales, radius=p["map_refine_radius"] * h, n_anchors=p["map_refine_anchors"],
                               eps=p["eps_d"], tol=p["tol"] * h, L=L, confidence_anchors=p["map_anchors"],
                               zoomout=p.get("map_zoomout", 0), h=h,
                               regrow=REGROW if p["map_reach"] == "shape" else 0.0,
                               max_distortion=p["map_max_distortion"], max_involution=p["map_max_involution"],
                               grow_nbr=nbr)
        if p["compact"]:
            from .compact import merge_repeats

            # refined maps can show two reported symmetries to be one isometry: the compaction's test again
            scales = merge_repeats(D, scales, h=h, repeat_iou=p["repeat_iou"])
        timings["refine"] = time.perf_counter() - t
    if vote is not None and p["compact"] and p["self_maps"] and p["own_map_margin"] > 0:
        from .own import own_maps
        from .refine import rescored

        # after the refinement, as measured (docs/decisions.md): the new maps are as voted and grown
        t = time.perf_counter()
        scales = own_maps(D, scales, vote, p=p, h=h, margin=p["own_map_margin"],
                          rescore=lambda f: rescored(D, f, f.target, eps=p["eps_d"], tol=p["tol"] * h, L=L,
                                                     confidence_anchors=p["map_anchors"]))
        timings["own"] = time.perf_counter() - t
    return scales
