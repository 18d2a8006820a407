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
2. **Extension.** A sample gets the image that best keeps its distances to
   the map's anchors (up to ``n_anchors`` correspondences spread by farthest
   point), the criterion (1) idea applied to a point:
   y = argmin_y mean_a |d(x, a) - d(y, f(a))| / (eps_d max + tol), among the
   y that pass the first equation of (1) with a known pair next to x (a
   shell, not every sample). A correspondence is kept when it satisfies (1)
   with at least ``min_confidence`` of the anchors. The anchors are spread
   over the core and the probes it maps (3), not over the core alone: a core
   found on one limb has all its anchors there, and far samples would be
   checked against little. So a map of copy 1 <-> copy 3 finds no image for
   copy 2 and leaves it out, and a limb's fold maps little more than the limb.
3. **Choice.** The cores are peeled in batches of ``max_maps + 2`` and
   compared on ``n_probe`` spread domain samples first (the share mapped
   with confidence); the best are grown over the domain from their pairs
   and those probes (as in 4, within the domain), kept when they map
   ``min_coverage`` of the domain and do not repeat a map already kept (half
   of their common sources' images within 2 h), up to ``max_maps``, ordered
   by the share of the domain they map. A core half of whose pairs a kept
   map already makes is a piece of it and is not grown, and the pairs a
   grown map makes are dropped before the next batch is peeled (two at
   most): on three copies the first batch's cores are all pieces of the
   scene's mirror (copies 1 <-> 3, the middle one onto itself, the bulk of
   the pairs), and the transposition 2 <-> 3 only comes out once they are
   gone (issue 16; with compact.py's ``FURTHER`` the copy-to-copy share of the
   3-figure tuning scenes went 0.54 -> 0.87 and 0.53 -> 0.77 on seeds 0 and 4,
   seed 5 stayed at 0.53).
4. **Beyond the domain** (``reach="shape"``, the default). The domain is
   where the scale's clustering put the symmetry; the isometry may go
   further (TOSCA centaur0: the torso's mirror is the whole body's). Each
   map is grown along the shape, wave after wave over each sample's nearest
   samples (:func:`neighbours`): an unmapped sample next to the map gets the
   image near its mapped neighbour's image that keeps its distances to the
   anchors, kept with confidence, then checked once more against anchors
   spread over the grown map. A map repeating one already grown (of another
   symmetry) takes that one's rows beyond its domain instead.
5. **Quality, from intrinsic distances alone.** Each correspondence's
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
from numba import njit

from ..voting.criterion import _consistency, _greedy_matching, _passes, _peel


#: The share of a map's anchors a correspondence must satisfy criterion (1) with to be kept (steps 2 and 4).
MIN_CONFIDENCE = 0.5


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
    reach : share of all the shape's samples mapped: a map goes beyond its
        symmetry's domain where the isometry does (``reach="shape"``).
    """

    source: np.ndarray
    target: np.ndarray
    confidence: np.ndarray
    voted: np.ndarray
    distortion_mean: float
    distortion_p90: float
    involution_error: float
    coverage: float
    reach: float = float("nan")

    def image(self, n: int) -> np.ndarray:
        """(n,) int64: each sample's image, -1 where the map does not reach."""
        out = np.full(n, -1, np.int64)
        out[self.source] = self.target
        return out

    def quality(self) -> dict:
        """The map's scores as plain numbers (result.json's ``map_distortion`` entries)."""
        return {"mean": self.distortion_mean, "p90": self.distortion_p90, "involution": self.involution_error,
                "coverage": self.coverage, "reach": self.reach}


def consistent_involutions(D: np.ndarray, pairs: np.ndarray, *, eps_d: float, tol: float, agreement: float = 0.9,
                           min_pairs: int = 3, max_maps: int = 6, max_pairs: int = 3000) -> list[np.ndarray]:
    """Split sample pairs into partial involutions whose pairs satisfy (1) with each other.

    Returns index arrays into ``pairs``, largest core first, each one-to-one
    (no sample in two of its pairs). Pairs in no core of at least
    ``min_pairs`` are left out. Only the first ``max_pairs`` pairs enter (the
    consistency matrix is m x m).
    """
    cores = _Cores(D, pairs, eps_d, tol, agreement, min_pairs, max_pairs)
    out = []
    while len(out) < max_maps:
        core = cores.next()
        if core is None:
            break
        out.append(core)
    return out


