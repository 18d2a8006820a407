"""A triangle mesh's topology: components, boundary, non-manifold edges and vertices, Euler
characteristic (:class:`MeshTopology`, what :meth:`~intrinsym.shapes.Mesh.topology` reports and
the pre-processing of Sec. 7 repairs)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

__all__ = ["MeshTopology"]


@dataclass(frozen=True)
class MeshTopology:
    """Combinatorial facts about a mesh, as counts.

    Attributes
    ----------
    n_vertices, n_faces : sizes of the arrays (unreferenced vertices included).
    n_components : connected components of the faces, two faces being
        connected when they share a vertex. Unreferenced vertices are not
        components.
    n_unreferenced_vertices : vertices no face uses.
    n_edges : distinct undirected edges (a face that repeats a vertex index
        contributes no edge between the repeated corners).
    n_boundary_edges : edges used by exactly one face.
    n_boundary_loops : connected chains of boundary edges, after splitting each
        vertex into its fans (so two triangles touching at one corner have two
        loops, not one figure-eight).
    n_nonmanifold_edges : edges used by more than two faces.
    n_nonmanifold_vertices : vertices whose incident faces do not form a single
        fan connected through edges incident to the vertex.
    n_degenerate_faces : faces that repeat a vertex index or have zero area
        (area <= ZERO_LENGTH_RTOL * extent**2).
    euler_characteristic : V - E + F with V the *referenced* vertices.
    is_closed : no boundary edge.
    is_manifold : no non-manifold edge and no non-manifold vertex.
    """

    n_vertices: int
    n_faces: int
    n_components: int
    n_unreferenced_vertices: int
    n_edges: int
    n_boundary_edges: int
    n_boundary_loops: int
    n_nonmanifold_edges: int
    n_nonmanifold_vertices: int
    n_degenerate_faces: int
    euler_characteristic: int
    is_closed: bool
    is_manifold: bool

    def as_dict(self) -> dict[str, int | bool]:
        """The fields as a JSON-ready dict of plain ints and bools."""
        return {
            f.name: (bool(v) if isinstance(v, (bool, np.bool_)) else int(v))
            for f in dataclasses.fields(self)
            for v in [getattr(self, f.name)]
        }

    def summary(self) -> str:
        """One line, e.g. ``1000 vertices, 1996 faces, 1 component, closed, manifold, chi=2``."""

        def count(n: int, one: str, many: str | None = None) -> str:
            return f"{n} {one if n == 1 else (many or one + 's')}"

        parts = [
            count(self.n_vertices, "vertex", "vertices"),
            count(self.n_faces, "face"),
            count(self.n_components, "component"),
        ]
        if self.is_closed:
            parts.append("closed")
        else:
            parts.append(
                f"open ({count(self.n_boundary_edges, 'boundary edge')} in "
                f"{count(self.n_boundary_loops, 'loop')})"
            )
        if self.is_manifold:
            parts.append("manifold")
        else:
            parts.append(
                f"non-manifold ({count(self.n_nonmanifold_edges, 'edge')}, "
                f"{count(self.n_nonmanifold_vertices, 'vertex', 'vertices')})"
            )
        parts.append(f"chi={self.euler_characteristic}")
        if self.n_unreferenced_vertices:
            parts.append(count(self.n_unreferenced_vertices, "unreferenced vertex", "unreferenced vertices"))
        if self.n_degenerate_faces:
            parts.append(count(self.n_degenerate_faces, "degenerate face"))
        return ", ".join(parts)


@dataclass(frozen=True)
class _TopologyData:
    """Arrays behind :class:`MeshTopology` (kept for the index queries)."""

    topology: MeshTopology
    boundary_edges: np.ndarray  # (B, 2) int64, sorted vertex pairs
    nonmanifold_edges: np.ndarray  # (N, 2) int64
    nonmanifold_vertices: np.ndarray  # (K,) int64
    face_component: np.ndarray  # (F,) int64, labels 0..n_components-1


def _connected_components(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(g, directed=False)


def _compute_topology(vertices: np.ndarray, faces: np.ndarray, degenerate: np.ndarray) -> _TopologyData:
    nv, nf = len(vertices), len(faces)
    corner_v = faces.ravel()
    corner_f = np.repeat(np.arange(nf, dtype=np.int64), 3)
    referenced = np.zeros(nv, dtype=bool)
    referenced[corner_v] = True
    n_ref = int(referenced.sum())

    # face sides as undirected edges, without the sides between repeated corners
    sa = faces.ravel()
    sb = faces[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(sa, sb), np.maximum(sa, sb)
    keep = lo != hi
    lo, hi, sf = lo[keep], hi[keep], corner_f[keep]
    key = lo * nv + hi
    order = np.lexsort((sf, key))
    key, lo, hi, sf = key[order], lo[order], hi[order], sf[order]
    # one (edge, face) pair per face, even if a degenerate face uses an edge twice
    first = np.ones(len(key), dtype=bool)
    first[1:] = (key[1:] != key[:-1]) | (sf[1:] != sf[:-1])
    key, lo, hi, sf = key[first], lo[first], hi[first], sf[first]
    new_edge = np.ones(len(key), dtype=bool)
    new_edge[1:] = key[1:] != key[:-1]
    edge_start = np.flatnonzero(new_edge)
    edge_count = np.diff(np.append(edge_start, len(key)))
    n_edges = len(edge_start)

    is_boundary = edge_count == 1
    is_nonmanifold = edge_count > 2
    boundary_edges = np.stack([lo[edge_start[is_boundary]], hi[edge_start[is_boundary]]], axis=1)
    nonmanifold_edges = np.stack(
        [lo[edge_start[is_nonmanifold]], hi[edge_start[is_nonmanifold]]], axis=1
    )

    # components of faces through shared vertices
    n_lab, vlabel = _connected_components(nv, lo, hi)
    ref_labels, face_component = np.unique(vlabel[faces[:, 0]], return_inverse=True)
    n_components = len(ref_labels)

    # vertex fans: nodes are (vertex, face) incidences, joined when two faces
    # share an edge incident to the vertex
    ckey = np.unique(corner_v * nf + corner_f)

    def node(v: np.ndarray, f: np.ndarray) -> np.ndarray:
        return np.searchsorted(ckey, v * nf + f)

    same = ~new_edge[1:]  # pair i and i+1 belong to the same edge
    i0 = np.flatnonzero(same)
    i1 = i0 + 1
    a = np.concatenate([node(lo[i0], sf[i0]), node(hi[i0], sf[i0])])
    b = np.concatenate([node(lo[i1], sf[i1]), node(hi[i1], sf[i1])])
    n_fans, fan = _connected_components(len(ckey), a, b)
    fan_vertex = np.zeros(n_fans, dtype=np.int64)
    fan_vertex[fan] = ckey // nf
    fans_per_vertex = np.bincount(fan_vertex, minlength=nv)
    nonmanifold_vertices = np.flatnonzero(fans_per_vertex > 1).astype(np.int64)

    # boundary loops: boundary edges joined at the fans of their endpoints
    bi = edge_start[is_boundary]
    if len(bi):
        fa = fan[node(lo[bi], sf[bi])]
        fb = fan[node(hi[bi], sf[bi])]
        _, loop = _connected_components(n_fans, fa, fb)
        n_loops = len(np.unique(loop[fa]))
    else:
        n_loops = 0

    n_nm_e = int(is_nonmanifold.sum())
    topo = MeshTopology(
        n_vertices=int(nv),
        n_faces=int(nf),
        n_components=int(n_components),
        n_unreferenced_vertices=int(nv - n_ref),
        n_edges=int(n_edges),
        n_boundary_edges=int(is_boundary.sum()),
        n_boundary_loops=int(n_loops),
        n_nonmanifold_edges=n_nm_e,
        n_nonmanifold_vertices=int(len(nonmanifold_vertices)),
        n_degenerate_faces=int(degenerate.sum()),
        euler_characteristic=int(n_ref - n_edges + nf),
        is_closed=bool(not is_boundary.any()),
        is_manifold=bool(n_nm_e == 0 and len(nonmanifold_vertices) == 0),
    )
    for arr in (boundary_edges, nonmanifold_edges, nonmanifold_vertices, face_component):
        arr.setflags(write=False)
    return _TopologyData(
        topology=topo,
        boundary_edges=boundary_edges.astype(np.int64, copy=False),
        nonmanifold_edges=nonmanifold_edges.astype(np.int64, copy=False),
        nonmanifold_vertices=nonmanifold_vertices,
        face_component=face_component.astype(np.int64, copy=False),
    )
