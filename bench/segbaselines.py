"""Standard mesh segmenters, as baselines at a requested segment count K.

Two segmenters of the Princeton Segmentation Benchmark (Chen, Golovinskiy & Funkhouser 2009, "A
benchmark for 3D mesh segmentation", ACM TOG 28(3)), the ones a user would pick instead of ours,
plus the textbook spectral form of the first:

* :func:`normalized_cut`: the benchmark's "NormCuts" (Golovinskiy & Funkhouser 2008, "Randomized
  cuts for 3D mesh analysis", ACM TOG 27(5), hierarchical clustering section). It is hierarchical
  *bottom-up*: every face starts as its own segment and the two adjacent segments whose merge
  lowers the area-normalised cut cost ``sum_S cut(S) / area(S)`` the most are merged, greedily,
  until ``count`` segments remain. (Not recursive spectral bisection: the sources below merge.)
* :func:`normalized_cut_spectral`: k-way normalised-cut spectral clustering (Shi & Malik 2000,
  "Normalized cuts and image segmentation", IEEE PAMI 22(8); relaxation and row normalisation of
  Ng, Jordan & Weiss 2002, "On spectral clustering", NIPS 14) with the same edge weights.
* :func:`kmeans_segmentation`: the benchmark's "KMeans" (Shlafman, Tal & Katz 2002, "Metamorphosis
  of polyhedral surfaces using decomposition", Computer Graphics Forum 21(3)): k representative
  faces far apart, faces assigned to the nearest by dual-graph shortest path, representatives
  re-centred, until they stop moving; the arc lengths are those of Katz & Tal 2003 ("Hierarchical
  mesh decomposition using fuzzy clustering and cuts", ACM TOG 22(3)).

All three work on the dual graph (:func:`dual_graph`): faces are nodes, two faces sharing an edge are
joined. Its quantities are lengths, areas and dihedral angles, so a rigid motion of the vertices
leaves every result unchanged. NormCuts and KMeans keep this even where a symmetric mesh makes
choices tie exactly (they compare rounded savings and exact path sums, and give ties to the lower
index); the spectral segmenter keeps it where no two choices tie.

Constants, and where they come from
-----------------------------------
``CONCAVE_EXPONENT = 10`` (NormCuts): Golovinskiy & Funkhouser: "if θ is the exterior dihedral angle
across an edge, we define a concave weight w(θ) = min((θ/π)^α, 1)"; the cut cost of a dual edge is
its mesh edge's length times w. θ = π - α on a concave edge and π + α on a convex one (α, the angle
between the face normals), so a convex or flat edge costs its full length and a concave one
(1 - α/π)^10 of it: a 90° concave crease costs 0.1% of its length. The quotation is as given in
libigl's tutorial code, α = 10 there and in Matthew Matl's public reimplementation of the paper
(edge length x min((θ/π)^10, 1), merges by area-normalised cut cost); the paper itself was not
readable through the stored sources.

``CONVEX_ETA = 0.2`` and ``GEODESIC_DELTA = 0.8`` (KMeans): Katz & Tal's arc length between
adjacent faces f_i, f_j is ``δ Geod(f_i, f_j) / avg(Geod) + (1 - δ) AngDist(α_ij) / avg(AngDist)``
with ``AngDist(α) = η (1 - cos α)``, η = 1 on concave edges and "a small positive" η on convex ones
(so a path is penalised for crossing concave creases, where parts meet). The formulas are the
paper's (read in a summary of it); the values 0.2 and 0.8 are those of the public reimplementations
of Katz & Tal that could be read (a C++ one: ETA = 0.2, DELTA = 0.8; a Python one: eta 0.2), not
read in the paper. ``Geod`` is the distance between the two face centroids over the surface, exact
for the two triangles unfolded about their shared edge.

Every result is face-connected, each label one piece of the dual graph, whenever the dual graph has
at most ``count`` connected components (otherwise ``count`` labels cannot all be connected, and the
smallest components are merged into each other).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from numbers import Integral

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.sparse.linalg import eigsh

from intrinsym.segmentation.normcut import CONCAVE_EXPONENT, FaceGraph, agglomerate, face_graph

__all__ = ["normalized_cut", "normalized_cut_spectral", "kmeans_segmentation", "dual_graph",
           "DualGraph", "CONCAVE_EXPONENT", "CONVEX_ETA", "GEODESIC_DELTA"]

#: Katz & Tal's η on convex edges (η = 1 on concave ones)
CONVEX_ETA = 0.2
#: Katz & Tal's δ: the share of the geodesic term in the dual-graph arc length
GEODESIC_DELTA = 0.8

#: :attr:`DualGraph.arc_length` is a whole number of 1/ARC_STEPS (its mean is 1)
ARC_STEPS = 2.0 ** 32

#: k-means restarts in the spectral embedding, and Lloyd iterations per restart
KMEANS_RESTARTS = 10
KMEANS_ITERATIONS = 100
#: representative updates of :func:`kmeans_segmentation` at most, and the central faces (by distance
#: to the cluster's boundary) tried as a cluster's new representative besides the current one
KMEANS_MAX_ROUNDS = 30
RECENTRE_CANDIDATES = 8
#: eigenvectors computed beyond the K-th, to keep whole a group of repeated eigenvalues (a
#: symmetric mesh's; 6 covers groups of up to 7, a sphere's degree-3 harmonics)
MULTIPLET_EXTRA = 6
#: below this many faces the spectral embedding comes from a dense eigensolver
DENSE_FACES = 1000


@dataclass(frozen=True)
class DualGraph(FaceGraph):
    """The dual graph of a triangle mesh, one row of the per-edge arrays per pair of adjacent faces:
    :class:`intrinsym.segmentation.normcut.FaceGraph` (``n_faces``, ``pairs``, ``edges``, ``edge_length``,
    ``normal_angle``, ``convex``, ``area``, their ``exterior_angle`` and the NormCuts ``cut_cost``) plus

    centroid_distance : (E,) distance between the two face centroids over the two triangles,
        unfolded into a plane about their shared edge.
    """

    centroid_distance: np.ndarray = field(kw_only=True)

    @property
    def arc_length(self) -> np.ndarray:
        """(E,) Katz & Tal's dual arc length: δ Geod/avg(Geod) + (1 - δ) η(1 - cos α)/avg(AngDist),
        rounded to a multiple of 2^-32."""
        ang = np.where(self.convex, CONVEX_ETA, 1.0) * (1.0 - np.cos(self.normal_angle))
        geod = self.centroid_distance
        # a flat mesh has no angular distance at all; a zero-length mesh no geodesic one
        geod = geod / geod.mean() if geod.size and geod.mean() > 0 else geod
        ang = ang / ang.mean() if ang.size and ang.mean() > 0 else ang
        out = GEODESIC_DELTA * geod + (1.0 - GEODESIC_DELTA) * ang
        # snapped to multiples of 2^-32 (the mean arc is 1), every path length is an exact sum, the
        # same in any order: paths equally long in exact arithmetic tie exactly, and a rigid motion
        # cannot break the tie differently. No arc is shorter than one step (csgraph drops zeros).
        return np.maximum(np.round(out * ARC_STEPS), 1.0) / ARC_STEPS

    def matrix(self, values: np.ndarray, reduce: str = "sum") -> sp.csr_matrix:
        """(F, F) symmetric sparse matrix with ``values`` on each dual edge.

        Two faces joined by more than one edge (non-manifold meshes) get the sum of their values
        (``reduce="sum"``, for costs) or the smallest (``reduce="min"``, for path lengths).
        """
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        v = np.asarray(values, dtype=np.float64)
        if reduce == "min" and len(v):
            lo, hi = np.minimum(i, j), np.maximum(i, j)
            order = np.lexsort((v, hi, lo))
            key = lo[order] * self.n_faces + hi[order]
            first = np.r_[True, key[1:] != key[:-1]]
            i, j, v = lo[order][first], hi[order][first], v[order][first]
        n = self.n_faces
        m = sp.coo_matrix((np.r_[v, v], (np.r_[i, j], np.r_[j, i])), shape=(n, n))
        return m.tocsr()


def dual_graph(vertices, faces) -> DualGraph:
    """The :class:`DualGraph` of a triangle mesh (the vertices and faces are checked first).

    Parameters
    ----------
    vertices : (V, 3) float array.
    faces : (F, 3) integer array of vertex indices.

    Returns
    -------
    DualGraph
    """
    vertices, faces = _check_mesh(vertices, faces)
    return _dual_graph(vertices, faces)


def normalized_cut(vertices, faces, count: int, rng=0) -> np.ndarray:
    """Golovinskiy & Funkhouser's NormCuts: greedy bottom-up merging by area-normalised cut cost.

    Every face starts as its own segment. The cost of a segmentation is ``sum_S cut(S) / area(S)``,
    where ``cut(S)`` sums :attr:`DualGraph.cut_cost` over the boundary of S; the pair of adjacent
    segments whose merge lowers it the most is merged, until ``count`` segments remain. Merged
    segments are always adjacent, so every segment is face-connected.

    A few faces walled in by nearly folded-back concave edges (normals over ~140° apart, mesh
    defects) cost almost nothing to cut off, so they stay segments of their own: on the benchmark's
    mesh 281 (50,542 faces), 4 of the 10 segments at K = 10 have 2-3 faces. That is the optimum of
    the objective, kept as published.

    Parameters
    ----------
    vertices : (V, 3) float array.
    faces : (F, 3) integer array of vertex indices.
    count : number of segments K, 1 <= K <= F.
    rng : accepted for the common signature; the merge order is deterministic (ties go to the
        lower segment index), so the result does not depend on it.

    Returns
    -------
    (F,) int64 labels 0..K-1, numbered in order of each segment's first face.
    """
    graph = _graph_or_labels(vertices, faces, count)
    if not isinstance(graph, DualGraph):
        return graph
    return _make_connected(graph, _agglomerate(graph, count), count)


def normalized_cut_spectral(vertices, faces, count: int, rng=0) -> np.ndarray:
    """k-way normalised-cut spectral clustering of the dual graph (Shi & Malik; Ng, Jordan & Weiss).

    The affinity of two adjacent faces is their edge's :attr:`DualGraph.cut_cost` (the NormCuts
    weights). The K eigenvectors of smallest eigenvalue of the normalised Laplacian
    ``I - D^-1/2 W D^-1/2`` (sparse shift-invert Lanczos) give each face a point in R^K; the rows
    are normalised to unit length and clustered by k-means (k-means++ seeding, several restarts,
    the lowest within-cluster sum of squares kept). Each cluster is then split into its
    face-connected pieces, and the smallest pieces are merged into the neighbour they share the
    longest boundary with until exactly K remain (pieces are split if k-means left fewer).

    One departure from Ng, Jordan & Weiss: if the K-th eigenvalue is repeated (a symmetric mesh),
    every eigenvector of that eigenvalue is kept (up to 6 beyond the K-th), since choosing K of
    them would leave the embedding to rounding. Even so, a symmetric mesh can leave k-means two
    mirror-image optima of equal cost, and then rounding (so a rigid motion) picks one.

    Parameters and returns as :func:`normalized_cut`; ``rng``: int seed or numpy Generator
    (Lanczos start vector, k-means seeding).
    """
    graph = _graph_or_labels(vertices, faces, count)
    if not isinstance(graph, DualGraph):
        return graph
    rng = np.random.default_rng(rng)
    W = graph.matrix(graph.cut_cost)
    degree = np.asarray(W.sum(axis=1)).ravel()
    # an isolated face has no degree: its row of the Laplacian is the identity's (eigenvalue 1)
    scale = 1.0 / np.sqrt(np.where(degree > 0, degree, 1.0))
    n = graph.n_faces
    L = (sp.identity(n, format="csr") - sp.diags(scale) @ W @ sp.diags(scale)).tocsc()
    wanted = min(count + MULTIPLET_EXTRA, n - 1)
    if n <= DENSE_FACES or wanted >= n - 1:
        values, U = np.linalg.eigh(L.toarray())
    else:
        # shift-invert about a point just below the spectrum (L is positive semi-definite, its
        # smallest eigenvalue 0): Lanczos then converges fast on the smallest eigenvalues; a wider
        # Krylov space and a 1e-8 tolerance (ample for clustering) halve the time at 50,000 faces
        values, U = eigsh(L, k=wanted, sigma=-1e-5, which="LM", v0=rng.standard_normal(n),
                          ncv=min(n, max(4 * wanted, 40)), tol=1e-8)
        order = np.argsort(values)
        values, U = values[order], U[:, order]
    # a symmetric mesh repeats eigenvalues; when the K-th is one of a repeated group, any K of
    # them is an arbitrary (rounding-chosen) subspace, so the whole group is kept: the embedding
    # is then the same subspace whatever the rounding, and so is the clustering
    same = values[count:] - values[count - 1] <= 1e-5 * abs(values[count - 1]) + 1e-12
    U = U[:, :count + int(np.cumprod(same).sum())]
    norms = np.linalg.norm(U, axis=1, keepdims=True)
    X = U / np.where(norms > 0, norms, 1.0)
    return _make_connected(graph, _kmeans(X, count, rng), count)


def kmeans_segmentation(vertices, faces, count: int, rng=0) -> np.ndarray:
    """Shlafman, Tal & Katz's k-means segmentation (the benchmark's KMeans).

    Dual-graph paths have Katz & Tal's arc lengths (:attr:`DualGraph.arc_length`: geodesic plus
    angular distance, concave creases long to cross). The first representative is the face farthest
    from a face the rng picks; each next one is the face farthest from all chosen so far. Each
    round, every face joins its nearest representative (one multi-source Dijkstra, so every cluster
    is face-connected: a face's shortest path runs through its own cluster), and each cluster's
    representative moves to the face of least summed path length to the cluster's faces (paths
    inside the cluster) among the current one and the cluster's most central faces (farthest from
    its boundary). Rounds stop when no representative moves (or one set of them repeats).

    Parameters and returns as :func:`normalized_cut`; ``rng``: int seed or numpy Generator
    (the face the farthest-point seeding starts from).
    """
    graph = _graph_or_labels(vertices, faces, count)
    if not isinstance(graph, DualGraph):
        return graph
    rng = np.random.default_rng(rng)
    G = graph.matrix(graph.arc_length, reduce="min")
    reps = _farthest_faces(G, int(rng.integers(graph.n_faces)), count)
    seen = {tuple(reps)}
    labels = _nearest(G, reps)
    for _ in range(KMEANS_MAX_ROUNDS):
        reps = _recentre(G, labels, reps)
        if tuple(reps) in seen:
            break
        seen.add(tuple(reps))
        labels = _nearest(G, reps)
    return _make_connected(graph, labels, count)


# --- input checks ---------------------------------------------------------------------------------

def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    V = np.asarray(vertices)
    if V.ndim != 2 or V.shape[1] != 3 or not np.issubdtype(V.dtype, np.number):
        raise ValueError(f"vertices must be a (V, 3) array of coordinates, got shape {V.shape} "
                         f"and dtype {V.dtype}")
    V = V.astype(np.float64)
    if not np.isfinite(V).all():
        raise ValueError("vertices must be finite, got NaN or infinite coordinates")
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"faces must be a (F, 3) array of vertex indices, got shape {F.shape}")
    if F.size and not np.issubdtype(F.dtype, np.integer):
        raise ValueError(f"faces must hold integer vertex indices, got dtype {F.dtype}")
    F = F.astype(np.int64)
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError(f"faces must index into the {len(V):,} vertices (0..{len(V) - 1}), got "
                         f"indices from {F.min()} to {F.max()}")
    return V, F


def _check_count(count, n_faces: int) -> None:
    if isinstance(count, bool) or not isinstance(count, Integral):
        raise ValueError(f"count must be an integer, got {count!r}")
    if not 1 <= count <= n_faces:
        raise ValueError(f"count must be between 1 and the number of faces ({n_faces:,}), got {count}")


def _graph_or_labels(vertices, faces, count):
    """The checked mesh's dual graph, or the labels themselves when ``count`` leaves no choice."""
    vertices, faces = _check_mesh(vertices, faces)
    _check_count(count, len(faces))
    if count == 1 or count == len(faces):
        return _trivial(len(faces), count)
    return _dual_graph(vertices, faces)


