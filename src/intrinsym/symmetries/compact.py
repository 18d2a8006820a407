"""A compact result: every level of symmetry once, each domain where its map holds.

Beyond the paper. Its output is every scale cluster's SCM clusters (Sec. 6);
on real meshes that is 11-24 scales where the paper shows 2-5, one isometry
found again at many of them (TOSCA centaur0: the body's mirror at six
scales) and domains that are whatever the clustering cut (a patchwork of
torso and legs). The self-maps (:mod:`.maps`) say what each symmetry is, so:

1. **Consistent maps only.** A map is kept when it is a near-isometry: the
   90th percentile of its distortion and its involution error are both at
   most ``max_distortion`` / ``max_involution`` of L_X (default eps_d: the
   tolerance criterion (1) gives a pair of distances, at worst) plus two
   sample spacings (a map between samples is off by up to a spacing at each
   end of a pair where the isometry is exact: 150 samples of an ellipsoid,
   h = 9% of L_X, give its mirrors a distortion p90 of 6-8%). A map that
   repeats a better one of the same symmetry on its own extent (its extent
   80% inside the other's, half its rows the other's within 2 h) is a
   fragment and goes. A symmetry with no map left is dropped.
2. **Domains follow the maps.** A symmetry's domain becomes its maps'
   extents (sources mapped with confidence and their images) within
   ``near`` sample spacings of its cluster or the cluster's image: where the
   isometry holds, not where the clustering of one scale happened to put the
   cut (a TOSCA three-cat scene: one cat's own mirror at IoU 0.42 with the cat
   as a cluster, 0.89 as its map), and not as far as the isometry goes (the
   middle figure's mirror of a Family scene is the whole scene's mirror:
   without ``near`` it would be that one's repeat).
   A domain whose parts the maps keep apart (no sample of one within two
   spacings of another but where the maps hold both still, no row from one
   to another) is split into one symmetry per part when the parts' widths
   are alike: the SCM fuses the own mirrors of several copies at one scale
   into one cluster (the paper's Fig. 10 limit), whose map is then the
   three mirrors at once, the base between them held still. Parts of
   unlike widths are factors of one isometry (the scene's mirror: outer
   copies swapped, the middle one mirrored) and stay one symmetry. A map
   that holds 90% of its rows still (d(x, f(x)) at most a spacing) is the
   identity and goes, and so does a symmetry whose best map holds half of
   them still once the parts it holds still are split off. Rows are counted
   on the symmetry's own domain: a map grown beyond it (``reach="shape"``)
   is the identity on whatever hangs from the domain's axis, and a thin
   figure's mirror grown over the rest of a scene holds most rows still.
3. **Repeats merged.** A symmetry repeats an earlier one (of a larger scale)
   when their domains overlap at IoU >= ``repeat_iou`` (or it lies inside
   the earlier one and covers half of it) and half of its rows are the
   earlier one's within 2 h; it is merged into that one (its raw symmetries
   listed in ``raw``). A scale with no symmetry left goes.
4. **Levels.** Scales whose widths lie within ``level_ratio`` of each other
   (the paper's scale, a median pair width) hold one level of the hierarchy
   (TOSCA cat scene: each cat's own mirror at three scales of widths 34-43,
   one per cat) and are merged, largest first, repeats merged again.
4b. **Detection again within a half** (``redetect``, beyond the paper). Where
   the largest level's largest symmetry holds half of the shape or more, its
   map g splits the shape into two halves (the
   samples nearer a most-moved sample a than g(a), and the others) and the
   smaller symmetries found hold under half of a half, the whole detection
   runs again on that half's samples alone (their distances' sub-matrix):
   on a Family scene whose copies' own mirrors voting missed (their pairs
   are few among the scene's), a half holds one outer copy whole, and there
   its mirror is the half's dominant symmetry. Of the half's symmetries
   narrower than the largest level that no symmetry holds yet (IoU below a
   half), the one with the most voted pairs joins the level of its width (a
   level of its own when none is within ``level_ratio``); steps 5 and 6 then
   carry it and find the middle copy. Nothing runs, and nothing changes,
   where the halves are held. A half of more than ``redetect_max`` samples
   is detected on that many, spread, and what it finds extended to the rest
   (:func:`intrinsym.pipeline.part_detector`; a 1,939-sample half of a TOSCA
   scene took 1.3 s of compaction on 250 of its samples, 8.3 s on 1,000; a
   half of 250 region samples takes 0.4-0.9 s).
5. **Carried symmetries.** A symmetry f of a part A, and a map g of the
   smallest larger symmetry holding A that maps A onto a part B apart from it, give
   g f g^-1, a symmetry of B: one copy's own mirror carried by the scene's
   map to another copy is that copy's own mirror, where the voting or the
   SCM missed it. Kept at f's level when it is a consistent map and B holds
   no symmetry yet (IoU below a half with every one).
6. **Invariant parts.** Where the map g of a symmetry swaps two symmetries it
   holds at one level (the scene's mirror swapping the outer copies, each
   with its own mirror), g permutes objects, and a part of the rest of its
   domain that g maps onto itself at their width is one more object, g
   there its own symmetry: the middle copy of a Family scene, whose mirror
   is the scene's restricted to it, so that its pairs land in the scene's
   cluster and no scale holds it alone.
7. **Containment.** Each symmetry names the smallest symmetry with a larger
   domain that holds 80% of its own (``parent``): the hierarchy the paper
   draws (group, object, limb). By domains, not by scales: the body's mirror
   holds the legs' maps, whose widths d(x, f(x)) are the larger.

The raw scales (what Sec. 5-6 produce) stay in ``DetectionResult.raw_scales``.
Everything here takes arrays and the results' dataclasses, whatever the kind
of shape.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..results import Scale, Symmetry
from .maps import MIN_CONFIDENCE, made_share

#: a map's row counts (in its extent, width and agreement) at this confidence, the maps' own threshold
CONFIDENT = MIN_CONFIDENCE
#: samples this many spacings apart are neighbours when a domain is split into the parts its maps keep apart
LINK = 2.0
#: a row that moves a sample at most this many spacings holds it still; a map whose median row does is
#: the identity (nearest-sample images put a mirror's axis within a spacing of itself)
STILL = 1.0
#: a map that holds this share of its rows still is the identity; a symmetry whose best map holds half
#: still (once the parts it holds still are split off) is too
IDENTITY_Q = 90.0
#: share of a map's extent inside another's for it to be a fragment, and of a symmetry's domain inside a
#: larger one's for that one to be its parent
INSIDE = 0.8
#: share of rows that must agree (within ``SAME`` sample spacings) for two maps to be one isometry: the
#: rule maps.py uses for repeats (half of the common sources' images within 2 h)
AGREE = 0.5
SAME = 2.0
#: share of rows that must agree for a symmetry to repeat another
REPEAT_AGREE = 0.5
#: share of rows two maps share to be one: a repeat's maps below it are kept beside the ones it repeats
#: (on a thin figure a copy-to-copy translation and the scene's mirror agree near each figure's axis:
#: 0.78 of the rows on the generated two-figure mesh)
SAME_MAP = 0.9
#: share of a map's rows moved more than ``sibling_width`` times as far as a symmetry's maps move them for
#: it to be another transposition of that symmetry's parts, when it is no wider than the symmetry's best map
#: (issue 16: 3-figure scenes; the tuning seeds 0, 4, 5 of the generated scenes gave the same at 0.25 and 0.4)
FURTHER = 0.25
#: maps of one compact symmetry at most (the maps' own ``max_maps``)
MAX_MAPS = 4
#: a symmetry inside another that covers this share of it is the other found again
HALF = 0.5


def extent(m, min_confidence: float = CONFIDENT) -> np.ndarray:
    """The samples a map holds on: its sources mapped with confidence and their images."""
    ok = m.confidence >= min_confidence
    return np.union1d(m.source[ok], m.target[ok])


def consistent(m, max_distortion: float, max_involution: float) -> bool:
    """Whether a map is a near-isometry (distortion p90 and involution error in units of L_X)."""
    inv = m.involution_error
    return bool(m.distortion_p90 <= max_distortion and (np.isnan(inv) or inv <= max_involution))


def explained(D: np.ndarray, images: list, m, h: float, min_confidence: float = CONFIDENT) -> float:
    """Share of ``m``'s confident rows that one of ``images`` (image arrays of other maps) also makes.

    A row x -> y is made by an image array g when g[x] lies within
    ``SAME * h`` of y; rows whose source no other map reaches count as not made.
    """
    ok = m.confidence >= min_confidence
    return made_share(D, images, m.source[ok], m.target[ok], SAME * h)


def _further(D, images, m, ratio, min_confidence: float = CONFIDENT) -> float:
    """Share of ``m``'s confident rows x -> y that move x more than ``ratio`` times as far as any of
    ``images`` moves it (rows whose source none of them reaches count as not)."""
    ok = m.confidence >= min_confidence
    x, y = m.source[ok], m.target[ok]
    if len(x) == 0:
        return 0.0
    reach = np.zeros(len(x), bool)
    most = np.zeros(len(x))
    for g in images:
        gx = g[x]
        hit = gx >= 0
        reach |= hit
        most[hit] = np.maximum(most[hit], D[x[hit], gx[hit]])
    return float(np.mean(reach & (D[x, y] > ratio * most)))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    inter = len(np.intersect1d(a, b, assume_unique=True))
    union = len(a) + len(b) - inter
    return inter / union if union else 1.0


def _most_of(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether domain ``a`` lies inside ``b`` (``INSIDE`` of it) and covers half of ``b`` or more: step 3's
    other repeat (the body's mirror found again on three quarters of the body)."""
    return _inside(a, b) >= INSIDE and len(a) >= HALF * len(b)


