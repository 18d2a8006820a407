"""Golovinskiy & Funkhouser's area-normalised cut on a mesh's dual graph (array core).

Golovinskiy & Funkhouser 2008 ("Randomized cuts for 3D mesh analysis", ACM TOG 27(5), hierarchical
clustering): segments are merged bottom-up, greedily, the two adjacent ones whose merge lowers
``sum_S cut(S) / area(S)`` the most first. ``cut(S)`` sums the cost of the dual edges (pairs of faces
sharing a mesh edge) on S's boundary: the edge's length times the concave weight
``min((theta / pi)^CONCAVE_EXPONENT, 1)`` of its exterior dihedral angle theta, so a cut along a concave
crease costs little (the minima rule) and one across a flat or convex stretch its full length.

:func:`merge_segments` is how :func:`~intrinsym.segmentation.hierarchy.cut` reaches a count below the
hierarchy's finest cut on a mesh (docs/decisions.md, "Segmentation: the count by merging"); the
benchmark's NormCuts baseline (``bench/segbaselines.py``) is :func:`agglomerate` from single faces.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

__all__ = ["CONCAVE_EXPONENT", "FaceGraph", "agglomerate", "crease_cost", "exterior_angle", "face_graph",
           "merge_segments"]

#: alpha of Golovinskiy & Funkhouser's concave weight min((theta/pi)^alpha, 1) (the value of libigl's
#: tutorial code and of a public reimplementation; bench/segbaselines.py says where it was read)
CONCAVE_EXPONENT = 10.0


@dataclass(frozen=True)
class FaceGraph:
    """A triangle mesh's dual graph: one row of the per-edge arrays per pair of adjacent faces.

    ``pairs`` (E, 2) the two faces (trimesh's ``face_adjacency``), ``edges`` (E, 2) the vertices of the
    mesh edge they share, ``edge_length`` (E,) its length, ``normal_angle`` (E,) the angle in [0, pi] between their normals (0 where either face is
    degenerate), ``convex`` (E,) True on a convex or flat edge, ``area`` (F,) the face areas, floored at
    1e-12 of the mean so that no segment has zero area.
    """

    n_faces: int
    pairs: np.ndarray
    edges: np.ndarray
    edge_length: np.ndarray
    normal_angle: np.ndarray
    convex: np.ndarray
    area: np.ndarray

    @property
    def exterior_angle(self) -> np.ndarray:
        """(E,) :func:`exterior_angle` of each dual edge."""
        return exterior_angle(self.normal_angle, self.convex)

    @property
    def cut_cost(self) -> np.ndarray:
        """(E,) :func:`crease_cost` of each dual edge."""
        return crease_cost(self.edge_length, self.normal_angle, self.convex)


def exterior_angle(normal_angle, convex) -> np.ndarray:
    """The exterior dihedral angle theta: pi on a flat edge, pi - the normals' angle on a concave one, pi +
    it on a convex one."""
    return np.where(convex, np.pi + normal_angle, np.pi - normal_angle)


def crease_cost(edge_length, normal_angle, convex) -> np.ndarray:
    """Golovinskiy & Funkhouser's cost of cutting along edges: length x min((theta/pi)^10, 1), theta the
    :func:`exterior_angle`."""
    return edge_length * np.minimum((exterior_angle(normal_angle, convex) / np.pi) ** CONCAVE_EXPONENT, 1.0)


def face_graph(vertices: np.ndarray, faces: np.ndarray) -> FaceGraph:
    """The :class:`FaceGraph` of checked (V, 3) float ``vertices`` and (F, 3) int ``faces``."""
    import trimesh

    V, F = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    mesh = trimesh.Trimesh(V, F, process=False)
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    edges = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)
    normals = np.asarray(mesh.face_normals)
    n0, n1 = normals[pairs[:, 0]], normals[pairs[:, 1]]
    has_normal = (np.linalg.norm(n0, axis=1) > 0.5) & (np.linalg.norm(n1, axis=1) > 0.5)
    angle = np.where(has_normal, np.arccos(np.clip(np.einsum("ij,ij->i", n0, n1), -1.0, 1.0)), 0.0)
    convex = np.asarray(mesh.face_adjacency_convex, dtype=bool).reshape(-1)
    length = np.linalg.norm(V[edges[:, 1]] - V[edges[:, 0]], axis=1)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    floor = 1e-12 * (area.mean() if len(area) and area.mean() > 0 else 1.0)
    return FaceGraph(len(F), pairs, edges, length, angle, convex, np.maximum(area, floor))


def agglomerate(n: int, pairs: np.ndarray, cost: np.ndarray, area: np.ndarray, count: int) -> np.ndarray:
    """(n,) labels after merging adjacent nodes by area-normalised cut cost down to ``count`` segments.

    ``pairs`` (E, 2) join nodes 0..n-1 (a pair may repeat: its costs add up), ``cost`` (E,) the cost of
    cutting each, ``area`` (n,) > 0. Fewer merges when the graph has more than ``count`` components.
    Labels are numbered in the order the final segments were formed (unmerged nodes first).
    """
    area = np.asarray(area, np.float64).tolist()
    cost = np.asarray(cost, np.float64)
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    cut = np.bincount(pairs.ravel(), weights=np.repeat(cost, 2), minlength=n).tolist()
    nbr: list = [{} for _ in range(n)]
    for (i, j), w in zip(pairs.tolist(), cost.tolist()):
        nbr[i][j] = nbr[i].get(j, 0.0) + w
        nbr[j][i] = nbr[i][j]
    members: list = [[f] for f in range(n)]
    alive = [True] * n
    # savings are compared after rounding to 1e-12 of a single node's typical cut/area, so that
    # a rigid motion's last-bit differences cannot reorder merges that tie in exact arithmetic
    ratio = np.asarray(cut) / np.asarray(area)
    inv = 1.0 / (float(ratio.mean()) if n and ratio.mean() > 0 else 1.0)

    def key(s: int, t: int, w: float) -> float:
        merged = (cut[s] + cut[t] - 2.0 * w) / (area[s] + area[t])
        return -round((cut[s] / area[s] + cut[t] / area[t] - merged) * inv, 12)

    heap = [(key(s, t, w), s, t) for s in range(n) for t, w in nbr[s].items() if s < t]
    heapq.heapify(heap)
    segments = n
    while segments > count and heap:
        _, s, t = heapq.heappop(heap)
        if not (alive[s] and alive[t]):
            continue
        u = len(area)
        big, small = (s, t) if len(nbr[s]) >= len(nbr[t]) else (t, s)
        into, other = nbr[big], nbr[small]
        shared = into.pop(small)
        del other[big]
        for x, w in other.items():
            into[x] = into.get(x, 0.0) + w
        area.append(area[s] + area[t])
        cut.append(cut[s] + cut[t] - 2.0 * shared)
        grown, rest = (members[s], members[t]) if len(members[s]) >= len(members[t]) \
            else (members[t], members[s])
        grown.extend(rest)
        members.append(grown)
        nbr.append(into)
        alive.append(True)
        alive[s] = alive[t] = False
        nbr[s] = nbr[t] = members[s] = members[t] = None
        for x, w in into.items():
            dx = nbr[x]
            dx.pop(s, None)
            dx.pop(t, None)
            dx[u] = w
            heapq.heappush(heap, (key(u, x, w), min(u, x), max(u, x)))
        segments -= 1
    labels = np.empty(n, np.int64)
    for label, seg in enumerate(s for s in range(len(alive)) if alive[s]):
        labels[members[seg]] = label
    return labels


def merge_segments(face_labels: np.ndarray, graph: FaceGraph, count: int) -> np.ndarray:
    """The merged segment (0 .. count - 1) of each label 0..max of ``face_labels`` ((F,) non-negative), by
    :func:`agglomerate` over ``graph``'s dual edges between the segments; -1 for a label no face has."""
    present, lab = np.unique(np.asarray(face_labels, np.int64), return_inverse=True)
    a, b = lab[graph.pairs[:, 0]], lab[graph.pairs[:, 1]]
    between = a != b
    area = np.bincount(lab, graph.area, minlength=len(present))
    group = agglomerate(len(present), np.stack([a[between], b[between]], axis=1), graph.cut_cost[between],
                        area, count)
    out = np.full(int(present.max(initial=-1)) + 1, -1, np.int64)
    out[present] = group
    return out
