"""Pre-processing of meshes before their distances (paper, Sec. 7).

The paper needs "a compact, connected 2-manifold" (Sec. 3) and says how it
got one from real models: "Some 3D models contain close-by but disconnected
parts [...] we fuse the disconnected parts. In cases where a model contains
too many disconnected [parts], we resort to voxelization and use inner
distance in the constructed volume". It does not say how it fused. Here
(each step logged with what it did, each can be switched off):

1. **Repair** (``repair="auto"``): vertices where the surface is not a
   2-manifold (edges with more than two faces, vertices whose faces form
   several fans) are split, one copy per fan, the fans being joined only
   across edges with exactly two faces. Faces keep their number and order,
   so points given by (face, barycentric) are the same points after it.
   Each copy is then joined to the first by a bridge of length 0, so a
   path through a pinched vertex keeps its length and one that crossed a
   non-manifold edge between two of its sheets now crosses at one of the
   edge's ends (at most one edge longer). It lets every geodesic code run
   (the exact one crashes on non-manifold edges). ``repair="off"`` refuses such
   a mesh with the counts.
2. **Fusing** (``fuse="auto"``): parts (connected components) whose
   surfaces come within ``fuse_tolerance`` of each other are joined by
   bridges: straight segments from vertices of one part to the nearest
   point of the other's surface, where the two are at most ``contact_band``
   farther apart than their gap (the contact: where parts cross, the curve
   where they meet), at most one per ``bridge_spacing`` along it. A path
   may cross a bridge at its Euclidean length, so the distance is that of
   the surface plus the bridges (see :mod:`intrinsym.distances.bridged`).
   Only the contact is bridged because every bridge is also a shortcut:
   two unit spheres 0.05 apart bridged wherever they come within 0.3 (2
   mean edges of an icosphere) had their far poles 5.64 apart instead of
   2 pi + 0.05 = 6.33. A mesh whose parts the bridges do not join into one
   piece is refused, naming the gap.
3. **Voxelising** (``voxelize="auto"`` when the mesh has more than
   ``max_parts`` parts, or ``"on"``): the distance is the inner distance of
   the solid the surface encloses, on a voxel grid (see
   :mod:`intrinsym.distances.volume`).

:func:`prepare_mesh` returns a frozen :class:`Preparation`; the distance
stage uses it, the rest of the pipeline sees the input mesh unchanged.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .mesh import BARYCENTRIC_MIN, Mesh
from .topology import _connected_components

__all__ = ["Bridges", "Preparation", "PREPARE_DEFAULTS", "Volume", "check_prepare_options", "component_gaps",
           "prepare_mesh", "split_nonmanifold", "voxel_solid"]

logger = logging.getLogger("intrinsym")

#: Defaults of :func:`prepare_mesh` (``fuse_tolerance``, ``contact_band`` and ``bridge_spacing``
#: in units of the mesh's mean edge length; see docs/decisions.md for the
#: measurements behind them).
PREPARE_DEFAULTS = dict(repair="auto", fuse="auto", fuse_tolerance=2.0, contact_band=0.1, bridge_spacing=2.0,
                        max_bridges_per_contact=64, voxelize="auto", max_parts=50, voxel_resolution=64)


@dataclass(frozen=True, eq=False)
class Bridges:
    """Straight segments a path may take between two surface points.

    Attributes
    ----------
    face : (B, 2) int64, the face of each end.
    barycentric : (B, 2, 3) float64, each end's coordinates in its face
        (strictly inside it, as samples are).
    positions : (B, 2, 3) float64, the ends.
    length : (B,) float64, ``|end0 - end1|`` (0 for the copies of a split vertex).
    """

    face: np.ndarray
    barycentric: np.ndarray
    positions: np.ndarray
    length: np.ndarray

    def __post_init__(self) -> None:
        for a in (self.face, self.barycentric, self.positions, self.length):
            a.setflags(write=False)

    def __len__(self) -> int:
        return len(self.length)

    @staticmethod
    def empty() -> "Bridges":
        return Bridges(np.zeros((0, 2), np.int64), np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), np.zeros(0))

    @staticmethod
    def concatenate(parts: list["Bridges"]) -> "Bridges":
        parts = [p for p in parts if len(p)]
        if not parts:
            return Bridges.empty()
        return Bridges(*(np.concatenate([getattr(p, k) for p in parts])
                         for k in ("face", "barycentric", "positions", "length")))


@dataclass(frozen=True, eq=False)
class Preparation:
    """What pre-processing made of a mesh, for the distance stage.

    Attributes
    ----------
    mesh : the mesh the geodesic codes run on: the input, or its repaired copy
        (same faces in the same order, split vertices appended).
    vertex_origin : (V',) int64, the input vertex each vertex of ``mesh`` copies.
    bridges : :class:`Bridges` (split vertices and fused parts).
    volume : the voxelised solid when distances are inner distances of the
        enclosed volume, else None.
    voxel_resolution : voxels along the longest side of the bounding box.
    n_parts : connected components of the input.
    n_split : vertices added by the repair.
    n_nonmanifold_edges, n_nonmanifold_vertices : the input's counts.
    largest_gap : the widest gap between parts that fusing joins (0 if none).
    gap_tolerance : the fusing tolerance in the mesh's units (voxelising
        closes gaps up to it too).
    actions : one sentence per step taken, as logged.
    input_hash : :meth:`Mesh.content_hash` of the input, so a preparation is
        never used with another mesh.
    """

    mesh: Mesh
    vertex_origin: np.ndarray
    bridges: Bridges
    volume: Volume | None = None
    voxel_resolution: int = 0
    n_parts: int = 1
    n_split: int = 0
    n_nonmanifold_edges: int = 0
    n_nonmanifold_vertices: int = 0
    largest_gap: float = 0.0
    gap_tolerance: float = 0.0
    actions: tuple[str, ...] = field(default_factory=tuple)
    input_hash: str = ""

    @property
    def voxelize(self) -> bool:
        return self.volume is not None

    def key(self) -> dict:
        """What determines the distances beyond the mesh and samples (for caches)."""
        if self.voxelize:
            return {"voxelize": self.voxel_resolution, "close_gap": self.gap_tolerance}
        if not len(self.bridges):
            return {}
        import hashlib

        h = hashlib.sha256()
        for a in (self.bridges.face, self.bridges.barycentric, self.vertex_origin):
            h.update(np.ascontiguousarray(a).tobytes())
        return {"bridges": h.hexdigest()[:16]}

    def describe(self) -> dict:
        """JSON-ready summary (recorded in result.json)."""
        return {"parts": self.n_parts, "nonmanifold_edges": self.n_nonmanifold_edges,
                "nonmanifold_vertices": self.n_nonmanifold_vertices, "split_vertices": self.n_split,
                "bridges": int(len(self.bridges)), "largest_gap": float(self.largest_gap),
                "voxelize": bool(self.voxelize),
                "voxel_resolution": int(self.voxel_resolution) if self.voxelize else None,
                "actions": list(self.actions)}


# ----------------------------------------------------------------------------
# repair
# ----------------------------------------------------------------------------


def split_nonmanifold(mesh: Mesh) -> tuple[Mesh, np.ndarray]:
    """Split every vertex into one copy per fan of faces joined across manifold edges.

    Corners (face, vertex) are joined when their faces share an edge that
    exactly two faces use; each connected set of corners around a vertex is
    a fan. The first fan of a vertex (the one holding its first corner in
    face order) keeps the vertex's index; the others get new vertices,
    appended in order. A 2-manifold mesh comes back unchanged.

    Returns the new mesh and ``origin``: for each of its vertices, the input
    vertex it copies.
    """
    F = np.asarray(mesh.faces, np.int64)
    nf, nv = len(F), mesh.n_vertices
    # face sides (f, k): corner k to corner k+1, as undirected vertex pairs
    a, b = F.ravel(), F[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    side_face = np.repeat(np.arange(nf), 3)
    corner_lo = np.where(a < b, np.arange(3 * nf), 3 * side_face + (np.arange(3 * nf) % 3 + 1) % 3)
    corner_hi = np.where(a < b, 3 * side_face + (np.arange(3 * nf) % 3 + 1) % 3, np.arange(3 * nf))
    ok = np.flatnonzero(lo != hi)
    key = lo[ok] * nv + hi[ok]
    order = np.lexsort((side_face[ok], key))
    idx, skey = ok[order], key[order]
    # one side per (edge, face), as Mesh.topology counts: a degenerate face uses its edge twice
    once = np.r_[True, (skey[1:] != skey[:-1]) | (side_face[idx][1:] != side_face[idx][:-1])]
    idx, skey = idx[once], skey[once]
    start = np.flatnonzero(np.r_[True, skey[1:] != skey[:-1]])
    count = np.diff(np.r_[start, len(skey)])
    pair = start[count == 2]
    s0, s1 = idx[pair], idx[pair + 1]
    # a degenerate face's repeated corners are one corner of its vertex
    f3 = np.arange(nf) * 3
    same = [(F[:, i] == F[:, j], i, j) for i, j in ((0, 1), (1, 2), (0, 2))]
    ra = np.r_[corner_lo[s0], corner_hi[s0], *(f3[m] + i for m, i, _ in same)]
    rb = np.r_[corner_lo[s1], corner_hi[s1], *(f3[m] + j for m, _, j in same)]
    _, fan = _connected_components(3 * nf, ra, rb)
    # fans in order of first corner; the first fan of each vertex keeps it, the
    # others are numbered from nv on in that order
    fans, first_corner = np.unique(fan, return_index=True)
    order = np.argsort(first_corner, kind="stable")
    fan_vertex = F.ravel()[first_corner[order]]
    keeps = np.zeros(len(order), bool)
    keeps[np.unique(fan_vertex, return_index=True)[1]] = True
    if keeps.all():
        return mesh, np.arange(nv, dtype=np.int64)
    extra = fan_vertex[~keeps]
    new_index = np.empty(len(fans), np.int64)
    new_index[order] = np.where(keeps, fan_vertex, nv + np.cumsum(~keeps) - 1)
    lookup = np.empty(fan.max() + 1, np.int64)
    lookup[fans] = new_index
    new_F = lookup[fan].reshape(nf, 3)
    origin = np.r_[np.arange(nv), extra.astype(np.int64)]
    new_V = np.asarray(mesh.vertices)[origin]
    return Mesh.from_arrays(new_V, new_F, source=mesh.source), origin


def _corner_point(mesh: Mesh, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A point strictly inside a face at each vertex (its first face, barycentric (1 - 2e, e, e))."""
    F = np.asarray(mesh.faces)
    first = np.full(mesh.n_vertices, -1, np.int64)
    used, where = np.unique(F.ravel(), return_index=True)  # each vertex's first corner
    first[used] = where
    c = first[vertices]
    face, k = c // 3, c % 3
    e = BARYCENTRIC_MIN
    bary = np.full((len(vertices), 3), e)
    bary[np.arange(len(vertices)), k] = 1.0 - 2.0 * e
    return face, bary