def _inside(a: np.ndarray, b: np.ndarray) -> float:
    """Share of ``a`` inside ``b``."""
    return len(np.intersect1d(a, b, assume_unique=True)) / len(a) if len(a) else 0.0


class _Entry:
    """A symmetry of the compact result while it is built."""

    def __init__(self, domain, maps, images, coverage, raw):
        self.domain, self.maps, self.images = domain, maps, images
        self.coverage, self.raw = coverage, raw


def _kept_maps(D, sym, h, max_distortion, max_involution):
    """Step 1 for one symmetry: its consistent maps that are no fragment of a better one, with extents.

    Maps that hold half their rows still come after the others (a mirror of copies on a base held still
    is a symmetry once the base is split off; the identity on part of a mirror's domain is not its best map).
    Held still on the symmetry's samples, that is: a 2D three-figure scene's first figure has its own
    mirror grown over the rest of the scene as the identity (the rest hangs from its axis), 337 rows of
    which half are still, and put last it lost to an arm-to-leg map (docs/decisions.md, issue 17).
    """
    n = len(D)
    maps, images, extents = [], [], []
    for m in sorted(sym.maps, key=lambda m: width(D, m, within=sym.samples) <= STILL * h):
        if not consistent(m, max_distortion, max_involution):
            continue
        e = extent(m)
        if len(e) == 0 or width(D, m, IDENTITY_Q, within=sym.samples) <= STILL * h:
            continue
        if any(_inside(e, f) >= INSIDE and explained(D, [g], m, h) >= AGREE for f, g in zip(extents, images)):
            continue
        maps.append(m)
        images.append(m.image(n))
        extents.append(e)
    return maps, images, extents


