"""Exact inner distances in a polygonal region (2D shapes).

The intrinsic distance of a 2D shape in Xu et al. 2012 (Sec. 3, "Overview:
inner distances for 2D shapes") is the *inner distance* of Ling & Jacobs 2007
(PAMI 29(2)): the length of the shortest path between two points that stays
inside the (closed) region.

For a polygonal region with holes the shortest path is a polyline whose
interior vertices are reflex vertices of the region (interior angle > 180
degrees; with the region on the left of every ring, a right turn). So, with
``R`` the reflex vertices:

1. visibility between nodes (reflex vertices and query points): the open
   segment stays in the closed region;
2. ``G = `` all-pairs shortest paths over the reflex visibility graph
   (Dijkstra, :func:`scipy.sparse.csgraph.shortest_path`);
3. ``A(s, r) = min_{r' visible from s} |s - r'| + G(r', r)``;
4. ``D(s, t) = |s - t|`` if ``t`` is visible from ``s`` (the straight
   segment is then the shortest path), otherwise
   ``min_{r visible from t} A(s, r) + |r - t|`` (evaluated from both ends,
   which makes the matrix symmetric bit for bit).

The result is exact up to floating-point rounding. Steps 1, 3 and 4 are the
hot loops and run in numba (parallel over rows).

Visibility and the polygon's preparation (rings, reflex vertices, the edge grid) are in
:mod:`.visibility2d`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._threads import in_blocks
from .._log import logger
from ..constants import COLLINEAR_RTOL
from ..errors import InputError
from .visibility2d import (_BOX_MARGIN, _as_rings, _extent, _geometry, _inside_all, _vis_cross, _vis_self, _visible,
                           reflex_vertices)

__all__ = ["InnerDistanceSolver", "inner_distance_matrix", "reflex_vertices"]


# ----------------------------------------------------------------------------
# inner distances from visibility (steps 3 and 4)
# ----------------------------------------------------------------------------


@njit(cache=True)
def _first_hop(ptr, nbr, dist, G):
    """A(s, r) = min over visible reflex r' of |s - r'| + G(r', r).  -> (n, R)."""
    n = ptr.shape[0] - 1
    R = G.shape[0]
    A = np.full((n, R), np.inf)
    for s in range(n):
        for kk in range(ptr[s], ptr[s + 1]):
            rp = nbr[kk]
            d0 = dist[kk]
            for r in range(R):
                v = d0 + G[rp, r]
                if v < A[s, r]:
                    A[s, r] = v
    return A


def _rows_kernel(idx, pts, A, ptr, nbr, dist, cone, geo):
    """Distance rows D[idx, :] (:func:`_rows_block` on threads).

    Symmetric by construction: the visibility test always runs from the
    lower-indexed point, and the reflex path term is the minimum over both
    directions, so D[s, t] and D[t, s] come out bit-identical.
    """
    out = np.empty((idx.shape[0], pts.shape[0]))
    in_blocks(_rows_block, idx.shape[0], idx, pts, A, ptr, nbr, dist, cone, geo, out)
    return out


@njit(cache=True, nogil=True)
def _rows_block(idx, pts, A, ptr, nbr, dist, cone, geo, out, lo, hi):
    n = pts.shape[0]
    E = geo[0].shape[0]
    for k in range(lo, hi):
        s = idx[k]
        buf = np.empty(E + 1)
        stamp = np.zeros(E, dtype=np.int64)
        ctr = np.zeros(1, dtype=np.int64)
        for t in range(n):
            if t == s:
                out[k, t] = 0.0
                continue
            i = min(s, t)
            j = max(s, t)
            dx = pts[j, 0] - pts[i, 0]
            dy = pts[j, 1] - pts[i, 1]
            if _visible(pts[i, 0], pts[i, 1], -1, pts[j, 0], pts[j, 1], -1, cone, geo, buf, stamp, ctr):
                # a visible pair's shortest path is the straight segment
                out[k, t] = math.sqrt(dx * dx + dy * dy)
                continue
            best = np.inf
            for kk in range(ptr[t], ptr[t + 1]):
                v = A[s, nbr[kk]] + dist[kk]
                if v < best:
                    best = v
            for kk in range(ptr[s], ptr[s + 1]):
                v = A[t, nbr[kk]] + dist[kk]
                if v < best:
                    best = v
            out[k, t] = best


def _csr_from_mask(vis: np.ndarray, P: np.ndarray, Rv: np.ndarray):
    """Per-row lists of visible reflex vertices with their Euclidean distances."""
    rows, cols = np.nonzero(vis)
    ptr = np.zeros(vis.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=vis.shape[0]), out=ptr[1:])
    d = np.hypot(P[rows, 0] - Rv[cols, 0], P[rows, 1] - Rv[cols, 1])
    return ptr, cols.astype(np.int64), d.astype(np.float64)


