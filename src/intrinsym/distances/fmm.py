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
from numba import njit, prange

#: Measured on TOSCA and PSB meshes against exact MMP (BENCHMARKS.md): going
#: from 0 to 1 lowered the worst error by about a third, at no cost.
DEFAULT_REACH = 1.0


@njit(cache=True, inline="always")
def _push(keys, vals, size, key, val):
    if size >= keys.shape[0]:
        nk = np.empty(2 * keys.shape[0])
        nv = np.empty(2 * keys.shape[0], np.int64)
        nk[:size] = keys[:size]
        nv[:size] = vals[:size]
        keys, vals = nk, nv
    i = size
    keys[i] = key
    vals[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= key:
            break
        keys[i] = keys[p]
        vals[i] = vals[p]
        i = p
    keys[i] = key
    vals[i] = val
    return keys, vals, size + 1


@njit(cache=True, inline="always")
def _pop(keys, vals, size):
    key0 = keys[0]
    val0 = vals[0]
    size -= 1
    key = keys[size]
    val = vals[size]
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
        vals[i] = vals[c]
        i = c
    if size > 0:
        keys[i] = key
        vals[i] = val
    return key0, val0, size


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
def _march(faces, len2, vf_ptr, vf_idx, free, reach, source, targets, n_distinct_targets):
    n_vertices = free.shape[0]
    d = np.full(n_vertices, np.inf)
    accepted = np.zeros(n_vertices, np.bool_)
    pending = np.zeros(n_vertices, np.bool_)
    for t in targets:
        pending[t] = True
    keys = np.empty(8 * n_vertices + 16)
    vals = np.empty(8 * n_vertices + 16, np.int64)
    size = 0
    d[source] = 0.0
    keys, vals, size = _push(keys, vals, size, 0.0, source)
    remaining = n_distinct_targets
    while size > 0:
        key, u, size = _pop(keys, vals, size)
        if accepted[u] or key > d[u]:
            continue
        accepted[u] = True
        if pending[u]:
            pending[u] = False
            remaining -= 1
            if remaining == 0:
                break
        du = d[u]
        for k in range(vf_ptr[u], vf_ptr[u + 1]):
            f = vf_idx[k]
            iu = 0
            if faces[f, 1] == u:
                iu = 1
            elif faces[f, 2] == u:
                iu = 2
            for step in range(1, 3):
                iw = (iu + step) % 3
                ix = 3 - iu - iw
                w = faces[f, iw]
                if accepted[w]:
                    continue
                x = faces[f, ix]
                # len2[f, k] is the squared length of the edge opposite corner k
                uw2 = len2[f, ix]
                nd = du + np.sqrt(uw2)
                if accepted[x]:
                    c = _point_source_update(len2[f, iw], uw2, len2[f, iu], du, d[x], free[u], free[x], reach)
                    if c < nd:
                        nd = c
                if nd < d[w]:
                    d[w] = nd
                    keys, vals, size = _push(keys, vals, size, nd, w)
    out = np.empty(targets.shape[0])
    for i in range(targets.shape[0]):
        out[i] = d[targets[i]]
    return out


@njit(cache=True, parallel=True)
def fmm_distance_rows(faces, len2, vf_ptr, vf_idx, free, reach, sources, targets):
    """Distances from each of ``sources`` to each of ``targets`` (vertex ids).

    Parameters
    ----------
    faces : (F, 3) int64 triangles.
    len2 : (F, 3) float64, squared length of the edge opposite each corner.
    vf_ptr, vf_idx : CSR vertex-to-face incidence (see :func:`vertex_faces`).
    free : (V,) bool, interior vertices with angle sum <= 2 pi (:func:`free_vertices`).
    reach : how far beside a free vertex (in edge lengths) a point-source
        update may pass; 0 gives the strict update, 1 is the default
        (:data:`DEFAULT_REACH`).
    sources, targets : int64 vertex ids.

    Returns
    -------
    (len(sources), len(targets)) float64; inf where a target is unreachable
    (another component).
    """
    out = np.empty((sources.shape[0], targets.shape[0]))
    n_distinct = np.unique(targets).shape[0]
    for i in prange(sources.shape[0]):
        out[i] = _march(faces, len2, vf_ptr, vf_idx, free, reach, sources[i], targets, n_distinct)
    return out


def vertex_faces(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR incidence: the faces of vertex v are ``idx[ptr[v]:ptr[v+1]]``."""
    flat = np.ascontiguousarray(faces, dtype=np.int64).ravel()
    counts = np.bincount(flat, minlength=n_vertices)
    ptr = np.zeros(n_vertices + 1, np.int64)
    np.cumsum(counts, out=ptr[1:])
    idx = (np.argsort(flat, kind="stable") // 3).astype(np.int64)
    return ptr, idx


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