def width(D, m, q: float = 50.0, within: np.ndarray | None = None) -> float:
    """A map's median geodesic width d(x, f(x)) over its confident rows (or its ``q``-th percentile);
    ``within``: over the rows whose source lies in these samples only (none there: all rows)."""
    ok = m.confidence >= CONFIDENT
    if within is not None:
        inside = ok & np.isin(m.source, within)
        ok = inside if inside.any() else ok
    return float(np.percentile(D[m.source[ok], m.target[ok]], q)) if ok.any() else 0.0


def _entry_of(D, sym, key, h, max_distortion, max_involution, sibling_width, near):
    """A raw symmetry's candidate: its best kept map and the other parts of a permutation, or None.

    Several maps of one symmetry are the transpositions of a symmetry of
    several parts (copy 1 <-> 2, copy 2 <-> 3) when their extents overlap but
    neither holds the other and their widths are alike (within
    ``sibling_width``), and when a map of alike width no wider than the best
    one moves ``FURTHER`` of its rows more than ``sibling_width`` times as far
    as the group's maps do (the scene's mirror of three copies swaps the outer
    two and mirrors the middle one onto itself; the transposition 2 <-> 3,
    nested in its extent, moves the middle one to another copy). Another map
    nested in the best one, or of another width (a copy-to-copy map beside one
    copy's mirror), is another isometry, of another level, and is left to the
    symmetry that has it as its best map.
    """
    maps, images, extents = _kept_maps(D, sym, h, max_distortion, max_involution)
    if not maps:
        return None
    w = [width(D, m) for m in maps]
    group = [0]
    for i in range(1, len(maps)):
        alike = max(w[i], w[0]) <= sibling_width * max(min(w[i], w[0]), 1e-12)
        if not alike:
            continue
        apart = all(_inside(extents[i], extents[j]) < INSIDE and _inside(extents[j], extents[i]) < INSIDE
                    for j in group)
        # nested in the best map's extent, but moving what the group holds within a part to another
        # part: three copies, the scene's mirror (copy 1 <-> 3, copy 2 onto itself) and 2 <-> 3
        if apart or (w[i] <= w[0] and _further(D, [images[j] for j in group], maps[i], sibling_width) >= FURTHER):
            group.append(i)
    dom = np.unique(np.concatenate([extents[i] for i in group]))
    if near is not None:
        # where the map holds, near where the clustering put the symmetry (or its image); ``near`` is the
        # sparse matrix of sample pairs within that distance
        seed = np.zeros(len(D))
        seed[sym.samples] = 1.0
        for m in maps:
            seed[m.target[np.isin(m.source, sym.samples)]] = 1.0
        dom = dom[near[dom] @ seed > 0]
    return _Entry(dom, [maps[i] for i in group], [images[i] for i in group], sym.coverage, (key,))


