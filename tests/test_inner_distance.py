"""Exact inner distance (Ling & Jacobs 2007) on polygons: hand-computed cases,
a brute-force reference, and properties of a metric."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path
from shapely.geometry import Polygon

from intrinsym.distances.inner2d import InnerDistanceSolver, inner_distance_matrix, reflex_vertices
from intrinsym.errors import InputError
from intrinsym.shapes.region2d import Region2D

TOL = 1e-9

L_SHAPE = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float)
SQUARE4 = np.array([(-2, -2), (2, -2), (2, 2), (-2, 2)], float)
HOLE2 = np.array([(-1, -1), (-1, 1), (1, 1), (1, -1)], float)  # clockwise
STAIRS = np.array([(0, 0), (4, 0), (4, 1), (3, 1), (3, 2), (2, 2), (2, 3), (1, 3), (1, 4), (0, 4)], float)


def brute_force(rings, points):
    """Dense visibility graph over ALL polygon vertices and the points, visibility
    by shapely's exact ``covers``, shortest paths by Dijkstra."""
    rings = [np.asarray(r, float) for r in rings]
    poly = Polygon(rings[0], rings[1:])
    V = np.concatenate(rings + [np.asarray(points, float)])
    N = len(V)
    n = len(points)
    i, j = np.triu_indices(N, 1)
    same = np.all(V[i] == V[j], axis=1)
    lines = shapely.linestrings(np.stack([V[i], V[j]], axis=1))
    ok = np.asarray(shapely.covers(poly, lines)) | same
    w = np.maximum(np.hypot(*(V[i] - V[j]).T), 1e-300)[ok]
    g = coo_matrix((w, (i[ok], j[ok])), shape=(N, N)).tocsr()
    D = shortest_path(g, method="D", directed=False, indices=np.arange(N - n, N))[:, N - n:]
    return D


def euclid(P):
    return np.hypot(*(P[:, None, :] - P[None, :, :]).transpose(2, 0, 1))


def check_metric(D, P):
    n = len(P)
    assert D.shape == (n, n)
    assert np.all(np.isfinite(D))
    assert np.array_equal(D, D.T)
    assert np.all(np.diag(D) == 0.0)
    assert np.all(D >= euclid(P) - 1e-12)
    # triangle inequality D[i,j] <= D[i,k] + D[k,j]
    assert np.all(D[:, None, :] <= D[:, :, None] + D[None, :, :] + TOL)


# ----------------------------------------------------------------------------
# hand-computed cases
# ----------------------------------------------------------------------------


def test_l_shape_around_the_corner_and_visible_pairs():
    c = np.array([1.0, 1.0])
    P = np.array([(1.8, 0.8), (0.2, 1.5), (1.5, 0.2), (0.5, 0.5), (0.4, 1.9), (1.9, 0.3)])
    D = inner_distance_matrix([L_SHAPE], P)
    d = lambda a, b: float(np.hypot(*(np.asarray(a) - np.asarray(b))))
    # not mutually visible (the segment passes above c, through the removed
    # square): the path bends at c
    for s, t in [(0, 1), (0, 4), (5, 4)]:
        assert abs(D[s, t] - (d(P[s], c) + d(c, P[t]))) <= TOL, (s, t)
    # visible pairs (some pass just below c): Euclidean
    for s, t in [(0, 2), (0, 3), (1, 3), (1, 4), (2, 3), (3, 4), (2, 1), (2, 4), (5, 1)]:
        assert abs(D[s, t] - d(P[s], P[t])) <= TOL, (s, t)
    check_metric(D, P)


def test_l_shape_segment_grazing_the_reflex_corner_is_visible():
    # the segment from (1.5, 0.5) to (0.5, 1.5) passes exactly through (1, 1)
    P = np.array([(1.5, 0.5), (0.5, 1.5), (1.0, 1.0), (2.0, 0.0)])
    D = inner_distance_matrix([L_SHAPE], P)
    assert abs(D[0, 1] - math.sqrt(2)) <= TOL
    # points on the boundary (a reflex and a convex vertex) are allowed
    assert abs(D[2, 3] - math.sqrt(2)) <= TOL
    assert abs(D[1, 3] - (math.hypot(0.5, 0.5) + math.sqrt(2))) <= TOL


def test_annulus_paths_around_the_hole():
    P = np.array([(-1.5, 0.0), (1.5, 0.0), (-1.5, -1.5), (1.5, 1.5), (0.0, 1.5), (0.0, -1.5)])
    D = inner_distance_matrix([SQUARE4, HOLE2], P)
    # opposite sides: over two hole corners (-1, 1), (1, 1) (or symmetric below)
    assert abs(D[0, 1] - (2 * math.sqrt(0.25 + 1) + 2)) <= TOL
    # opposite outer corners: over one hole corner, (-1, 1) or (1, -1)
    assert abs(D[2, 3] - 2 * math.sqrt(6.5)) <= TOL
    # top middle to bottom middle: around two corners on either side
    assert abs(D[4, 5] - (2 * math.sqrt(1 + 0.25) + 2)) <= TOL
    # a quarter round: the straight segment would cut the hole's corner
    assert abs(D[0, 4] - 2 * math.sqrt(1.25)) <= TOL
    # same side: Euclidean
    assert abs(D[0, 2] - 1.5) <= TOL
    check_metric(D, P)
    assert np.allclose(D, brute_force([SQUARE4, HOLE2], P), atol=TOL, rtol=0)