def _reflex_apsp(Rv: np.ndarray, vis: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    R = len(Rv)
    if R == 0:
        return np.zeros((0, 0))
    i, j = np.nonzero(np.triu(vis, 1))
    w = np.hypot(Rv[i, 0] - Rv[j, 0], Rv[i, 1] - Rv[j, 1])
    # csgraph drops zero weights as "no edge"; coincident vertices (a hole
    # touching the outer ring) must stay connected.
    w = np.maximum(w, 1e-300)
    g = coo_matrix((w, (i, j)), shape=(R, R)).tocsr()
    G = shortest_path(g, method="D", directed=False)
    G = np.minimum(G, G.T)
    np.fill_diagonal(G, 0.0)
    return np.ascontiguousarray(G)


# ----------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------


class InnerDistanceSolver:
    """Inner distances between fixed points of a polygonal region.

    The precomputation (reflex visibility graph, its all-pairs shortest
    paths, point-to-reflex visibility and the first-hop matrix ``A``) is done
    once here; :meth:`rows` then gives any subset of distance rows, so rows
    can be computed in independent pieces.

    Parameters
    ----------
    region_or_rings : Region2D or list of ndarray
        A :class:`~intrinsym.shapes.Region2D`, or rings ``[outer, *holes]``
        each of shape (k, 2) (orientation is normalised here).
    points : array_like, shape (n, 2)
        Points in the closed region (boundary included), n >= 2.

    Raises
    ------
    InputError
        Points not of shape (n, 2), non-finite, fewer than 2, or outside the
        region (the first such point is named).

    Attributes
    ----------
    points : ndarray, shape (n, 2), read-only
    n : int
    reflex : ndarray, shape (R, 2), read-only
        The graph's bend vertices (see :func:`reflex_vertices`).
    n_reflex : int
    extent : float
        Bounding-box diagonal of the rings.

    Notes
    -----
    Ling & Jacobs 2007; Xu et al. 2012, Sec. 3. The rings are trusted to
    form a valid polygon (a :class:`~intrinsym.shapes.Region2D` is validated
    when built); only orientation is normalised here.

    Cost: (R + n)^2 visibility tests, each touching the boundary edges in
    the grid cells along the segment (a uniform grid of about one cell per
    edge), then min-plus products of O(n R k) and O(n^2 k) for a point that
    sees k reflex vertices. Measured on 2 cores: 500 points in MPEG-7
    silhouettes of 200-700 vertices take 0.03-0.15 s in all.
    """

    def __init__(self, region_or_rings, points):
        rings = _as_rings(region_or_rings)
        P = np.asarray(points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 2:
            raise InputError(f"points: expected an array of shape (n, 2), got shape {P.shape}")
        if len(P) < 2:
            raise InputError(f"points: need at least 2 points, got {len(P)}")
        bad = ~np.isfinite(P).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"point {i} is ({float(P[i, 0])}, {float(P[i, 1])}); expected finite coordinates")
        P = np.ascontiguousarray(P)
        # Work about the bounding-box centre: for a shape far from the origin
        # (relative to its size) the subtraction is exact (Sterbenz) and all
        # later cross products are then accurate to ~eps * extent**2, well
        # inside the collinearity tolerance.
        allv = np.concatenate(rings, axis=0)
        centre = 0.5 * (allv.min(axis=0) + allv.max(axis=0))
        rings = [np.ascontiguousarray(r - centre) for r in rings]
        Pc = np.ascontiguousarray(P - centre)
        self._centre = centre
        self._rings = rings
        self.extent = _extent(rings)
        self._eps = COLLINEAR_RTOL * self.extent
        self._margin = _BOX_MARGIN * self.extent
        self._geo = _geometry(rings, self._eps, self._margin)
        geo = self._geo
        inside = _inside_all(Pc, geo)
        if not inside.all():
            i = int(np.flatnonzero(~inside)[0])
            raise InputError(
                f"point {i} at ({float(P[i, 0])!r}, {float(P[i, 1])!r}) lies outside the region; "
                "expected every point inside the closed region"
            )
        P.setflags(write=False)
        self.points = P
        self._pc = Pc
        self.n = len(P)
        Rv, Rk, cone = reflex_vertices(rings, self._eps, with_cones=True)
        reflex = Rv + centre
        reflex.setflags(write=False)
        self.reflex = reflex
        self.n_reflex = len(Rv)
        self._cone = cone
        if len(Rv):
            vis_rr = _vis_self(Rv, Rk, cone, geo)
            vis_pr = _vis_cross(Pc, np.full(self.n, -1, np.int64), Rv, Rk, cone, geo)
        else:
            vis_rr = np.zeros((0, 0), bool)
            vis_pr = np.zeros((self.n, 0), bool)
        self._G = _reflex_apsp(Rv, vis_rr)
        self._ptr, self._nbr, self._dist = _csr_from_mask(vis_pr, Pc, Rv)
        self._A = _first_hop(self._ptr, self._nbr, self._dist, self._G) if len(Rv) else np.zeros((self.n, 0))
        logger.debug("inner distance: %d edges, %d reflex vertices, %d points, %.1f reflex seen per point",
                     len(geo[0]), self.n_reflex, self.n, len(self._nbr) / max(self.n, 1))

    def rows(self, idx) -> np.ndarray:
        """Distance rows for a subset of the points.

        Parameters
        ----------
        idx : array_like of int, shape (m,)
            Point indices in ``[0, n)``.

        Returns
        -------
        ndarray, shape (m, n), float64
            ``out[k, t]`` = inner distance between point ``idx[k]`` and point
            ``t``. Entries equal the corresponding ones of :meth:`matrix`
            bit for bit, whatever subset they are computed in.
        """
        ix = np.asarray(idx)
        if ix.ndim == 0:
            ix = ix.reshape(1)
        if ix.ndim != 1 or (ix.size and not np.issubdtype(ix.dtype, np.integer)):
            raise InputError(f"row indices: expected a 1-D array of integers, got {ix.dtype} of shape {ix.shape}")
        ix = ix.astype(np.int64)
        if ix.size and (ix.min() < 0 or ix.max() >= self.n):
            bad = ix[(ix < 0) | (ix >= self.n)][0]
            raise InputError(f"row index {int(bad)} is out of range; expected 0 <= index < {self.n}")
        if ix.size == 0:
            return np.empty((0, self.n))
        out = _rows_kernel(ix, self._pc, self._A, self._ptr, self._nbr, self._dist, self._cone, self._geo)
        if not np.isfinite(out).all():
            logger.warning("inner distance: %d pairs found no path (degenerate polygon?)",
                           int((~np.isfinite(out)).sum()))
        return out

    def matrix(self) -> np.ndarray:
        """All-pairs inner distances.

        Returns
        -------
        ndarray, shape (n, n), float64
            Symmetric (``min(D, D.T)``, a no-op since rows are symmetric by
            construction), exact zero diagonal.
        """
        D = self.rows(np.arange(self.n))
        D = np.minimum(D, D.T)
        np.fill_diagonal(D, 0.0)
        return D


def inner_distance_matrix(rings, points) -> np.ndarray:
    """All-pairs inner distances between points of a polygonal region.

    Parameters
    ----------
    rings : list of ndarray, each shape (k, 2), or a Region2D
        Outer ring (counter-clockwise) then holes (clockwise); orientation is
        normalised if it is the other way.
    points : array_like, shape (n, 2)
        Points inside the closed region.

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric, zero diagonal; ``D[i, j]`` is the length of the shortest
        path from point i to point j inside the region (Ling & Jacobs 2007).
    """
    return InnerDistanceSolver(rings, points).matrix()