def _parts(D, entry, h, min_part, adjacency, L, sibling_width):
    """The entry split into the parts of its domain that its maps keep apart, or [entry].

    Samples within ``LINK`` spacings of each other (``adjacency``, sparse)
    that a map moves, and each sample and its image, are linked; the
    connected groups of the domain are independent symmetries when there are
    several of at least ``min_part`` samples whose maps' widths are alike
    (within ``sibling_width``): the SCM fuses the own mirrors of three copies
    of one object at one scale into one cluster (the paper's Fig. 10 limit),
    and their maps, each copy onto itself, then make one map of three parts
    that meet only where it holds the base still.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    dom = entry.domain
    n = len(D)
    local = np.full(n, -1, np.int64)
    local[dom] = np.arange(len(dom))
    r, c = adjacency[dom][:, dom].nonzero()
    r, c = _moving_links(D, entry.images, dom, r, c, h)
    rows, cols = [r], [c]
    for g in entry.images:
        x = dom[g[dom] >= 0]
        y = local[g[x]]
        ok = y >= 0
        rows.append(local[x[ok]])
        cols.append(y[ok])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    k, comp = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(dom),) * 2),
                                   directed=False)
    sizes = np.bincount(comp, minlength=k)
    big = np.flatnonzero(sizes >= min_part)
    if len(big) < 2:
        return [entry]
    out = []
    for b in big:
        part = dom[comp == b]
        maps, images = [], []
        for m in entry.maps:
            sel = np.isin(m.source, part)
            if sel.sum() >= 2:
                sub = _restricted(D, m, sel, part, L)
                maps.append(sub)
                images.append(sub.image(n))
        if maps:
            out.append(_Entry(part, maps, images, entry.coverage, entry.raw))
    # parts the maps hold still (a base between copies, each sample its own image) are no symmetry; the
    # rest are the own mirrors of copies when their widths are alike, else factors of one isometry (the
    # scene's mirror: the outer copies swapped, the middle one onto itself, joined on its axis) kept whole
    w = [width(D, e.maps[0]) for e in out]
    moving = [i for i, x in enumerate(w) if x > STILL * h]
    if len(moving) > 1:
        out, w = [out[i] for i in moving], [w[i] for i in moving]
    if len(out) > 1 and max(w) > sibling_width * max(min(w), 1e-12):
        return [entry]
    return out or [entry]


def _moving_links(D, images, dom, r, c, h):
    """The neighbour links (``dom[r]``, ``dom[c]``) that some map moves: a link whose two ends every map
    with images for both holds still (within ``STILL`` spacings) is cut.

    The own mirrors of copies on a base, found as one map, are an isometry of
    the whole (the base onto itself, each copy mirrored about its stem), but
    one that factors: the copies meet only where the map is the identity.
    """
    x, y = dom[r], dom[c]
    still, seen = np.ones(len(r), bool), np.zeros(len(r), bool)
    for g in images:
        gx, gy = g[x], g[y]
        both = (gx >= 0) & (gy >= 0)
        held = np.zeros(len(r), bool)
        held[both] = (D[x[both], gx[both]] <= STILL * h) & (D[y[both], gy[both]] <= STILL * h)
        still &= held | ~both
        seen |= both
    keep = ~(still & seen)
    return r[keep], c[keep]


def _restricted(D, m, sel, part, L):
    """A map's rows ``sel``, scored again (distortion, involution error, coverage of ``part``)."""
    return _scored(D, m.source[sel], m.target[sel], m.confidence[sel], m.voted[sel], part, L)


def _scored(D, src, tgt, confidence, voted, part, L):
    """The map of these rows with its scores (distortion, involution error, coverage of ``part``)."""
    from .maps import SelfMap, involution_error, map_distortion

    mean, p90 = map_distortion(D, src, tgt, L)
    ok = confidence >= CONFIDENT
    return SelfMap(source=src, target=tgt, confidence=confidence, voted=voted, distortion_mean=mean,
                   distortion_p90=p90, involution_error=involution_error(D, src, tgt, L),
                   coverage=float(np.isin(part, src[ok]).mean()), reach=len(src) / len(D))


def _repeat_of(D, entries, new, h, repeat_iou):
    """The entry that ``new`` repeats (step 3), or None.

    A repeat overlaps it at ``repeat_iou``, or lies inside it and covers
    at least half of it (the body's mirror found again on three quarters of
    the body), and makes its rows. One object's mirror inside the scene's
    (the middle figure of a Family scene) covers a third of it: no repeat.
    """
    for e in entries:
        same_place = _iou(e.domain, new.domain) >= repeat_iou or _most_of(new.domain, e.domain)
        if same_place and np.mean([explained(D, e.images, m, h) for m in new.maps]) >= REPEAT_AGREE:
            return e
    return None


def _merge_into(D, entries, new, h, repeat_iou, home=None):
    """``new`` into the entry of ``entries`` it repeats, else appended to ``home`` (default ``entries``)."""
    rep = _repeat_of(D, entries, new, h, repeat_iou)
    if rep is None:
        (entries if home is None else home).append(new)
    else:
        _absorb(D, rep, new, h)


def _absorb(D, rep, new, h):
    """``new`` merged into the symmetry it repeats: its raw symmetries, and its maps that are not one of
    ``rep``'s (a copy-to-copy map beside the scene's mirror, on one domain), up to ``MAX_MAPS``."""
    rep.raw = rep.raw + new.raw
    rep.coverage = max(rep.coverage, new.coverage)
    for m, g in zip(new.maps, new.images):
        if len(rep.maps) < MAX_MAPS and explained(D, rep.images, m, h) < SAME_MAP:
            rep.maps.append(m)
            rep.images.append(g)


