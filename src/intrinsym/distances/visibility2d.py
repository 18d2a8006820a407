"""Visibility inside a polygonal region with holes: the predicates the inner distance stands on.

A segment is visible when it stays in the closed region (:mod:`.inner2d`, step 1). Visibility is
robust for image-traced polygons (many collinear vertices, segments that graze reflex vertices or
run along edges): a segment is visible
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

from ..constants import COLLINEAR_RTOL
from ..errors import InputError

__all__ = ["reflex_vertices"]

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
