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

Visibility is robust for image-traced polygons (many collinear vertices,
segments that graze reflex vertices or run along edges): a segment is visible
iff no boundary edge crosses it *properly* and, after splitting it at every
boundary vertex lying on it, the midpoint of every piece lies in the closed
region. Every predicate asks whether a point lies within
``eps = COLLINEAR_RTOL * extent`` of a line (each cross product is compared
with eps times the length of the vector spanning the line), so the tests are
consistent with one another (:data:`intrinsym.constants.COLLINEAR_RTOL`).
The computation runs about the bounding-box centre, which keeps the
arithmetic error far below eps even for shapes far from the origin.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._threads import in_blocks
from .._log import logger
from ..constants import COLLINEAR_RTOL
from ..errors import InputError

__all__ = ["InnerDistanceSolver", "inner_distance_matrix", "reflex_vertices"]

# Bounding-box culling margin, relative to the extent. Only an optimisation:
# it is much wider than any tolerance used by the predicates.
_BOX_MARGIN = 1e-6
# Grid cells per boundary edge for the edge lookup of the visibility test.
_GRID_DENSITY = 1.0


# ----------------------------------------------------------------------------
# numba kernels
# ----------------------------------------------------------------------------


# Geometry bundle passed to the kernels, built by _geometry:
#   geo = (ax, ay, bx, by, elen, cell_ptr, cell_edges, fpar, ipar)
# edges e run from (ax[e], ay[e]) to (bx[e], by[e]) with length elen[e]; a
# uniform grid lists the edges near each cell (cell = iy * nx + ix),
# fpar = (gx, gy, h, eps, margin), ipar = (nx, ny). The grid only prunes:
# every predicate is evaluated exactly as it would be over all edges.
#
# Tolerance: every predicate is "is this point within eps of that line",
# eps = COLLINEAR_RTOL * extent, a length. Each cross product is compared with
# eps times the length of the vector that spans the line, so the on-segment,
# proper-crossing, on-edge and cone tests all agree with each other; mixing
# tolerances of different scales lets a segment slip past a vertex that its
# midpoint test then finds "on the boundary".


@njit(cache=True, inline="always")
def _sgn(v, tol):
    if v > tol:
        return 1
    if v < -tol:
        return -1
    return 0