def _fold(D, entries, h):
    """One level's entries, largest first, each fragment (80% inside a larger one, its rows agreeing) folded."""
    kept: list[_Entry] = []
    for e in sorted(entries, key=lambda e: -len(e.domain)):
        home = next((k for k in kept if _inside(e.domain, k.domain) >= INSIDE
                     and np.mean([explained(D, k.images, m, h) for m in e.maps]) >= AGREE), None)
        if home is None:
            kept.append(e)
        else:
            home.raw = home.raw + e.raw
    return kept


def compact_scales(D: np.ndarray, scales, *, h: float, max_distortion: float, max_involution: float,
                   repeat_iou: float = 0.8, level_ratio: float = 1.3,
                   sibling_width: float = 2.0, near: float | None = 4.0,
                   min_part: int | None = 20, transport: bool = True, invariant: bool = True,
                   redetect=None) -> tuple[Scale, ...]:
    """The compact scales (see the module's text) of raw ``scales`` (largest first, with maps).

    Parameters
    ----------
    D : (n, n) distances between all samples.
    scales : the raw scales (``Scale`` objects whose symmetries carry maps), largest scale first.
    h : sample spacing.
    max_distortion, max_involution : a kept map's distortion p90 and involution error, in units of L_X,
        beyond a sample spacing at each end of a pair (2 h / L_X is added to both).
    repeat_iou : two symmetries whose domains overlap this much and whose maps agree are one.
    level_ratio : scales whose widths lie within this factor of the level's largest are one level.
    sibling_width : maps of one symmetry whose widths lie within this factor are parts of one permutation.
    near : a domain is its maps' extents within this many sample spacings of its cluster (None: all of them).
    min_part : parts of a domain that its maps keep apart, of at least this many samples, are split into
        symmetries of their own (None: never split).
    transport : carry each symmetry by the maps of the smallest larger one that holds it onto the parts
        they map it to (step 5).
    invariant : where a symmetry's map swaps two of the symmetries it holds, the parts of the rest it maps
        onto themselves at their width are symmetries of that level too (step 6; needs ``min_part``).
    redetect : step 4b, or None (off): a callable taking a sorted array of sample indices P and returning
        the symmetries a detection on P alone reports, as (domain, maps, coverage) with indices into ``D``
        (:func:`intrinsym.pipeline.part_detector`, which detects on a spread subset of a large half).

    Returns
    -------
    tuple of Scale, largest first; each symmetry's ``raw`` lists the raw
    (scale, symmetry) indices it stands for, ``parent`` the (scale, symmetry)
    of the compact result that contains it (or None).
    """
    from scipy.sparse import csr_matrix

    L = float(D.max())
    slack = 2.0 * h / L  # an exact isometry between samples is off by up to a spacing at each end
    adjacency = csr_matrix(D <= LINK * h) if min_part else None
    within = None if near is None else csr_matrix(D <= near * h)
    max_distortion, max_involution = max_distortion + slack, max_involution + slack
    levels: list[list] = []  # [width, [entries], [raw scales]]
    for k, sc in enumerate(scales):
        entries: list[_Entry] = []
        for j, sym in enumerate(sc.symmetries):
            if sym.void or not sym.maps:
                continue
            new = _entry_of(D, sym, (k, j), h, max_distortion, max_involution, sibling_width, within)
            if new is None:
                continue
            for new in _parts(D, new, h, min_part, adjacency, L, sibling_width) if min_part else [new]:
                if width(D, new.maps[0], within=new.domain) <= STILL * h:  # most of it held still: the identity
                    continue
                # a repeat of a larger scale's symmetry (or of this one's) is merged there
                _merge_into(D, [e for lev in levels for e in lev[1]] + entries, new, h, repeat_iou, entries)
        if not entries:
            continue
        if levels and levels[-1][0] <= level_ratio * sc.scale:
            for e in entries:
                _merge_into(D, levels[-1][1], e, h, repeat_iou)
            levels[-1][2].append(sc)
        else:
            levels.append([sc.scale, entries, [sc]])
    if redetect is not None and levels:
        _within_halves(D, levels, h, redetect, level_ratio, min_part or 20, L)
    if transport:
        _transport(D, levels, h, max_distortion, max_involution, L)
    if invariant and min_part:
        _invariant_parts(D, levels, h, max_distortion, max_involution, L, sibling_width, min_part)
    return _scales_of(D, levels, h, scales)


