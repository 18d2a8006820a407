"""Fast marching with point-source triangle updates (array core, numba).

A Dijkstra-ordered front over mesh vertices (Kimmel & Sethian 1998) in which
a vertex ``c`` of a triangle ``(a, b, c)`` with ``a`` and ``b`` accepted is
updated from the *virtual point source* ``S`` that the two known distances
place in the triangle's unfolded plane (``|S - a| = d_a``, ``|S - b| = d_b``,
``S`` on the far side of ``ab``): ``d_c = |S - c|`` when the segment ``S c``
crosses ``ab``, else the Dijkstra edge update. The classic planar-wave
update assumes a straight front; the point-source one is exact for a flat
unfolding of a single source, which is why its error is several times lower
on real meshes (measured in BENCHMARKS.md against exact MMP).

All geometry enters as per-face squared edge lengths, so the core is
intrinsic: it never looks at vertex coordinates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._threads import in_blocks

#: Measured on TOSCA and PSB meshes against exact MMP (BENCHMARKS.md): going
#: from 0 to 1 lowered the worst error by about a third, at no cost.
DEFAULT_REACH = 1.0


@njit(cache=True, inline="always")
def _sift_up(keys, verts, pos, i):
    key = keys[i]
    v = verts[i]
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= key:
            break
        keys[i] = keys[p]
        verts[i] = verts[p]
        pos[verts[i]] = i
        i = p
    keys[i] = key
    verts[i] = v
    pos[v] = i


@njit(cache=True, inline="always")
def _pop(keys, verts, pos, size):
    """Remove and return the vertex of smallest key from the indexed heap."""
    v0 = verts[0]
    pos[v0] = -1
    size -= 1
    if size == 0:
        return v0, size
    key = keys[size]
    v = verts[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and keys[c + 1] < keys[c]:
            c += 1
        if keys[c] >= key:
            break
        keys[i] = keys[c]
        verts[i] = verts[c]
        pos[verts[i]] = i
        i = c
    keys[i] = key
    verts[i] = v
    pos[v] = i
    return v0, size


@njit(cache=True, inline="always")
def _point_source_update(ab2, ac2, bc2, da, db, free_a, free_b, reach):
    """Distance at c from the virtual source fixed by (da, db); inf if not applicable.

    When the segment S -> c misses the edge ab, the geodesic passes beside a
    (or b). If that vertex is *free* (interior, angle sum <= 2 pi) a straight
    path beside it exists in the unfolding and ``|S - c|`` is kept, within
    ``reach`` edge lengths; beside a saddle or boundary vertex the path must
    bend there, which the Dijkstra edge update covers.
    """
    L = np.sqrt(ab2)
    cx = (ac2 - bc2 + ab2) / (2.0 * L)
    cy2 = ac2 - cx * cx
    if cy2 <= 0.0:
        return np.inf
    cy = np.sqrt(cy2)
    sx = (da * da - db * db + ab2) / (2.0 * L)
    sy2 = da * da - sx * sx
    if sy2 < 0.0:
        return np.inf
    sy = -np.sqrt(sy2)
    # where the straight segment S -> c crosses the line through a and b
    xi = sx + (-sy / (cy - sy)) * (cx - sx)
    if xi < 0.0 and not (free_a and xi > -reach * L):
        return np.inf
    if xi > L and not (free_b and xi < (1.0 + reach) * L):
        return np.inf
    return np.sqrt((cx - sx) ** 2 + (cy - sy) ** 2)


@njit(cache=True)
def _march(inc_ptr, inc_w, inc_l2, free, reach, source, targets, n_distinct_targets):
    n_vertices = free.shape[0]
    d = np.full(n_vertices, np.inf)
    accepted = np.zeros(n_vertices, np.bool_)
    pending = np.zeros(n_vertices, np.bool_)
    for t in targets:
        pending[t] = True
    # an indexed heap (decrease-key): each vertex is in it at most once
    keys = np.empty(n_vertices)
    verts = np.empty(n_vertices, np.int64)
    pos = np.full(n_vertices, -1, np.int64)
    d[source] = 0.0
    keys[0] = 0.0
    verts[0] = source
    pos[source] = 0
    size = 1
    remaining = n_distinct_targets
    while size > 0:
        u, size = _pop(keys, verts, pos, size)
        accepted[u] = True
        if pending[u]:
            pending[u] = False
            remaining -= 1
            if remaining == 0:
                break
        du = d[u]
        fu = free[u]
        for k in range(inc_ptr[u], inc_ptr[u + 1]):
            # the face's two other corners w0, w1 and its squared sides |u w0|, |u w1|, |w0 w1|
            for side in range(2):
                w = inc_w[k, side]
                if accepted[w]:
                    continue
                x = inc_w[k, 1 - side]
                uw2 = inc_l2[k, side]
                nd = du + np.sqrt(uw2)
                if accepted[x]:
                    c = _point_source_update(inc_l2[k, 1 - side], uw2, inc_l2[k, 2], du, d[x],
                                             fu, free[x], reach)
                    if c < nd:
                        nd = c
                if nd < d[w]:
                    d[w] = nd
                    i = pos[w]
                    if i < 0:
                        i = size
                        size += 1
                    keys[i] = nd
                    verts[i] = w
                    _sift_up(keys, verts, pos, i)
    out = np.empty(targets.shape[0])
    for i in range(targets.shape[0]):
        out[i] = d[targets[i]]
    return out


def fmm_distance_rows(inc_ptr, inc_w, inc_l2, free, reach, sources, targets, *, threads=None):
    """Distances from each of ``sources`` to each of ``targets`` (vertex ids).

    Parameters
    ----------
    inc_ptr, inc_w, inc_l2 : the corner incidence of the triangles, from
        :func:`corner_incidence`.
    free : (V,) bool, interior vertices with angle sum <= 2 pi (:func:`free_vertices`).
    reach : how far beside a free vertex (in edge lengths) a point-source
        update may pass; 0 gives the strict update, 1 is the default
        (:data:`DEFAULT_REACH`).
    sources, targets : int64 vertex ids.

    Returns
    -------
    (len(sources), len(targets)) float64; inf where a target is unreachable
    (another component).
    threads : threads marching at once (default: :func:`~intrinsym._threads.default_threads`).
    """
    out = np.empty((sources.shape[0], targets.shape[0]))
    n_distinct = np.unique(targets).shape[0]
    in_blocks(_march_rows, sources.shape[0], inc_ptr, inc_w, inc_l2, free, float(reach), sources, targets,
              n_distinct, out, threads=threads)
    return out


@njit(cache=True, nogil=True)
def _march_rows(inc_ptr, inc_w, inc_l2, free, reach, sources, targets, n_distinct, out, lo, hi):
    for i in range(lo, hi):
        out[i] = _march(inc_ptr, inc_w, inc_l2, free, reach, sources[i], targets, n_distinct)


def corner_incidence(faces: np.ndarray, len2: np.ndarray, n_vertices: int):
    """Per-vertex list of its corners, laid out for the marching loop.

    Entry ``k`` in ``ptr[u]:ptr[u+1]`` is one face around ``u``: ``w[k]`` its two
    other vertices, ``l2[k]`` the squared sides ``|u w0|, |u w1|, |w0 w1|``.
    Contiguous per vertex, so the hot loop reads memory in order.

    Returns
    -------
    ptr : (V+1,) int64. w : (3F, 2) int64. l2 : (3F, 3) float64.
    """
    F = np.ascontiguousarray(faces, dtype=np.int64)
    L2 = np.asarray(len2, np.float64)
    corner = np.repeat(np.arange(3)[None], len(F), axis=0).ravel()
    owner = F.ravel()
    fidx = np.repeat(np.arange(len(F)), 3)
    k1, k2 = (corner + 1) % 3, (corner + 2) % 3
    w = np.stack([F[fidx, k1], F[fidx, k2]], axis=1)
    # |u w0| is opposite corner k2, |u w1| opposite k1, |w0 w1| opposite the corner itself
    l2 = np.stack([L2[fidx, k2], L2[fidx, k1], L2[fidx, corner]], axis=1)
    order = np.argsort(owner, kind="stable")
    ptr = np.zeros(n_vertices + 1, np.int64)
    np.cumsum(np.bincount(owner, minlength=n_vertices), out=ptr[1:])
    return ptr, np.ascontiguousarray(w[order]), np.ascontiguousarray(l2[order])


def opposite_edge_lengths2(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) squared length of the edge opposite each corner of each face."""
    p = vertices[faces]
    return np.stack(
        [
            np.sum((p[:, 2] - p[:, 1]) ** 2, axis=1),
            np.sum((p[:, 0] - p[:, 2]) ** 2, axis=1),
            np.sum((p[:, 1] - p[:, 0]) ** 2, axis=1),
        ],
        axis=1,
    )


def free_vertices(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) bool: interior vertices whose angle sum is at most 2 pi.

    Geodesics never pass through a saddle (angle sum > 2 pi) or boundary
    vertex's interior side as straight lines; they may bend there.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    p = V[F]
    angle_sum = np.zeros(len(V))
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        na = np.linalg.norm(a, axis=1)
        nb = np.linalg.norm(b, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.einsum("ij,ij->i", a, b) / (na * nb)
        np.add.at(angle_sum, F[:, k], np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), -1.0, 1.0)))
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    boundary = np.zeros(len(V), bool)
    boundary[uniq[count != 2].ravel()] = True
    return (angle_sum <= 2.0 * np.pi + 1e-9) & ~boundary