@njit(cache=True, inline="always")
def _clampi(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(cache=True, inline="always")
def _row_span(px, py, qx, qy, iy, gx, gy, h, nx, margin):
    """Grid columns in row iy met by the segment p-q widened by ``margin``.

    The segment points within ``margin`` (in y) of the row's slab span an
    x-interval; widened by ``margin`` it covers every cell of the row that
    the margin-box around the segment touches.
    """
    ya = max(min(py, qy), gy + iy * h - margin)
    yb = min(max(py, qy), gy + (iy + 1) * h + margin)
    xl = min(px, qx) - margin
    xh = max(px, qx) + margin
    dy = qy - py
    lo = xl
    hi = xh
    if dy != 0.0 and ya <= yb:
        s = (qx - px) / dy
        xa = px + (ya - py) * s
        xb = px + (yb - py) * s
        lo = max(min(xa, xb) - margin, xl)
        hi = min(max(xa, xb) + margin, xh)
    ix0 = _clampi(int(math.floor((lo - gx) / h)), 0, nx - 1)
    ix1 = _clampi(int(math.floor((hi - gx) / h)), 0, nx - 1)
    return ix0, ix1


@njit(cache=True, inline="always")
def _row_range(py, qy, gy, h, ny, margin):
    iy0 = _clampi(int(math.floor((min(py, qy) - margin - gy) / h)), 0, ny - 1)
    iy1 = _clampi(int(math.floor((max(py, qy) + margin - gy) / h)), 0, ny - 1)
    return iy0, iy1


@njit(cache=True)
def _build_grid(ax, ay, bx, by, gx, gy, h, nx, ny, margin):
    """CSR lists of the edges whose margin-widened segment meets each cell."""
    ncell = nx * ny
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for rep in range(2):
        if rep == 1:
            for c in range(ncell):
                counts[c + 1] += counts[c]
            cell_edges = np.empty(counts[ncell], dtype=np.int64)
            fill = counts[:-1].copy()
        for e in range(ax.shape[0]):
            iy0, iy1 = _row_range(ay[e], by[e], gy, h, ny, margin)
            for iy in range(iy0, iy1 + 1):
                ix0, ix1 = _row_span(ax[e], ay[e], bx[e], by[e], iy, gx, gy, h, nx, margin)
                for ix in range(ix0, ix1 + 1):
                    c = iy * nx + ix
                    if rep == 0:
                        counts[c + 1] += 1
                    else:
                        cell_edges[fill[c]] = e
                        fill[c] += 1
    return counts, cell_edges


@njit(cache=True)
def _in_closed(mx, my, geo, stamp, ctr):
    """Point in the closed region: within eps of an edge, or odd crossing number.

    The ray goes in +x, so only the cells of the point's row from its column
    on can hold edges it crosses.
    """
    ax, ay, bx, by, elen, cptr, cedge, fpar, ipar = geo
    gx, gy, h, eps, margin = fpar[0], fpar[1], fpar[2], fpar[3], fpar[4]
    nx, ny = ipar[0], ipar[1]
    ctr[0] += 1
    cur = ctr[0]
    iy = _clampi(int(math.floor((my - gy) / h)), 0, ny - 1)
    ix0 = _clampi(int(math.floor((mx - margin - gx) / h)), 0, nx - 1)
    inside = False
    for ix in range(ix0, nx):
        c = iy * nx + ix
        for kk in range(cptr[c], cptr[c + 1]):
            e = cedge[kk]
            if stamp[e] == cur:
                continue
            stamp[e] = cur
            x0 = ax[e]
            y0 = ay[e]
            x1 = bx[e]
            y1 = by[e]
            ex = x1 - x0
            ey = y1 - y0
            cr = ex * (my - y0) - ey * (mx - x0)
            tl = eps * elen[e]
            if abs(cr) <= tl:
                d = (mx - x0) * ex + (my - y0) * ey
                if d >= -tl and d <= ex * ex + ey * ey + tl:
                    return True
            if (y0 > my) != (y1 > my):
                xi = x0 + (my - y0) * ex / ey
                if mx < xi:
                    inside = not inside
    return inside


@njit(cache=True, inline="always")
def _cone(k, dx, dy, cone, tol):
    """Where direction (dx, dy) leaves a strictly reflex vertex: -1 outside, 1 inside, 0 along an edge.

    ``cone[k] = (ax, ay, bx, by)``: vectors to the previous and next vertex.
    The region's exterior near a reflex vertex is the convex wedge spanned
    by them. ``tol = eps * |(dx, dy)|``: "along an edge" means the neighbour
    vertex is within eps of the segment's line.
    """
    c1 = cone[k, 0] * dy - cone[k, 1] * dx
    c2 = dx * cone[k, 3] - dy * cone[k, 2]
    if c1 > tol and c2 > tol:
        return -1
    if c1 < -tol or c2 < -tol:
        return 1
    return 0


@njit(cache=True)
def _visible(px, py, pk, qx, qy, qk, cone, geo, buf, stamp, ctr):
    """Does the segment p-q lie in the closed region?

    ``pk``/``qk``: row of ``cone`` when the endpoint is a strictly reflex
    vertex, else -1. ``buf`` (float, >= number of edges), ``stamp`` (int,
    one per edge) and ``ctr`` (int, length 1) are per-thread scratch.
    """
    ax, ay, bx, by, elen, cptr, cedge, fpar, ipar = geo
    gx, gy, h, eps, margin = fpar[0], fpar[1], fpar[2], fpar[3], fpar[4]
    nx, ny = ipar[0], ipar[1]
    dx = qx - px
    dy = qy - py
    L2 = dx * dx + dy * dy
    if L2 == 0.0:
        return True
    Ld = math.sqrt(L2)
    tol = eps * Ld  # cross(q - p, v - p) within this: v is within eps of the line
    t_eps = eps / Ld  # a vertex within eps of an endpoint is that endpoint
    # Without any boundary contact the segment is wholly interior (both ends
    # are in the region); contact forces the piecewise midpoint test. At a
    # reflex endpoint the local cone settles the contact with the vertex itself.
    touch = False
    p_self = False
    q_self = False
    if pk >= 0:
        c = _cone(pk, dx, dy, cone, tol)
        if c < 0:
            return False
        p_self = c > 0
    if qk >= 0:
        c = _cone(qk, -dx, -dy, cone, tol)
        if c < 0:
            return False
        q_self = c > 0
    ctr[0] += 1
    cur = ctr[0]
    ns = 0
    n0 = 0
    n1 = 0
    iy0, iy1 = _row_range(py, qy, gy, h, ny, margin)
    for iy in range(iy0, iy1 + 1):
        ix0, ix1 = _row_span(px, py, qx, qy, iy, gx, gy, h, nx, margin)
        for ix in range(ix0, ix1 + 1):
            c = iy * nx + ix
            for kk in range(cptr[c], cptr[c + 1]):
                e = cedge[kk]
                if stamp[e] == cur:
                    continue
                stamp[e] = cur
                x0 = ax[e]
                y0 = ay[e]
                x1 = bx[e]
                y1 = by[e]
                o1 = dx * (y0 - py) - dy * (x0 - px)
                o2 = dx * (y1 - py) - dy * (x1 - px)
                s1 = _sgn(o1, tol)
                s2 = _sgn(o2, tol)
                if s1 * s2 < 0:
                    ex = x1 - x0
                    ey = y1 - y0
                    te = eps * elen[e]
                    s3 = _sgn(ex * (py - y0) - ey * (px - x0), te)
                    s4 = _sgn(ex * (qy - y0) - ey * (qx - x0), te)
                    if s3 * s4 < 0:
                        return False
                    if s3 == 0 or s4 == 0:
                        touch = True  # an endpoint lies on this edge's interior
                if s1 == 0:
                    # Each vertex starts exactly one edge: every vertex is seen once.
                    t = ((x0 - px) * dx + (y0 - py) * dy) / L2
                    if t > -t_eps and t < 1.0 + t_eps:
                        if t <= t_eps:
                            n0 += 1
                        elif t >= 1.0 - t_eps:
                            n1 += 1
                        else:
                            touch = True
                            buf[ns] = t
                            ns += 1
    # A reflex endpoint meets itself once; anything more is real contact.
    if n0 > 0 and not (p_self and n0 == 1):
        touch = True
    if n1 > 0 and not (q_self and n1 == 1):
        touch = True
    if not touch:
        return True
    # insertion sort: ns is almost always 0-2
    for i in range(1, ns):
        v = buf[i]
        j = i - 1
        while j >= 0 and buf[j] > v:
            buf[j + 1] = buf[j]
            j -= 1
        buf[j + 1] = v
    prev = 0.0
    for k in range(ns + 1):
        cur_t = buf[k] if k < ns else 1.0
        if cur_t > prev:
            tm = 0.5 * (prev + cur_t)
            if not _in_closed(px + tm * dx, py + tm * dy, geo, stamp, ctr):
                return False
        prev = cur_t
    return True


@njit(cache=True)
def _vis_cross(P, Pk, Q, Qk, cone, geo):
    """Visibility between every point of P (m,2) and every point of Q (k,2)."""
    m = P.shape[0]
    k = Q.shape[0]
    E = geo[0].shape[0]
    out = np.zeros((m, k), dtype=np.bool_)
    for i in range(m):
        buf = np.empty(E + 1)
        stamp = np.zeros(E, dtype=np.int64)
        ctr = np.zeros(1, dtype=np.int64)
        for j in range(k):
            out[i, j] = _visible(P[i, 0], P[i, 1], Pk[i], Q[j, 0], Q[j, 1], Qk[j], cone, geo, buf, stamp, ctr)
    return out


@njit(cache=True)
def _vis_self(P, Pk, cone, geo):
    """Symmetric visibility among the points of P (m,2); each pair tested once."""
    m = P.shape[0]
    E = geo[0].shape[0]
    out = np.zeros((m, m), dtype=np.bool_)
    for i in range(m):
        buf = np.empty(E + 1)
        stamp = np.zeros(E, dtype=np.int64)
        ctr = np.zeros(1, dtype=np.int64)
        out[i, i] = True
        for j in range(i + 1, m):
            v = _visible(P[i, 0], P[i, 1], Pk[i], P[j, 0], P[j, 1], Pk[j], cone, geo, buf, stamp, ctr)
            out[i, j] = v
            out[j, i] = v
    return out


@njit(cache=True)
def _inside_all(P, geo):
    E = geo[0].shape[0]
    out = np.zeros(P.shape[0], dtype=np.bool_)
    for i in range(P.shape[0]):
        stamp = np.zeros(E, dtype=np.int64)
        ctr = np.zeros(1, dtype=np.int64)
        out[i] = _in_closed(P[i, 0], P[i, 1], geo, stamp, ctr)
    return out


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



# ----------------------------------------------------------------------------
# geometry preparation
# ----------------------------------------------------------------------------


def _signed_area(ring: np.ndarray) -> float:
    x = ring[:, 0] - ring[:, 0].mean()
    y = ring[:, 1] - ring[:, 1].mean()
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _as_rings(region_or_rings) -> list[np.ndarray]:
    """Rings as float64 arrays, outer counter-clockwise and holes clockwise."""
    rings = getattr(region_or_rings, "rings", region_or_rings)
    if isinstance(rings, np.ndarray):
        rings = [rings]
    out = []
    for i, r in enumerate(rings):
        a = np.asarray(r, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 2 or len(a) < 3:
            raise InputError(f"ring {i}: expected an array of shape (k, 2) with k >= 3, got shape {a.shape}")
        if not np.isfinite(a).all():
            raise InputError(f"ring {i}: has non-finite coordinates; expected finite numbers")
        if len(a) > 1 and np.all(a[0] == a[-1]):
            a = a[:-1]
        ccw = i == 0
        if (_signed_area(a) > 0) != ccw:
            a = a[::-1]
        out.append(np.ascontiguousarray(a))
    if not out:
        raise InputError("expected at least one ring (the outer boundary), got none")
    return out


def _extent(rings) -> float:
    allv = np.concatenate(rings, axis=0)
    return float(np.hypot(*(allv.max(axis=0) - allv.min(axis=0))))


def reflex_vertices(rings, eps: float | None = None, *, with_cones: bool = False):
    """Vertices at which shortest paths may bend.

    Parameters
    ----------
    rings : list of (k, 2) arrays, outer counter-clockwise, holes clockwise.
    eps : distance under which a vertex counts as on the line through its
        neighbours (default ``COLLINEAR_RTOL * extent``).
    with_cones : also return the cone data used by the visibility test.

    Returns
    -------
    ndarray, shape (R, 2)
        Strictly reflex vertices (right turns), plus the vertices whose turn
        is within ``eps`` of straight but not exactly straight: keeping those
        as nodes means a path bending at a barely reflex vertex is never lost
        to the tolerance of the visibility predicates, while exactly collinear
        vertices (the bulk of a pixel contour's straight runs) never are bend
        points and are left out.
    kind : ndarray of int64, shape (R,)  (only with ``with_cones``)
        Row into ``cones`` for strictly reflex vertices, -1 for nearly
        straight ones.
    cones : ndarray, shape (R, 4)  (only with ``with_cones``)
        ``(prev - v, next - v)`` for each vertex.
    """
    rings = [np.asarray(r, dtype=np.float64) for r in rings]
    if eps is None:
        eps = COLLINEAR_RTOL * _extent(rings)
    verts, kinds, cones = [], [], []
    for r in rings:
        prev = np.roll(r, 1, axis=0)
        nxt = np.roll(r, -1, axis=0)
        a = r - prev
        b = nxt - r
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        # |cross| / |next - prev| is the distance of the vertex from its chord
        tol = eps * np.hypot(*(nxt - prev).T)
        strict = cross < -tol
        keep = strict | ((np.abs(cross) <= tol) & (cross != 0.0))
        verts.append(r[keep])
        kinds.append(strict[keep])
        cones.append(np.hstack([prev - r, nxt - r])[keep])
    V = np.ascontiguousarray(np.concatenate(verts, axis=0))
    if not with_cones:
        return V
    strict = np.concatenate(kinds)
    kind = np.where(strict, np.arange(len(V)), -1).astype(np.int64)
    return V, kind, np.ascontiguousarray(np.concatenate(cones, axis=0))


def _edges(rings):
    a = np.concatenate(rings, axis=0)
    b = np.concatenate([np.roll(r, -1, axis=0) for r in rings], axis=0)
    return (np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(a[:, 1]),
            np.ascontiguousarray(b[:, 0]), np.ascontiguousarray(b[:, 1]))


def _geometry(rings, eps: float, margin: float, density: float = _GRID_DENSITY):
    """The kernels' geometry bundle: edges plus a uniform grid over them."""
    ax, ay, bx, by = _edges(rings)
    elen = np.hypot(bx - ax, by - ay)
    E = len(ax)
    allv = np.concatenate(rings, axis=0)
    lo = allv.min(axis=0) - 2 * margin
    hi = allv.max(axis=0) + 2 * margin
    W, H = hi - lo
    h = float(np.sqrt(W * H / max(density * E, 1.0)))
    nx = int(max(1, min(np.ceil(W / h), 4 * E)))
    ny = int(max(1, min(np.ceil(H / h), 4 * E)))
    h = float(max(W / nx, H / ny))
    cptr, cedge = _build_grid(ax, ay, bx, by, float(lo[0]), float(lo[1]), h, nx, ny, margin)
    fpar = np.array([lo[0], lo[1], h, eps, margin], dtype=np.float64)
    ipar = np.array([nx, ny], dtype=np.int64)
    return (ax, ay, bx, by, elen, cptr, cedge, fpar, ipar)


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