def _points(mesh: Mesh, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    return np.einsum("nk,nkd->nd", bary, np.asarray(mesh.vertices)[np.asarray(mesh.faces)[face]])


def _split_bridges(mesh: Mesh, origin: np.ndarray) -> Bridges:
    """Length-0 bridges from each added copy to the vertex it copies."""
    copies = np.arange(len(origin))[np.arange(len(origin)) != origin]
    if not len(copies):
        return Bridges.empty()
    fa, ba = _corner_point(mesh, origin[copies])
    fb, bb = _corner_point(mesh, copies)
    return Bridges(np.stack([fa, fb], 1), np.stack([ba, bb], 1),
                   np.stack([_points(mesh, fa, ba), _points(mesh, fb, bb)], 1), np.zeros(len(copies)))


# ----------------------------------------------------------------------------
# fusing
# ----------------------------------------------------------------------------


class _Part:
    """One part's faces, with the search structures its nearest surface points need (built once)."""

    def __init__(self, mesh: Mesh, faces_of: np.ndarray):
        from scipy.spatial import cKDTree

        self.V, self.F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        self.faces_of = faces_of
        sub = self.F[faces_of]
        self.verts = np.unique(sub)
        self.tree = cKDTree(self.V[self.verts])
        # vertex -> faces of this part (CSR)
        corner_v = sub.ravel()
        self.order = np.argsort(corner_v, kind="stable")
        self.ptr = np.searchsorted(corner_v[self.order], np.arange(len(self.V) + 1))

    def nearest(self, points: np.ndarray, k: int = 8):
        """Nearest surface point of the part to each point: ``(distance, face, barycentric)``.

        Candidates: the faces around the part's k vertices nearest to the
        point (exact when the nearest surface point lies on one of them,
        which holds unless the part's triangles are much larger than the gap).
        """
        from trimesh.triangles import closest_point, points_to_barycentric

        V, F, ptr = self.V, self.F, self.ptr
        kk = min(k, len(self.verts))
        _, nn = self.tree.query(points, k=kk)
        nn = self.verts[np.asarray(nn).reshape(len(points), kk)]
        cand_p, cand_f = [], []
        for j in range(kk):
            v = nn[:, j]
            n_inc = ptr[v + 1] - ptr[v]
            rep = np.repeat(np.arange(len(points)), n_inc)
            # the runs ptr[v] .. ptr[v + 1] laid end to end
            off = np.arange(int(n_inc.sum())) - np.repeat(np.cumsum(n_inc) - n_inc - ptr[v], n_inc)
            cand_p.append(rep)
            cand_f.append(self.faces_of[self.order[off] // 3])
        cp, cf = np.concatenate(cand_p), np.concatenate(cand_f)
        q = closest_point(V[F[cf]], points[cp])
        d = np.linalg.norm(q - points[cp], axis=1)
        best = np.full(len(points), np.inf)
        np.minimum.at(best, cp, d)
        pick = np.full(len(points), -1, np.int64)
        hit = np.flatnonzero(d <= best[cp])
        pick[cp[hit]] = hit  # any candidate at the minimum
        face = cf[pick]
        bary = points_to_barycentric(V[F[face]], q[pick])
        bary = np.clip(bary, BARYCENTRIC_MIN, None)
        bary /= bary.sum(axis=1, keepdims=True)
        return best, face, bary


def component_gaps(mesh: Mesh, within: float, comp: np.ndarray | None = None) -> tuple[np.ndarray, list]:
    """Gaps between the parts of ``mesh`` and the vertex-to-surface links closer than ``within``.

    ``comp`` gives each face's part (default: the mesh's connected components).

    Returns ``gap`` (k, k): the smallest distance from a vertex of one part
    to the surface of the other (inf where none is within ``within`` plus the
    part's longest edge, beyond which no vertex is looked at), and
    ``links``: for each ordered pair (a, b) with a gap within ``within``,
    ``(a, b, vertex, distance, face, barycentric)`` arrays of the vertices of
    a within ``within`` of b's surface and their nearest points on it.
    """
    comp = mesh.face_components() if comp is None else np.asarray(comp, np.int64)
    k = int(comp.max()) + 1
    V = np.asarray(mesh.vertices)
    parts = [_Part(mesh, np.flatnonzero(comp == c)) for c in range(k)]
    verts = [part.verts for part in parts]
    e = mesh.edges
    elen = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    vcomp = np.full(len(V), -1, np.int64)
    for c in range(k):
        vcomp[verts[c]] = c
    longest = np.zeros(k)
    np.maximum.at(longest, vcomp[e[:, 0]], elen)
    gap = np.full((k, k), np.inf)
    links = []
    for b in range(k):
        reach = within + longest[b]
        for a in range(k):
            if a == b:
                continue
            d0, _ = parts[b].tree.query(V[verts[a]], distance_upper_bound=reach)
            near = verts[a][np.isfinite(d0)]
            if not len(near):
                continue
            d, face, bary = parts[b].nearest(V[near])
            gap[a, b] = d.min()
            ok = d <= within
            if ok.any():
                links.append((a, b, near[ok], d[ok], face[ok], bary[ok]))
    return np.minimum(gap, gap.T), links


def _fuse_bridges(mesh: Mesh, links: list, spacing: float, cap: int, band: float) -> Bridges:
    """At most one bridge per ``spacing`` along each contact (links within ``band`` of the gap), shortest first."""
    out = []
    by_pair: dict = {}
    for a, b, v, d, face, bary in links:
        by_pair.setdefault((min(a, b), max(a, b)), []).append((v, d, face, bary))
    for key in sorted(by_pair):
        v = np.concatenate([x[0] for x in by_pair[key]])
        d = np.concatenate([x[1] for x in by_pair[key]])
        face = np.concatenate([x[2] for x in by_pair[key]])
        bary = np.concatenate([x[3] for x in by_pair[key]])
        near = d <= d.min() + band
        v, d, face, bary = v[near], d[near], face[near], bary[near]
        fv, bv = _corner_point(mesh, v)
        pv, pf = _points(mesh, fv, bv), _points(mesh, face, bary)
        # greedy: shortest links first, none within spacing of a chosen one
        chosen: list[int] = []
        for i in np.argsort(d, kind="stable"):
            if chosen and np.linalg.norm(pv[chosen] - pv[i], axis=1).min() < spacing:
                continue
            chosen.append(int(i))
            if len(chosen) >= cap:
                break
        c = np.asarray(chosen, np.int64)
        out.append(Bridges(np.stack([fv[c], face[c]], 1), np.stack([bv[c], bary[c]], 1),
                           np.stack([pv[c], pf[c]], 1), np.linalg.norm(pv[c] - pf[c], axis=1)))
    return Bridges.concatenate(out)


def _nearest_gap(mesh: Mesh, comp: np.ndarray, label: np.ndarray) -> float:
    """Smallest vertex-to-vertex distance from the group of part 0 to the other groups."""
    from scipy.spatial import cKDTree

    F = np.asarray(mesh.faces)
    inside = label[comp] == label[0]
    a, b = np.unique(F[inside]), np.unique(F[~inside])
    return float(cKDTree(np.asarray(mesh.vertices)[b]).query(np.asarray(mesh.vertices)[a])[0].min())


def _widest_joined_gap(gap: np.ndarray) -> float:
    """The largest edge of a minimum spanning tree of the parts' gaps: the widest gap fusing must cross."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    # csgraph reads 0 as no edge: touching parts get a tiny positive weight
    w = np.where(np.isfinite(gap), np.maximum(gap, 1e-300), 0.0)
    np.fill_diagonal(w, 0.0)
    tree = minimum_spanning_tree(w).toarray()
    return float(tree.max()) if tree.size else 0.0


def _joined(k: int, pairs) -> np.ndarray:
    pairs = np.asarray(list(pairs), np.int64).reshape(-1, 2)
    return _connected_components(k, pairs[:, 0], pairs[:, 1])[1]


# ----------------------------------------------------------------------------
# voxelising
# ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Volume:
    """The solid a surface encloses, as voxels: voxel (i, j, k) is the cube
    of side ``pitch`` whose lowest corner is ``origin + pitch * (i, j, k)``."""

    solid: np.ndarray
    origin: np.ndarray
    pitch: float

    def __post_init__(self) -> None:
        self.solid.setflags(write=False)
        self.origin.setflags(write=False)


def voxel_solid(vertices: np.ndarray, faces: np.ndarray, resolution: int, close_gap: float = 0.0):
    """The filled voxel grid of a surface: ``(solid, origin, pitch)``.

    The grid has ``resolution`` cubic voxels (side ``pitch``) along the
    longest side of the bounding box, plus padding. The surface is marked by
    subdividing the faces to edges under ``pitch / 2`` and marking the voxel
    of every vertex, so a connected surface marks 26-connected voxels.

    ``solid`` is a boolean (X, Y, Z) array; voxel (i, j, k) is the cube of
    side ``pitch`` whose lowest corner is ``origin + pitch * (i, j, k)``.
    ``close_gap``: gaps up to about this width between marked voxels are
    closed (a morphological closing of radius ``ceil(close_gap / 2 pitch)``
    voxels), so that parts that close make one solid.
    """
    from scipy import ndimage
    from trimesh.remesh import subdivide_to_size

    V = np.asarray(vertices, np.float64)
    lo, hi = V.min(axis=0), V.max(axis=0)
    pitch = float((hi - lo).max()) / int(resolution)
    radius = int(np.ceil(close_gap / (2.0 * pitch))) if close_gap > 0 else 0
    # padding: one voxel so the outside is connected, plus the closing's reach
    pad = 1 + radius
    origin = lo - pad * pitch
    shape = tuple(int(x) for x in np.floor((hi - origin) / pitch).astype(np.int64) + 1 + pad)
    fine_v, _ = subdivide_to_size(V, np.asarray(faces, np.int64), max_edge=pitch / 2, max_iter=64)
    ijk = np.clip(np.floor((fine_v - origin) / pitch).astype(np.int64), 0, np.array(shape) - 1)
    solid = np.zeros(shape, bool)
    solid[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    if radius:
        # the padding keeps the erosion away from the border, so the closing is exact
        solid = ndimage.binary_closing(solid, structure=ndimage.generate_binary_structure(3, 3),
                                       iterations=radius)
    # the outside is 6-connected to the padding; a marked surface closes at 26
    solid = ndimage.binary_fill_holes(solid)
    return solid, origin, pitch




# ----------------------------------------------------------------------------
# the public entry
# ----------------------------------------------------------------------------


def _choice(name: str, value, allowed: tuple) -> str:
    if value not in allowed:
        raise InputError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value


def _positive(name: str, value, integer: bool = False):
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value) == int(value)
    if not ok or not np.isfinite(value) or value <= 0:
        what = "a positive integer" if integer else "a positive number"
        raise InputError(f"{name} must be {what}, got {value!r}")
    return int(value) if integer else float(value)


def check_prepare_options(options: dict) -> dict:
    """Validated pre-processing options (unknown names and bad values are one-line errors)."""
    unknown = sorted(set(options) - set(PREPARE_DEFAULTS))
    if unknown:
        raise InputError(f"unknown pre-processing option(s) {', '.join(unknown)}; "
                         f"expected some of {', '.join(PREPARE_DEFAULTS)}")
    o = {**PREPARE_DEFAULTS, **{k: v for k, v in options.items() if v is not None}}
    _choice("repair", o["repair"], ("auto", "off"))
    _choice("fuse", o["fuse"], ("auto", "off"))
    _choice("voxelize", o["voxelize"], ("auto", "on", "off"))
    for name in ("fuse_tolerance", "bridge_spacing"):
        o[name] = _positive(name, o[name])
    if not isinstance(o["contact_band"], (int, float)) or not np.isfinite(o["contact_band"]) or o["contact_band"] < 0:
        raise InputError(f"contact_band must be a number >= 0, got {o['contact_band']!r}")
    for name in ("max_bridges_per_contact", "max_parts"):
        o[name] = _positive(name, o[name], integer=True)
    o["voxel_resolution"] = _positive("voxel_resolution", o["voxel_resolution"], integer=True)
    if o["voxel_resolution"] < 8:
        raise InputError(f"voxel_resolution must be at least 8 voxels, got {o['voxel_resolution']}")
    return o


def prepare_mesh(mesh: Mesh, **options) -> Preparation:
    """Make ``mesh`` one connected 2-manifold for its distances, or refuse it (module docstring).

    Options (:data:`PREPARE_DEFAULTS`): ``repair`` ("auto" | "off"),
    ``fuse`` ("auto" | "off"), ``fuse_tolerance``, ``contact_band`` and
    ``bridge_spacing`` (in mean edge lengths), ``max_bridges_per_contact``, ``voxelize``
    ("auto" | "on" | "off"), ``max_parts`` (more parts: voxelise when
    "auto"), ``voxel_resolution`` (voxels along the longest side).
    """
    o = check_prepare_options(options)
    topo = mesh.topology()
    n_parts = topo.n_components
    counts = dict(n_parts=n_parts, n_nonmanifold_edges=topo.n_nonmanifold_edges,
                  n_nonmanifold_vertices=topo.n_nonmanifold_vertices)
    where = mesh.source or "the mesh"
    parts = f"{n_parts} separate parts"
    if o["voxelize"] == "on" or (o["voxelize"] == "auto" and n_parts > o["max_parts"]):
        why = "as asked" if o["voxelize"] == "on" else f"it has {parts}, more than max_parts = {o['max_parts']}"
        from scipy import ndimage

        tol = o["fuse_tolerance"] * mesh.mean_edge_length
        solid, origin, pitch = voxel_solid(mesh.vertices, mesh.faces, o["voxel_resolution"], tol)
        _, pieces = ndimage.label(solid, structure=ndimage.generate_binary_structure(3, 3))
        if pieces > 1:
            raise InputError(f"{where}: its voxelised volume ({o['voxel_resolution']} voxels of {pitch:.4g} along "
                             f"the longest side, gaps closed up to {tol:.4g}) falls apart into {pieces} pieces; "
                             "raise --fuse-tolerance or lower --voxel-resolution to join parts farther apart")
        msg = (f"{where}: distances are inner distances of the enclosed volume, {int(solid.sum())} voxels of "
               f"{pitch:.4g} ({o['voxel_resolution']} along the longest side; {why})")
        logger.warning(msg)
        return Preparation(mesh, np.arange(mesh.n_vertices, dtype=np.int64), Bridges.empty(),
                           volume=Volume(solid, np.asarray(origin, np.float64), float(pitch)),
                           voxel_resolution=o["voxel_resolution"], gap_tolerance=tol, actions=(msg,),
                           input_hash=mesh.content_hash(), **counts)
    actions = []
    work, origin, bridges = mesh, np.arange(mesh.n_vertices, dtype=np.int64), Bridges.empty()
    if not topo.is_manifold:
        what = (f"{topo.n_nonmanifold_edges} non-manifold edge(s) and "
                f"{topo.n_nonmanifold_vertices} non-manifold vertex(es)")
        if o["repair"] == "off":
            raise InputError(f"{where} has {what}; the geodesic codes need a 2-manifold "
                             "(repair is off; --repair auto splits them)")
        work, origin = split_nonmanifold(mesh)
        after = work.topology()
        if not after.is_manifold:
            raise InputError(f"{where} has {what}, and splitting them left {after.n_nonmanifold_edges} "
                             f"edge(s) and {after.n_nonmanifold_vertices} vertex(es) non-manifold")
        bridges = _split_bridges(work, origin)
        actions.append(f"{where}: split {what} into {work.n_vertices - mesh.n_vertices} added "
                       "vertices, joined to their originals at distance 0")
    # parts are the input's components: the copies of a split vertex are
    # already joined by their length-0 bridges (faces keep their order)
    k = n_parts
    largest = 0.0
    h = work.mean_edge_length
    tol = o["fuse_tolerance"] * h
    if k > 1:
        if o["fuse"] == "off":
            raise InputError(f"{where} has {k} separate parts and fusing is off; the distances need one "
                             "connected surface (--fuse auto bridges close parts, --voxelize on uses the volume, "
                             "--largest-part keeps the largest)")
        gap, links = component_gaps(work, tol, mesh.face_components())
        pairs = [(a, b) for a, b, *_ in links]
        label = _joined(k, pairs) if pairs else np.arange(k)
        if len(np.unique(label)) > 1:
            # the gap that would join the rest: the smallest gap leaving the part of component 0
            need = _nearest_gap(work, mesh.face_components(), label)
            raise InputError(f"{where} has {k} separate parts, and {int(len(np.unique(label)))} groups of them "
                             f"are farther apart than the fusing tolerance {tol:.4g} "
                             f"({o['fuse_tolerance']:g} mean edges; the nearest gap between them is about "
                             f"{need:.4g}, {need / h:.2g} mean edges); raise --fuse-tolerance, use --voxelize on or "
                             "keep the largest part (--largest-part)")
        fused = _fuse_bridges(work, links, o["bridge_spacing"] * h, o["max_bridges_per_contact"],
                              o["contact_band"] * h)
        largest = _widest_joined_gap(gap)
        actions.append(f"{where}: fused {k} separate parts with {len(fused)} bridges where they meet; the "
                       f"widest gap they cross is {largest:.3g} ({largest / h:.2g} mean edges; the tolerance "
                       f"is {o['fuse_tolerance']:g})")
        bridges = Bridges.concatenate([bridges, fused])
    for a in actions:
        logger.warning(a)
    return Preparation(work, origin, bridges, n_split=work.n_vertices - mesh.n_vertices, largest_gap=largest,
                       gap_tolerance=tol, actions=tuple(actions),
                       input_hash=mesh.content_hash(), **counts)
