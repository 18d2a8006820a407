"""The distance-based symmetry criterion (1) of Sec. 3, over all pairs at once.

Two pairs {x, x'} and {y, y'} pass when

    d(x, y) = d(x', y')   AND   d(x, y') = d(y, x'),

each "=" meaning ``|a - b| < eps_d * max(a, b) + tol`` (Sec. 4: "each
distance difference is less than eps_d of the maximum of the two compared
distances"; ``tol`` is an optional absolute floor, 0 in the paper).
Swapping the labels inside either pair gives the same two equations, so one
test covers every ordering.

The kernels read only the two rows ``D[x]`` and ``D[x']``: for a candidate
{y, y'} = {i, j}, d(x, i), d(x', j), d(x, j), d(x', i) are all in them.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _passes(a1, b1, a2, b2, eps, tol):
    return (abs(a1 - b1) < eps * max(a1, b1) + tol) and (abs(a2 - b2) < eps * max(a2, b2) + tol)


@njit(cache=True, parallel=True)
def _count_rows(D, x, xp, eps, tol, min_width):
    n = D.shape[0]
    counts = np.zeros(n, np.int64)
    rx = D[x]
    rxp = D[xp]
    for i in prange(n):
        c = 0
        for j in range(i + 1, n):
            if D[i, j] < min_width:
                continue
            if _passes(rx[i], rxp[j], rx[j], rxp[i], eps, tol):
                c += 1
        counts[i] = c
    return counts


@njit(cache=True, parallel=True)
def _fill_rows(D, x, xp, eps, tol, min_width, offsets, out):
    n = D.shape[0]
    rx = D[x]
    rxp = D[xp]
    for i in prange(n):
        k = offsets[i]
        for j in range(i + 1, n):
            if D[i, j] < min_width:
                continue
            if _passes(rx[i], rxp[j], rx[j], rxp[i], eps, tol):
                out[k, 0] = i
                out[k, 1] = j
                k += 1


def pairs_satisfying(D: np.ndarray, pair, *, eps_d: float, tol: float = 0.0, min_width: float = 0.0) -> np.ndarray:
    """All pairs {i, j} (i < j) that satisfy criterion (1) with ``pair``.

    Parameters
    ----------
    D : (n, n) float64 symmetric distance matrix (C-contiguous).
    pair : (x, x') sample indices.
    eps_d : relative tolerance of each equality (paper: 0.03).
    tol : absolute floor added to each tolerance (paper: 0).
    min_width : only pairs with d(i, j) >= min_width are considered (the
        guard against near-identity pairs).

    Returns
    -------
    (k, 2) int64, rows (i, j) with i < j, in lexicographic order.
    """
    x, xp = int(pair[0]), int(pair[1])
    counts = _count_rows(D, x, xp, float(eps_d), float(tol), float(min_width))
    offsets = np.zeros(len(counts), np.int64)
    np.cumsum(counts[:-1], out=offsets[1:])
    out = np.empty((int(counts.sum()), 2), np.int64)
    _fill_rows(D, x, xp, float(eps_d), float(tol), float(min_width), offsets, out)
    return out


@njit(cache=True, parallel=True)
def _filter(D, cand, x, xp, eps, tol):
    keep = np.zeros(cand.shape[0], np.bool_)
    for k in prange(cand.shape[0]):
        i = cand[k, 0]
        j = cand[k, 1]
        keep[k] = _passes(D[x, i], D[xp, j], D[x, j], D[xp, i], eps, tol)
    return keep


def filter_satisfying(D, candidates: np.ndarray, pair, *, eps_d: float, tol: float = 0.0) -> np.ndarray:
    """The rows of ``candidates`` ((k, 2) pairs) that satisfy criterion (1) with ``pair``."""
    if len(candidates) == 0:
        return candidates
    keep = _filter(D, np.ascontiguousarray(candidates, np.int64), int(pair[0]), int(pair[1]),
                   float(eps_d), float(tol))
    return candidates[keep]


@njit(cache=True, parallel=True)
def _deviation(D, x, xp, pairs):
    out = np.empty(pairs.shape[0])
    for k in prange(pairs.shape[0]):
        i = pairs[k, 0]
        j = pairs[k, 1]
        out[k] = max(abs(D[x, i] - D[xp, j]), abs(D[x, j] - D[xp, i]))
    return out


def criterion_deviation(D: np.ndarray, pair, pairs: np.ndarray) -> np.ndarray:
    """delta(pair, pi) of Sec. 6 for every pi in ``pairs``: the larger of the two differences of (1).

    delta({x, x'}, {y, y'}) = max(|d(x, y) - d(x', y')|, |d(x, y') - d(y, x')|);
    like the criterion it does not depend on the labelling inside either pair.
    """
    if len(pairs) == 0:
        return np.empty(0)
    return _deviation(D, int(pair[0]), int(pair[1]), np.ascontiguousarray(pairs, np.int64))


@njit(cache=True)
def _agreement(D, pairs, eps, tol):
    m = pairs.shape[0]
    count = np.zeros(m, np.int64)
    for a in range(m):
        x = pairs[a, 0]
        xp = pairs[a, 1]
        for b in range(a + 1, m):
            i = pairs[b, 0]
            j = pairs[b, 1]
            if _passes(D[x, i], D[xp, j], D[x, j], D[xp, i], eps, tol):
                count[a] += 1
                count[b] += 1
    return count


@njit(cache=True)
def _greedy_matching(pairs, order, n):
    used = np.zeros(n, np.bool_)
    keep = np.empty(len(order), np.int64)
    m = 0
    for k in order:
        i = pairs[k, 0]
        j = pairs[k, 1]
        if not used[i] and not used[j]:
            used[i] = True
            used[j] = True
            keep[m] = k
            m += 1
    return keep[:m]


def as_partial_map(D, sigma: np.ndarray, alpha, beta, *, eps_d: float, tol: float = 0.0,
                   min_agreement: float = 0.5) -> np.ndarray:
    """Reduce a voted set to a consistent partial involution.

    Sec. 6 reads a supporting set as the self-map f^{alpha,beta}; a map gives
    each point one image. A set can however be *degenerate*: when x and x'
    reach the rest of the shape through one bottleneck (a stem, a limb's
    root) at equal distance, (1) reduces to "y and y' are equidistant from
    the bottleneck", which thousands of unrelated pairs satisfy. So: (a)
    greedy one-to-one matching, best pairs first (smallest max(delta(alpha,
    pi), delta(beta, pi))); (b) keep the matched pairs that satisfy (1) with
    at least ``min_agreement`` of the others -- the pairs of a true involution
    all do (Lemma 1), those of a degenerate set mostly do not.
    """
    if len(sigma) == 0:
        return sigma
    dev = np.maximum(criterion_deviation(D, alpha, sigma), criterion_deviation(D, beta, sigma))
    order = np.argsort(dev, kind="stable")
    keep = _greedy_matching(np.ascontiguousarray(sigma, np.int64), order, len(D))
    matched = np.ascontiguousarray(sigma[np.sort(keep)])
    if len(matched) < 3:
        return matched
    agree = _agreement(D, matched, float(eps_d), float(tol))
    return matched[agree >= min_agreement * (len(matched) - 1)]
