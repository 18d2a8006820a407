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
from numba import njit

from .._threads import in_blocks


@njit(cache=True, inline="always")
def _passes(a1, b1, a2, b2, eps, tol):
    """Both equations of (1), |a1 - b1| and |a2 - b2| within tolerance: branch-free (``&``), as the
    callers' loops test many of them in a row and a branch per test was a coin toss for the predictor."""
    return (abs(a1 - b1) < eps * max(a1, b1) + tol) & (abs(a2 - b2) < eps * max(a2, b2) + tol)


@njit(cache=True)
def _window(a, eps, tol):
    """A range of b holding every b with ``|a - b| < eps * max(a, b) + tol``, a little wider.

    For b >= a the inequality is b (1 - eps) < a + tol, for b < a it is
    b > a (1 - eps) - tol (any signs). The ends are widened by a relative
    1e-9 so that rounding, in them or in the test, cannot drop a b; the
    exact test follows.
    """
    if eps >= 1.0:
        return -np.inf, np.inf
    slack = 1e-9 * (abs(a) + abs(tol)) + 1e-300
    return a * (1.0 - eps) - tol - slack, (a + tol) / (1.0 - eps) + slack


@njit(cache=True)
def _scan_row(D, rx, rxp, order, vals, rxo, i, eps, tol, min_width, out, k, fill):
    """Pairs (i, j > i) passing (1) against the pair with rows ``rx``, ``rxp``.

    Without ``fill``: how many pass (1), the width not checked (an upper
    bound of the row's pairs). With ``fill``: those that also have
    d(i, j) >= ``min_width``, written from ``out[k]``, and their count.

    The first equation, d(x, i) = d(x', j), holds only for j whose d(x', j)
    is within a window around d(x, i): ``vals`` (= ``rxp[order]``, sorted)
    gives them by two binary searches, and only they are tested in full
    (``rxo = rx[order]``: the window's values are read in sequence). A
    window holds a few percent of the samples (TOSCA centaur0, 3,000
    samples), where the scan over all j > i tested half of them (half of a
    window passes the first equation: the test is branch-free). D[i, j], a read far from the
    two rows (a cache miss each: 3/4 of the scan's time), is read once, by
    the filling pass.
    """
    a = rx[i]
    if not np.isfinite(a):  # |inf - b| < eps max + tol never holds (inf < inf, nan)
        return 0
    ai = rxp[i]
    lo, hi = _window(a, eps, tol)
    start = _bisect(vals, lo, False)
    stop = _bisect(vals, hi, True)
    c = 0
    for t in range(start, stop):
        j = order[t]
        b1 = vals[t]
        b2 = rxo[t]
        ok = (j > i) & _passes(a, b1, b2, ai, eps, tol)
        if not fill:
            c += ok
        elif ok and D[i, j] >= min_width:
            out[k + c, 0] = i
            out[k + c, 1] = j
            c += 1
    if fill and c > 1:
        _sort_column(out, k, k + c, 1)  # in order of j, as the scan over j gave them
    return c


