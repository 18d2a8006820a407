"""Distances over a surface plus bridges (pre-processing, paper Sec. 7).

A fused mesh (:mod:`intrinsym.shapes.prepare`) is its surface plus straight
bridges between pairs of surface points. A shortest path between two
samples either stays on the surface, or it first reaches some bridge end p
over the surface, goes from bridge end to bridge end (over bridges and over
the surface between them) to some end q, and reaches the other sample from q
over the surface. So with the surface distances among the samples S and
the bridge ends E (one distance computation with E as extra sources, inf
between parts), the distances of the bridged surface are exact:

    C = closure of the E x E surface distances and the bridges (Floyd-Warshall, scipy)
    D'(x, y) = min(D(x, y), min_{p, q in E} D(x, p) + C(p, q) + D(q, y))

computed as two min-plus products (n x E x E, then n x n x E). This module
only takes arrays, so any surface distance (exact, fast marching, heat)
gets the same treatment.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .._threads import in_blocks

__all__ = ["bridge_closure", "bridged_distances"]


def _min_plus(A, B):
    """(A min-plus B)[i, j] = min_k A[i, k] + B[k, j]."""
    out = np.full((A.shape[0], B.shape[1]), np.inf)
    in_blocks(_min_plus_rows, A.shape[0], A, B, out)
    return out


@nb.njit(cache=True, nogil=True)
def _min_plus_rows(A, B, out, lo, hi):
    n, e = A.shape
    m = B.shape[1]
    for i in range(lo, hi):
        for k in range(e):
            a = A[i, k]
            if a == np.inf:
                continue
            for j in range(m):
                v = a + B[k, j]
                if v < out[i, j]:
                    out[i, j] = v



def bridge_closure(D_ends: np.ndarray, ends: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Shortest distances among bridge ends over the surface and the bridges.

    Parameters
    ----------
    D_ends : (E, E) surface distances among the ends (inf between parts).
    ends : (B, 2) int64, each bridge's two ends (indices into D_ends).
    length : (B,) the bridges' lengths.
    """
    G = np.array(D_ends, dtype=np.float64)
    a, b = np.asarray(ends[:, 0], np.int64), np.asarray(ends[:, 1], np.int64)
    w = np.asarray(length, np.float64)
    # several bridges may share ends: keep the shortest
    np.minimum.at(G, (a, b), w)
    np.minimum.at(G, (b, a), w)
    np.fill_diagonal(G, 0.0)
    from scipy.sparse.csgraph import csgraph_from_dense, shortest_path

    # inf marks no edge, so that bridges of length 0 stay edges
    return shortest_path(csgraph_from_dense(G, null_value=np.inf), method="FW", directed=False)


def bridged_distances(D: np.ndarray, n: int, ends: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Distances among the first ``n`` nodes of ``D`` once paths may take bridges.

    Parameters
    ----------
    D : (n + E, n + E) symmetric surface distances: the samples first, then
        the bridge ends (inf between parts).
    n : number of samples.
    ends : (B, 2) int64 bridge ends, as indices ``0 .. E-1`` of the ends.
    length : (B,) bridge lengths.

    Returns the (n, n) distances of the bridged surface.
    """
    D = np.asarray(D, np.float64)
    if D.shape[0] == n or not len(length):
        return np.array(D[:n, :n])
    C = bridge_closure(D[n:, n:], ends, length)
    to_ends = _min_plus(np.ascontiguousarray(D[:n, n:]), C)
    through = _min_plus(to_ends, np.ascontiguousarray(D[n:, :n]))
    return np.minimum(D[:n, :n], through)