def _transport(D, levels, h, max_distortion, max_involution, L):
    """Each symmetry carried by its parent's maps onto the parts they map its domain to (step 5).

    If f is an isometry of a part A and g maps A isometrically onto B, then
    g f g^-1 is one of B: one copy's own mirror, carried by the scene's map
    from that copy to another, is the other's own mirror, where the voting or
    the SCM missed it (a third centaur of a Ballet scene). Kept at f's level
    when it is a near-isometry that moves samples and B holds no symmetry of
    any level yet (IoU below a half).
    """
    n = len(D)
    for k in range(1, len(levels)):
        for e in list(levels[k][1]):
            f = e.images[0]
            # by its parent's maps only (the smallest larger symmetry holding it): the hierarchy's own
            # copies; every holder's maps carried a limb's thin mirror to every limb
            parent = _parent_of(e, [p for lev in levels[:k] for p in lev[1]])
            for g in parent.images if parent is not None else []:
                ok = e.domain[g[e.domain] >= 0]
                if len(ok) < INSIDE * len(e.domain):
                    continue
                B = np.unique(g[ok])
                if _inside(B, e.domain) >= 1.0 - INSIDE or any(_iou(B, o.domain) >= HALF for lev in levels
                                                         for o in lev[1]):
                    continue
                back = np.full(n, -1, np.int64)
                back[g[ok][::-1]] = ok[::-1]  # the first source of each image
                x = back[B]
                fx = np.where(x >= 0, f[np.maximum(x, 0)], -1)
                z = np.where(fx >= 0, g[np.maximum(fx, 0)], -1)
                keep = z >= 0
                if keep.sum() < 2:
                    continue
                src, tgt = B[keep], z[keep]
                m = _scored(D, src, tgt, np.ones(len(src)), np.zeros(len(src), bool), B, L)
                if consistent(m, max_distortion, max_involution) and width(D, m) > STILL * h:
                    dom = np.union1d(src, tgt)
                    levels[k][1].append(_Entry(dom, [m], [m.image(n)], e.coverage, e.raw))


def halves(D: np.ndarray, m) -> list[np.ndarray]:
    """The two halves a map splits the samples into: those nearer a most-moved source a than its image
    g(a), and those nearer g(a) (ties in neither)."""
    ok = m.confidence >= CONFIDENT
    src, tgt = (m.source[ok], m.target[ok]) if ok.any() else (m.source, m.target)
    if len(src) == 0:
        return []
    k = int(np.argmax(D[src, tgt]))
    a, b = int(src[k]), int(tgt[k])
    return [np.flatnonzero(D[:, a] < D[:, b]), np.flatnonzero(D[:, b] < D[:, a])]


def _within_halves(D, levels, h, redetect, level_ratio, min_part, L):
    """Step 4b: detection again on each half of the largest symmetry's map (when it holds half of the
    shape) that smaller symmetries hold under half of; of
    the half's symmetries narrower than the largest level that none holds yet, the one with the most
    voted pairs joins the level of its width (or one of its own)."""
    root = max(levels[0][1], key=lambda e: len(e.domain))
    if len(root.domain) < HALF * len(D):  # the largest level is no symmetry of the whole (limbs' maps)
        return
    small = [e.domain for lev in levels for e in lev[1] if len(e.domain) < HALF * len(root.domain)]
    held = np.zeros(len(D), bool)
    if small:
        held[np.concatenate(small)] = True
    existing = [e for lev in levels for e in lev[1]]  # the entries found on halves join it
    for P in halves(D, root.maps[0]):
        if len(P) < 2 * min_part or held[P].mean() >= HALF:
            continue
        best = None  # (coverage, domain, maps, width)
        for dom, maps, coverage in redetect(P):
            if len(dom) < min_part or (best is not None and coverage <= best[0]):
                continue
            w = width(D, maps[0])  # the rows and confidences are the whole shape's: its width as it is
            # (a map holding most samples still is the identity, as in the levels)
            if STILL * h < w and w * level_ratio < levels[0][0] and not any(_iou(dom, o.domain) >= HALF
                                                                              for o in existing):
                best = (coverage, dom, maps, w)
        if best is None:
            continue
        coverage, dom, maps, w = best
        maps = [_scored(D, m.source, m.target, m.confidence, m.voted, dom, L) for m in maps]
        e = _Entry(dom, maps, [m.image(len(D)) for m in maps], coverage, ())
        existing.append(e)
        lev = min(levels, key=lambda lv: abs(np.log(lv[0] / w)))
        if max(lev[0], w) <= level_ratio * min(lev[0], w):
            lev[1].append(e)
        else:
            levels.append([w, [e], []])
            levels.sort(key=lambda lv: -lv[0])


def _parent_of(e, larger):
    """The smallest symmetry of ``larger`` (entries of larger levels) that holds ``e``, or None."""
    holders = [p for p in larger if _inside(e.domain, p.domain) >= INSIDE]
    return min(holders, key=lambda p: len(p.domain)) if holders else None


