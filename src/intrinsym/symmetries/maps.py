"""Self-maps of the detected symmetries: which sample goes where.

The paper stops at domains and names the missing maps as its main
limitation (Sec. 8, "From clusters to self-maps"). A map is already in what
voting found: every voted set is reduced to a partial involution (one image
per point, ``as_map``), and a symmetry's pairs, the scale's pairs with an end
in its domain, are pieces of such involutions. Here they become maps:

1. **Conflicts.** The pairs of one isometric involution satisfy criterion
   (1) with each other (Lemma 1); pairs of two different ones mostly do not
   (a transposition copy 1 <-> copy 2 against copy 2 <-> copy 3). So the
   symmetry's pairs are split into consistent cores by the same peel as the
   voted sets (:func:`~intrinsym.voting.criterion.consistent_core`: each pair
   agrees with ``agreement`` of the others), the largest first, each made
   one-to-one. A symmetry of two mirror halves gets one map; one of three
   copies gets up to one per transposition (several maps, each an involution
   on its own part of the domain: the representation of a symmetry of more
   than two parts).
2. **Extension.** Every domain sample gets the image that best keeps its
   distances to the map's anchors (up to ``n_anchors`` correspondences spread
   over the core by farthest point), the criterion (1) idea applied to a
   point: y = argmin_y mean_a |d(x, a) - d(y, f(a))| / (eps_d max + tol),
   among the y that pass the first equation of (1) with the core pair nearest
   to x (a shell, not every sample). A correspondence is kept when it
   satisfies (1) with at least ``min_confidence`` of the anchors. Then once
   more with anchors spread over the whole extended map: a core found on one
   limb has all its anchors there, and far samples are checked against
   little. So a map of copy 1 <-> copy 3 finds no image for copy 2 and leaves
   it out, and a limb's fold maps little more than the limb.
3. **Choice.** The cores are compared on ``n_probe`` spread domain samples
   first (the share mapped with confidence); the best are extended in full,
   kept when they map ``min_coverage`` of the domain and do not repeat a map
   already kept (half of their common sources' images within 2 h), up to
   ``max_maps``, ordered by the share of the domain they map.
4. **Quality, from intrinsic distances alone.** Each correspondence's
   confidence is the share of the anchors it satisfies (1) with; a map's
   distortion is |d(x, y) - d(f(x), f(y))| / L_X over pairs of its sources
   (mean and 90th percentile), its involution error the mean
   d(f(f(x)), x) / L_X, its coverage the share of the domain it maps.

Everything here takes arrays (a distance matrix, sample pairs, index sets),
so 2D regions, meshes and point clouds share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..voting.criterion import _consistency, _greedy_matching, _peel


@dataclass(frozen=True, eq=False)
class SelfMap:
    """One partial self-map of a symmetry: sample ``source[k]`` goes to sample ``target[k]``.

    Attributes
    ----------
    source : (k,) int64, distinct samples of the symmetry's domain.
    target : (k,) int64, the image of each (a sample of the scale).
    confidence : (k,) float64 in [0, 1], the share of the map's anchors each
        correspondence satisfies criterion (1) with.
    voted : (k,) bool, True where the correspondence is a voted pair, False
        where the map was extended to the sample.
    distortion_mean, distortion_p90 : |d(x, y) - d(f(x), f(y))| / L_X over pairs
        of sources (up to 120 spread sources).
    involution_error : mean d(f(f(x)), x) / L_X over the sources whose image is
        a source too (NaN when none is).
    coverage : share of the domain's samples mapped with confidence >= 1/2.
    """

    source: np.ndarray
    target: np.ndarray
    confidence: np.ndarray
    voted: np.ndarray
    distortion_mean: float
    distortion_p90: float
    involution_error: float
    coverage: float

    def image(self, n: int) -> np.ndarray:
        """(n,) int64: each sample's image, -1 where the map does not reach."""
        out = np.full(n, -1, np.int64)
        out[self.source] = self.target
        return out

    def quality(self) -> dict:
        """The map's scores as plain numbers (result.json's ``map_distortion`` entries)."""
        return {"mean": self.distortion_mean, "p90": self.distortion_p90, "involution": self.involution_error,
                "coverage": self.coverage}