class _Cores:
    """The consistent cores of a list of pairs, peeled one at a time, largest first (Lemma 1: the
    pairs of one isometric involution satisfy (1) with each other). Pairs a map already found
    explains can be dropped between two cores (:meth:`drop`), so that the next core is another
    isometry, not another piece of the same one."""

    def __init__(self, D, pairs, eps_d, tol, agreement, min_pairs=3, max_pairs=3000):
        self.pairs = np.ascontiguousarray(np.asarray(pairs, np.int64).reshape(-1, 2)[:max_pairs])
        self.n, self.agreement, self.min_pairs = len(D), float(agreement), int(min_pairs)
        self.rest = np.arange(len(self.pairs))
        self.A = _consistency(D, self.pairs, float(eps_d), float(tol))[0] if len(self.pairs) >= min_pairs else None

    def next(self):
        """The next core (indices into ``pairs``, sorted, one-to-one), None when no core of
        ``min_pairs`` is left."""
        while len(self.rest) >= self.min_pairs:
            sub = self.A[np.ix_(self.rest, self.rest)]
            alive = _peel(sub, self.agreement)
            core = self.rest[alive]
            if len(core) < self.min_pairs:
                return None
            # one image per point: the best agreeing pairs first
            degree = sub[np.ix_(alive, alive)].sum(axis=1)
            order = np.argsort(-degree, kind="stable")
            keep = _greedy_matching(self.pairs[core], order, self.n)
            self.rest = self.rest[~alive]
            if len(keep) >= self.min_pairs:
                return np.sort(core[keep])
        return None

    def drop(self, image, D, radius):
        """Drop the pairs {x, y} left that the map ``image`` (each sample's image, -1 none) explains:
        f(x) within ``radius`` of y, or f(y) of x."""
        p = self.pairs[self.rest]
        hit = _made(D, [image], p[:, 0], p[:, 1], radius) | _made(D, [image], p[:, 1], p[:, 0], radius)
        self.rest = self.rest[~hit]


def fewer(D: np.ndarray, most: int, h: float) -> tuple[np.ndarray, float]:
    """The samples a part of ``len(D)`` samples is detected on: all, or ``most`` of them spread by farthest
    point (sorted), and their spacing (``h`` scaled to the fewer samples)."""
    m = len(D)
    S = np.arange(m) if m <= most else np.sort(spread(D, np.arange(m), most))
    return S, h * float(np.sqrt(m / len(S)))


def sub_distances(D: np.ndarray, rows) -> np.ndarray:
    """``D[rows][:, rows]``, C-contiguous and read-only like the detection's whole matrix
    (:class:`~intrinsym.distances.DistanceMatrix`): a numba kernel met with a writable matrix as well would
    be one more specialisation to compile and to load (15 of the 54 kernels of a 2D run were)."""
    rows = np.asarray(rows, np.int64)
    out = np.ascontiguousarray(D[np.ix_(rows, rows)])
    out.setflags(write=False)
    return out


def spread(D: np.ndarray, points: np.ndarray, k: int) -> np.ndarray:
    """Up to ``k`` of ``points`` in farthest-point order over ``D`` (the first is ``points[0]``)."""
    points = np.asarray(points, np.int64)
    if len(points) <= k:
        return points
    return points[_farthest(D, points, int(k))]


@njit(cache=True)
def _farthest(D, points, k):
    """Positions in ``points`` of :func:`spread`'s choice: the first, then each the farthest from those
    chosen (the first of equals, as ``np.argmax``). A loop over D's rows: numpy's gather of a row at
    ``points`` per step took 1 s of a 3D run's maps (1,600 calls); this is the same order, 2-6x faster."""
    m = len(points)
    chosen = np.empty(k, np.int64)
    chosen[0] = 0
    near = np.empty(m)
    r = points[0]
    for i in range(m):
        near[i] = D[r, points[i]]
    for c in range(1, k):
        best = 0
        value = near[0]
        for i in range(1, m):
            if near[i] > value:
                value = near[i]
                best = i
        chosen[c] = best
        r = points[best]
        for i in range(m):
            v = D[r, points[i]]
            if v < near[i]:
                near[i] = v
    return chosen


# No fancy indexing, slice assignment or inlining in these kernels: with them they took ~10 s of a
# fresh install's compiling (issue 19); the gathers below read the same values in the same order.
@njit(cache=True)
def _gather(row, idx):
    """``row[idx]``."""
    out = np.empty(len(idx))
    for k in range(len(idx)):
        out[k] = row[idx[k]]
    return out