def _trivial(n_faces: int, count: int) -> np.ndarray:
    # one segment, or one per face: the only partitions with those counts
    return np.zeros(n_faces, np.int64) if count == 1 else np.arange(n_faces, dtype=np.int64)


# --- the dual graph -------------------------------------------------------------------------------

def _dual_graph(V: np.ndarray, F: np.ndarray) -> DualGraph:
    g = face_graph(V, F)
    a, b = V[g.edges[:, 0]], V[g.edges[:, 1]]
    centroids = V[F].mean(axis=1)
    return DualGraph(g.n_faces, g.pairs, g.edges, g.edge_length, g.normal_angle, g.convex, g.area,
                     centroid_distance=_unfolded_distance(a, b, centroids[g.pairs[:, 0]], centroids[g.pairs[:, 1]],
                                                          g.edge_length))


def _unfolded_distance(a, b, c0, c1, length):
    """Distance between c0 and c1 with their triangles unfolded into one plane about edge ab."""
    u = (b - a) / np.where(length > 0, length, 1.0)[:, None]
    t0, t1 = np.einsum("ij,ij->i", c0 - a, u), np.einsum("ij,ij->i", c1 - a, u)
    h0 = np.linalg.norm(c0 - a - t0[:, None] * u, axis=1)
    h1 = np.linalg.norm(c1 - a - t1[:, None] * u, axis=1)
    # the centroids lie on opposite sides of the edge once unfolded
    unfolded = np.hypot(t0 - t1, h0 + h1)
    return np.where(length > 0, unfolded, np.linalg.norm(c1 - c0, axis=1))