def test_annulus_with_regular_polygon_outer_ring():
    ang = np.linspace(0, 2 * np.pi, 13)[:-1]
    outer = 3 * np.c_[np.cos(ang), np.sin(ang)]
    P = np.array([(-2.0, 0.0), (2.0, 0.0), (0.0, 2.0), (0.3, -2.2)])
    D = inner_distance_matrix([outer, HOLE2[::-1]], P)  # hole given counter-clockwise: normalised
    # (-2, 0) -> (2, 0): via (-1, 1) and (1, 1)
    assert abs(D[0, 1] - (2 * math.sqrt(1 + 1) + 2)) <= TOL
    assert np.allclose(D, brute_force([outer, HOLE2], P), atol=TOL, rtol=0)


def test_convex_polygon_equals_euclidean():
    ang = np.linspace(0, 2 * np.pi, 8)[:-1]
    hexa = np.c_[np.cos(ang), np.sin(ang)]
    rng = np.random.default_rng(3)
    reg = Region2D.from_polygon(hexa)
    P = np.concatenate([reg.uniform_points(40, rng), hexa[:3]])  # include boundary points
    s = InnerDistanceSolver(reg, P)
    assert s.n_reflex == 0
    assert np.allclose(s.matrix(), euclid(P), atol=1e-12, rtol=0)


def test_staircase_diagonal_grazes_three_reflex_vertices():
    # the line x + y = 4 touches the reflex corners (3,1), (2,2), (1,3)
    P = np.array([(3.5, 0.5), (0.5, 3.5), (2.5, 1.5), (3.9, 0.9), (0.9, 3.9), (0.2, 0.2)])
    D = inner_distance_matrix([STAIRS], P)
    assert abs(D[0, 1] - 3 * math.sqrt(2)) <= TOL
    assert abs(D[0, 2] - math.sqrt(2)) <= TOL
    check_metric(D, P)
    assert np.allclose(D, brute_force([STAIRS], P), atol=TOL, rtol=0)


def _densify(ring, step=1.0):
    """Insert collinear vertices every ``step`` along each edge."""
    out = []
    for a, b in zip(ring, np.roll(ring, -1, axis=0)):
        k = max(1, int(round(np.hypot(*(b - a)) / step)))
        out.extend(a + (b - a) * t for t in np.arange(k) / k)
    return np.array(out)


def comb():
    base = [(0, 0), (7, 0), (7, 4)]
    for x in (6, 5, 4, 3, 2, 1):
        base += [(x, 4), (x, 1)] if x % 2 == 0 else [(x, 1), (x, 4)]
    base += [(0, 4)]
    pts = []
    for p in base:  # drop duplicates created by the loop
        if not pts or pts[-1] != p:
            pts.append(p)
    return _densify(np.array(pts, float), 0.5)


def test_comb_with_collinear_vertices_against_brute_force():
    ring = comb()
    reg = Region2D.from_polygon(ring)
    assert len(reg.outer) > 40  # plenty of collinear vertices
    rng = np.random.default_rng(0)
    P = np.concatenate([
        reg.uniform_points(20, rng),
        [(0.5, 3.5), (2.5, 3.5), (6.5, 3.5), (1.0, 1.0), (2.0, 1.0), (1.5, 1.0), (7.0, 2.0), (0.0, 0.0)],
    ])
    D = inner_distance_matrix(reg, P)
    # tooth tip to tooth tip: down to the gap's corners, along the gap floor, up
    tip = 20
    assert abs(D[tip, tip + 1] - (2 * math.hypot(0.5, 2.5) + 1)) <= TOL
    # along the gap floor between two reflex corners: runs on the boundary
    assert abs(D[tip + 3, tip + 4] - 1.0) <= TOL
    check_metric(D, P)
    assert np.allclose(D, brute_force([reg.outer], P), atol=TOL, rtol=0)


def test_pixel_traced_mask_against_brute_force():
    m = np.zeros((12, 14), bool)
    m[1:11, 1:4] = True
    m[8:11, 1:13] = True
    m[1:11, 10:13] = True
    m[3, 4] = True  # a one-pixel bump on a wall
    m[5, 9] = True
    reg = Region2D.from_mask(m, simplify=0)
    P = np.concatenate([reg.uniform_points(25, np.random.default_rng(1)), reg.outer[::7]])
    D = inner_distance_matrix(reg, P)
    check_metric(D, P)
    assert np.allclose(D, brute_force(reg.rings, P), atol=TOL, rtol=0)


# ----------------------------------------------------------------------------
# properties over random polygons
# ----------------------------------------------------------------------------