@njit(cache=True)
def _agreeing(xa, xb, ry, A, B, eps, tol):
    """How many anchor correspondences a_k -> b_k agree with {x, y}: both equations of (1) hold for
    {x, y} and {a_k, b_k}. ``xa[k]`` = d(x, a_k), ``xb[k]`` = d(x, b_k), ``ry`` = y's row of D."""
    ok = 0
    for k in range(len(xa)):
        ok += _passes(xa[k], ry[B[k]], xb[k], ry[A[k]], eps, tol)
    return ok


@njit(cache=True)
def _shell_best(D, y0, r, xa, xb, ys, A, B, eps, tol):
    """Among the candidates ``ys`` that pass the first equation of (1) with x's known pair
    (|d(x, s) - d(y, f(s))| within tolerance, ``r`` = d(x, s), ``y0`` = f(s)), the one of least
    cost against the anchors (the mean of |d(x, a) - d(y, b)| in units of its tolerance), and its
    agreement count (-1, 0 when none passes). The cost's sum is given up as soon as it passes the
    best one's: the same argmin, fewer reads."""
    row = D[y0]
    b_sum = np.inf
    b_y = -1
    for c in range(len(ys)):
        y = ys[c]
        d = row[y]
        if abs(d - r) >= eps * max(d, r) + tol:
            continue
        ry = D[y]
        total = 0.0
        for k in range(len(A)):
            den = eps * max(xa[k], ry[B[k]]) + tol
            if den > 0.0:  # 0 only when both distances are (x an anchor, y its image) with tol 0, the paper's
                total += abs(xa[k] - ry[B[k]]) / den
            if total >= b_sum:
                break
        if total < b_sum:
            b_sum = total
            b_y = y
    if b_y < 0:
        return -1, 0
    return b_y, _agreeing(xa, xb, D[b_y], A, B, eps, tol)


@njit(cache=True)
def _extend(D, xs, src, tgt, A, B, cand, eps, tol):
    """Each x's best image among ``cand`` and that image's agreement count with the anchors a_k -> b_k.

    Only the y that pass the first equation of (1) with the map's pair
    nearest to x (s -> t) are tried in full: a shell around t instead of
    every candidate. Where none does, the image is t, with no agreement.
    """
    m = len(xs)
    best = np.empty(m, np.int64)
    agree = np.empty(m, np.int64)
    for q in range(m):
        rx = D[xs[q]]
        s_best = 0
        r = np.inf
        for k in range(len(src)):
            if rx[src[k]] < r:
                r = rx[src[k]]
                s_best = k
        y, ok = _shell_best(D, tgt[s_best], r, _gather(rx, A), _gather(rx, B), cand, A, B, eps, tol)
        best[q] = tgt[s_best] if y < 0 else y
        agree[q] = ok
    return best, agree


@njit(cache=True)
def _grow(D, xs, nbr, image, A, B, eps, tol):
    """One wave of growing a map along the shape: each x's image near where its nearest mapped
    neighbour s goes (among f(s) and its neighbours, by :func:`_shell_best`), and that image's
    agreement count with the anchors a_k -> b_k (-1, 0 where none is found)."""
    m = len(xs)
    best = np.empty(m, np.int64)
    agree = np.empty(m, np.int64)
    width = nbr.shape[1]
    for q in range(m):
        best[q] = -1
        agree[q] = 0
        x = xs[q]
        rx = D[x]
        for k in range(width):  # nearest first
            s = nbr[x, k]
            if image[s] >= 0:
                y0 = image[s]
                ys_q = np.empty(width + 1, np.int64)
                ys_q[0] = y0
                for t in range(width):
                    ys_q[t + 1] = nbr[y0, t]
                best[q], agree[q] = _shell_best(D, y0, rx[s], _gather(rx, A), _gather(rx, B), ys_q, A, B,
                                                eps, tol)
                break
    return best, agree


@njit(cache=True)
def _agreement(D, xs, ys, A, B, eps, tol):
    out = np.empty(len(xs), np.int64)
    for q in range(len(xs)):
        rx = D[xs[q]]
        out[q] = _agreeing(_gather(rx, A), _gather(rx, B), D[ys[q]], A, B, eps, tol)
    return out