def consistent_involutions(D: np.ndarray, pairs: np.ndarray, *, eps_d: float, tol: float, agreement: float = 0.9,
                           min_pairs: int = 3, max_maps: int = 6, max_pairs: int = 3000) -> list[np.ndarray]:
    """Split sample pairs into partial involutions whose pairs satisfy (1) with each other.

    Returns index arrays into ``pairs``, largest core first, each one-to-one
    (no sample in two of its pairs). Pairs in no core of at least
    ``min_pairs`` are left out. Only the first ``max_pairs`` pairs enter (the
    consistency matrix is m x m).
    """
    pairs = np.ascontiguousarray(np.asarray(pairs, np.int64)[:max_pairs])
    m = len(pairs)
    if m < min_pairs:
        return []
    A, _ = _consistency(D, pairs, float(eps_d), float(tol))
    rest = np.arange(m)
    out = []
    while len(rest) >= min_pairs and len(out) < max_maps:
        sub = A[np.ix_(rest, rest)]
        alive = _peel(sub, agreement)
        core = rest[alive]
        if len(core) < min_pairs:
            break
        # one image per point: the best agreeing pairs first
        degree = sub[np.ix_(alive, alive)].sum(axis=1)
        order = np.argsort(-degree, kind="stable")
        keep = _greedy_matching(pairs[core], order, len(D))
        if len(keep) >= min_pairs:
            out.append(np.sort(core[keep]))
        rest = rest[~alive]
    return out


def spread(D: np.ndarray, points: np.ndarray, k: int) -> np.ndarray:
    """Up to ``k`` of ``points`` in farthest-point order over ``D`` (the first is ``points[0]``)."""
    points = np.asarray(points, np.int64)
    if len(points) <= k:
        return points
    chosen = [0]
    near = D[points[0], points].copy()
    for _ in range(k - 1):
        nxt = int(np.argmax(near))
        chosen.append(nxt)
        np.minimum(near, D[points[nxt], points], out=near)
    return points[np.array(chosen)]


def spread_indices(points: np.ndarray, k: int) -> np.ndarray:
    """Up to ``k`` indices of ``points`` (coordinates) in farthest-point order, straight-line distances."""
    P = np.asarray(points, np.float64)
    if len(P) <= k:
        return np.arange(len(P))
    chosen = [0]
    near = np.linalg.norm(P - P[0], axis=1)
    for _ in range(k - 1):
        chosen.append(int(np.argmax(near)))
        np.minimum(near, np.linalg.norm(P - P[chosen[-1]], axis=1), out=near)
    return np.array(chosen)


@njit(cache=True, inline="always")
def _cost(xa, xb, ya, yb, eps, tol):
    """How far {x, y} is from the anchor correspondences a -> b, and how many anchors it agrees with.

    ``xa[k]`` = d(x, a_k), ``xb[k]`` = d(x, b_k), ``ya[k]`` = d(y, a_k), ``yb[k]`` = d(y, b_k). The
    cost is the mean of |d(x, a) - d(y, b)| in units of its tolerance (the first equation of (1));
    an anchor agrees when both equations of (1) hold for {x, y} and {a, b}.
    """
    c = 0.0
    ok = 0
    for k in range(len(xa)):
        t = eps * max(xa[k], yb[k]) + tol
        e = abs(xa[k] - yb[k])
        c += e / t
        ok += (e < t) & (abs(xb[k] - ya[k]) < eps * max(xb[k], ya[k]) + tol)
    return c / len(xa), ok


@njit(cache=True, parallel=True)
def _extend(D, xs, src, tgt, A, B, cand, CA, CB, eps, tol):
    """Each x's best image among ``cand`` and that image's agreement count with the anchors a_k -> b_k.

    Only the y that pass the first equation of (1) with the map's pair
    nearest to x (s -> t: |d(x, s) - d(y, t)| within tolerance) are tried in
    full: a shell around t instead of every candidate. ``CA``, ``CB`` are the
    candidates' distances to the anchors and their images.
    """
    m = len(xs)
    K = len(A)
    best = np.empty(m, np.int64)
    agree = np.zeros(m, np.int64)
    for q in prange(m):
        x = xs[q]
        rx = D[x]
        s_best = 0
        r = np.inf
        for k in range(len(src)):
            if rx[src[k]] < r:
                r = rx[src[k]]
                s_best = k
        y0 = tgt[s_best]
        xa = np.empty(K)
        xb = np.empty(K)
        for k in range(K):
            xa[k] = rx[A[k]]
            xb[k] = rx[B[k]]
        row = D[y0]
        b_cost = np.inf
        b_y = y0
        for c in range(len(cand)):
            d = row[cand[c]]
            if abs(d - r) >= eps * max(d, r) + tol:
                continue
            cost, ok = _cost(xa, xb, CA[c], CB[c], eps, tol)
            if cost < b_cost:
                b_cost = cost
                b_y = cand[c]
                agree[q] = ok
        best[q] = b_y
    return best, agree


