"""Pre-processing of meshes (paper Sec. 7): repair, fusing by bridges, voxelising."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import shortest_path

from conftest import data_path, grid_mesh, icosphere
from intrinsym.distances import intrinsic_distances
from intrinsym.distances.bridged import bridge_closure, bridged_distances
from intrinsym.distances.volume import VolumeSolver
from intrinsym.errors import InputError
from intrinsym.sampling import Samples, sample_shape
from intrinsym.shapes import Mesh, load_mesh
from intrinsym.shapes.prepare import check_prepare_options, prepare_mesh, split_nonmanifold


def book(pages: int = 3, k: int = 6, width: float = 1.0, length: float = 2.0):
    """``pages`` flat sheets sharing one spine (the z axis): its k edges are non-manifold when pages > 2."""
    spine = np.stack([np.zeros(k + 1), np.zeros(k + 1), np.linspace(0, length, k + 1)], 1)
    V, F = [spine], []
    for p in range(pages):
        ang = 2 * np.pi * p / pages
        d = np.array([np.cos(ang), np.sin(ang), 0.0])
        base = sum(len(v) for v in V)
        V.append(np.vstack([spine + d * width * (i / k) for i in range(1, k + 1)]))

        def idx(i, j, base=base):
            return j if i == 0 else base + (i - 1) * (k + 1) + j

        for i in range(k):
            for j in range(k):
                a, b, c, e = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
                F += [[a, b, c], [a, c, e]]
    return np.vstack(V), np.array(F)


def bowtie(k: int = 6):
    """Two flat unit squares in the plane z = 0 touching at one corner (0, 0): a pinched vertex."""
    V, F = grid_mesh(k + 1, k + 1)
    V2 = -V  # the square [-1, 0]^2; its corner (0, 0) is vertex 0 of both
    F2 = F + len(V)
    corner2 = 0 + len(V)
    F2 = np.where(F2 == corner2, 0, F2)
    return np.r_[V, V2], np.r_[F, F2]


def _point_samples(mesh: Mesh, points: np.ndarray) -> Samples:
    """Samples at given surface points (their faces found by barycentric coordinates)."""
    from trimesh.triangles import points_to_barycentric

    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    tri = V[F]
    faces, barys = [], []
    for p in points:
        b = points_to_barycentric(tri, np.repeat(p[None], len(F), 0))
        plane = np.abs(np.einsum("fk,fkd->fd", b, tri) - p).max(axis=1) < 1e-9
        ok = np.flatnonzero(plane & (b.min(axis=1) > 1e-9))
        faces.append(ok[0])
        barys.append(b[ok[0]])
    return Samples(positions=np.asarray(points, np.float64), spacing=0.1, face=np.array(faces, np.int64),
                   barycentric=np.array(barys))


# ---------------------------------------------------------------- repair


def test_a_manifold_mesh_is_left_as_it_is():
    m = Mesh.from_arrays(*icosphere(2))
    work, origin = split_nonmanifold(m)
    assert work is m and np.array_equal(origin, np.arange(m.n_vertices))
    p = prepare_mesh(m)
    assert p.mesh is m and len(p.bridges) == 0 and p.actions == () and not p.voxelize


@pytest.mark.parametrize("make, what", [(bowtie, "vertex"), (book, "edge")])
def test_split_makes_a_manifold_with_the_same_faces(make, what):
    V, F = make()
    m = Mesh.from_arrays(V, F)
    t = m.topology()
    assert not t.is_manifold and (t.n_nonmanifold_vertices if what == "vertex" else t.n_nonmanifold_edges) > 0
    work, origin = split_nonmanifold(m)
    assert work.topology().is_manifold
    assert work.n_faces == m.n_faces
    # every face has the same corners in space, and each vertex copies its origin
    np.testing.assert_array_equal(np.asarray(work.vertices)[work.faces], np.asarray(m.vertices)[m.faces])
    np.testing.assert_array_equal(origin[work.faces], m.faces)
    added = work.n_vertices - m.n_vertices
    # the bowtie's pinch gets one copy; no spine edge of the 3-page book has two faces, so every
    # page is cut off at each of the 7 spine vertices: two copies each
    assert added == (1 if what == "vertex" else 14)
    assert work.topology().n_components == (2 if what == "vertex" else 3)


def test_repair_keeps_the_distances_through_a_pinch():
    # exact geodesics on two squares touching at a corner: from x in one to y in the other the
    # path goes through the corner, |x| + |y|
    m = Mesh.from_arrays(*bowtie())
    pts = np.array([[0.55, 0.35, 0.0], [0.13, 0.71, 0.0], [-0.45, -0.2, 0.0], [-0.31, -0.83, 0.0]])
    s = _point_samples(m, pts)
    D = intrinsic_distances(m, s, method="exact", cache=False, workers=1).matrix
    r = np.linalg.norm(pts, axis=1)
    for i in range(2):
        for j in range(2, 4):
            assert D[i, j] == pytest.approx(r[i] + r[j], rel=1e-6)
    assert D[0, 1] == pytest.approx(np.linalg.norm(pts[0] - pts[1]), rel=1e-6)


def test_exact_geodesics_run_on_a_non_manifold_edge_after_repair(caplog):
    # the exact code segfaults on the 3-page book as it is (checked by hand); repaired, page 2
    # reaches page 0 across the spine: unfolded, the straight line between them
    V, F = book(k=8)
    m = Mesh.from_arrays(V, F)
    d = [np.array([np.cos(a), np.sin(a), 0.0]) for a in 2 * np.pi * np.arange(3) / 3]
    x = 0.37 * d[0] + [0, 0, 0.55]
    y = 0.61 * d[2] + [0, 0, 1.42]
    s = _point_samples(m, np.array([x, y]))
    with caplog.at_level(logging.WARNING, logger="intrinsym"):
        D = intrinsic_distances(m, s, method="exact", cache=False, workers=1)
    assert "split 8 non-manifold edge(s)" in caplog.text
    true = np.hypot(0.37 + 0.61, 1.42 - 0.55)
    # the split cuts the three pages apart, joined again at the spine vertices: the path crosses
    # the spine at a vertex, at most one spine step (0.25) longer than across the edge
    assert true - 1e-9 <= D.matrix[0, 1] <= true + 0.25
    assert D.preparation["split_vertices"] > 0 and D.preparation["bridges"] > 0


def test_repair_off_refuses_with_the_counts():
    m = Mesh.from_arrays(*book())
    with pytest.raises(InputError, match=r"6 non-manifold edge\(s\) and 0 non-manifold vertex\(es\).*repair is off"):
        prepare_mesh(m, repair="off")


def test_repair_changes_fast_marching_little_on_scape():
    # SCAPE's one pinched vertex (419): fast marching ran on the mesh as it is before the repair
    from intrinsym.distances import _compute, _symmetric, make_solver

    m = load_mesh(data_path("3d/scape/mesh000.off"))
    s = sample_shape(m, 150, rng=0)
    old = _symmetric(_compute(make_solver(m, s, "fmm"), len(s), "fmm"), "mean")
    new = intrinsic_distances(m, s, cache=False).matrix
    assert np.abs(old - new).max() < 1e-3 * old.max()


# ---------------------------------------------------------------- bridged distances


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 4), st.integers(1, 6))
def test_bridged_distances_are_shortest_paths_over_surface_and_bridges(seed, parts, n_bridges):
    # parts are point clusters with Euclidean distances inside (a metric), inf between; the
    # reference is all-pairs shortest paths over the complete graph plus the bridges
    rng = np.random.default_rng(seed)
    part = rng.integers(parts, size=30)
    P = rng.random((30, 2)) + 3.0 * part[:, None]
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    D[part[:, None] != part[None]] = np.inf
    n = 18
    ends = rng.integers(n, 30, size=(n_bridges, 2)) - n
    length = rng.random(n_bridges) * 2.0
    G = np.where(np.isfinite(D), D, 0.0)
    for (a, b), w in zip(ends + n, length):
        if a != b:
            old = G[a, b] if G[a, b] > 0 else np.inf
            G[a, b] = G[b, a] = min(old, w) if w > 0 else 1e-300
    ref = shortest_path(G, directed=False)[:n, :n]
    got = bridged_distances(D, n, ends, length)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def test_bridge_closure_keeps_the_shortest_of_parallel_bridges():
    C = bridge_closure(np.array([[0.0, np.inf], [np.inf, 0.0]]), np.array([[0, 1], [1, 0]]), np.array([2.0, 0.5]))
    np.testing.assert_array_equal(C, [[0.0, 0.5], [0.5, 0.0]])


# ---------------------------------------------------------------- fusing


def _two_spheres(gap: float, subdivisions: int = 3):
    V1, F1 = icosphere(subdivisions)
    return Mesh.from_arrays(np.r_[V1, V1 + [2.0 + gap, 0.0, 0.0]], np.r_[F1, F1 + len(V1)])


def _at_vertices(m: Mesh, vertices) -> Samples:
    """Samples a hair inside a face at each of ``vertices``."""
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    faces = np.array([np.flatnonzero((F == v).any(axis=1))[0] for v in vertices])
    b = np.full((len(vertices), 3), 1e-6)
    for r, (f, v) in enumerate(zip(faces, vertices)):
        b[r, list(F[f]).index(v)] = 1 - 2e-6
    return Samples(positions=np.einsum("nk,nkd->nd", b, V[F[faces]]), spacing=0.1, face=faces, barycentric=b)


def test_close_parts_are_fused_and_the_gap_crossed_at_its_length(caplog):
    # from the far pole of one unit sphere to the far pole of the other: half a great circle,
    # the gap, half a great circle
    gap = 0.05
    m = _two_spheres(gap)
    V = np.asarray(m.vertices)
    poles = [int(np.argmin(np.linalg.norm(V - p, axis=1))) for p in ([-1.0, 0, 0], [3.0 + gap, 0, 0])]
    with caplog.at_level(logging.WARNING, logger="intrinsym"):
        D = intrinsic_distances(m, _at_vertices(m, poles), method="exact", cache=False, workers=1)
    assert "fused 2 separate parts" in caplog.text
    assert D.preparation["bridges"] >= 1 and D.preparation["largest_gap"] == pytest.approx(gap, rel=0.05)
    far = np.linalg.norm(V[poles[0]] - [-1.0, 0, 0]) + np.linalg.norm(V[poles[1]] - [3.0 + gap, 0, 0])
    # the icosphere's geodesics are a little shorter than the round sphere's (pi each)
    assert 2 * np.pi * 0.98 + gap - far <= D.matrix[0, 1] <= 2 * np.pi + gap + 1e-6


def test_parts_beyond_the_tolerance_are_refused_with_the_gap():
    # icosphere(2) has edges of about 0.3: a gap of 1 is over 3 of them
    m = _two_spheres(1.0, subdivisions=2)
    with pytest.raises(InputError, match=r"2 separate parts.*tolerance .*nearest gap between them is about 1, 3\.3 mean edges"):
        prepare_mesh(m)
    p = prepare_mesh(m, fuse_tolerance=5.0)
    # one from each side of the contact (a vertex of one sphere to the other's surface, and back)
    assert 1 <= len(p.bridges) <= 2 and p.largest_gap == pytest.approx(1.0, rel=0.02)


def test_fuse_off_refuses_separate_parts():
    with pytest.raises(InputError, match="2 separate parts and fusing is off"):
        prepare_mesh(_two_spheres(0.05, 2), fuse="off")


def test_bridges_are_spaced_along_a_contact():
    # two flat sheets 0.01 apart along their whole length: bridges one per spacing, not one per vertex
    V, F = grid_mesh(21, 5, width=2.0, height=0.4)
    V2 = V + [0.0, 0.41, 0.0]
    m = Mesh.from_arrays(np.r_[V, V2], np.r_[F, F + len(V)])
    p = prepare_mesh(m, bridge_spacing=3.0)
    h = m.mean_edge_length
    ends = p.bridges.positions[:, 0]
    gaps = np.linalg.norm(ends[:, None] - ends[None], axis=2) + np.eye(len(ends)) * 1e9
    assert gaps.min() >= 3.0 * h - 1e-9
    assert 2 <= len(p.bridges) <= 2.0 / (3.0 * h) + 2
    # the ends sit a hair (1e-6 in barycentric coordinates) inside a face at the vertices
    np.testing.assert_allclose(p.bridges.length, 0.01, rtol=1e-4)


def test_the_fused_ant_of_pyvista():
    # pyvista's ant: 15 closed parts, the widest gap between them 1.1 mean edges
    m = load_mesh(data_path("3d/pip/pyvista_ant.ply"))
    p = prepare_mesh(m)
    assert p.n_parts == 15 and len(p.bridges) > 14
    assert p.largest_gap / m.mean_edge_length == pytest.approx(1.1, abs=0.05)
    D = intrinsic_distances(m, sample_shape(m, 150, rng=0), cache=False)
    assert np.isfinite(D.matrix).all() and D.preparation["parts"] == 15


# ---------------------------------------------------------------- voxelising


def _box(extents=(1.0, 0.6, 0.4)):
    import trimesh

    b = trimesh.creation.box(extents=extents).subdivide().subdivide().subdivide()
    return Mesh.from_arrays(b.vertices, b.faces)


def test_volume_distance_in_a_solid_box_is_near_the_straight_line():
    # a box is convex: its inner distance is the Euclidean one; the grid path is never shorter
    # (max with the straight line), longer by 2.5% on average (26-neighbour steps alone: 8%)
    # and at most by a few voxels (each end sits at its voxel's centre)
    m = _box()
    p = prepare_mesh(m, voxelize="on", voxel_resolution=32)
    s = sample_shape(m, 80, rng=1)
    D = VolumeSolver(p.volume, s).rows(np.arange(len(s)))
    E = np.linalg.norm(s.positions[:, None] - s.positions[None], axis=2)
    assert (D >= E - 1e-12).all()
    off = E > 0
    assert ((D[off] - E[off]) / E[off]).mean() < 0.04
    assert (D <= 1.06 * E + 3 * p.volume.pitch).all()
    # and the solid is filled: the box's volume, to a layer of voxels
    assert p.volume.solid.sum() * p.volume.pitch ** 3 == pytest.approx(0.24, rel=0.35)


def _cubes(cells, size: float) -> Mesh:
    """The closed surface of a set of lattice cubes (each side a square of two triangles)."""
    cells = {tuple(c) for c in cells}
    index: dict = {}
    faces = []
    quads = {(1, 0, 0): [(1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1)], (-1, 0, 0): [(0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0)],
             (0, 1, 0): [(0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0)], (0, -1, 0): [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)],
             (0, 0, 1): [(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], (0, 0, -1): [(0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0)]}
    for c in sorted(cells):
        for n, quad in quads.items():
            if tuple(np.add(c, n)) in cells:
                continue
            ids = [index.setdefault(tuple(np.add(c, q)), len(index)) for q in quad]
            faces += [[ids[0], ids[1], ids[2]], [ids[0], ids[2], ids[3]]]
    V = np.array(sorted(index, key=index.get), np.float64) * size
    return Mesh.from_arrays(V, np.array(faces))


def test_volume_distance_goes_around_a_reflex_corner():
    # an L-shaped solid: between the ends of its two arms the inner distance bends at the inner corner
    m = _cubes([(i, 0, 0) for i in range(4)] + [(0, j, 0) for j in range(1, 4)], 0.5)
    assert m.topology().is_manifold and m.topology().is_closed
    p = prepare_mesh(m, voxelize="on", voxel_resolution=64)
    x, y, c = np.array([2.0, 0.25, 0.25]), np.array([0.25, 2.0, 0.25]), np.array([0.5, 0.5, 0.25])
    s = Samples(positions=np.array([x, y]), spacing=0.1)
    d = VolumeSolver(p.volume, s).rows(np.array([0]))[0, 1]
    true = np.linalg.norm(x - c) + np.linalg.norm(c - y)
    assert true * 0.97 <= d <= true * 1.05  # measured 1.025
    assert d > 1.2 * np.linalg.norm(x - y)  # not the straight line, which leaves the solid


def test_many_parts_are_voxelised_with_a_message(caplog):
    # 4 overlapping boxes are 4 parts: more than max_parts = 3
    boxes = [_box((1.0, 0.3, 0.3)) for _ in range(4)]
    V = np.vstack([np.asarray(b.vertices) + [0.8 * i, 0.0, 0.0] for i, b in enumerate(boxes)])
    F = np.vstack([np.asarray(b.faces) + i * boxes[0].n_vertices for i, b in enumerate(boxes)])
    m = Mesh.from_arrays(V, F)
    with caplog.at_level(logging.WARNING, logger="intrinsym"):
        D = intrinsic_distances(m, sample_shape(m, 60, rng=0), cache=False, prepare=dict(max_parts=3))
    assert "inner distances of the enclosed volume" in caplog.text and "more than max_parts = 3" in caplog.text
    assert D.method == "volume" and np.isfinite(D.matrix).all() and D.preparation["voxelize"]


def test_a_volume_that_falls_apart_is_refused():
    with pytest.raises(InputError, match="falls apart into 2 pieces"):
        prepare_mesh(_two_spheres(1.0, 2), voxelize="on")


# ---------------------------------------------------------------- options


@pytest.mark.parametrize("options, pattern", [
    (dict(repair="yes"), "repair must be one of 'auto', 'off'"),
    (dict(fuse="on"), "fuse must be one of 'auto', 'off'"),
    (dict(voxelize=True), "voxelize must be one of"),
    (dict(fuse_tolerance=0), "fuse_tolerance must be a positive number"),
    (dict(fuse_tolerance=float("nan")), "fuse_tolerance must be a positive number"),
    (dict(max_parts=2.5), "max_parts must be a positive integer"),
    (dict(voxel_resolution=4), "voxel_resolution must be at least 8"),
    (dict(bridges=3), "unknown pre-processing option"),
])
def test_bad_prepare_options(options, pattern):
    with pytest.raises(InputError, match=pattern):
        check_prepare_options(options)


# ---------------------------------------------------------------- random non-manifold meshes


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 4), st.integers(1, 4))
def test_split_of_random_glued_sheets(seed, sheets, glue):
    # flat sheets stacked apart, then some of their vertices identified (pinches) and, when two
    # glued vertices are adjacent on both sheets, edges shared by more than two faces
    rng = np.random.default_rng(seed)
    V0, F0 = grid_mesh(4, 4)
    V = np.vstack([V0 + [0.0, 0.0, 0.5 * s] for s in range(sheets)])
    F = np.vstack([F0 + s * len(V0) for s in range(sheets)])
    target = np.arange(len(V))
    for _ in range(glue):
        a, b = rng.choice(sheets, 2, replace=False)
        v = rng.integers(len(V0), size=rng.integers(1, 4))
        target[b * len(V0) + v] = a * len(V0) + v  # vertex v of sheet b becomes vertex v of sheet a
    m = Mesh.from_arrays(V, target[F])
    work, origin = split_nonmanifold(m)
    t = work.topology()
    assert t.is_manifold
    np.testing.assert_array_equal(np.asarray(work.vertices)[work.faces], np.asarray(m.vertices)[m.faces])
    np.testing.assert_array_equal(origin[work.faces], m.faces)
    # a manifold mesh is a fixed point
    again, origin2 = split_nonmanifold(work)
    assert again is work and np.array_equal(origin2, np.arange(work.n_vertices))
    n_split = work.n_vertices - m.n_vertices
    assert (n_split > 0) == (not m.topology().is_manifold)
    # sheets 0.5 apart are within the fusing tolerance (2 edges of 1/3): always one piece; the
    # split's bridges come first and join each copy to its original at (almost) no length
    p = prepare_mesh(m)
    assert p.n_split == n_split and len(p.bridges) >= n_split
    assert (p.bridges.length[:n_split] < 1e-5).all()
    D = intrinsic_distances(m, sample_shape(m, 12, rng=seed), cache=False, prepare=p).matrix
    assert np.isfinite(D).all()


def test_a_degenerate_face_is_not_split_at_its_repeated_corner():
    # a pinched bowtie plus a face (a, a, b) that repeats a vertex: only the pinch is split
    V, F = bowtie()
    F = np.r_[F, [[5, 5, 6]]]
    work, origin = split_nonmanifold(Mesh.from_arrays(V, F))
    assert work.n_vertices == len(V) + 1 and origin[-1] == 0


def test_a_preparation_of_another_mesh_is_refused():
    a, b = Mesh.from_arrays(*icosphere(1)), Mesh.from_arrays(*bowtie())
    with pytest.raises(InputError, match="made of another mesh"):
        intrinsic_distances(b, sample_shape(b, 10, rng=0), cache=False, prepare=prepare_mesh(a))


def test_an_explicit_method_on_a_voxelised_mesh_is_said_to_be_replaced(caplog):
    m = _box()
    with caplog.at_level(logging.WARNING, logger="intrinsym"):
        D = intrinsic_distances(m, sample_shape(m, 20, rng=0), method="exact", cache=False,
                                prepare=dict(voxelize="on", voxel_resolution=16))
    assert D.method == "volume" and "--method exact does not apply to a voxelised volume" in caplog.text


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_nearest_surface_points_agree_with_brute_force(seed):
    # points within about an edge of a sphere's surface: the candidate faces (around the 8 nearest
    # vertices) hold the nearest point, as a search over every face finds it
    from trimesh.triangles import closest_point

    from intrinsym.shapes.prepare import _Part

    m = Mesh.from_arrays(*icosphere(2))
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(20, 3))
    P = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.8, 1.2, size=(20, 1))
    dist, face, bary = _Part(m, np.arange(m.n_faces)).nearest(P)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    brute = np.array([np.linalg.norm(closest_point(V[F], np.repeat(p[None], len(F), 0)) - p, axis=1).min()
                      for p in P])
    np.testing.assert_allclose(dist, brute, rtol=0, atol=1e-12)
    # the point returned lies on the face it names, at that distance (to the 1e-6 clamp)
    q = np.einsum("nk,nkd->nd", bary, V[F[face]])
    np.testing.assert_allclose(np.linalg.norm(q - P, axis=1), brute, atol=1e-5)
