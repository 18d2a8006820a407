"""Each reported map made more precise: every correspondence moved to the nearby image that best keeps
its distances to the map's anchors (beyond the paper, whose output has no maps, Sec. 8).

A map's voted correspondences are as precise as criterion (1)'s tolerance (``eps_d`` of the
distance plus ``tol``), and its extended ones as the 32 anchors they were checked against: on TOSCA
feature points (docs/decisions.md, "Refined maps") the single best map sent most misses 4-6 h from
the true mate while a sample within a few h of its image kept the distances better. So, ``rounds``
times: spread ``n_anchors`` of the map's sources a_k (farthest point), with their images f(a_k), and
give each source x the sample y within ``radius`` of f(x) that minimises

    mean_k |d(x, a_k) - d(y, f(a_k))|

(f(x) itself included: a correspondence only moves to a better one). It is intrinsic-ICP in the
space of the samples, on the distance matrix alone, so 2D regions, meshes and point clouds share it.
The domain and coverage of a map do not change (the same sources); its confidence, distortion and
involution error are measured again.

**Grown again** (``regrow``). A map of at least that share of the samples, of a symmetry whose domain
holds at least that share too, is then grown along the
shape once more, as the maps stage grows every map beyond its domain (``map_reach="shape"``;
:mod:`.maps`, step 4: the same criterion, tolerance and confidence), but from its refined rows, with
anchors spread over them: images a few h more precise carry the growth past where the first one
stopped (a bent limb of a TOSCA pose, where the first anchors' distances were off by more than
criterion (1) allows). The grown map is refined once more (anchors now spread over all its rows) and
kept when it still passes the compaction's near-isometry test; otherwise the map stays as refined
(docs/decisions.md, "Maps grown again after the refinement").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numba import njit

from .._threads import in_blocks
from .maps import (MIN_CONFIDENCE, SelfMap, _agreement, _Anchors, _grown, _self_map, involution_error,
                   map_distortion, spread)

__all__ = ["refine_map", "refine_scales", "regrown_map"]

#: Maps of at least this share of the samples, of symmetries whose domain holds this share too, are grown
#: again after their refinement (the whole shape's maps, docs/decisions.md).
REGROW = 0.5

# fastmath: the sum over anchors vectorises (each source's sum is still computed alike on any thread count)
@njit(cache=True, nogil=True, fastmath=True)
def _refine_block(XA, YB, D, tgt, nbr, radius, out, lo, hi):
    # XA[i] = d(x_i, a_k), YB[y] = d(y, f(a_k)): contiguous rows (D's columns A and B gathered once)
    m = XA.shape[1]
    for i in range(lo, hi):
        y0 = tgt[i]
        best = np.inf
        arg = y0
        for c in range(nbr.shape[1]):  # y0 itself first: a correspondence moves only to a strictly better one
            y = nbr[y0, c]
            if D[y0, y] > radius:  # nbr's rows are sorted by distance
                break
            s = 0.0
            for k in range(m):
                s += abs(XA[i, k] - YB[y, k])
            if s < best:
                best = s
                arg = y
        out[i] = arg


def candidates(D: np.ndarray, radius: float, k: int | None = None) -> np.ndarray:
    """(n, k) int64: each sample's ``k`` nearest samples, nearest (itself) first; by default ``k`` is the
    most samples any one has within ``radius``, so the kernel, which keeps those within it, misses none."""
    if k is None:
        k = int((D <= radius).sum(axis=1).max())
    k = max(1, min(k, len(D)))
    part = np.argpartition(D, k - 1, axis=1)[:, :k]
    order = np.argsort(np.take_along_axis(D, part, axis=1), axis=1, kind="stable")
    return np.ascontiguousarray(np.take_along_axis(part, order, axis=1).astype(np.int64))


def refine_map(D: np.ndarray, f: SelfMap, *, radius: float, nbr: np.ndarray, n_anchors: int = 128, rounds: int = 2,
               eps: float, tol: float, L: float, confidence_anchors: int = 32) -> SelfMap:
    """``f`` with each correspondence moved within ``radius`` of its image to keep its anchor distances best.

    ``nbr``: :func:`candidates` of ``D`` (shared by the maps of one shape); ``eps``, ``tol``:
    criterion (1)'s, for the confidence measured again against ``confidence_anchors`` spread
    correspondences (the maps' own ``map_anchors``); ``L``: the diameter, for the scores.
    """
    src = np.ascontiguousarray(f.source, np.int64)
    if len(src) < 2 or radius <= 0:
        return f
    tgt = np.ascontiguousarray(f.target, np.int64)
    where = np.full(len(D), -1, np.int64)
    where[src] = np.arange(len(src))
    for _ in range(rounds):
        A = np.ascontiguousarray(spread(D, src, n_anchors))
        B = np.ascontiguousarray(tgt[where[A]])
        # D is symmetric (intrinsic_distances makes it so): rows gathered and transposed read the same
        # values as the columns, at half the cost of a strided column gather
        XA = np.ascontiguousarray(D[A][:, src].T)
        YB = np.ascontiguousarray(D[B].T)
        new = np.empty_like(tgt)
        in_blocks(_refine_block, len(src), XA, YB, D, tgt, nbr, float(radius), new)
        if np.array_equal(new, tgt):
            break
        tgt = new
    if np.array_equal(tgt, f.target):
        return f
    return rescored(D, f, tgt, eps=eps, tol=tol, L=L, confidence_anchors=confidence_anchors)


def rescored(D: np.ndarray, f: SelfMap, target: np.ndarray, *, eps: float, tol: float, L: float,
             confidence_anchors: int = 32) -> SelfMap:
    """``f`` with new ``target`` images and its confidence and scores measured again (the same sources;
    a correspondence stays voted only where its image did not move)."""
    src = np.ascontiguousarray(f.source, np.int64)
    tgt = np.ascontiguousarray(target, np.int64)
    where = np.full(len(D), -1, np.int64)
    where[src] = np.arange(len(src))
    A = np.ascontiguousarray(spread(D, src, confidence_anchors))
    B = np.ascontiguousarray(tgt[where[A]])
    conf = _agreement(D, src, tgt, A, B, eps, tol) / len(A)
    mean, p90 = map_distortion(D, src, tgt, L)
    return replace(f, target=tgt, confidence=conf, voted=f.voted & (tgt == f.target), distortion_mean=mean,
                   distortion_p90=p90, involution_error=involution_error(D, src, tgt, L))


def regrown_map(D: np.ndarray, f: SelfMap, domain: np.ndarray, *, nbr: np.ndarray, eps: float, tol: float,
                L: float, n_anchors: int = 32) -> SelfMap:
    """``f`` grown along the whole shape from its own rows (anchors: ``n_anchors`` of them spread), each new
    row kept with the confidence the maps stage asks (half the anchors); scored with ``domain`` as its
    symmetry's samples (coverage). ``nbr``: :func:`~.maps.neighbours` of ``D``. ``f`` itself when
    nothing is added."""
    src, tgt = np.ascontiguousarray(f.source, np.int64), np.ascontiguousarray(f.target, np.int64)
    if len(src) < 3:
        return f
    anchors = _Anchors(D, src, tgt, n_anchors, np.zeros(0, np.int64))
    rows = _grown(D, (src, tgt, f.confidence, f.voted), anchors, np.ones(len(D), bool), nbr, eps, tol,
                  MIN_CONFIDENCE, n_anchors)
    if len(rows[0]) == len(src):
        return f
    in_dom = np.zeros(len(D), bool)
    in_dom[np.asarray(domain, np.int64)] = True
    return _self_map(D, *rows, in_dom, L)


def refine_scales(D: np.ndarray, scales, *, radius: float, n_anchors: int, eps: float, tol: float, L: float,
                  confidence_anchors: int = 32, zoomout: int = 0, h: float = 0.0, regrow: float = 0.0,
                  max_distortion: float = np.inf, max_involution: float = np.inf, grow_nbr=None):
    """The scales with every symmetry's maps refined (:func:`refine_map`); with ``zoomout`` > 0 the maps
    of the whole shape are also tried zoomed out to that many basis functions first
    (:func:`~.zoomout.zoomed_map`; ``h``: the sample spacing, for the basis). With ``regrow`` > 0, each
    refined map of at least that share of the samples, of a symmetry whose domain holds at least that
    share too, is grown again (:func:`regrown_map`), refined again, and kept when it passes the
    near-isometry test at ``max_distortion`` / ``max_involution`` (:func:`~.compact.consistent`);
    ``grow_nbr``: :func:`~.maps.neighbours` of ``D`` for that growth (None: computed when needed)."""
    if radius <= 0 or not any(sym.maps for sc in scales for sym in sc.symmetries):
        return tuple(scales)
    from .compact import consistent
    from .maps import neighbours

    def of_the_whole(f, domain):
        return regrow > 0 and min(len(domain), len(f.source)) >= regrow * len(D)

    nbr = candidates(D, radius)
    if not any(of_the_whole(f, sym.samples) for sc in scales for sym in sc.symmetries for f in sym.maps):
        grow_nbr = None
    elif grow_nbr is None:
        grow_nbr = neighbours(D)

    def refine(f):
        return refine_map(D, f, radius=radius, nbr=nbr, n_anchors=n_anchors, eps=eps, tol=tol, L=L,
                          confidence_anchors=confidence_anchors)

    basis = None
    if zoomout > 0:
        from .zoomout import MIN_SHARE, WIDTH, heat_basis, zoomed_map

        if any(len(f.source) >= MIN_SHARE * len(D) for sc in scales for sym in sc.symmetries for f in sym.maps):
            basis = heat_basis(D, zoomout, WIDTH * h)

    def one(f, domain):
        if basis is None:
            g = refine(f)
        else:
            g = zoomed_map(D, f, refine(f), basis, refine, k1=zoomout, L=L,
                           rescore=lambda m: rescored(D, m, m.target, eps=eps, tol=tol, L=L,
                                                      confidence_anchors=confidence_anchors))
        if grow_nbr is None or not of_the_whole(g, domain):
            return g
        grown = regrown_map(D, g, domain, nbr=grow_nbr, eps=eps, tol=tol, L=L, n_anchors=confidence_anchors)
        if grown is g:
            return g
        grown = refine(grown)
        return grown if consistent(grown, max_distortion, max_involution) else g

    out = []
    for sc in scales:
        syms = tuple(replace(sym, maps=tuple(one(f, sym.samples) for f in sym.maps)) if sym.maps else sym
                     for sym in sc.symmetries)
        out.append(replace(sc, symmetries=syms))
    return tuple(out)