@njit(cache=True, parallel=True)
def _agreement(D, xs, ys, A, B, eps, tol):
    out = np.empty(len(xs), np.int64)
    for q in prange(len(xs)):
        rx, ry = D[xs[q]], D[ys[q]]
        out[q] = _cost(rx[A], rx[B], ry[A], ry[B], eps, tol)[1]
    return out


class _Anchors:
    """A map's correspondences a_k -> b_k (up to k, spread) that new ones are checked against."""

    def __init__(self, D, src, tgt, k, cand):
        pos = {int(v): i for i, v in enumerate(src.tolist())}
        self.D, self.src, self.tgt = D, np.ascontiguousarray(src), np.ascontiguousarray(tgt)
        self.A = spread(D, src, k)
        self.B = tgt[[pos[int(a)] for a in self.A]]
        self.cand = cand
        # rows of D, then their columns: contiguous reads (D[np.ix_(cand, A)] gathers across rows)
        self.CA = np.ascontiguousarray(D[self.A][:, cand].T)
        self.CB = np.ascontiguousarray(D[self.B][:, cand].T)

    def extend(self, xs, eps, tol):
        return _extend(self.D, np.ascontiguousarray(xs, np.int64), self.src, self.tgt, self.A, self.B, self.cand,
                       self.CA, self.CB, eps, tol)

    def agreement(self, xs, ys, eps, tol):
        return _agreement(self.D, np.ascontiguousarray(xs, np.int64), np.ascontiguousarray(ys, np.int64), self.A,
                          self.B, eps, tol)


def map_distortion(D: np.ndarray, source: np.ndarray, target: np.ndarray, L: float,
                   max_points: int = 120) -> tuple[float, float]:
    """Mean and 90th percentile of |d(x, y) - d(f(x), f(y))| / L over pairs of (up to ``max_points`` spread) sources."""
    if len(source) < 2 or L <= 0:
        return float("nan"), float("nan")
    image = dict(zip(source.tolist(), target.tolist()))
    pts = spread(D, source, max_points)
    img = np.array([image[int(p)] for p in pts], np.int64)
    iu = np.triu_indices(len(pts), 1)
    dev = np.abs(D[np.ix_(pts, pts)][iu] - D[np.ix_(img, img)][iu]) / L
    return float(dev.mean()), float(np.percentile(dev, 90))


def involution_error(D: np.ndarray, source: np.ndarray, target: np.ndarray, L: float) -> float:
    """Mean d(f(f(x)), x) / L over the sources x whose image is a source too (NaN when none is)."""
    f = np.full(len(D), -1, np.int64)
    f[source] = target
    back = f[target]
    ok = back >= 0
    if not ok.any() or L <= 0:
        return float("nan")
    return float(D[back[ok], source[ok]].mean() / L)


