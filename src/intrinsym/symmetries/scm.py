"""The scale-aware symmetry correspondence matrix (SCM) of Sec. 6.

For one scale cluster Phi_i: the dissimilarity S between its points starts at
infinity; every representative <alpha, beta> whose supporting set lies more
than ``coverage`` (0.9) inside Phi_i sets, for each pair {p, q} of its set,

    S_pq = min(S_pq, D_f),   D_f = sqrt(mean_{pi in Sigma} max(delta(alpha, pi), delta(beta, pi))^2)   (eq. 2)

Entries never set get the translation upper bound (below). Then S is shifted
so its minimum is 0, bounded entrywise by the translation bounds, and turned
into the affinity ``C = exp(-(S / (sigma S_max))^2)``.

Translation upper bound: for points x_i, x_j, the translation t = x_j - x_i
applied to the samples, the mutually closest points of X and X + t as a
correspondence f, and D_t = sqrt(mean_p (d(x_i, p) - d(x_j, f(p)))^2): eq. (2)
with alpha = {x_i, x_j} and only the first equation of (1). The second
equation, d(x, y') = d(y, x'), holds for involutions; a translation is none,
and with it even an exact translation of a flat grid would score > 0
(tests/test_scm.py). A point whose
translated position has no sample within half the translation length has no
partner (at the boundary, the image falls off the shape). Only pairs of
each point with its ``knn`` nearest neighbours get a bound (NOTES.md: O(n^2)
translations otherwise; the kernel cannot see far pairs anyway), and the
correspondence of a point is looked for among its own ``knn`` neighbours
(a small translation moves a point next to where it was).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from .._threads import in_blocks
from ..voting.criterion import criterion_deviation


@dataclass(frozen=True, eq=False)
class SymmetryCorrespondence:
    """The SCM of one scale cluster.

    Attributes
    ----------
    points : (m,) sample indices of the scale cluster's points.
    dissimilarity : (m, m) S after the shift and the bounds (inf where unknown).
    affinity : (m, m) C, zero diagonal.
    n_representatives : representatives that updated S.
    """

    points: np.ndarray
    dissimilarity: np.ndarray
    affinity: np.ndarray
    n_representatives: int


@njit(cache=True, inline="always")
def _nearest_offset(O, cand, p, t0, t1, t2, sign):
    """Among p and its neighbours (``cand[p]``, p first), the point nearest to x_p + sign * t.

    ``O[p, c] = X[cand[p, c]] - X[p]`` (three coordinates; 2D ones padded
    with 0, which adds 0 exactly): the offsets are computed once. The
    first of equal distances wins, chosen by selects, not branches: a
    mispredicted branch per candidate kept the searches from overlapping
    (the kernel 1.5x faster so). Returns it and its squared distance.
    """
    kc = O.shape[1]
    best = 0
    best_dd = np.inf
    for c in range(kc):
        v0 = O[p, c, 0] - sign * t0
        v1 = O[p, c, 1] - sign * t1
        v2 = O[p, c, 2] - sign * t2
        dd = 0.0 + v0 * v0 + v1 * v1 + v2 * v2
        closer = dd < best_dd
        best = c if closer else best
        best_dd = dd if closer else best_dd
    return cand[p, best], best_dd


def _translation_bounds(D, idx, X, O, cand, stride):
    out = np.full((cand.shape[0], cand.shape[1] - 1), np.inf)
    in_blocks(_translation_block, cand.shape[0], D, idx, X, O, cand, stride, out)
    return out


@njit(cache=True, nogil=True)
def _translation_block(D, idx, X, O, cand, stride, out, lo, hi):
    m, kc = cand.shape
    for a in range(lo, hi):
        for kk in range(kc - 1):
            b = cand[a, kk + 1]
            if b == a:
                continue
            t0 = X[b, 0] - X[a, 0]
            t1 = X[b, 1] - X[a, 1]
            t2 = X[b, 2] - X[a, 2]
            tt = t0 * t0 + t1 * t1 + t2 * t2
            total = 0.0
            count = 0
            for p in range(0, m, stride):
                best, fd = _nearest_offset(O, cand, p, t0, t1, t2, 1.0)
                # the image must land near a sample (within half the
                # translation): far-off "closest points" are no correspondence.
                # When the search back finds p, its squared distance is fd bit
                # for bit (the same offset negated, and rounding is symmetric),
                # so fd decides before the search back is made
                if fd > 0.25 * tt:
                    continue
                # mutual: p must be the nearest to x_best - t among best and its neighbours
                back, bd = _nearest_offset(O, cand, best, t0, t1, t2, -1.0)
                if back != p or bd > 0.25 * tt:
                    continue
                # how far f (a -> b, p -> f(p)) is from an isometry: |d(a, p) - d(f(a), f(p))|
                dev = D[idx[a], idx[p]] - D[idx[b], idx[best]]
                total += dev * dev
                count += 1
            if count > 0:
                out[a, kk] = np.sqrt(total / count)


@njit(cache=True)
def _finite_max(S):
    """The largest finite entry of S (0 when there is none)."""
    best = -np.inf
    for v in S.ravel():
        if v > best and v < np.inf:
            best = v
    return best if best > -np.inf else 0.0


def translation_bounds(D_local: np.ndarray, X: np.ndarray, knn: int,
                       max_points: int = 128, points=None) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds D_t for each point and its ``knn`` Euclidean neighbours.

    Parameters
    ----------
    D_local : (m, m) intrinsic distances between the points; or, with
        ``points``, the distances between all samples, of which the points
        are ``points`` (read in place: no m x m copy).
    X : (m, d) their positions, d = 2 or 3 (a translation is a rigid map of the embedding).
    knn : neighbours per point.
    max_points : the RMS of eq. (2) runs over every ``ceil(m / max_points)``-th
        point's correspondence only: the cost is otherwise m^2 knn^2 per scale
        (6.2 s of a 26 s run on the 3D scene, 3,000 samples). 128 and 256
        gave the same IoUs on the 3D scene (seeds 0, 1, 2, 5; one figure
        0.63 -> 0.65) at half the cost (TOSCA centaur0: SCM stage 9.6 s ->
        7.1 s, 22 scales).

    Returns
    -------
    nbr : (m, knn) neighbour indices; bound : (m, knn) D_t (inf where no
    mutual correspondence exists).
    """
    m = len(X)
    k = min(knn, m - 1)
    X = np.ascontiguousarray(X, np.float64)
    nbr = cKDTree(X).query(X, k=k + 1)[1][:, 1:].astype(np.int64)
    stride = max(1, -(-m // max_points))
    cand = np.ascontiguousarray(np.concatenate([np.arange(m)[:, None], nbr], axis=1))
    X3 = np.zeros((m, 3))
    X3[:, :X.shape[1]] = X
    offsets = np.ascontiguousarray(X3[cand] - X3[:, None, :])
    idx = np.arange(m, dtype=np.int64) if points is None else np.ascontiguousarray(points, np.int64)
    bound = _translation_bounds(np.ascontiguousarray(D_local), idx, X3, offsets, cand, stride)
    return nbr, bound


def far_translation_bounds(D_local: np.ndarray, X: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """D_t for arbitrary point pairs (any translation length), by k-d tree.

    Mutually closest points of X and X + t, kept when the image lands within
    the median nearest-neighbour spacing of a sample.
    """
    tree = cKDTree(X)
    spacing = float(np.median(tree.query(X, k=2)[0][:, 1]))
    out = np.full(len(pairs), np.inf)
    for k, (a, b) in enumerate(pairs):
        t = X[b] - X[a]
        dist, fwd = tree.query(X + t)
        back = tree.query(X[fwd] - t)[1]
        ok = (back == np.arange(len(X))) & (dist <= spacing)
        if ok.any():
            p = np.flatnonzero(ok)
            out[k] = float(np.sqrt(np.mean((D_local[a, p] - D_local[b, fwd[p]]) ** 2)))
    return out


def set_deviations(D: np.ndarray, voting) -> np.ndarray:
    """Eq. (2)'s D_f of every voted set: how far its map f^{alpha,beta} is from an isometry.

    The RMS over the set's pairs pi of delta(pi) = max(delta(alpha, pi),
    delta(beta, pi)) (:func:`~intrinsym.voting.criterion_deviation`).
    Returns (n_sets,) float64.
    """
    out = np.empty(voting.n_sets)
    for s in range(voting.n_sets):
        sigma_pairs = voting.pairs[voting.set_members[voting.set_ptr[s]:voting.set_ptr[s + 1]]]
        alpha, beta = voting.representatives[s]
        dev = np.maximum(criterion_deviation(D, alpha, sigma_pairs), criterion_deviation(D, beta, sigma_pairs))
        out[s] = float(np.sqrt(np.mean(dev**2)))
    return out


def symmetry_correspondence(D: np.ndarray, positions: np.ndarray, voting, scale_members: np.ndarray, *,
                            sigma: float = 0.01, coverage: float = 0.9, knn: int = 12,
                            translation_bound: bool = True, s_max_samples: int = 0,
                            rng=None, set_deviation=None) -> SymmetryCorrespondence:
    """The SCM of the scale cluster made of the pairs ``voting.pairs[scale_members]``.

    Parameters
    ----------
    D : (n, n) distances between all samples. positions : (n, d) their coordinates.
    voting : the :class:`~intrinsym.voting.Voting` result.
    scale_members : indices into ``voting.pairs`` of the scale cluster Phi_i.
    sigma : Gaussian width of the kernel, relative to S_max (paper: 0.01).
    coverage : a representative counts when more than this share of its set is in Phi_i (paper: 0.9).
    knn : neighbours per point that get a translation bound.
    translation_bound : use the bound (the paper does); off for the ablation.
    s_max_samples : the paper bounds *every* entry by a translation, so its S_max
        (the kernel's unit) includes the large bounds of far translations; with
        bounds for neighbours only, S_max is far smaller and the kernel far
        wider. With s_max_samples > 0, that many random far pairs get their
        bound (:func:`far_translation_bounds`) and S_max is taken over them too
        (0: neighbours only).
    rng : Generator for those random pairs.
    set_deviation : :func:`set_deviations` of ``voting``, when the caller
        builds the SCM of several scales (it does not depend on the scale).
    """
    in_scale = np.zeros(len(voting.pairs), bool)
    in_scale[scale_members] = True
    points = np.unique(voting.pairs[scale_members])
    m = len(points)
    local = np.full(len(D), -1, np.int64)
    local[points] = np.arange(m)
    S = np.full((m, m), np.inf)
    used = 0
    if set_deviation is None:
        set_deviation = set_deviations(D, voting)
    for s in range(voting.n_sets):
        members = voting.set_members[voting.set_ptr[s]:voting.set_ptr[s + 1]]
        if in_scale[members].mean() <= coverage:
            continue
        sigma_pairs = voting.pairs[members]
        d_f = float(set_deviation[s])
        li, lj = local[sigma_pairs[:, 0]], local[sigma_pairs[:, 1]]
        ok = (li >= 0) & (lj >= 0)
        np.minimum.at(S, (li[ok], lj[ok]), d_f)
        np.minimum.at(S, (lj[ok], li[ok]), d_f)
        used += 1
    # whole-matrix operations instead of boolean-mask ones (inf - x = inf and
    # exp(-inf) = 0 leave the unknown entries as they were): the same values,
    # without the m^2 gathers and scatters of S[finite] (m = 3,000 on the largest scales)
    s_min = S.min() if m else np.inf
    if np.isfinite(s_min):
        S -= s_min
    if translation_bound and m > 1:
        nbr, bound = translation_bounds(D, positions[points], knn, points=points)
        rows = np.repeat(np.arange(m), nbr.shape[1])
        cols = nbr.ravel()
        b = bound.ravel()
        np.minimum.at(S, (rows, cols), b)
        np.minimum.at(S, (cols, rows), b)
    np.fill_diagonal(S, 0.0)
    s_max = _finite_max(S)
    if translation_bound and s_max_samples > 0 and m > 2:
        from .._rng import as_generator
        from .maps import sub_distances

        gen = as_generator(rng)
        far = gen.integers(m, size=(s_max_samples, 2))
        far = far[far[:, 0] != far[:, 1]]
        far_b = far_translation_bounds(sub_distances(D, points), positions[points], far)
        if np.isfinite(far_b).any():
            s_max = max(s_max, float(far_b[np.isfinite(far_b)].max()))
    if s_max > 0:
        C = np.exp(-((S / (sigma * s_max)) ** 2))
    else:
        C = np.zeros((m, m))
    np.fill_diagonal(C, 0.0)
    return SymmetryCorrespondence(points=points, dissimilarity=S, affinity=C, n_representatives=used)
