"""Farthest-point selection over a candidate set (array core, numba)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _fps(points, n, first):
    m, d = points.shape
    chosen = np.empty(n, np.int64)
    dist2 = np.full(m, np.inf)
    chosen[0] = first
    current = first
    for k in range(1, n):
        best = -1.0
        best_i = 0
        for i in range(m):
            s = 0.0
            for c in range(d):
                t = points[i, c] - points[current, c]
                s += t * t
            if s < dist2[i]:
                dist2[i] = s
            if dist2[i] > best:
                best = dist2[i]
                best_i = i
        chosen[k] = best_i
        current = best_i
    return chosen


def farthest_point_sampling(points: np.ndarray, n: int, first: int = 0) -> np.ndarray:
    """Indices of ``n`` points chosen greedily, each farthest from those before.

    Parameters
    ----------
    points : (m, d) float array of candidates.
    n : number to choose, 1 <= n <= m.
    first : index of the first choice (the caller draws it from its rng).

    Returns
    -------
    (n,) int64 array of distinct indices into ``points``.

    Euclidean distances: for samples of a surface this is the usual choice
    (Poisson-disk sampling in MeshLab, which the paper used, is Euclidean too);
    it only under-samples where two sheets of the surface nearly touch.
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if not 1 <= n <= len(pts):
        raise ValueError(f"cannot choose {n} of {len(pts)} candidates")
    return _fps(pts, int(n), int(first))


@njit(cache=True)
def _fps_matrix(D, first):
    m = D.shape[0]
    order = np.empty(m, np.int64)
    dist = D[first].copy()
    order[0] = first
    for k in range(1, m):
        best_i = 0
        for i in range(m):
            if dist[i] > dist[best_i]:
                best_i = i
        order[k] = best_i
        for i in range(m):
            if D[best_i, i] < dist[i]:
                dist[i] = D[best_i, i]
    return order


def farthest_point_order(D: np.ndarray, first: int = 0) -> np.ndarray:
    """All indices of a distance matrix in farthest-point order (the metric of ``D``, not Euclidean).

    Like :func:`farthest_point_sampling`, each next index is the farthest
    from those before (the lowest index among ties), starting at ``first``.
    """
    return _fps_matrix(np.ascontiguousarray(D, dtype=np.float64), int(first))