# Hand-written searchsorted and sort: numba's own took ~5 s of a fresh install's compiling (issue 19).
@njit(cache=True)
def _bisect(vals, x, right):
    """``np.searchsorted(vals, x, side="right" if right else "left")`` for a sorted ``vals`` without NaN."""
    lo = 0
    hi = vals.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if vals[mid] < x or (right and vals[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _sort_column(a, start, stop, col):
    """Sort ``a[start:stop, col]`` in place (Shell sort, Ciura's gaps; the rows' values are distinct)."""
    gaps = (39365, 17495, 7775, 3455, 1536, 701, 301, 132, 57, 23, 10, 4, 1)  # Ciura, then x 2.25
    n = stop - start
    for gap in gaps:
        if gap >= n:
            continue
        for i in range(start + gap, stop):
            v = a[i, col]
            j = i
            while j - start >= gap and a[j - gap, col] > v:
                a[j, col] = a[j - gap, col]
                j -= gap
            a[j, col] = v


@njit(cache=True)
def _count_rows(D, x, xp, eps, tol, order, vals, rxo):
    n = D.shape[0]
    counts = np.zeros(n, np.int64)
    rx = D[x]
    rxp = D[xp]
    dummy = np.empty((0, 2), np.int64)
    for i in range(n):
        counts[i] = _scan_row(D, rx, rxp, order, vals, rxo, i, eps, tol, 0.0, dummy, 0, False)
    return counts


@njit(cache=True, nogil=True)
def _fill_rows(D, x, xp, eps, tol, min_width, order, vals, rxo, offsets, out, kept, lo, hi):
    """Rows ``lo <= i < hi``: each row's pairs from ``out[offsets[i]]`` (room for the upper bound), their count in ``kept``."""
    rx = D[x]
    rxp = D[xp]
    for i in range(lo, hi):
        kept[i] = _scan_row(D, rx, rxp, order, vals, rxo, i, eps, tol, min_width, out, offsets[i], True)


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
    eps, tol = float(eps_d), float(tol)
    order = np.argsort(D[xp], kind="stable")
    vals = np.ascontiguousarray(D[xp][order])
    rxo = np.ascontiguousarray(D[x][order])
    counts = _count_rows(D, x, xp, eps, tol, order, vals, rxo)
    offsets = np.zeros(len(counts), np.int64)
    np.cumsum(counts[:-1], out=offsets[1:])
    room = np.empty((int(counts.sum()), 2), np.int64)
    kept = np.zeros(len(counts), np.int64)
    in_blocks(_fill_rows, len(counts), D, x, xp, eps, tol, float(min_width), order, vals, rxo, offsets, room, kept)
    # each row's kept pairs, packed in row order
    start = np.repeat(offsets - (np.cumsum(kept) - kept), kept)
    return room[start + np.arange(len(start))]


@njit(cache=True)
def _filter(D, cand, x, xp, eps, tol):
    keep = np.zeros(cand.shape[0], np.bool_)
    for k in range(cand.shape[0]):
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


@njit(cache=True)
def _deviation(D, x, xp, pairs):
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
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


def _consistency(D, pairs, eps, tol):
    """The pairwise agreement under (1) of ``pairs`` (m, 2) and its row sums: (A (m, m) bool, degree (m,))."""
    m = pairs.shape[0]
    A = np.empty((m, m), np.bool_)
    degree = np.empty(m, np.int64)
    in_blocks(_consistency_rows, m, D, pairs[:, 0].copy(), pairs[:, 1].copy(), eps, tol, A, degree)
    return A, degree


@njit(cache=True, nogil=True)
def _consistency_rows(D, first, second, eps, tol, A, degree, lo, hi):
    # Every row in full, though (1) is symmetric in its two pairs (for a
    # symmetric D) and the upper triangle would do: the mirrored write
    # A[b, a] touched a new cache line per test and the triangle left one
    # thread three quarters of the work. Each row gathers its four distances
    # first, then tests them (branch-free). Returns A and its row sums
    # (the peel's degrees, counted here while the row is in cache).
    m = first.shape[0]
    for a in range(lo, hi):
        rx = D[first[a]]
        rxp = D[second[a]]
        g1 = np.empty(m)
        g2 = np.empty(m)
        g3 = np.empty(m)
        g4 = np.empty(m)
        for b in range(m):
            i = first[b]
            j = second[b]
            g1[b] = rx[i]
            g2[b] = rxp[j]
            g3[b] = rx[j]
            g4[b] = rxp[i]
        row = A[a]
        for b in range(m):
            row[b] = _passes(g1[b], g2[b], g3[b], g4[b], eps, tol)
        row[a] = False
        c = 0
        for b in range(m):
            c += row[b]
        degree[a] = c


def _peel(A, rho, degree=None):
    """:func:`_peel_from` the degrees of ``A`` (its row sums, counted here unless given)."""
    degree = A.sum(axis=1, dtype=np.int64) if degree is None else degree.copy()
    return _peel_from(A, float(rho), degree)


@njit(cache=True)
def _peel_from(A, rho, degree):
    """Remove the least consistent pair until every pair agrees with rho of the rest.

    The least consistent is the lowest index among the smallest degrees
    (``np.argmin``'s first minimum; a removed pair's degree is set far
    above any other). Each removal subtracts its row from every degree and
    looks for the next minimum over all pairs: two straight passes, three
    times faster than one pass over the pairs left with the branches to skip
    the removed (16 -> 5 ms per voted set of 3,000 pairs on TOSCA centaur0).
    """
    m = A.shape[0]
    alive = np.ones(m, np.bool_)
    if m <= 1:
        return alive
    removed = np.int64(1) << 40  # above any degree minus the m decrements it may still get
    left = m
    worst = np.argmin(degree)
    while left > 1:
        if degree[worst] >= rho * (left - 1):
            break
        alive[worst] = False
        row = A[worst]  # A is symmetric: read the row, not the column
        for b in range(m):
            degree[b] -= row[b]
        degree[worst] = removed
        left -= 1
        worst = np.argmin(degree)
    return alive


def consistent_core(D, sigma: np.ndarray, *, eps_d: float, tol: float = 0.0, min_agreement: float = 0.9,
                    max_pairs: int = 3000, first=None) -> np.ndarray:
    """The largest mostly mutually consistent subset of ``sigma`` (a boolean mask).

    Pairs of one intrinsic isometry satisfy (1) with each other (Lemma 1), so
    they form a near-clique of the graph "satisfies (1) with"; a voted set
    that mixes symmetries, or adds pairs that only share a bottleneck
    distance with alpha and beta, does not. Peeling the least consistent pair
    until each agrees with ``min_agreement`` of the others keeps the densest
    part (the k-core idea; cf. Leordeanu & Hebert 2005 for the same view of
    correspondence sets). Only the ``max_pairs`` pairs first in the order
    ``first`` (default: as given) enter, to bound the m^2 matrix.
    """
    keep = np.zeros(len(sigma), bool)
    if len(sigma) == 0:
        return keep
    idx = np.arange(len(sigma)) if first is None else np.asarray(first)
    idx = idx[:max_pairs]
    A, degree = _consistency(D, np.ascontiguousarray(sigma[idx], np.int64), float(eps_d), float(tol))
    keep[idx[_peel(A, min_agreement, degree)]] = True
    return keep


def as_partial_map(D, sigma: np.ndarray, alpha, beta, *, eps_d: float, tol: float = 0.0,
                   min_agreement: float = 0.9) -> np.ndarray:
    """Reduce a voted set to a consistent partial involution.

    Sec. 6 reads a supporting set as the self-map f^{alpha,beta}; a map gives
    each point one image. A set can however be *degenerate*: when x and x'
    reach the rest of the shape through one bottleneck (a stem, a limb's
    root) at equal distance, (1) reduces to "y and y' are equidistant from
    the bottleneck", which thousands of unrelated pairs satisfy; it can also
    mix two symmetries that both hold alpha and beta. So: (a) keep the
    consistent core (:func:`consistent_core`): the pairs of a true involution
    all satisfy (1) with each other (Lemma 1), those of a degenerate set
    mostly do not; (b) greedy one-to-one matching over the core, best pairs
    first (smallest max(delta(alpha, pi), delta(beta, pi))).

    Measured on the figures' mirror symmetry in the earlier three-figure
    scene of constant-width boxes (500 samples): the voted set held 75 of the 84 true mirror pairs among 2,422;
    greedy matching followed by a 0.5 agreement filter kept 24 pairs, 13 of
    them true and none from the other two figures.
    """
    if len(sigma) == 0:
        return sigma
    dev = np.maximum(criterion_deviation(D, alpha, sigma), criterion_deviation(D, beta, sigma))
    order = np.argsort(dev, kind="stable")
    core = consistent_core(D, sigma, eps_d=eps_d, tol=tol, min_agreement=min_agreement, first=order)
    order = order[core[order]]
    keep = _greedy_matching(np.ascontiguousarray(sigma, np.int64), order, len(D))
    return np.ascontiguousarray(sigma[np.sort(keep)])