def _invariant_parts(D, levels, h, max_distortion, max_involution, L, sibling_width, min_part):
    """The parts a permutation of objects maps onto themselves, as symmetries at its objects' level (step 6).

    When a symmetry's map g swaps two of the symmetries it holds at one
    level (the scene's mirror swapping the outer copies, each with its own
    mirror), g is a permutation of objects, and where it maps a part of the
    rest of its domain onto itself at the objects' width, that part is one
    more object and g there its own symmetry: the middle copy of a Family
    scene, whose mirror is the scene's restricted to it (its pairs land in
    the scene's cluster, so no scale holds it alone). A part is a connected
    group (samples within ``LINK`` spacings) of the parent's domain outside
    the children and their images whose rows move at most ``sibling_width``
    times the swapped children's width; kept when g maps ``INSIDE`` of it
    into itself, it has ``min_part`` samples and a size within
    ``sibling_width`` of the swapped ones', no symmetry holds it yet (IoU
    below a half) and the restricted map is consistent and moves samples.
    """
    from scipy.sparse.csgraph import connected_components

    n = len(D)
    for k in range(1, len(levels)):
        larger = [p for lev in levels[:k] for p in lev[1]]
        families: dict = {}
        for e in levels[k][1]:
            p = _parent_of(e, larger)
            if p is not None:
                families.setdefault(id(p), (p, []))[1].append(e)
        for p, children in list(families.values()):
            g = p.images[0]

            def image(a):
                y = g[a]
                return np.unique(y[y >= 0])

            swapped = [a for a in children if any(b is not a and _iou(image(a.domain), b.domain) >= HALF
                                                  for b in children)]
            if not swapped:
                continue
            taken = np.concatenate([a.domain for a in children] + [image(a.domain) for a in children])
            rest = p.domain[~np.isin(p.domain, taken) & (g[p.domain] >= 0)]
            reach = sibling_width * max(width(D, a.maps[0]) for a in swapped)
            rest = rest[D[rest, g[rest]] <= reach]
            if len(rest) < min_part:
                continue
            _, comp = connected_components(D[np.ix_(rest, rest)] <= LINK * h, directed=False)
            size = np.mean([len(a.domain) for a in swapped])
            for c in np.unique(comp):
                part = rest[comp == c]
                if not (len(part) >= min_part and size <= sibling_width * len(part)
                        and len(part) <= sibling_width * size and np.isin(g[part], part).mean() >= INSIDE):
                    continue
                if any(_iou(part, o.domain) >= HALF for lev in levels for o in lev[1]):
                    continue
                m0 = p.maps[0]
                sel = np.isin(m0.source, part) & np.isin(m0.target, part)
                if sel.sum() < 2:
                    continue
                m = _restricted(D, m0, sel, part, L)
                if consistent(m, max_distortion, max_involution) and width(D, m) > STILL * h:
                    levels[k][1].append(_Entry(np.union1d(m.source, m.target), [m], [m.image(n)], p.coverage,
                                               p.raw))


def _points_and_labels(domains):
    """A scale's points (every domain's samples) and each point's symmetry; a shared point shows the later,
    smaller, nested symmetry (as sample_labels)."""
    points = np.unique(np.concatenate(domains))
    labels = np.full(len(points), -1, np.int64)
    for j, dom in enumerate(domains):
        labels[np.searchsorted(points, dom)] = j
    return points, labels


def _pairs_of(stood):
    """The union of these scales' pairs: (sorted pair indices, their pairs)."""
    idx, first = np.unique(np.concatenate([sc.pair_indices for sc in stood]), return_index=True)
    return idx, np.concatenate([sc.pairs for sc in stood])[first]


def _scales_of(D, levels, h, scales) -> tuple[Scale, ...]:
    out = []
    for width, entries, raw in levels:
        entries = _fold(D, entries, h)
        points, labels = _points_and_labels([e.domain for e in entries])
        if len(raw) > 1:
            # a level of several raw scales: the median width of their pairs (Sec. 5's scale)
            own = np.concatenate([sc.pairs for sc in raw])
            width = float(np.median(D[own[:, 0], own[:, 1]]))
        # its pairs: those of every raw scale it stands for, the repeats merged into it included (the
        # body's mirror, found at nine raw scales, has the pairs of all nine); a level found by step 4b
        # alone stands for none
        stood = list({id(sc): sc for sc in raw + [scales[k] for e in entries for k, _ in e.raw]}.values())
        idx, pairs = _pairs_of(stood) if stood else (np.zeros(0, np.int64), np.zeros((0, 2), np.int64))
        out.append((width, idx, pairs, points, labels, entries))
    # the hierarchy by domains: a symmetry's parent is the smallest larger one holding its domain (the
    # body's mirror holds the legs' maps, whose widths, d(x, f(x)), are the larger)
    flat = [(len(e.domain), k, j, e.domain) for k, o in enumerate(out) for j, e in enumerate(o[5])]
    result = []
    for k, (width, idx, pairs, points, labels, entries) in enumerate(out):
        syms = []
        for j, e in enumerate(entries):
            holders = [(size, s, t) for size, s, t, dom in flat
                       if size > len(e.domain) and _inside(e.domain, dom) >= INSIDE]
            parent = min(holders)[1:] if holders else None
            syms.append(Symmetry(samples=e.domain, void=False, coverage=int(e.coverage), maps=tuple(e.maps),
                                 raw=tuple(e.raw), parent=parent))
        result.append(Scale(scale=float(width), pair_indices=idx, pairs=pairs, points=points, labels=labels,
                            symmetries=tuple(syms)))
    return tuple(result)