def symmetry_maps(D: np.ndarray, pairs: np.ndarray, domain: np.ndarray, candidates: np.ndarray, *, eps_d: float,
                  tol: float, h: float, L: float | None = None, agreement: float = 0.9, n_anchors: int = 32,
                  max_maps: int = 4, min_coverage: float = 0.2, min_confidence: float = 0.5,
                  n_probe: int = 200) -> tuple[SelfMap, ...]:
    """The self-maps of one symmetry (see the module's text), best first.

    Parameters
    ----------
    D : (n, n) distances between all samples.
    pairs : (m, 2) the symmetry's sample pairs (the scale's pairs with an end in the domain).
    domain : the symmetry's samples; candidates : the samples images may be (the scale's points).
    eps_d, tol : criterion (1)'s tolerances (``tol`` in distance units).
    h : sample spacing (two images within 2 h are the same image).
    L : L_X (default ``D.max()``).
    agreement : share of a core's other pairs each of its pairs satisfies (1) with.
    n_anchors : anchors of the extension and of the confidence.
    max_maps : at most this many maps (and two more cores tried).
    min_coverage : a map must map at least this share of the domain with
        confidence; a consistent core that only a limb's fold supports maps
        little more than itself.
    min_confidence : a correspondence is kept when it satisfies (1) with at
        least this share of the anchors.
    n_probe : spread domain samples on which the cores are compared first.
    """
    domain = np.unique(np.asarray(domain, np.int64))
    candidates = np.unique(np.asarray(candidates, np.int64))
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    L = float(D.max()) if L is None else float(L)
    eps, tol = float(eps_d), float(tol)
    in_dom = np.zeros(len(D), bool)
    in_dom[domain] = True
    cores = consistent_involutions(D, pairs, eps_d=eps, tol=tol, agreement=agreement, min_pairs=3,
                                   max_maps=max_maps + 2)
    probe = spread(D, domain, n_probe)
    found = []
    for core in cores:
        p = pairs[core]
        # both directions of the involution (rows only for sources in the domain)
        src, tgt = np.r_[p[:, 0], p[:, 1]], np.r_[p[:, 1], p[:, 0]]
        anchors = _Anchors(D, src, tgt, n_anchors, np.union1d(candidates, tgt))
        # compared first on spread probes: the share of them mapped with confidence
        img, ok = anchors.extend(probe, eps, tol)
        good = ok >= min_confidence * len(anchors.A)
        share = float(np.mean(good))
        if share >= min_coverage:
            found.append((share, src, tgt, anchors, probe[good], img[good]))
    found.sort(key=lambda f: -f[0])
    maps = []
    for _, src, tgt, anchors, p_src, p_tgt in found:
        if len(maps) >= max_maps:
            break
        f = _full_map(D, domain, in_dom, src, tgt, anchors, p_src, p_tgt, eps, tol, L, min_confidence)
        if f.coverage >= min_coverage and not any(_repeats(D, f, g, 2.0 * h) for g in maps):
            maps.append(f)
    maps.sort(key=lambda f: -f.coverage)
    return tuple(maps)


def _full_map(D, domain, in_dom, src, tgt, anchors, p_src, p_tgt, eps, tol, L, min_confidence) -> SelfMap:
    """A core extended to every domain sample, from anchors spread over the core and the probes it maps
    (the core's own anchors may all lie on one limb; the probes reach the whole domain, and make each
    sample's nearest known pair near, so its shell thin), with its scores."""
    if len(p_src):
        # both directions of the probes' correspondences, as for the core's pairs (a probe's
        # image may be a core sample or another probe: keep each sample's first correspondence)
        both_s, both_t = np.r_[src, p_src, p_tgt], np.r_[tgt, p_tgt, p_src]
        _, first = np.unique(both_s, return_index=True)
        anchors = _Anchors(D, both_s[np.sort(first)], both_t[np.sort(first)], len(anchors.A), anchors.cand)
    keep = in_dom[src]
    s_rows, t_rows = src[keep], tgt[keep]
    todo = domain[~np.isin(domain, s_rows)]
    ext, ext_ok = anchors.extend(todo, eps, tol)
    own_ok = anchors.agreement(s_rows, t_rows, eps, tol)
    source, target = np.r_[s_rows, todo], np.r_[t_rows, ext]
    conf = np.r_[own_ok, ext_ok] / len(anchors.A)
    voted = np.r_[np.ones(len(s_rows), bool), np.zeros(len(todo), bool)]
    good = conf >= min_confidence
    order = np.argsort(source[good], kind="stable")
    source, target, conf, voted = (a[good][order] for a in (source, target, conf, voted))
    mean, p90 = map_distortion(D, source, target, L)
    return SelfMap(source=source, target=target, confidence=conf, voted=voted, distortion_mean=mean,
                   distortion_p90=p90, involution_error=involution_error(D, source, target, L),
                   coverage=float(len(source) / len(domain)))


def _repeats(D, f, g, radius, same=0.5) -> bool:
    """Whether map f repeats map g: on their common sources (half of the smaller or more), ``same`` of the
    images within ``radius``."""
    common, fi, gi = np.intersect1d(f.source, g.source, return_indices=True)
    if len(common) < 0.5 * min(len(f.source), len(g.source)):
        return False
    return bool(np.mean(D[f.target[fi], g.target[gi]] <= radius) >= same)