# --- NormCuts: greedy merging ---------------------------------------------------------------------

def _agglomerate(graph: DualGraph, count: int) -> np.ndarray:
    """(F,) labels after merging adjacent segments by area-normalised cut cost down to ``count``
    segments (fewer merges when the dual graph has more than ``count`` components)."""
    return agglomerate(graph.n_faces, graph.pairs, graph.cut_cost, graph.area, count)


# --- spectral: k-means in the embedding -----------------------------------------------------------

def _kmeans(X: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """(N,) labels of the best of several k-means++ seeded Lloyd runs (lowest inertia)."""
    best, best_inertia = None, np.inf
    sq = np.einsum("ij,ij->i", X, X)
    rows = np.arange(len(X))
    # Lloyd stops once the centres move by less than this (squared, summed), as scikit-learn does
    tol = 1e-6 * float(X.var(axis=0).sum())
    for _ in range(KMEANS_RESTARTS):
        C = _kmeanspp(X, sq, k, rng)
        for _ in range(KMEANS_ITERATIONS):
            labels = _closest(X, C)
            member = sp.csr_matrix((np.ones(len(X)), (labels, rows)), shape=(k, len(X)))
            sizes = np.bincount(labels, minlength=k)
            new = (member @ X) / np.maximum(sizes, 1)[:, None]
            empty = np.flatnonzero(sizes == 0)
            if len(empty):
                # an empty cluster restarts at the point worst served by its centre
                worst = ((X - C[labels]) ** 2).sum(axis=1)
                for c in empty:
                    far = int(np.argmax(worst))
                    new[c], worst[far] = X[far], -1.0
            shift = float(((new - C) ** 2).sum())
            C = new
            if shift <= tol:
                break
        labels = _closest(X, C)
        inertia = float(((X - C[labels]) ** 2).sum())
        if inertia < best_inertia:
            best, best_inertia = labels, inertia
    return best.astype(np.int64)


def _closest(X: np.ndarray, C: np.ndarray) -> np.ndarray:
    # |x - c|^2 = |x|^2 - 2 x.c + |c|^2, and |x|^2 does not change which centre is closest
    return np.argmin(np.einsum("ij,ij->i", C, C)[None] - 2.0 * (X @ C.T), axis=1)


def _kmeanspp(X, sq, k, rng):
    centres = [int(rng.integers(len(X)))]
    d2 = np.maximum(sq - 2.0 * X @ X[centres[0]] + sq[centres[0]], 0.0)
    for _ in range(1, k):
        total = d2.sum()
        nxt = int(rng.choice(len(X), p=d2 / total)) if total > 0 else int(rng.integers(len(X)))
        centres.append(nxt)
        d2 = np.minimum(d2, np.maximum(sq - 2.0 * X @ X[nxt] + sq[nxt], 0.0))
    return X[centres].copy()


# --- KMeans: representatives and nearest-representative cells ------------------------------------

def _farthest_faces(G: sp.csr_matrix, start: int, count: int) -> list[int]:
    """``count`` faces far apart: the farthest from ``start``, then each the farthest from the chosen
    (faces another component holds are infinitely far, so every component gets one first)."""
    d = dijkstra(G, directed=False, indices=start)
    reps = [_argmax_inf(d)]
    mind = dijkstra(G, directed=False, indices=reps[0])
    for _ in range(1, count):
        reps.append(_argmax_inf(mind))
        mind = np.minimum(mind, dijkstra(G, directed=False, indices=reps[-1]))
    return reps


def _argmax_inf(d: np.ndarray) -> int:
    unreached = np.flatnonzero(np.isinf(d))
    return int(unreached[0]) if len(unreached) else int(np.argmax(d))


def _nearest(G: sp.csr_matrix, reps: list[int]) -> np.ndarray:
    """(F,) index into ``reps`` of each face's nearest representative (-1: none reachable)."""
    _, _, source = dijkstra(G, directed=False, indices=reps, min_only=True, return_predecessors=True)
    where = np.full(G.shape[0], -1, np.int64)
    where[np.asarray(reps)] = np.arange(len(reps))
    return np.where(source >= 0, where[np.maximum(source, 0)], -1)


def _recentre(G: sp.csr_matrix, labels: np.ndarray, reps: list[int]) -> list[int]:
    """Each cluster's face of least summed in-cluster path length to its faces, among the current
    representative and the cluster's faces farthest from its boundary."""
    rows, cols = G.nonzero()
    crossing = labels[rows] != labels[cols]
    on_boundary = np.zeros(len(labels), bool)
    on_boundary[rows[crossing]] = True
    out = []
    for c, rep in enumerate(reps):
        idx = np.flatnonzero(labels == c)
        edge = on_boundary[idx]
        if not edge.any() or edge.all():
            out.append(rep)  # a whole component, or all boundary: nothing more central to try
            continue
        sub = G[idx][:, idx]
        depth = dijkstra(sub, directed=False, indices=np.flatnonzero(edge), min_only=True)
        local_rep = int(np.searchsorted(idx, rep))
        central = np.argsort(-depth, kind="stable")[:RECENTRE_CANDIDATES]
        cands = [local_rep] + [int(i) for i in central if i != local_rep]
        total = dijkstra(sub, directed=False, indices=cands).sum(axis=1)
        out.append(int(idx[cands[int(np.argmin(total))]]))  # ties keep the current one
    return out


# --- connected labels, exactly count of them ------------------------------------------------------

def _make_connected(graph: DualGraph, labels: np.ndarray, count: int) -> np.ndarray:
    """Split every label into its face-connected pieces, merge the smallest piece (by area) into the
    neighbour it shares the longest boundary with until ``count`` remain, split the largest while
    fewer remain; labels renumbered 0..count-1 in order of first face.

    Pieces without any neighbour (whole components of the dual graph) are merged only when nothing
    else is left, smallest into next smallest, breaking connectivity where it cannot be kept."""
    n = graph.n_faces
    i, j = graph.pairs[:, 0], graph.pairs[:, 1]
    same = labels[i] == labels[j]
    adj = sp.coo_matrix((np.ones(int(same.sum())), (i[same], j[same])), shape=(n, n))
    n_pieces, piece = connected_components(adj, directed=False)
    piece = piece.astype(np.int64)
    area = np.bincount(piece, weights=graph.area, minlength=n_pieces).tolist()
    cross = piece[i] != piece[j]
    B = sp.coo_matrix((graph.edge_length[cross], (piece[i[cross]], piece[j[cross]])),
                      shape=(n_pieces, n_pieces))
    B = (B + B.T).tocsr()
    nbr = [dict(zip(B.indices[B.indptr[p]:B.indptr[p + 1]].tolist(),
                    B.data[B.indptr[p]:B.indptr[p + 1]].tolist())) for p in range(n_pieces)]
    into = list(range(n_pieces))  # what each piece was merged into
    alive = [True] * n_pieces
    version = [0] * n_pieces
    heap = [(area[p], p, 0) for p in range(n_pieces)]
    heapq.heapify(heap)
    pieces, isolated = n_pieces, []
    while pieces > count and heap:
        a, p, v = heapq.heappop(heap)
        if not alive[p] or v != version[p]:
            continue
        if not nbr[p]:
            isolated.append(p)
            continue
        q = max(nbr[p].items(), key=lambda item: (item[1], -item[0]))[0]
        del nbr[q][p]
        for x, b in nbr[p].items():
            if x != q:
                nbr[q][x] = nbr[q].get(x, 0.0) + b
                nbr[x][q] = nbr[x].get(q, 0.0) + b
                del nbr[x][p]
        nbr[p] = {}
        alive[p], into[p] = False, q
        area[q] += area[p]
        version[q] += 1
        heapq.heappush(heap, (area[q], q, version[q]))
        pieces -= 1
    if pieces > count:
        # only whole components are left: join them, smallest into next smallest
        rest = [(area[p], p) for p in isolated if alive[p]]
        heapq.heapify(rest)
        while pieces > count:
            _, p = heapq.heappop(rest)
            _, q = heapq.heappop(rest)
            alive[p], into[p] = False, q
            area[q] += area[p]
            heapq.heappush(rest, (area[q], q))
            pieces -= 1
    root = np.array(into, np.int64)
    for _ in range(n_pieces):  # follow merges to the surviving piece (pointer jumping)
        nxt = root[root]
        if np.array_equal(nxt, root):
            break
        root = nxt
    out = root[piece]
    while pieces < count:
        out = _split_largest(graph, out)
        pieces += 1
    _, first = np.unique(out, return_index=True)
    rank = np.empty(out.max() + 1, np.int64)
    rank[out[np.sort(first)]] = np.arange(len(first))
    return rank[out]


def _split_largest(graph: DualGraph, labels: np.ndarray) -> np.ndarray:
    """Split the largest segment of more than one face in two connected halves: the cells of two
    far-apart faces of it (a double sweep) under in-segment centroid distances."""
    area = np.bincount(labels, weights=graph.area)
    sizes = np.bincount(labels)
    area[sizes < 2] = -1.0
    target = int(np.argmax(area))
    idx = np.flatnonzero(labels == target)
    sub = graph.matrix(np.maximum(graph.centroid_distance, 1e-12), reduce="min")[idx][:, idx]
    a = _argmax_inf(dijkstra(sub, directed=False, indices=0))
    b = _argmax_inf(dijkstra(sub, directed=False, indices=a))
    _, _, source = dijkstra(sub, directed=False, indices=[a, b], min_only=True,
                            return_predecessors=True)
    out = labels.copy()
    out[idx[source == b]] = labels.max() + 1
    return out
