"""Tests of intrinsym.shapes.mesh: loaders, validation, topology, areas, sampling."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intrinsym.errors import InputError
from intrinsym.shapes.mesh import Mesh, MeshTopology
from intrinsym.shapes.mesh_io import load_mesh

# ----------------------------------------------------------------------------
# small meshes with known answers
# ----------------------------------------------------------------------------

TET_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])

CUBE_V = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    dtype=float,
)
CUBE_QUADS = np.array(
    [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
)

# two unit squares side by side, as two quads
QUAD_V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], dtype=float)
QUAD_P = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])


def fan(polys) -> np.ndarray:
    """Expected fan triangulation (p0, pi, pi+1)."""
    out = []
    for p in polys:
        for i in range(1, len(p) - 1):
            out.append([p[0], p[i], p[i + 1]])
    return np.array(out, dtype=np.int64)


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """An open n x n square grid of 2 n^2 triangles in the z=0 plane."""
    xs, ys = np.meshgrid(np.arange(n + 1, dtype=float), np.arange(n + 1, dtype=float), indexing="xy")
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    f = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            b, c, d = a + 1, a + n + 2, a + n + 1
            f += [[a, b, c], [a, c, d]]
    return v, np.array(f)


def annulus(n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    t = 2 * np.pi * np.arange(n) / n
    inner = np.stack([np.cos(t), np.sin(t), np.zeros(n)], axis=1)
    v = np.concatenate([inner, 2 * inner])
    f = []
    for i in range(n):
        j = (i + 1) % n
        f += [[i, j, n + j], [i, n + j, n + i]]
    return v, np.array(f)


def fmt(x: float) -> str:
    return format(float(x), ".17g")


def write_off(path: Path, v, polys, *, inline_counts=False, comments=False, header="OFF") -> Path:
    lines = []
    if comments:
        lines.append("# a comment before the header")
    if inline_counts:
        lines.append(f"{header} {len(v)} {len(polys)} 0")
    else:
        lines += [header, f"{len(v)} {len(polys)} 0"]
    if comments:
        lines.append("   # indented comment")
    for p in v:
        lines.append(" ".join(fmt(x) for x in p) + ("  # vertex" if comments else ""))
    for p in polys:
        lines.append(f"{len(p)} " + " ".join(str(int(i)) for i in p))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_obj(path: Path, v, polys, *, style="plain") -> Path:
    lines = ["# obj", "o thing", "mtllib none.mtl"]
    lines += ["v " + " ".join(fmt(x) for x in p) for p in v]
    lines += ["vt 0.5 0.5", "vn 0 0 1"]
    for p in polys:
        idx = [int(i) + 1 for i in p]
        if style == "plain":
            toks = [str(i) for i in idx]
        elif style == "vt":
            toks = [f"{i}/1" for i in idx]
        elif style == "vn":
            toks = [f"{i}//1" for i in idx]
        elif style == "vtvn":
            toks = [f"{i}/1/1" for i in idx]
        elif style == "negative":
            toks = [str(i - 1 - len(v)) for i in idx]
        lines.append("f " + " ".join(toks))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ply_ascii(path: Path, v, polys, *, face_count=None, extra_face_prop=False) -> Path:
    lines = ["ply", "format ascii 1.0", "comment test", f"element vertex {len(v)}",
             "property double x", "property double y", "property double z",
             f"element face {len(polys) if face_count is None else face_count}",
             "property list uchar int vertex_indices"]  # fmt: skip
    if extra_face_prop:
        lines.append("property uchar red")
    lines.append("end_header")
    lines += [" ".join(fmt(x) for x in p) for p in v]
    lines += [f"{len(p)} " + " ".join(str(int(i)) for i in p) + (" 255" if extra_face_prop else "") for p in polys]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ply_binary_polys(path: Path, v, polys) -> Path:
    """Binary little-endian PLY with fixed-size polygon lists (written by hand)."""
    k = len(polys[0])
    head = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {len(polys)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    vd = np.asarray(v, dtype="<f4").tobytes()
    fd = np.zeros(len(polys), dtype=[("n", "u1"), ("i", "<i4", (k,))])
    fd["n"] = k
    fd["i"] = polys
    path.write_bytes(head + vd + fd.tobytes())
    return path


def trimesh_export(path: Path, v, f, **kw) -> Path:
    import trimesh

    trimesh.Trimesh(v, f, process=False).export(str(path), **kw)
    return path


# ----------------------------------------------------------------------------
# round trips
# ----------------------------------------------------------------------------

MESHES = {
    "tetrahedron": (TET_V, TET_F),
    "quads": (QUAD_V, QUAD_P),
    "grid": grid(3),
    "cube_quads": (CUBE_V, CUBE_QUADS),
}


@pytest.mark.parametrize("name", list(MESHES))
@pytest.mark.parametrize("fmt_", ["off", "off_inline", "obj", "obj_vtvn", "obj_negative", "ply_ascii"])
def test_text_round_trip(tmp_path, name, fmt_):
    v, p = MESHES[name]
    path = tmp_path / f"m.{fmt_.split('_')[0]}"
    if fmt_ == "off":
        write_off(path, v, p, comments=True)
    elif fmt_ == "off_inline":
        write_off(path, v, p, inline_counts=True)
    elif fmt_ == "obj":
        write_obj(path, v, p)
    elif fmt_ == "obj_vtvn":
        write_obj(path, v, p, style="vtvn")
    elif fmt_ == "obj_negative":
        write_obj(path, v, p, style="negative")
    else:
        write_ply_ascii(path, v, p)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, fan(p))
    assert m.source == str(path)
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64


@pytest.mark.parametrize("name", ["tetrahedron", "grid"])
@pytest.mark.parametrize("encoding", ["ascii", "binary"])
def test_ply_round_trip_trimesh_export(tmp_path, name, encoding):
    v, f = MESHES[name]
    path = trimesh_export(tmp_path / "m.ply", v, f, encoding=encoding)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, f)


def test_binary_ply_quads_are_fan_triangulated(tmp_path):
    path = write_ply_binary_polys(tmp_path / "cube.ply", CUBE_V, CUBE_QUADS)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.vertices, CUBE_V)
    np.testing.assert_array_equal(m.faces, fan(CUBE_QUADS))
    assert m.n_faces == 12


def test_ascii_ply_mixed_polygons_and_face_property(tmp_path):
    polys = [[0, 1, 4, 3], [1, 2, 5]]
    path = write_ply_ascii(tmp_path / "m.ply", QUAD_V, polys, extra_face_prop=True)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.faces, [[0, 1, 4], [0, 4, 3], [1, 2, 5]])


@pytest.mark.parametrize("name", ["tetrahedron", "grid"])
@pytest.mark.parametrize("ftype", ["stl", "stl_ascii"])
def test_stl_round_trip_merges_identical_corners(tmp_path, name, ftype):
    v, f = MESHES[name]
    path = trimesh_export(tmp_path / "m.stl", v, f, file_type=ftype)
    m = load_mesh(path)
    # first-appearance order of the corners in the soup
    order = list(dict.fromkeys(f.ravel().tolist()))
    np.testing.assert_array_equal(m.vertices, v[order])
    remap = np.empty(len(v), dtype=np.int64)
    remap[order] = np.arange(len(order))
    np.testing.assert_array_equal(m.faces, remap[f])
    assert m.topology().n_components == 1


def test_quads_become_two_triangles_each(tmp_path):
    m = load_mesh(write_off(tmp_path / "cube.off", CUBE_V, CUBE_QUADS))
    assert m.n_faces == 2 * len(CUBE_QUADS)
    assert m.area == pytest.approx(6.0)
    t = m.topology()
    assert t.is_closed and t.is_manifold and t.euler_characteristic == 2 and t.n_edges == 18


@pytest.mark.parametrize("style", ["plain", "vt", "vn", "vtvn", "negative"])
def test_obj_face_token_forms(tmp_path, style):
    m = load_mesh(write_obj(tmp_path / "t.obj", TET_V, TET_F, style=style))
    np.testing.assert_array_equal(m.vertices, TET_V)
    np.testing.assert_array_equal(m.faces, TET_F)


def test_obj_relative_indices_interleaved(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -3 -1 -2\n"
    path = tmp_path / "r.obj"
    path.write_text(text)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [1, 3, 2]])


def test_obj_distinct_normals_keep_vertex_count(tmp_path):
    # each corner has its own normal: a splitting loader would give 12 vertices
    lines = ["v " + " ".join(map(str, p)) for p in TET_V]
    for k, face in enumerate(TET_F):
        for c in range(3):
            lines.append(f"vn {k} {c} 1")
    lines.append("vt 0 0")
    for k, face in enumerate(TET_F):
        lines.append("f " + " ".join(f"{i + 1}/1/{3 * k + c + 1}" for c, i in enumerate(face)))
    path = tmp_path / "n.obj"
    path.write_text("\n".join(lines) + "\n")
    m = load_mesh(path)
    assert m.n_vertices == 4
    assert m.topology().is_closed


def test_obj_ignores_other_records_and_comments(tmp_path):
    text = (
        "# header\nmtllib x.mtl\no obj\ng grp\ns 1\nusemtl m\n"
        "v 0 0 0 # comment\nv 1 0 0 1.0\nv 0 1 0 0.5 0.5 0.5\nvp 0.1\n"
        "l 1 2\np 3\nf 1 2 3 # tail\n"
    )
    path = tmp_path / "o.obj"
    path.write_text(text)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.vertices, TET_V[:3])
    np.testing.assert_array_equal(m.faces, [[0, 1, 2]])


@pytest.mark.parametrize("header", ["COFF", "NOFF", "CNOFF"])
def test_off_variants_ignore_colours_and_normals(tmp_path, header):
    lines = [header, "3 1 0"]
    extra = {"COFF": " 0.1 0.2 0.3 1", "NOFF": " 0 0 1", "CNOFF": " 0 0 1 0.1 0.2 0.3 1"}[header]
    lines += [" ".join(map(str, p)) + extra for p in TET_V[:3]]
    lines.append("3 0 1 2 255 0 0")  # face colour
    path = tmp_path / "c.off"
    path.write_text("\r\n".join(lines) + "\r\n")
    m = load_mesh(path)
    np.testing.assert_array_equal(m.vertices, TET_V[:3])
    np.testing.assert_array_equal(m.faces, [[0, 1, 2]])


def test_unreferenced_vertices_are_kept(tmp_path):
    v = np.vstack([TET_V, [[5.0, 5.0, 5.0]]])
    for path in (write_off(tmp_path / "u.off", v, TET_F), write_obj(tmp_path / "u.obj", v, TET_F)):
        m = load_mesh(path)
        np.testing.assert_array_equal(m.vertices, v)
        t = m.topology()
        assert t.n_unreferenced_vertices == 1 and t.n_components == 1
        assert m.sample_capacity() == 4
        assert m.extent == pytest.approx(math.sqrt(3))  # unreferenced vertex not in the bbox


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(*[st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False)] * 3),
        min_size=3,
        max_size=12,
    ),
    st.sampled_from(["off", "obj", "ply"]),
)
def test_coordinates_round_trip_exactly(tmp_path_factory, pts, ext):
    v = np.vstack([TET_V, np.array(pts, dtype=float)])
    f = TET_F
    path = tmp_path_factory.mktemp("h") / f"m.{ext}"
    {"off": write_off, "obj": write_obj, "ply": write_ply_ascii}[ext](path, v, f)
    m = load_mesh(path)
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, f)


# ----------------------------------------------------------------------------
# topology
# ----------------------------------------------------------------------------


def topo(v, f) -> MeshTopology:
    return Mesh.from_arrays(v, f).topology()


def test_topology_closed_tetrahedron():
    t = topo(TET_V, TET_F)
    assert (t.n_components, t.n_boundary_edges, t.n_boundary_loops) == (1, 0, 0)
    assert t.euler_characteristic == 2 and t.n_edges == 6
    assert t.is_closed and t.is_manifold
    assert t.n_nonmanifold_edges == t.n_nonmanifold_vertices == t.n_degenerate_faces == 0


def test_topology_open_grid():
    v, f = grid(4)
    t = topo(v, f)
    assert t.n_boundary_edges == 16 and t.n_boundary_loops == 1
    assert t.euler_characteristic == 1 and not t.is_closed and t.is_manifold


def test_topology_two_disjoint_triangles():
    v = np.vstack([TET_V[:3], TET_V[:3] + [0, 0, 5]])
    t = topo(v, [[0, 1, 2], [3, 4, 5]])
    assert t.n_components == 2 and t.n_boundary_loops == 2 and t.n_boundary_edges == 6


def test_topology_book_with_three_pages():
    v = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0]], dtype=float)
    t = topo(v, [[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    assert t.n_nonmanifold_edges == 1 and t.n_nonmanifold_vertices == 0
    assert not t.is_manifold and t.n_boundary_edges == 6


def test_topology_two_tetrahedra_sharing_a_vertex():
    v = np.vstack([TET_V, -TET_V[1:]])
    f2 = np.where(TET_F == 0, 0, TET_F + 3)[:, ::-1]
    m = Mesh.from_arrays(v, np.vstack([TET_F, f2]))
    t = m.topology()
    assert t.n_nonmanifold_vertices == 1 and t.n_nonmanifold_edges == 0
    np.testing.assert_array_equal(m.nonmanifold_vertices(), [0])
    assert t.n_components == 1 and t.is_closed and not t.is_manifold
    assert t.euler_characteristic == 3


def test_topology_bowtie_has_two_loops():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], dtype=float)
    t = topo(v, [[0, 1, 2], [0, 3, 4]])
    assert t.n_boundary_loops == 2 and t.n_nonmanifold_vertices == 1 and t.n_components == 1


def test_topology_annulus_two_loops():
    v, f = annulus(8)
    t = topo(v, f)
    assert t.n_boundary_loops == 2 and t.n_boundary_edges == 16 and t.euler_characteristic == 0


def test_topology_moebius_strip_one_loop():
    n = 10
    t_ = 2 * np.pi * np.arange(n) / n
    v = np.concatenate(
        [np.stack([np.cos(t_), np.sin(t_), -0.2 + 0 * t_], 1), np.stack([np.cos(t_), np.sin(t_), 0.2 + 0 * t_], 1)]
    )
    f = []
    for i in range(n):
        a, b = i, n + i
        c, d = ((i + 1), n + i + 1) if i + 1 < n else (n, 0)  # half twist at the seam
        f += [[a, c, d], [a, d, b]]
    t = topo(v, f)
    assert t.n_boundary_loops == 1 and t.euler_characteristic == 0 and t.is_manifold


def test_topology_unreferenced_vertex_and_degenerate_faces():
    v = np.vstack([TET_V, [[9.0, 9.0, 9.0], [0.5, 0.0, 0.0]]])
    # a repeated-index face and a zero-area (collinear) face on top of the tetrahedron
    f = np.vstack([TET_F, [[0, 0, 1], [0, 5, 1]]])
    m = Mesh.from_arrays(v, f)
    t = m.topology()
    assert t.n_unreferenced_vertices == 1 and t.n_degenerate_faces == 2
    assert t.n_components == 1
    assert m.sample_capacity() == 5


def test_topology_is_cached_and_serialisable():
    m = Mesh.from_arrays(*grid(2))
    assert m.topology() is m.topology()
    d = m.topology().as_dict()
    assert json.loads(json.dumps(d)) == d
    assert all(type(x) in (int, bool) for x in d.values())
    s = m.topology().summary()
    assert s == "9 vertices, 8 faces, 1 component, open (8 boundary edges in 1 loop), manifold, chi=1"
    v = np.vstack([TET_V, [[9.0, 9.0, 9.0]]])
    s2 = Mesh.from_arrays(v, np.vstack([TET_F, [[0, 0, 1]]])).topology().summary()
    # the repeated-index face is a third face on edge (0, 1): reported as it is, not hidden
    assert s2 == (
        "5 vertices, 5 faces, 1 component, closed, non-manifold (1 edge, 0 vertices), chi=3, "
        "1 unreferenced vertex, 1 degenerate face"
    )


# ----------------------------------------------------------------------------
# areas, sampling, queries
# ----------------------------------------------------------------------------


def test_areas():
    m = Mesh.from_arrays(TET_V[:3], [[0, 1, 2]])
    assert m.area == pytest.approx(0.5) and m.face_areas.shape == (1,)
    cube = Mesh.from_arrays(CUBE_V, fan(CUBE_QUADS))
    assert cube.area == pytest.approx(6.0)
    np.testing.assert_allclose(cube.face_areas, 0.5)
    assert cube.extent == pytest.approx(math.sqrt(3))


def test_uniform_points_are_barycentric_combinations():
    m = Mesh.from_arrays(*grid(3))
    pts, face, bary = m.uniform_points(500, np.random.default_rng(1))
    assert pts.shape == (500, 3) and face.shape == (500,) and bary.shape == (500, 3)
    assert face.dtype == np.int64
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-14)
    assert bary.min() >= 1e-6
    recon = np.einsum("mk,mkd->md", bary, m.vertices[m.faces[face]])
    np.testing.assert_allclose(pts, recon, atol=1e-12)


def test_uniform_points_proportional_to_area():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 1], [6, 0, 1], [0, 1, 1]], dtype=float)
    m = Mesh.from_arrays(v, [[0, 1, 2], [3, 4, 5]])
    np.testing.assert_allclose(m.face_areas, [1.0, 3.0])
    n = 40000
    _, face, _ = m.uniform_points(n, np.random.default_rng(7))
    k = int((face == 0).sum())
    sd = math.sqrt(n * 0.25 * 0.75)
    assert abs(k - n / 4) < 4 * sd


def test_uniform_points_uniform_inside_a_triangle():
    m = Mesh.from_arrays(TET_V[:3], [[0, 1, 2]])
    n = 40000
    pts, _, _ = m.uniform_points(n, np.random.default_rng(3))
    # P(x + y < 1/2) = 1/4 for the unit right triangle, and the mean is the centroid
    k = int((pts[:, 0] + pts[:, 1] < 0.5).sum())
    assert abs(k - n / 4) < 4 * math.sqrt(n * 0.25 * 0.75)
    np.testing.assert_allclose(pts.mean(axis=0), [1 / 3, 1 / 3, 0], atol=0.01)
    # chi-square over the 4 congruent sub-triangles of the midpoint subdivision
    x, y = pts[:, 0], pts[:, 1]
    cell = np.where(x > 0.5, 0, np.where(y > 0.5, 1, np.where(x + y < 0.5, 2, 3)))
    obs = np.bincount(cell, minlength=4)
    chi2 = (((obs - n / 4) ** 2) / (n / 4)).sum()
    assert chi2 < 16.27  # p = 0.001 for 3 degrees of freedom


def test_uniform_points_never_picks_zero_area_faces():
    v = np.vstack([TET_V, [[0.5, 0, 0]]])
    m = Mesh.from_arrays(v, [[0, 4, 1], [0, 1, 2], [1, 4, 0]])  # faces 0 and 2 are degenerate
    _, face, _ = m.uniform_points(2000, np.random.default_rng(0))
    assert set(face.tolist()) == {1}


def test_uniform_points_reproducible():
    m = Mesh.from_arrays(*grid(2))
    a = m.uniform_points(50, np.random.default_rng(42))
    b = m.uniform_points(50, np.random.default_rng(42))
    c = m.uniform_points(50, np.random.default_rng(43))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])
    p, f, b0 = m.uniform_points(0, np.random.default_rng(0))
    assert p.shape == (0, 3) and f.shape == (0,) and b0.shape == (0, 3)


@pytest.mark.parametrize("m_arg, rng_arg, match", [
    (-1, np.random.default_rng(0), "non-negative integer"),
    (2.5, np.random.default_rng(0), "non-negative integer"),
    (True, np.random.default_rng(0), "non-negative integer"),
    (5, 123, "numpy.random.Generator"),
])  # fmt: skip
def test_uniform_points_bad_arguments(m_arg, rng_arg, match):
    m = Mesh.from_arrays(TET_V, TET_F)
    with pytest.raises(InputError, match=match):
        m.uniform_points(m_arg, rng_arg)


def test_nearest_vertex_is_euclidean_not_largest_weight():
    v = np.array([[0, 0, 0], [2, 0, 0], [1, 0.01, 0]], dtype=float)
    m = Mesh.from_arrays(v, [[0, 1, 2]])
    b = np.array([[0.4, 0.3, 0.3]])
    assert np.argmax(b[0]) == 0  # the largest weight is corner 0 ...
    np.testing.assert_array_equal(m.nearest_vertex(np.array([0]), b), [2])  # ... the nearest is 2


def test_nearest_vertex_matches_brute_force():
    mesh = Mesh.from_arrays(*annulus(12))
    pts, face, bary = mesh.uniform_points(300, np.random.default_rng(5))
    got = mesh.nearest_vertex(face, bary)
    corners = mesh.faces[face]
    d = np.linalg.norm(mesh.vertices[corners] - pts[:, None], axis=2)
    np.testing.assert_array_equal(got, corners[np.arange(300), d.argmin(1)])
    assert got.dtype == np.int64
    with pytest.raises(InputError, match="out of range"):
        mesh.nearest_vertex(np.array([10**6]), np.array([[1 / 3] * 3]))
    with pytest.raises(InputError, match="shape"):
        mesh.nearest_vertex(np.array([0]), np.array([1 / 3] * 3))


def test_content_hash_and_describe():
    m1 = Mesh.from_arrays(TET_V, TET_F, source="a.off")
    m2 = Mesh.from_arrays(TET_V.copy(), TET_F.astype(np.int32))
    assert m1.content_hash() == m2.content_hash()
    expect = hashlib.sha256(TET_V.astype("<f8").tobytes() + TET_F.astype("<i8").tobytes()).hexdigest()
    assert m1.content_hash() == expect
    v = TET_V.copy()
    v[0, 0] = 1e-9
    assert Mesh.from_arrays(v, TET_F).content_hash() != m1.content_hash()
    d = m1.describe()
    assert json.loads(json.dumps(d)) == d
    assert d["kind"] == "mesh" and d["source"] == "a.off" and d["n_vertices"] == 4 and d["n_faces"] == 4
    assert d["bbox"] == {"min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]}
    assert d["topology"]["euler_characteristic"] == 2
    assert d["area"] == pytest.approx(1.5 + math.sqrt(3) / 2)


def test_arrays_are_read_only_copies():
    v, f = TET_V.copy(), TET_F.copy()
    m = Mesh.from_arrays(v, f)
    v[0, 0] = 99.0
    f[0, 0] = 3
    assert m.vertices[0, 0] == 0.0 and m.faces[0, 0] == 0
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        m.faces[0, 0] = 1
    with pytest.raises(ValueError):
        m.face_areas[0] = 1.0
    assert Mesh.kind == "mesh" and Mesh.dim == 3 and m.kind == "mesh"
    with pytest.raises(InputError, match="from_arrays"):
        Mesh(TET_V.copy(), TET_F.copy())


# ----------------------------------------------------------------------------
# errors
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("vertices, faces, match", [
    (np.zeros((3, 2)), [[0, 1, 2]], r"vertices must be a \(V, 3\) array of coordinates, got shape \(3, 2\)"),
    (np.zeros(9), [[0, 1, 2]], r"vertices must be a \(V, 3\).*got shape \(9,\)"),
    (np.zeros((0, 3)), [[0, 1, 2]], "no vertices"),
    ([["a", "b", "c"]] * 3, [[0, 1, 2]], "not convertible to a numeric array"),
    ([[0, 0, 0], [1, 0], [0, 1, 0]], [[0, 1, 2]], "not convertible to a numeric array"),
    ([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], [[0, 1, 2]], r"vertex 2 has a non-finite coordinate"),
    ([[0, 0, 0], [np.inf, 0, 0], [0, 1, 0]], [[0, 1, 2]], r"vertex 1 has a non-finite"),
    (TET_V, np.zeros((0, 3), dtype=int), "mesh has no faces"),
    (TET_V, [], "mesh has no faces"),
    (TET_V, [[0, 1, 2, 3]], r"faces must be a \(F, 3\) array.*got shape \(1, 4\)"),
    (TET_V[:3], [[0, 1, 99]], r"^faces index vertex 99 but the mesh has 3 vertices"),
    (TET_V[:3], [[0, 1, 2], [0, 1, 5], [99, 0, 1]], r"faces index vertex 99 but the mesh has 3 vertices"),
    (TET_V[:3], [[0, -1, 2]], r"faces index vertex -1 .*must be >= 0"),
    (TET_V[:3], [[0.0, 1.5, 2.0]], "integer vertex indices"),
    (TET_V[:3], [["0", "1", "2"]], "integer vertex indices"),
    ([[0, 0, 0], [1, 1, 1], [2, 2, 2]], [[0, 1, 2]], "zero area"),
    ([[0, 0, 0], [1, 1, 1], [2, 2, 2], [0, 1, 0]], [[0, 1, 2], [0, 0, 3]], "zero area"),
    ([[0, 0, 0]], [[0, 0, 0]], "zero area"),
])  # fmt: skip
def test_from_arrays_errors(vertices, faces, match):
    with pytest.raises(InputError, match=match):
        Mesh.from_arrays(vertices, faces)


def test_from_arrays_accepts_float_integral_faces_and_bad_source():
    m = Mesh.from_arrays(TET_V, TET_F.astype(float))
    np.testing.assert_array_equal(m.faces, TET_F)
    with pytest.raises(InputError, match="source must be a string"):
        Mesh.from_arrays(TET_V, TET_F, source=3)


def _bin_ply(tmp_path: Path) -> bytes:
    return trimesh_export(tmp_path / "full.ply", *grid(3), encoding="binary").read_bytes()


ERROR_FILES = [
    # (file name, content as str or bytes or callable(tmp_path) -> bytes, match)
    ("e.off", "", "file is empty"),
    ("e.obj", "   \n\n", "file is empty"),
    ("e.ply", b"", "file is empty"),
    ("e.stl", b"", "file is empty"),
    ("t.off", "OFF\n8 6 0\n0 0 0\n1 0 0\n0 1 0\n",
     r"truncated OFF: the header declares 8 vertices and 6 faces \(14 records\) but only 3"),
    ("t2.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "truncated OFF"),
    ("n.off", "OFF\n3 1 0\n0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n", r"line 4: cannot parse 'abc' as a number"),
    ("n2.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 x\n", r"cannot parse 'x' as a vertex index"),
    ("n3.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n", r"cannot parse 'three' as a corner count"),
    ("c.off", "OFF\nthree one zero\n", "OFF counts line"),
    ("c2.off", "OFF\n", "no vertex/face counts"),
    ("h.off", "PLY\n3 1 0\n", r"expected an 'OFF' header, got 'PLY'"),
    ("h2.off", "# only a comment\n", "no data"),
    ("b.off", "OFF BINARY\n", "binary OFF is not supported"),
    ("d.off", "4OFF\n3 1 0\n", "not supported"),
    ("s.off", "OFF\n3 1 0\n0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"line 3: vertex record has 2 values; expected 3"),
    ("f2.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "face with 2 corners; expected at least 3"),
    ("f4.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "declares 4 corners but has 3 values"),
    ("nan.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 nan 0\n3 0 1 2\n", r"vertex 2 has a non-finite coordinate"),
    ("r.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99\n", r"r\.off: faces index vertex 99 but the mesh has 3 vertices"),
    ("neg.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", r"faces index vertex -1"),
    ("pts.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", r"has 3 vertices but no faces \(a point set\?\)"),
    ("z.off", "OFF\n3 1 0\n0 0 0\n1 1 1\n2 2 2\n3 0 1 2\n", "zero area"),
    ("p.obj", "".join(f"v {i} {i % 3} 0\n" for i in range(12)), r"p\.obj: OBJ has 12 vertices but no faces \(a point set\?\)"),
    ("nov.obj", "# nothing\nvn 0 0 1\n", "no vertices"),
    ("u.obj", "v 0 0 0\nv 1 0 zz\nv 0 1 0\nf 1 2 3\n", r"line 2: cannot parse 'zz' as a number"),
    ("u2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 q/1\n", r"line 4: cannot parse 'q/1' as a vertex index"),
    ("z.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "OBJ indices start at 1"),
    ("rel.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", r"relative index -3 refers before the first vertex"),
    ("short.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "face with 2 corners"),
    ("vshort.obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", r"line 1: vertex \('v'\) record has 2 values"),
    ("big.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 100\n", r"faces index vertex 99 but the mesh has 3 vertices"),
    ("col.obj", "v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n", "zero area"),
    ("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 1 inf\nf 1 2 3\n", "vertex 2 has a non-finite"),
    ("x.ply", "plx\n", "not a PLY file"),
    ("nh.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", "not terminated by 'end_header'"),
    ("fmt.ply", "ply\nformat weird 1.0\nend_header\n", "PLY format must be"),
    ("kw.ply", "ply\nformat ascii 1.0\nbogus line\nend_header\n", "unknown keyword 'bogus'"),
    ("ty.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n", "cannot parse 'property quad x'"),
    ("pts.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
     "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n", r"has 3 vertices but no faces \(a point set\?\)"),
    ("noz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
     "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0\n3 0 0 0\n", "no 'z' property"),
    ("ta.ply", "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
     "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
     r"truncated PLY: the header declares 10 records \(8 vertex, 2 face\) but only 4 lines follow"),
    ("na.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
     "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n",
     r"line 12: cannot parse 'one' as a number"),
    ("tb.ply", lambda tmp: _bin_ply(tmp)[:-7], "binary PLY body does not match its header"),
    ("tb2.ply", lambda tmp: _bin_ply(tmp)[:-100], "binary PLY body does not match its header"),
    ("g.stl", b"\x00" * 80 + b"\x02\x00\x00\x00" + b"\x01" * 60,
     r"as binary STL the header declares 2 triangles \(184 bytes\) but the file has 144 bytes"),
    ("g1.stl", b"\x01\x02\x03", "shorter than a binary STL header"),
    ("g2.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid\n",
     "1 facets but 2 vertices"),
    ("g3.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 q\nendloop\n"
     "endfacet\nendsolid\n", "cannot parse 'q' as a number"),
    ("z.stl", "solid x\nendsolid x\n", r"STL has no triangles"),
    ("z2.stl", b"\x00" * 84, r"STL has no triangles"),
    ("col.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 1 1\nvertex 2 2 2\nendloop\n"
     "endfacet\nendsolid\n", "zero area"),
    ("e.xyz", "1 2 3\n", "unknown mesh extension"),
]  # fmt: skip


@pytest.mark.parametrize("name, content, match", ERROR_FILES, ids=[e[0] for e in ERROR_FILES])
def test_load_errors(tmp_path, name, content, match):
    if callable(content):
        content = content(tmp_path)
    path = tmp_path / name
    if isinstance(content, str):
        path.write_text(content)
    else:
        path.write_bytes(content)
    with pytest.raises(InputError, match=match) as exc:
        load_mesh(path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert name in msg  # the message names the file


def test_truncated_trimesh_ascii_ply(tmp_path):
    text = trimesh_export(tmp_path / "full.ply", *grid(3), encoding="ascii").read_text()
    path = tmp_path / "cut.ply"
    path.write_text(text[: len(text) // 2])
    with pytest.raises(InputError, match="truncated PLY|cannot parse|face record"):
        load_mesh(path)


def test_binary_ply_with_mixed_polygons_is_refused(tmp_path):
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 5\n"
        "property float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]], dtype="<f4").tobytes()
    f = bytes([4]) + np.array([0, 1, 2, 3], "<i4").tobytes() + bytes([3]) + np.array([0, 1, 4], "<i4").tobytes()
    path = tmp_path / "mixed.ply"
    path.write_bytes(head + v + f)
    with pytest.raises(InputError, match="mixed corner counts"):
        load_mesh(path)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_mesh(tmp_path / "absent.off")
    d = tmp_path / "dir.off"
    d.mkdir()
    with pytest.raises(InputError, match="not a regular file|cannot read"):
        load_mesh(d)


# ----------------------------------------------------------------------------
# shared data (skipped when the folder is absent)
# ----------------------------------------------------------------------------

DATA = Path(os.environ.get("INTRINSYM_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
SHARED = ["3d/tosca/michael0.off", "3d/scape/mesh000.off", "3d/psb_shrec07/1.off", "3d/odedstein/hand_lowres.obj"]


def manifest_row(name: str) -> dict[str, str]:
    path = DATA / "MANIFEST.tsv"
    if not path.is_file():
        pytest.skip(f"no shared data manifest at {path}")
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh, delimiter="\t"):
            if row["file"] == name:
                return row
    pytest.skip(f"{name} not in the manifest")


@pytest.mark.shared_data
@pytest.mark.parametrize("name", SHARED)
def test_shared_meshes_match_manifest(name):
    path = DATA / name
    if not path.is_file():
        pytest.skip(f"shared data file {path} is absent")
    row = manifest_row(name)
    t0 = time.perf_counter()
    m = load_mesh(path)
    load_s = time.perf_counter() - t0
    t = m.topology()
    assert t.n_vertices == int(row["vertices"])
    assert t.n_faces == int(row["faces"])
    assert t.n_components == int(row["components"])
    assert t.n_boundary_edges == int(row["boundary_edges"])
    assert t.is_closed == (row["closed"] == "True")
    assert t.n_unreferenced_vertices == 0
    assert m.source == str(path)
    if row["single_connected_2manifold"] == "True":
        assert t.is_manifold and t.n_components == 1
    if row["genus"] not in ("", "None"):
        assert t.euler_characteristic == round(2 - 2 * float(row["genus"]))
    if name.endswith("michael0.off"):
        assert load_s < 2.0, f"michael0.off took {load_s:.2f} s to load"
    if name.endswith("mesh000.off"):
        np.testing.assert_array_equal(m.nonmanifold_vertices(), [419])
        assert t.n_nonmanifold_edges == 0
    if name.endswith("hand_lowres.obj"):
        assert t.n_boundary_loops == 1
    # the hash of what was loaded is stable and the description is JSON-ready
    assert len(m.content_hash()) == 64
    json.dumps(m.describe())


def test_vertex_noise_has_the_asked_mean_displacement():
    from intrinsym.shapes.generate import figures_on_base_mesh

    m = figures_on_base_mesh(1, voxel=1.0)
    F = m.faces
    edges = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    mean_edge = np.linalg.norm(m.vertices[edges[:, 0]] - m.vertices[edges[:, 1]], axis=1).mean()
    assert m.mean_edge_length == pytest.approx(mean_edge, rel=1e-12)
    square = Mesh.from_arrays(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]), np.array([[0, 1, 2], [1, 3, 2]]))
    assert square.mean_edge_length == pytest.approx((4 + np.sqrt(2)) / 5)  # four sides and one diagonal
    for level in (0.25, 1.0):
        noisy = m.with_noise(level, rng=0)
        disp = np.linalg.norm(noisy.vertices - m.vertices, axis=1).mean()
        assert disp / mean_edge == pytest.approx(level, rel=0.05)
        np.testing.assert_array_equal(noisy.faces, m.faces)
    np.testing.assert_array_equal(m.with_noise(0.5, rng=3).vertices, m.with_noise(0.5, rng=3).vertices)
    with pytest.raises(InputError, match="noise level"):
        m.with_noise(-1.0)
