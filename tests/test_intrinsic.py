"""Intrinsic Delaunay flips: checked against planar Delaunay and invariants."""

import numpy as np
from conftest import icosphere
from scipy.spatial import Delaunay

from intrinsym.distances.fmm import opposite_edge_lengths2
from intrinsym.distances.intrinsic import halfedge_twins, intrinsic_delaunay


def _heron(L):
    a, b, c = L.T
    s = (a + b + c) / 2
    return np.sqrt(np.maximum(s * (s - a) * (s - b) * (s - c), 0))


def _angles(L):
    a, b, c = L.T  # a opposite corner 0, ...
    A = np.arccos(np.clip((b**2 + c**2 - a**2) / (2 * b * c), -1, 1))
    B = np.arccos(np.clip((a**2 + c**2 - b**2) / (2 * a * c), -1, 1))
    return np.c_[A, B, np.pi - A - B]


def _edges(F):
    e = np.sort(np.r_[F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=1)
    return {tuple(x) for x in e}


def _bad_planar_mesh(seed=0):
    """Random points in a square, triangulated badly (a fan from one corner per strip)."""
    rng = np.random.default_rng(seed)
    P = np.r_[[[0, 0], [1, 0], [1, 1], [0, 1]], rng.uniform(0.05, 0.95, (40, 2))]
    tri = Delaunay(P).simplices
    # start from Delaunay, then scramble by flipping with extrinsic (planar) flips is
    # awkward; instead insert the points one by one with 1-to-3 splits (slivers)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    for i in range(4, len(P)):
        for f_idx, f in enumerate(F):
            a, b, c = P[f]
            M = np.c_[b - a, c - a]
            lam = np.linalg.solve(M, P[i] - a)
            if lam.min() >= 0 and lam.sum() <= 1:
                F = np.r_[np.delete(F, f_idx, 0), [[f[0], f[1], i], [f[1], f[2], i], [f[2], f[0], i]]]
                break
    return P, F, tri


def test_planar_result_is_the_delaunay_triangulation():
    P, F, tri = _bad_planar_mesh()
    V = np.c_[P, np.zeros(len(P))]
    L = np.sqrt(opposite_edge_lengths2(V, F))
    F2, L2, flips = intrinsic_delaunay(F, L)
    assert flips > 0
    assert _edges(F2) == _edges(tri)
    # in the plane an intrinsic edge length is the Euclidean one
    np.testing.assert_allclose(L2, np.sqrt(opposite_edge_lengths2(V, F2)), atol=1e-12)


def test_invariants_on_a_sphere():
    V, F = icosphere(2)
    rng = np.random.default_rng(1)
    from intrinsym.distances.geodesic3d import insert_points

    V2, F2, _ = insert_points(V, F, rng.integers(len(F), size=100), rng.dirichlet([1, 1, 1], 100) * 0.98 + 0.0066)
    L = np.sqrt(opposite_edge_lengths2(V2, F2))
    F3, L3, flips = intrinsic_delaunay(F2, L)
    assert flips > 0
    assert np.isclose(_heron(L3).sum(), _heron(L).sum(), rtol=1e-10)
    sums = lambda F_, L_: np.bincount(F_.ravel(), _angles(L_).ravel(), minlength=len(V2))  # noqa: E731
    np.testing.assert_allclose(sums(F3, L3), sums(F2, L), atol=1e-9)
    # every interior edge is Delaunay: opposite angles sum to at most pi
    twin = halfedge_twins(F3)
    ang = _angles(L3).ravel()
    h = np.flatnonzero(twin.ravel() >= 0)
    assert (ang[h] + ang[twin.ravel()[h]] <= np.pi + 1e-9).all()
    # and the minimum angle went up
    assert _angles(L3).min() > _angles(L).min()


def test_boundary_edges_have_no_twin():
    F = np.array([[0, 1, 2], [0, 2, 3]])
    twin = halfedge_twins(F)
    assert (twin >= 0).sum() == 2  # only the shared diagonal
    assert twin[0, 1] == 3 * 1 + 2 and twin[1, 2] == 3 * 0 + 1
