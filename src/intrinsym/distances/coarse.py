"""Fast marching on a coarser copy of the mesh, its resolution set by the sample count (issue 19).

The distances are only needed between the samples, and a front marching over a mesh far finer
than the samples' spacing spends its time on detail the matrix does not see: on TOSCA michael0
(52,565 vertices) with 3,000 samples, fast marching took 36 s on 2 cores. Method ``"fmm-coarse"``
marches on a copy simplified to :data:`VERTICES_PER_SAMPLE` vertices per sample (at least
:data:`MIN_VERTICES`) by quadric edge
collapse (Garland & Heckbert 1997; the ``fast-simplification`` package, the one pyvista uses), with
each sample moved to the closest point of the copy. Against fast marching on the full mesh, 40
rows of 3,000 samples (docs/decisions.md, "fmm on a coarser mesh"): mean 0.03-0.06%, max
0.27-0.44% of the largest distance on michael0, cat0 and a KIDS mesh, 3-4x faster.

The copy is used only where it is safe: the mesh must have :data:`MIN_REDUCTION` times the vertices asked for,
and the copy the same connected parts, the same Euler characteristic (no handle closed or
opened), no edge in more than two faces, no face of zero area, and no sample moved by more than
:data:`MAX_MOVE` of the bounding box's diagonal; otherwise the full mesh is marched (and the log
says why). Everything but the distances (samples, labels, outputs) stays on the input mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._log import logger

#: vertices of the coarse copy per sample (15,000 for the default 3,000 samples)
VERTICES_PER_SAMPLE = 5
#: the fewest vertices of a copy: coarser, its own discretisation shows (a 600-vertex copy of a sphere,
#: 5 per sample of 120: 2.4% of pi at most against great circles, where the full 2,562 give 1.5%)
MIN_VERTICES = 10_000
#: a mesh is coarsened only when it has this many times the copy's vertices (TOSCA cat0, 27,894 -> 15,000
#: at 3,000 samples: 1.9x faster, 0.29% of L_X from fast marching on the full mesh at most)
MIN_REDUCTION = 1.5
#: the farthest a sample may move onto the copy, as a share of the bounding box's diagonal
MAX_MOVE = 0.01
#: candidate faces per sample for its closest point (nearest by centroid)
_CANDIDATES = 16
#: how far inside its face a moved sample is put (barycentric floor): a sample on an edge or a
#: vertex would make a degenerate triangle when it is inserted
_INSIDE = 0.01


@dataclass(frozen=True)
class Surface:
    """A triangle mesh as the distance solvers read it."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def mean_edge_length(self) -> float:
        """As :attr:`intrinsym.shapes.Mesh.mean_edge_length`."""
        from ..shapes.mesh import _mean_edge_length, _unique_edges

        return _mean_edge_length(np.asarray(self.vertices, np.float64), _unique_edges(np.asarray(self.faces)))


def _topology(V: np.ndarray, F: np.ndarray):
    """(connected parts, Euler characteristic, largest number of faces on one edge) of the used vertices."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    used = np.unique(F)
    edges = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique_edges, per_edge = np.unique(edges, axis=0, return_counts=True)
    graph = coo_matrix((np.ones(len(unique_edges)), (unique_edges[:, 0], unique_edges[:, 1])), shape=(len(V), len(V)))
    parts = connected_components(graph, directed=False)[1][used]
    return len(np.unique(parts)), len(used) - len(unique_edges) + len(F), int(per_edge.max())


def _closest_points(V: np.ndarray, F: np.ndarray, P: np.ndarray):
    """Each point's closest point on the mesh (V, F) among its nearest faces by centroid: (points, faces, distances)."""
    from scipy.spatial import cKDTree
    from trimesh.triangles import closest_point

    k = min(_CANDIDATES, len(F))
    _, cand = cKDTree(V[F].mean(axis=1)).query(P, k=k)
    cand = cand.reshape(len(P), k)
    near = closest_point(V[F[cand.ravel()]], np.repeat(P, k, axis=0)).reshape(len(P), k, 3)
    dist = np.linalg.norm(near - P[:, None], axis=2)
    best = dist.argmin(axis=1)
    rows = np.arange(len(P))
    return near[rows, best], cand[rows, best].astype(np.int64), dist[rows, best]


def coarse_mesh(mesh, samples, per_sample: float = VERTICES_PER_SAMPLE):
    """A simplified copy of ``mesh`` and ``samples`` moved onto it, or None where the full mesh is to
    be marched (too coarse already, or the copy failed a check of the module's docstring).

    Returns ``(Surface, Samples)``: the samples' faces and barycentric coordinates are those on the copy.
    """
    import fast_simplification
    from trimesh.triangles import points_to_barycentric

    from ..sampling import Samples

    V = np.asarray(mesh.vertices, np.float64)
    F = np.asarray(mesh.faces, np.int64)
    target = max(int(per_sample * len(samples)), MIN_VERTICES)
    if len(V) < MIN_REDUCTION * target:
        return None
    # (writable copies: the extension refuses read-only arrays)
    Vc, Fc = fast_simplification.simplify(V.copy(), F.copy(), target_reduction=1.0 - target / len(V))
    Vc, Fc = np.asarray(Vc, np.float64), np.asarray(Fc, np.int64)
    diagonal = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    area = np.linalg.norm(np.cross(Vc[Fc[:, 1]] - Vc[Fc[:, 0]], Vc[Fc[:, 2]] - Vc[Fc[:, 0]]), axis=1)
    before, after = _topology(V, F), _topology(Vc, Fc)
    why = None
    if after[:2] != before[:2]:
        why = f"parts and Euler characteristic {before[:2]} -> {after[:2]}"
    elif after[2] > 2:
        why = f"an edge in {after[2]} faces"
    elif area.min() <= 1e-12 * diagonal**2:
        why = "a face of zero area"
    if why is None:
        P, face, moved = _closest_points(Vc, Fc, np.asarray(samples.positions, np.float64))
        if moved.max() > MAX_MOVE * diagonal:
            why = f"a sample moved by {moved.max() / diagonal:.2%} of the diagonal"
    if why is not None:
        logger.info("fmm-coarse: the simplified mesh is not used (%s); marching on the full mesh", why)
        return None
    tri = Vc[Fc[face]]
    bary = np.clip(points_to_barycentric(tri, P), _INSIDE, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    logger.info("fmm-coarse: marching on %d vertices instead of %d", len(Vc), len(V))
    moved_samples = Samples(positions=np.einsum("ij,ijk->ik", bary, tri), spacing=samples.spacing,
                            face=face, barycentric=bary)
    return Surface(Vc, Fc), moved_samples