def star_polygon(rng, k, with_hole):
    # angular gaps below pi/2 and radii >= 0.5 keep a disk of radius 0.35 inside
    ang = (np.arange(k) + rng.uniform(-0.3, 0.3, k)) * 2 * np.pi / k
    r = rng.uniform(0.5, 1.0, k)
    outer = np.c_[r * np.cos(ang), r * np.sin(ang)]
    holes = []
    if with_hole:
        h = int(rng.integers(3, 6))
        ha = np.linspace(0, 2 * np.pi, h, endpoint=False) + rng.uniform(0, 1)
        hr = rng.uniform(0.1, 0.25, h)
        holes.append(np.c_[hr * np.cos(ha), hr * np.sin(ha)])
    return Region2D.from_polygon(outer, holes)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(5, 14), with_hole=st.booleans(), n=st.integers(2, 12))
def test_random_star_polygons(seed, k, with_hole, n):
    rng = np.random.default_rng(seed)
    reg = star_polygon(rng, k, with_hole)
    P = np.concatenate([reg.uniform_points(n, rng), reg.outer[:2]])
    D = inner_distance_matrix(reg, P)
    check_metric(D, P)
    assert np.allclose(D, brute_force(reg.rings, P), atol=TOL, rtol=0)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), fill=st.floats(0.45, 0.75))
def test_random_pixel_masks(seed, fill):
    rng = np.random.default_rng(seed)
    m = rng.random((7, 7)) < fill
    if not m.any():
        m[3, 3] = True
    if m[1:-1, 1:-1].all():
        m[3, 3] = False
    reg = Region2D.from_mask(m, largest_blob=True, simplify=0, min_hole_area=1)
    P = np.concatenate([reg.uniform_points(8, rng), reg.outer[::5][:6]])
    D = inner_distance_matrix(reg, P)
    check_metric(D, P)
    assert np.allclose(D, brute_force(reg.rings, P), atol=TOL, rtol=0)


# ----------------------------------------------------------------------------
# the solver object
# ----------------------------------------------------------------------------


def test_rows_match_matrix_bit_for_bit():
    reg = Region2D.from_polygon(comb())
    P = reg.uniform_points(30, np.random.default_rng(5))
    s = InnerDistanceSolver(reg, P)
    D = s.matrix()
    assert np.array_equal(s.rows([3, 17, 0]), D[[3, 17, 0]])
    assert np.array_equal(s.rows(np.arange(10, 30)), D[10:])
    assert s.rows(np.array([], dtype=np.int64)).shape == (0, 30)
    assert s.rows(4).shape == (1, 30)


def test_reflex_vertices_l_shape_and_hole():
    assert np.array_equal(reflex_vertices([L_SHAPE]), [[1.0, 1.0]])
    R = reflex_vertices([SQUARE4, HOLE2])
    assert sorted(map(tuple, R)) == sorted(map(tuple, HOLE2))
    # exactly collinear vertices are not bend points
    assert len(reflex_vertices([_densify(SQUARE4, 0.5)])) == 0


def test_solver_accepts_rings_in_either_orientation():
    P = np.array([(1.8, 0.8), (0.2, 1.5)])
    a = inner_distance_matrix([L_SHAPE], P)
    b = inner_distance_matrix([L_SHAPE[::-1]], P)
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "points, pattern",
    [
        (np.zeros((3, 3)), r"shape \(n, 2\), got shape \(3, 3\)"),
        (np.array([[0.5, 0.5]]), r"at least 2 points, got 1"),
        (np.array([[0.5, 0.5], [np.nan, 0.5]]), r"point 1 is \(nan, 0.5\); expected finite"),
        (np.array([[0.5, 0.5], [0.2, 0.2], [1.5, 1.5]]), r"point 2 at \(1.5, 1.5\) lies outside the region"),
    ],
)
def test_solver_rejects_bad_points(points, pattern):
    with pytest.raises(InputError, match=pattern):
        InnerDistanceSolver([L_SHAPE], points)


def test_solver_rejects_bad_rings_and_rows():
    with pytest.raises(InputError, match=r"ring 0: expected an array of shape \(k, 2\)"):
        InnerDistanceSolver([np.zeros((2, 2))], np.zeros((2, 2)))
    with pytest.raises(InputError, match="non-finite"):
        InnerDistanceSolver([np.array([(0, 0), (1, 0), (np.inf, 1)])], np.zeros((2, 2)))
    with pytest.raises(InputError, match="at least one ring"):
        InnerDistanceSolver([], np.zeros((2, 2)))
    s = InnerDistanceSolver([L_SHAPE], np.array([(0.5, 0.5), (0.2, 0.2)]))
    with pytest.raises(InputError, match=r"row index 2 is out of range; expected 0 <= index < 2"):
        s.rows([0, 2])
    with pytest.raises(InputError, match="row indices: expected a 1-D array of integers"):
        s.rows([0.5])


def test_boundary_points_are_inside():
    # every vertex and edge midpoint of the annulus is a valid query point
    mids = 0.5 * (HOLE2 + np.roll(HOLE2, -1, axis=0))
    P = np.concatenate([SQUARE4, HOLE2, mids])
    D = inner_distance_matrix([SQUARE4, HOLE2], P)
    check_metric(D, P)
    assert np.allclose(D, brute_force([SQUARE4, HOLE2], P), atol=TOL, rtol=0)
