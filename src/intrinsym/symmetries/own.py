"""Each part's map searched again on the part's own distances (beyond the paper, whose output has no maps,
Sec. 8; issue 17: each object's own symmetry found as a map; docs/decisions.md, "A part's map found
again on its own distances").

A symmetry's map comes from the pairs voted on the whole shape, and voting proposes a point's partners
by comparing whole rows of D (``voting/vote.py``). On an object that hangs from the rest of a scene off
its own mirror axis (a hat on a stem under one side of its brim), those rows are dominated by the
distances to the rest of the scene, all through the stem: the pairs voted there are of a reflection
about the stem's vertical, and the map reported for the object's domain is that reflection, a
near-isometry at criterion (1)'s tolerance, while the object's mirror keeps the object's own
distances better (docs/decisions.md, issue 17, seventh session).

So, after the compaction, every symmetry whose domain holds under half of the samples (a part, not
the whole) is looked at on its domain alone: Sec. 4's voting on the domain's own distance matrix
(at most ``MAX_SAMPLES`` of its samples, spread by farthest point, with ``p_e`` and ``p_t`` keeping
their pairs per sample, as the compaction's step 4b does), the voted pairs made maps as any
symmetry's are (:func:`~.maps.symmetry_maps`, within the domain), and the first of them, the largest
consistent core's map, grown back to every sample of the domain when it was found on fewer. It
replaces the symmetry's first map when it maps at least ``MIN_SHARE`` times as much of the domain, its
mean distortion over the domain is below ``margin`` times the old map's there, and it passes the
compaction's test of a near-isometry; the domain then keeps the samples where its maps hold.

A part can have more than one symmetry of its own: a silhouette nearly as tall as wide has a
near-isometric flip as well as its mirror, a strip its half turn, and the bell of MPEG-7 four maps
within a tenth of a spacing of one another's distortion (docs/decisions.md, "The parts' further
maps"). The one voting on the whole shape found first need not be the mirror a user means. So the
domain's other maps are added after the symmetry's own (at most ``max_maps`` in all), each where it
passes the near-isometry test, maps at least ``EXTRA_SHARE`` times as much of the domain as the first
map, and does not repeat a kept map (makes under ``REPEAT`` of its rows as one of them does, the
compaction's test of one map). Adding maps leaves the domain as it is.

Everything here takes arrays (a distance matrix, index sets, and a ``vote`` callable: Sec. 4 on a
matrix), so 2D regions, meshes and point clouds share it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .maps import fewer, grown_map, map_distortion, sub_distances, symmetry_maps

__all__ = ["own_maps"]

#: a domain of more samples is voted on this many, spread (the compaction's ``redetect_max`` default)
MAX_SAMPLES = 250
#: parts of fewer samples are left alone (the compaction's ``min_part``)
MIN_PART = 20
#: parts: domains of under this share of the samples
PART = 0.5
#: the new map must map at least this many times the share of the domain the old one maps
MIN_SHARE = 0.8
#: a further map must map at least this many times the share of the domain the first one maps
EXTRA_SHARE = 0.6
#: a further map that makes this share of its rows as a kept one repeats it
REPEAT = 0.5


def own_maps(D: np.ndarray, scales, vote, *, p: dict, h: float, margin: float, rescore) -> tuple:
    """The scales with each part's first map replaced by the one found on the part's own distances, where
    that keeps them better and is a near-isometry by the compaction's test, and the part's further
    near-isometries added to its maps (module text).

    The compact result's promises hold after it: a replaced symmetry's domain is cut to where its maps
    hold (the new map's confident extent and the other maps'), its scale's points and labels follow,
    and a symmetry whose parent no longer holds it gets the smallest larger one that does.

    ``vote(DS, hs)``: Sec. 4 on the matrix ``DS`` of some of the samples, spaced ``hs``, with ``p_e``
    and ``p_t`` keeping their pairs per sample (an object with ``pairs``); ``p``: the detection's
    parameters; ``rescore(f)``: ``f`` (on indices into ``D``) with its confidence and scores measured
    on ``D``.
    """
    from .compact import _points_and_labels, consistent, explained, extent

    n = len(D)
    L = float(D.max())
    out, changed = [], False
    for sc in scales:
        syms, here = [], False
        for sym in sc.symmetries:
            if not sym.void and sym.maps and MIN_PART <= len(sym.samples) < PART * n:
                dom0 = np.sort(np.asarray(sym.samples, np.int64))
                s0, t0 = _within(dom0, n, sym.maps[0])
                if len(s0) < 2:  # the first map leaves the domain: left alone
                    syms.append(sym)
                    continue
                found = [replace(rescore(f), reach=len(f.source) / n)
                         for f in _own_candidates(D, dom0, vote, p, h, L)]
                maps, rest, rows = list(sym.maps), found, len(s0)
                if found and _beats(D, found[0], s0, t0, L, margin) \
                        and consistent(found[0], p["map_max_distortion"], p["map_max_involution"]):
                    # (a candidate's rows all lie in the domain)
                    maps[0], rest, rows = found[0], found[1:], len(found[0].source)
                images = [m.image(n) for m in maps]
                for f in rest:  # the part's further maps (module text)
                    if len(maps) >= p["max_maps"]:
                        break
                    if (consistent(f, p["map_max_distortion"], p["map_max_involution"])
                            and len(f.source) >= EXTRA_SHARE * rows
                            and explained(D, images, f, h) < REPEAT):
                        maps.append(f)
                        images.append(f.image(n))
                if maps[0] is not sym.maps[0]:  # the domain cut to where the maps hold
                    maps = tuple(maps)
                    dom = sym.samples[np.isin(sym.samples, np.concatenate([extent(m) for m in maps]))]
                    if len(dom) >= MIN_PART:
                        sym, here = replace(sym, samples=dom, maps=maps), True
                elif len(maps) > len(sym.maps):  # maps added within the domain: it stays as it is
                    sym = replace(sym, maps=tuple(maps))
            syms.append(sym)
        if here:
            points, labels = _points_and_labels([s.samples for s in syms])
            sc, changed = replace(sc, points=points, labels=labels), True
        out.append(replace(sc, symmetries=tuple(syms)))
    return _parents_kept(out) if changed else tuple(out)


def _parents_kept(scales) -> tuple:
    """The scales with every parent that no longer holds its child's domain (INSIDE of it, and larger)
    replaced by the smallest larger symmetry that does, or none (the compaction's rule)."""
    from .compact import INSIDE, _inside

    flat = {(k, j): s.samples for k, sc in enumerate(scales) for j, s in enumerate(sc.symmetries)}

    def holds(dom, child):
        return len(dom) > len(child) and _inside(np.sort(child), np.sort(dom)) >= INSIDE

    out = []
    for sc in scales:
        syms = []
        for s in sc.symmetries:
            if s.parent is not None and not holds(flat[tuple(s.parent)], s.samples):
                holders = [(len(dom), key) for key, dom in flat.items() if holds(dom, s.samples)]
                s = replace(s, parent=min(holders)[1] if holders else None)
            syms.append(s)
        out.append(replace(sc, symmetries=tuple(syms)))
    return tuple(out)


def _within(dom: np.ndarray, n: int, f):
    """``f``'s correspondences with both ends in ``dom``."""
    inside = np.zeros(n, bool)
    inside[dom] = True
    keep = inside[f.source] & inside[f.target]
    return f.source[keep], f.target[keep]


def _own_candidates(D, dom, vote, p, h, L):
    """The domain's own maps (indices into ``D``), best first, each grown to every sample of the domain
    when found on fewer."""
    m = len(dom)
    DP = sub_distances(D, dom)
    S, hs = fewer(DP, MAX_SAMPLES, h)
    ms = len(S)
    DS = sub_distances(DP, S)
    pairs = vote(DS, hs).pairs
    if len(pairs) < 3:
        return []
    every = np.arange(ms)
    found = symmetry_maps(DS, pairs, every, every, eps_d=p["eps_d"], tol=p["tol"] * hs, h=hs, L=L,
                          agreement=p["map_agreement"], n_anchors=p["map_anchors"], max_maps=p["max_maps"],
                          min_coverage=p["map_min_coverage"], reach="domain")
    out = []
    for f in found:
        f = replace(f, source=S[f.source], target=S[f.target])
        if ms < m:
            f = grown_map(DP, f, np.arange(m), eps_d=p["eps_d"], tol=p["tol"] * hs, n_anchors=p["map_anchors"], L=L)
        out.append(replace(f, source=dom[f.source], target=dom[f.target]))
    return out


def _beats(D, f, s0, t0, L, margin) -> bool:
    """Whether ``f`` maps at least MIN_SHARE times as many of the domain's samples as the old map's rows
    ``s0 -> t0`` within it, with a mean distortion below ``margin`` times theirs."""
    if len(f.source) < MIN_SHARE * len(s0):
        return False
    return map_distortion(D, f.source, f.target, L)[0] < margin * map_distortion(D, s0, t0, L)[0]