class _Anchors:
    """A map's correspondences a_k -> b_k (up to k, spread) that new ones are checked against."""

    def __init__(self, D, src, tgt, k, cand):
        pos = {int(v): i for i, v in enumerate(src.tolist())}
        self.D, self.src, self.tgt = D, np.ascontiguousarray(src), np.ascontiguousarray(tgt)
        self.A = spread(D, src, k)
        self.B = tgt[[pos[int(a)] for a in self.A]]
        self.cand = cand

    def extend(self, xs, eps, tol):
        return _extend(self.D, np.ascontiguousarray(xs, np.int64), self.src, self.tgt, self.A, self.B,
                       np.ascontiguousarray(self.cand, np.int64), eps, tol)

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
                  max_maps: int = 4, min_coverage: float = 0.2, min_confidence: float = MIN_CONFIDENCE,
                  n_probe: int = 200, reach: str = "shape", known: list | None = None,
                  nbr: np.ndarray | None = None) -> tuple[SelfMap, ...]:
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
    reach : ``"shape"``: each map is also grown beyond the domain, to every
        sample of the shape it reaches with confidence; ``"domain"``: the
        domain only.
    known : (map, its image array) of the maps found before (of other
        symmetries), extended beyond their domains; a map that repeats one of
        them on its domain takes that one's rows beyond it instead of
        extending again (one isometry, found at several scales, is extended
        once). New maps are appended to it.
    nbr : :func:`neighbours` of ``D`` (computed when needed and not given).
    """
    if reach not in ("shape", "domain"):
        raise ValueError(f"reach must be 'shape' or 'domain', got {reach!r}")
    domain = np.unique(np.asarray(domain, np.int64))
    candidates = np.unique(np.asarray(candidates, np.int64))
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    L = float(D.max()) if L is None else float(L)
    eps, tol = float(eps_d), float(tol)
    in_dom = np.zeros(len(D), bool)
    in_dom[domain] = True
    cores = _Cores(D, pairs, eps, tol, agreement)
    probe = spread(D, domain, n_probe)
    maps, images, peeled = [], [], 0
    # Batches of max_maps + 2 cores, each tried on the probes first and grown best first. The pairs
    # a kept map explains are dropped before the next batch is peeled: on three copies, every core of
    # the first batch is a piece of the scene's mirror (copy 1 <-> 3), and the transposition
    # 2 <-> 3 is only peeled once the mirror's pairs are gone. Two batches at most.
    while len(maps) < max_maps and peeled < 2 * (max_maps + 2):
        batch = []
        for _ in range(max_maps + 2):
            core = cores.next()
            if core is None:
                break
            peeled += 1
            p = pairs[core]
            # both directions of the involution (rows only for sources in the domain)
            src, tgt = np.r_[p[:, 0], p[:, 1]], np.r_[p[:, 1], p[:, 0]]
            anchors = _Anchors(D, src, tgt, n_anchors, np.union1d(candidates, tgt))
            # compared first on spread probes: the share of them mapped with confidence
            img, ok = anchors.extend(probe, eps, tol)
            good = ok >= min_confidence * len(anchors.A)
            share = float(np.mean(good))
            if share >= min_coverage:
                batch.append((share, src, tgt, anchors, probe[good], img[good], ok[good] / len(anchors.A)))
        if not batch:
            break
        batch.sort(key=lambda f: -f[0])
        if nbr is None:
            nbr = neighbours(D)
        for _, src, tgt, anchors, p_src, p_tgt, p_ok in batch:
            if len(maps) >= max_maps:
                break
            if images and made_share(D, images, src, tgt, 2.0 * h) >= 0.5:
                continue  # a piece of a map kept already
            rows = _domain_rows(D, in_dom, src, tgt, anchors, p_src, p_tgt, p_ok, eps, tol, min_confidence, nbr)
            coverage = len(rows[0]) / len(domain)
            if coverage < min_coverage:
                continue
            if reach == "shape":
                same = next((g for g, g_img in (known or []) if _repeats_image(D, rows[0], rows[1], g_img,
                                                                                 len(g.source), 2.0 * h, same=0.8)),
                            None)
                if same is not None:
                    rows = _merged(rows, _rows_of(same))
                else:
                    rows = _grown(D, rows, None, np.ones(len(D), bool), nbr, eps, tol, min_confidence, n_anchors)
            f = _self_map(D, *rows, in_dom, L)
            image = f.image(len(D))
            cores.drop(image, D, 2.0 * h)
            if not any(_repeats(D, f, g, 2.0 * h) for g in maps):
                maps.append(f)
                images.append(image)
                if known is not None and reach == "shape":
                    known.append((f, image))
    maps.sort(key=lambda f: -f.coverage)
    return tuple(maps)


def _domain_rows(D, in_dom, src, tgt, anchors, p_src, p_tgt, p_ok, eps, tol, min_confidence, nbr):
    """A core grown over its domain from its voted pairs and the probes it maps, with anchors spread over
    both (the core's own anchors may all lie on one limb; the probes reach the whole domain):
    (source, target, confidence, voted) of the rows kept, sorted by source."""
    if len(p_src):
        # both directions of the probes' correspondences, as for the core's pairs (a probe's
        # image may be a core sample or another probe: keep each sample's first correspondence)
        both_s, both_t = np.r_[src, p_src, p_tgt], np.r_[tgt, p_tgt, p_src]
        _, first = np.unique(both_s, return_index=True)
        anchors = _Anchors(D, both_s[np.sort(first)], both_t[np.sort(first)], len(anchors.A), anchors.cand)
    keep = in_dom[src]
    s_rows, t_rows = src[keep], tgt[keep]
    own_ok = anchors.agreement(s_rows, t_rows, eps, tol)
    voted = _kept(s_rows, t_rows, own_ok / len(anchors.A), np.ones(len(s_rows), bool), min_confidence)
    probes = _kept(p_src, p_tgt, p_ok, np.zeros(len(p_src), bool), min_confidence)
    return _grown(D, _merged(voted, probes), anchors, in_dom, nbr, eps, tol, min_confidence)


def _made(D, images, source, target, radius) -> np.ndarray:
    """Which correspondences source -> target one of ``images`` (image arrays, -1 where a map does not
    reach) makes within ``radius``."""
    made = np.zeros(len(source), bool)
    for g in images:
        gx = g[source]
        hit = gx >= 0
        made[hit] |= D[gx[hit], target[hit]] <= radius
    return made


def made_share(D: np.ndarray, images: list, source: np.ndarray, target: np.ndarray, radius: float) -> float:
    """Share of the correspondences source -> target that one of ``images`` makes within ``radius``
    (:func:`_made`; 0 when there are none)."""
    made = _made(D, images, source, target, radius)
    return float(made.mean()) if len(made) else 0.0


def _kept(source, target, conf, voted, min_confidence):
    good = conf >= min_confidence
    order = np.argsort(source[good], kind="stable")
    return tuple(a[good][order] for a in (source, target, conf, voted))


def neighbours(D: np.ndarray, k: int = 32) -> np.ndarray:
    """(n, k) each sample's ``k`` nearest other samples, nearest first (the map's growth follows them)."""
    k = min(k, len(D) - 1)
    idx = np.argpartition(D, k, axis=1)[:, :k + 1]
    order = np.argsort(np.take_along_axis(D, idx, axis=1), axis=1, kind="stable")
    idx = np.take_along_axis(idx, order, axis=1)
    # drop each sample itself (first, at distance 0, unless a duplicate ties with it)
    own = idx == np.arange(len(D))[:, None]
    return np.array([row[~o][:k] for row, o in zip(idx, own)], np.int64)


def _grown(D, rows, anchors, allowed, nbr, eps, tol, min_confidence, n_anchors=32, max_waves=200):
    """The rows grown along the shape over the ``allowed`` samples: wave after wave, each unmapped
    sample next to the map gets the image near its mapped neighbour's image that keeps its distances
    to the ``anchors`` (None: spread over the rows), kept with confidence; a sample is tried again
    only once a new neighbour of it is mapped. Then every grown row is checked once more against
    anchors spread over the whole grown map: a wave that drifted agrees with half of the first
    anchors but not with the far side of the map."""
    source, target = rows[0], rows[1]
    if len(source) < 3:
        return rows
    if anchors is None:
        anchors = _Anchors(D, source, target, n_anchors, np.zeros(0, np.int64))
    need = int(np.ceil(min_confidence * len(anchors.A)))
    image = np.full(len(D), -1, np.int64)
    image[source] = target
    fresh = np.zeros(len(D), bool)
    fresh[source] = True
    add_s, add_t = [], []
    for _ in range(max_waves):
        # unmapped allowed samples with a neighbour mapped since they were last tried
        front = np.flatnonzero(allowed & (image < 0) & fresh[nbr].any(axis=1))
        if len(front) == 0:
            break
        fresh[:] = False
        y, ok = _grow(D, front, nbr, image, anchors.A, anchors.B, eps, tol)
        good = (y >= 0) & (ok >= need)
        if not good.any():
            break
        image[front[good]] = y[good]
        fresh[front[good]] = True
        add_s.append(front[good])
        add_t.append(y[good])
    if not add_s:
        return rows
    s_, t_ = np.concatenate(add_s), np.concatenate(add_t)
    grown = _merged(rows, (s_, t_, np.zeros(len(s_)), np.zeros(len(s_), bool)))
    check = _Anchors(D, grown[0], grown[1], len(anchors.A), np.zeros(0, np.int64))
    ok = check.agreement(s_, t_, eps, tol)
    keep = ok >= min_confidence * len(check.A)
    return _merged(rows, (s_[keep], t_[keep], ok[keep] / len(check.A), np.zeros(int(keep.sum()), bool)))


def grown_map(D: np.ndarray, f: SelfMap, allowed: np.ndarray, *, eps_d: float, tol: float, n_anchors: int = 32,
              min_confidence: float = MIN_CONFIDENCE, nbr: np.ndarray | None = None, L: float | None = None) -> SelfMap:
    """``f``, a map found on fewer samples (a detection on a spread subset of them), grown along the shape
    over the ``allowed`` samples as a map is beyond its domain (step 4 of the module's text), scored with
    ``allowed`` as its domain (its distortion in units of ``L``, default ``D.max()``).

    ``f``'s own images are only as precise as the fewer samples' spacing, so once the rest is grown from
    them they are chosen again, from their grown neighbours, as every other sample's (rows ``f`` had and
    the second growth does not reach keep their images)."""
    in_dom = np.zeros(len(D), bool)
    in_dom[np.asarray(allowed, np.int64)] = True
    nbr = neighbours(D) if nbr is None else nbr
    eps, tol = float(eps_d), float(tol)
    rows = _grown(D, (f.source, f.target, f.confidence, f.voted), None, in_dom, nbr, eps, tol, min_confidence,
                  n_anchors)
    grown = ~np.isin(rows[0], f.source)
    if grown.sum() >= 3:
        again = _grown(D, tuple(a[grown] for a in rows), None, in_dom, nbr, eps, tol, min_confidence, n_anchors)
        rows = _merged(again, rows)
    return _self_map(D, *rows, in_dom, float(D.max()) if L is None else float(L))


def _rows_of(f):
    return f.source, f.target, f.confidence, np.zeros(len(f.source), bool)


def _merged(rows, more):
    """``rows`` and the rows of ``more`` whose sources ``rows`` does not have, sorted by source."""
    new = ~np.isin(more[0], rows[0])
    merged = tuple(np.r_[a, b[new]] for a, b in zip(rows, more))
    order = np.argsort(merged[0], kind="stable")
    return tuple(a[order] for a in merged)


def _self_map(D, source, target, conf, voted, in_dom, L, scores: bool = True) -> SelfMap:
    """The SelfMap of kept rows, with its scores (without them, NaN: only its rows are needed)."""
    mean, p90 = map_distortion(D, source, target, L) if scores else (float("nan"), float("nan"))
    n_dom = int(in_dom.sum())
    return SelfMap(source=source, target=target, confidence=conf, voted=voted, distortion_mean=mean,
                   distortion_p90=p90,
                   involution_error=involution_error(D, source, target, L) if scores else float("nan"),
                   coverage=float(in_dom[source].sum() / n_dom), reach=float(len(source) / len(D)))


def _repeats_image(D, source, target, g_image, g_len, radius, same) -> bool:
    """:func:`_repeats` of rows (source -> target) against a map given by its image array."""
    other = g_image[source]
    common = other >= 0
    if common.sum() < 0.5 * min(len(source), g_len) or not common.any():
        return False
    return bool(np.mean(D[target[common], other[common]] <= radius) >= same)


def _repeats(D, f, g, radius, same=0.5) -> bool:
    """Whether map f repeats map g: on their common sources (half of the smaller or more), ``same`` of the
    images within ``radius``."""
    common, fi, gi = np.intersect1d(f.source, g.source, return_indices=True)
    if len(common) < 0.5 * min(len(f.source), len(g.source)):
        return False
    return bool(np.mean(D[f.target[fi], g.target[gi]] <= radius) >= same)