def merge_repeats(D: np.ndarray, scales, *, h: float, repeat_iou: float = 0.8,
                  contained: bool = True) -> tuple[Scale, ...]:
    """The scales with every symmetry that repeats an earlier one (larger scales first) merged into it.

    A repeat: domains at IoU >= ``repeat_iou`` and the maps of one making at
    least half of the other's rows, either way (within ``SAME`` spacings).
    The compaction merges repeats as it meets them, on the maps as found;
    refined maps (:mod:`.refine`) can show two symmetries to be one isometry
    (TOSCA david0 and SCAPE mesh000, seed 1: three such pairs each), so this
    runs again on the maps as reported. The earlier one keeps its maps and
    lists the other's raw symmetries, its scale takes the other's scale's
    pairs in (as a compact level has the pairs of every raw scale it stands
    for); ``parent`` indices follow.

    With ``contained``, also a repeat in either order of scales: a symmetry
    lying inside a larger one (``INSIDE`` of its domain) and covering half of
    it or more, whose maps are that one's (``SAME_MAP`` of their rows made by
    its maps, mean over its maps), is that one again, merged into the
    smallest such. Step 3 meets repeats largest scale first, so it misses
    those whose container comes later: the body's mirror at a small width
    after the limbs' maps of larger widths, found again on half the body
    (TOSCA michael0, seed 0). Half the rows would not do here: a figure's
    clean mirror lies inside a map that is the mirror on 57% of its rows
    (its rows made at 0.62). Domains at IoU >= ``repeat_iou`` go by the
    first test, the earlier one kept.
    """
    n = len(D)
    flat = [(k, j, sym, [m.image(n) for m in sym.maps])
            for k, sc in enumerate(scales) for j, sym in enumerate(sc.symmetries)]
    into: dict = {}
    if contained:
        # larger domains first, so that a container is known to stay before anything merges into it
        by_size = sorted(flat, key=lambda t: -len(t[2].samples))
        for k, j, sym, _ in by_size:
            if not sym.maps:
                continue
            homes = [(len(other.samples), k2, j2) for k2, j2, other, other_images in by_size
                     if len(other.samples) > len(sym.samples) and (k2, j2) not in into and other.maps
                     and _most_of(sym.samples, other.samples)
                     and _iou(sym.samples, other.samples) < repeat_iou  # those: the test below
                     and np.mean([explained(D, other_images, m, h) for m in sym.maps]) >= SAME_MAP]
            if homes:
                into[(k, j)] = min(homes)[1:]
    kept: list = []  # (k, j, symmetry, images)
    for k, j, sym, images in flat:
        if (k, j) in into:
            continue
        for k2, j2, other, other_images in kept:
            if _iou(sym.samples, other.samples) < repeat_iou or not sym.maps or not other.maps:
                continue
            ab = np.mean([explained(D, other_images, m, h) for m in sym.maps])
            ba = np.mean([explained(D, images, m, h) for m in other.maps])
            if max(ab, ba) >= REPEAT_AGREE:
                into[(k, j)] = (k2, j2)
                break
        else:
            kept.append((k, j, sym, images))
    for key in into:  # a container merged by IoU later: to its home
        while into[key] in into:
            into[key] = into[into[key]]
    if not into:
        return tuple(scales)
    raw = {(k, j): list(s.raw) for k, j, s, _ in kept}
    for key, home in into.items():
        raw[home] += list(scales[key[0]].symmetries[key[1]].raw)
    new_index: dict = {}
    for k, sc in enumerate(scales):
        left = [j for j in range(len(sc.symmetries)) if (k, j) not in into]
        for j in left:
            new_index[(k, j)] = (k, left.index(j))
    order = sorted({k for k, _ in new_index.values()})
    new_index = {key: (order.index(k), j) for key, (k, j) in new_index.items()}
    for key, home in into.items():
        new_index[key] = new_index[home]
    # a scale that takes a repeat in takes its scale's pairs too, as the compaction's levels do
    stood = {k: {k} for k in range(len(scales))}
    for (k, _), (k2, _) in into.items():
        stood[k2].add(k)
    out = []
    for k, sc in enumerate(scales):
        syms = []
        for j, sym in enumerate(sc.symmetries):
            if (k, j) in into:
                continue
            parent = None if sym.parent is None else new_index.get(tuple(sym.parent))
            syms.append(replace(sym, raw=tuple(dict.fromkeys(tuple(r) for r in raw[(k, j)])),
                                parent=None if parent == new_index[(k, j)] else parent))
        if not syms:
            continue
        points, labels = _points_and_labels([s.samples for s in syms])
        idx, pairs = _pairs_of([scales[i] for i in sorted(stood[k])])
        out.append(replace(sc, pair_indices=idx, pairs=pairs, points=points, labels=labels,
                           symmetries=tuple(syms)))
    return tuple(out)


__all__ = ["compact_scales", "consistent", "explained", "extent", "halves", "merge_repeats"]
