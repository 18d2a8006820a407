"""Over-segmenting a mesh by the minima rule: part boundaries along concave creases.

The minima rule (Hoffman & Richards 1984) puts part boundaries where the
surface's minimum principal curvature has its negative minima; the paper
over-segments with "any shape segmentation method based on the minima rule
[Shamir 2008]" (Sec. 7). Here it is the marker watershed of Page, Koschan &
Abidi 2003 (a minima-rule segmentation by fast-marching watersheds) on a
mesh's vertex graph:

1. the concavity of vertex v is ``c(v) = max(0, -k_min(v)) * sqrt(A)``,
   ``k_min`` the minimum principal curvature (libigl's quadric fit over a
   ring of ``radius * sqrt(A)``), ``A`` the surface's area: a number without
   units, so a shape and its copy scaled by 10 segment alike;
2. the markers are the connected regions of ``c <= depth`` of at least
   ``min_area * A``: the convex or mildly curved pieces between creases;
3. the rest of the surface is flooded from the markers in increasing order
   of ``c`` (a priority flood), so the segments meet on the creases' ridges.

The over-segmentation is meant to be finer than the parts a person would
name (lower legs apart from thighs, thighs with the hips): the snapping
(:mod:`.snap`) keeps a segment boundary only where a symmetry's own
boundary comes near it.
"""

from __future__ import annotations

import heapq
import logging

import numpy as np
import scipy.sparse as sp
from numba import njit

from ..shapes.mesh import _face_areas, _unique_edges
from scipy.sparse.csgraph import connected_components

__all__ = ["MINIMA_DEPTH", "MINIMA_MIN_AREA", "MINIMA_RADIUS", "concavity", "flood", "mesh_segments",
           "vertex_areas"]

logger = logging.getLogger("intrinsym")

#: Curvature neighbourhood, in units of sqrt(area): 2% (5-6 mean edges on TOSCA's 50k-vertex
#: meshes, 2 on SHREC'07's 6k) smooths the triangulation's noise and keeps finger-wide creases.
MINIMA_RADIUS = 0.02
#: Concavity above which a vertex is on a crease: k_min < -0.7 / sqrt(A). Chosen by looking at
#: the segments of the tuning meshes (docs/decisions.md): 2.0 left the legs of TOSCA michael0
#: with the torso, 0.7 cuts knees and the waist.
MINIMA_DEPTH = 0.7
#: Smallest marker, as a share of the area: smaller flat pockets between creases are flooded.
MINIMA_MIN_AREA = 0.002
#: libigl's k-ring radius (in mean edges) is kept within these: below 2 the quadric fit is noise,
#: above 12 it costs seconds on 50k vertices.
_RING = (2, 12)


