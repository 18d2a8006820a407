"""Geodesic distances on meshes, against analytic values and exact MMP."""

import numpy as np
import pytest
from conftest import data_path, grid_mesh, icosphere, prism_mesh

from intrinsym import InputError, Mesh, intrinsic_distances, sample_shape
from intrinsym.distances.geodesic3d import insert_points
from intrinsym.distances.fmm import free_vertices


def _face_areas(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def test_insert_points_keeps_the_surface():
    V, F = icosphere(2)
    rng = np.random.default_rng(0)
    face = np.r_[rng.integers(len(F), size=60), [5, 5, 5, 9, 9]]  # some faces hold several points
    bary = rng.dirichlet([2, 2, 2], size=len(face))
    V2, F2, pv = insert_points(V, F, face, bary)
    np.testing.assert_allclose(V2[pv], np.einsum("ij,ijk->ik", bary, V[F[face]]), atol=1e-14)
    assert np.isclose(_face_areas(V2, F2).sum(), _face_areas(V, F).sum(), rtol=1e-12)
    # orientation kept: every new triangle's normal points outward like its parent's
    c = V2[F2].mean(axis=1)
    n = np.cross(V2[F2[:, 1]] - V2[F2[:, 0]], V2[F2[:, 2]] - V2[F2[:, 0]])
    assert (np.einsum("ij,ij->i", n, c) > 0).all()
    assert len(F2) == len(F) + 2 * len(face)


def _dist(V, F, n, method, seed=0):
    m = Mesh.from_arrays(V, F)
    s = sample_shape(m, n, rng=seed)
    return s, intrinsic_distances(m, s, method=method, cache=False)


@pytest.mark.parametrize("method, tol", [("exact", 1e-9), ("fmm", 0.015), ("heat", 0.05)])
def test_plane_is_euclidean(method, tol):
    V, F = grid_mesh(25, 17, 3.0, 2.0)
    s, d = _dist(V, F, 150, method)
    E = np.linalg.norm(s.positions[:, None] - s.positions[None], axis=2)
    err = np.abs(d.matrix - E) / E.max()
    assert err.max() <= tol, (method, err.max())
    if method == "fmm":
        assert err.mean() <= 0.005


def _prism_error(method, k, rings):
    """Max and mean error (of the diameter) on a k-sided prism against its unrolling."""
    R, H = 1.0, 2.0
    V, F = prism_mesh(k, rings, R, H)
    s, d = _dist(V, F, 150, method)
    side = 2 * R * np.sin(np.pi / k)
    ang = np.mod(np.arctan2(s.positions[:, 1], s.positions[:, 0]), 2 * np.pi)
    j = np.floor(ang / (2 * np.pi / k)).astype(int) % k
    c0 = np.c_[R * np.cos(2 * np.pi * j / k), R * np.sin(2 * np.pi * j / k)]
    arc = j * side + np.linalg.norm(s.positions[:, :2] - c0, axis=1)  # position along the perimeter
    ds = np.abs(arc[:, None] - arc[None])
    ds = np.minimum(ds, k * side - ds)
    dz = s.positions[:, 2][:, None] - s.positions[:, 2][None]
    E = np.hypot(ds, dz)
    err = np.abs(d.matrix - E) / E.max()
    return err.max(), err.mean()


def test_prism_unrolls_flat_exact():
    # a k-sided prism is intrinsically flat: unrolled, the geodesic is a
    # straight segment around the shorter side of the perimeter
    worst, _ = _prism_error("exact", 12, 15)
    assert worst <= 1e-9, worst


def test_prism_fmm_converges():
    # fast marching is worst where the front meets itself (antipodal pairs,
    # the cut locus); its error there must shrink as the mesh is refined
    coarse, _ = _prism_error("fmm", 12, 15)
    fine, fine_mean = _prism_error("fmm", 48, 60)
    assert fine <= 0.6 * coarse, (coarse, fine)
    assert fine <= 0.02 and fine_mean <= 0.005, (fine, fine_mean)


# fmm is held to the accuracy bar it claims everywhere: max 1.5%, mean 0.5% of the diameter
@pytest.mark.parametrize("method, tol", [("exact", 0.004), ("fmm", 0.015), ("heat", 0.03)])
def test_sphere_great_circles(method, tol):
    V, F = icosphere(4)
    s, d = _dist(V, F, 120, method)
    P = s.positions / np.linalg.norm(s.positions, axis=1, keepdims=True)
    E = np.arccos(np.clip(P @ P.T, -1, 1))
    # the icosphere is a polyhedron: even exact distances differ from great
    # circles by its discretisation (0.3% of pi at 4 subdivisions)
    err = np.abs(d.matrix - E) / np.pi
    assert err.max() <= tol, (method, err.max())
    assert err.mean() <= 0.005, (method, err.mean())


def test_fmm_keeps_the_other_direction_where_a_front_meets_itself(monkeypatch):
    # a 40K-vertex sphere, 1,000 samples: where the front from x closes around the antipode of x, the
    # point-source update combines both sides into one nearer virtual source, and some rows come out
    # short by 3% of L_X; the row from the other end is right there, and the matrix takes it
    import intrinsym.distances as dist

    V, F = icosphere(6)
    m = Mesh.from_arrays(V, F)
    s = sample_shape(m, 1000, rng=0)
    P = s.positions / np.linalg.norm(s.positions, axis=1, keepdims=True)
    E = np.arccos(np.clip(P @ P.T, -1, 1))
    seen, real = [], dist._compute  # the rows the matrix is made of, as fast marching gave them (marched once)

    def rows(solver, *args):
        seen.append((real(solver, *args), solver.cut_gap))
        return seen[-1][0]

    monkeypatch.setattr(dist, "_compute", rows)
    D = intrinsic_distances(m, s, method="fmm", cache=False).matrix
    (R, cut_gap), = seen
    R = np.array(R)
    np.fill_diagonal(R, 0.0)
    L = np.pi
    assert ((R - E) / L).min() < -0.025  # one direction short at the cut locus
    assert ((0.5 * (R + R.T) - E) / L).min() < -0.015  # and their mean still too short
    err = np.abs(D - E) / L
    assert err.max() <= 0.015 and err.mean() <= 0.005, (err.max(), err.mean())
    # only the cut locus changes: elsewhere the matrix is the mean of both directions
    near = np.abs(R - R.T) <= cut_gap
    np.testing.assert_allclose(D[near], 0.5 * (R + R.T)[near], rtol=0, atol=1e-12)


def test_matrix_properties_and_diameter():
    V, F = icosphere(3)
    s, d = _dist(V, F, 80, "fmm")
    D = d.matrix
    assert np.array_equal(D, D.T) and (np.diag(D) == 0).all() and np.isfinite(D).all()
    assert d.diameter == D.max()
    assert not D.flags.writeable


def test_free_vertices():
    V, F = icosphere(2)
    assert free_vertices(V, F).all()  # convex: every angle sum below 2 pi
    V, F = grid_mesh(5, 5)
    free = free_vertices(V, F)
    interior = (V[:, 0] > 0) & (V[:, 0] < 1) & (V[:, 1] > 0) & (V[:, 1] < 1)
    np.testing.assert_array_equal(free, interior)


def test_far_apart_parts_are_an_error():
    # two unit spheres 3 apart (gap 3, about 5 mean edges): beyond the fusing tolerance
    V1, F1 = icosphere(1)
    V = np.r_[V1, V1 + [5, 0, 0]]
    F = np.r_[F1, F1 + len(V1)]
    m = Mesh.from_arrays(V, F)
    s = sample_shape(m, 40, rng=0)
    with pytest.raises(InputError, match=r"2 separate parts.*nearest gap between them is about 3, 5\.2 mean edges"):
        intrinsic_distances(m, s, cache=False)


def test_cache_roundtrip(tmp_path):
    V, F = icosphere(2)
    m = Mesh.from_arrays(V, F)
    s = sample_shape(m, 50, rng=0)
    a = intrinsic_distances(m, s, cache_dir=tmp_path)
    b = intrinsic_distances(m, s, cache_dir=tmp_path)
    assert not a.from_cache and b.from_cache
    np.testing.assert_array_equal(a.matrix, b.matrix)
    # other samples, other method: other entries
    c = intrinsic_distances(m, sample_shape(m, 50, rng=1), cache_dir=tmp_path)
    assert not c.from_cache
    assert len(list(tmp_path.glob("distances-*.npy"))) == 2


def test_unknown_method():
    V, F = icosphere(1)
    m = Mesh.from_arrays(V, F)
    with pytest.raises(InputError, match="unknown 3D distance method"):
        intrinsic_distances(m, sample_shape(m, 10, rng=0), method="dijkstra")


@pytest.mark.shared_data
def test_fmm_against_exact_on_a_real_mesh():
    from intrinsym import load_mesh

    m = load_mesh(data_path("3d/psb_shrec07/1.off"))
    s = sample_shape(m, 150, rng=0)
    fast = intrinsic_distances(m, s, method="fmm", cache=False).matrix
    exact = intrinsic_distances(m, s, method="exact", cache=False).matrix
    err = np.abs(fast - exact) / exact.max()
    assert err.mean() <= 0.005 and err.max() <= 0.015, (err.mean(), err.max())