def vertex_areas(faces: np.ndarray, face_areas: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) float64: a third of the area of each face a vertex is a corner of (0 for a vertex in none)."""
    return np.bincount(np.asarray(faces).ravel(), np.repeat(np.asarray(face_areas) / 3.0, 3), minlength=n_vertices)


def concavity(vertices: np.ndarray, faces: np.ndarray, *, radius: float = MINIMA_RADIUS) -> np.ndarray:
    """(V,) float64: each vertex's concavity ``max(0, -k_min) * sqrt(area)`` (0 where the fit fails).

    ``k_min`` is libigl's ``principal_curvature`` (a quadric fitted over the
    vertex's k-ring, k = ``radius * sqrt(area)`` in mean edge lengths, within
    2-12), with the sign of outward normals: a concave crease has
    ``k_min < 0``.
    """
    V = np.ascontiguousarray(vertices, np.float64)
    F = np.ascontiguousarray(faces, np.int64)
    return _concavity(V, F, _unique_edges(F), float(_face_areas(V, F).sum()), radius)


def _concavity(V, F, edges, area, radius):
    import igl

    mean_edge = float(np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1).mean())
    ring = int(np.clip(round(radius * np.sqrt(area) / mean_edge), *_RING))
    _, _, _, k_min, bad = igl.principal_curvature(V, F, radius=ring)
    c = np.nan_to_num(np.maximum(0.0, -np.asarray(k_min)) * np.sqrt(area), nan=0.0, posinf=0.0)
    if len(bad):
        c[np.asarray(bad, np.int64)] = 0.0
    return c


def flood(adjacency: sp.csr_matrix, height: np.ndarray, markers: np.ndarray) -> np.ndarray:
    """Marker watershed on a graph: every node takes the label of the marker that reaches it lowest.

    Parameters
    ----------
    adjacency : (n, n) sparse, symmetric; only its pattern is used.
    height : (n,) float, the relief (ridges are boundaries).
    markers : (n,) int, a label >= 0 on the marker nodes, -1 elsewhere.

    Returns
    -------
    (n,) int64: each node's label; nodes no marker reaches keep -1. Ties are
    broken by node index, so the result is deterministic.
    """
    A = sp.csr_matrix(adjacency)
    return _flood(A.indptr.astype(np.int64), A.indices.astype(np.int64), np.asarray(height, np.float64),
                  np.asarray(markers, np.int64).copy())


@njit(cache=True)
def _flood(indptr, indices, height, out):  # pragma: no cover - compiled
    # a priority flood: the lowest (height, node) first, each node labelled once
    heap = [(0.0, np.int64(0), np.int64(0))]
    heap.pop()
    for v in range(len(out)):
        if out[v] >= 0:
            for k in range(indptr[v], indptr[v + 1]):
                u = indices[k]
                if out[u] < 0:
                    heap.append((height[u], u, out[v]))
    heapq.heapify(heap)
    while len(heap) > 0:
        _, u, label = heapq.heappop(heap)
        if out[u] >= 0:
            continue
        out[u] = label
        for k in range(indptr[u], indptr[u + 1]):
            w = indices[k]
            if out[w] < 0:
                heapq.heappush(heap, (height[w], w, label))
    return out


def mesh_segments(vertices, faces, *, radius: float = MINIMA_RADIUS, depth: float = MINIMA_DEPTH,
                  min_area: float = MINIMA_MIN_AREA) -> np.ndarray:
    """(V,) int64: a minima-rule over-segmentation of a triangle mesh, one segment label per vertex.

    Segments are numbered 0, 1, ... in the order of their first vertex;
    vertices in no face get -1, as do those of a component without a marker
    (a piece wholly concave or smaller than ``min_area``), which then form
    one segment of their own per component. See the module's docstring for
    the method and the parameters' units.
    """
    V = np.ascontiguousarray(vertices, np.float64)
    F = np.ascontiguousarray(faces, np.int64)
    n = len(V)
    e = _unique_edges(F)
    face_area = _face_areas(V, F)
    c = _concavity(V, F, e, float(face_area.sum()), radius)
    adjacency = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                              shape=(n, n)).tocsr()
    vertex_area = vertex_areas(F, face_area, n)
    flat = c <= depth
    keep = flat[e[:, 0]] & flat[e[:, 1]]
    flat_graph = sp.coo_matrix((np.ones(int(keep.sum())), (e[keep, 0], e[keep, 1])), shape=(n, n))
    n_regions, region = connected_components(flat_graph, directed=False)
    region_area = np.bincount(region[flat], vertex_area[flat], minlength=n_regions)
    big = region_area >= min_area * face_area.sum()
    markers = np.where(flat & big[region], region, -1)
    labels = flood(adjacency, c, markers)
    # a component no marker reached (all crease, or tiny) is one segment of its own
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    _, comp = connected_components(adjacency, directed=False)
    orphan = used & (labels < 0)
    labels[orphan] = labels.max(initial=-1) + 1 + comp[orphan]
    labels[~used] = -1
    # number the segments by first vertex
    seen = labels[labels >= 0]
    ids, first = np.unique(seen, return_index=True)
    lut = np.full(int(labels.max(initial=-1)) + 1, -1, np.int64)
    lut[ids[np.argsort(first)]] = np.arange(len(ids))
    out = np.where(labels >= 0, lut[np.maximum(labels, 0)], -1).astype(np.int64)
    logger.debug("minima rule: %d segments on %d vertices (ring radius %.3g sqrt(A), depth %.3g)",
                 int(out.max(initial=-1)) + 1, n, radius, depth)
    return out
