"""Property tests over random shapes (hypothesis): the pipeline's invariants hold for any valid input.

Random star-shaped polygons (with a hole sometimes) and random smooth bumpy spheres and open
caps: sampling, distances and detection never crash, distance matrices are symmetric with zero
diagonal and satisfy the triangle inequality (exactly for the 2D inner distance, within the fast
marching error in 3D), samples lie on the shape, and every label is in range.
"""

import numpy as np
import shapely.geometry
from conftest import icosphere
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intrinsym.pipeline import detect
from intrinsym.distances import intrinsic_distances
from intrinsym.sampling import sample_shape
from intrinsym.shapes import Mesh, Region2D

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _star(rng, k, lo, centre=(0.0, 0.0), scale=1.0):
    # one direction per sector of 2 pi / k: sorted, and no gap reaches pi, so the ring is simple
    angles = 2 * np.pi * (np.arange(k) + rng.uniform(0.05, 0.95, k)) / k
    r = rng.uniform(lo, 1.0, k) * scale
    return np.c_[centre[0] + r * np.cos(angles), centre[1] + r * np.sin(angles)]


@st.composite
def polygons(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    outer = _star(rng, draw(st.integers(5, 40)), draw(st.floats(0.3, 0.9)), scale=10.0)
    holes = []
    if draw(st.booleans()):  # a small hole well inside the outer polygon's inner radius
        inner = shapely.geometry.Polygon(outer).exterior.distance(shapely.geometry.Point(0, 0))
        holes = [_star(rng, 6, 0.6, scale=0.4 * inner)]
    return Region2D.from_polygon(outer, holes)


@st.composite
def meshes(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    V, F = icosphere(2)
    # smooth radial bumps (low-order terms of the directions): a closed genus-0 surface
    c = rng.normal(0, 0.15, (3, 3))
    V = V * (1.0 + np.einsum("ij,nj->n", c, V)[:, None] * V[:, :1] + 0.2 * V[:, 1:2] ** 2 * rng.uniform())
    V = V * rng.uniform(0.5, 2.0, 3)
    if draw(st.booleans()):  # an open cap: boundaries are fine
        keep = np.all(V[F][:, :, 2] < np.quantile(V[:, 2], draw(st.floats(0.5, 0.9))), axis=1)
        F = F[keep]
        used = np.unique(F)
        remap = np.full(len(V), -1)
        remap[used] = np.arange(len(used))
        V, F = V[used], remap[F]
    return Mesh.from_arrays(V, F)


def _check_matrix(D, slack):
    assert np.array_equal(D, D.T) and np.all(np.diag(D) == 0) and np.all(np.isfinite(D))
    assert D[~np.eye(len(D), dtype=bool)].min() > 0
    # triangle inequality: D[i, k] <= D[i, j] + D[j, k] for all i, j, k
    via = (D[:, :, None] + D[None, :, :]).min(axis=1)
    assert np.all(D <= via + slack * D.max())


@SETTINGS
@given(polygons(), st.integers(10, 60), st.integers(0, 10_000))
def test_random_polygons(region, n, seed):
    samples = sample_shape(region, n, rng=seed)
    poly = shapely.geometry.Polygon(region.outer, region.holes)
    assert all(poly.distance(shapely.geometry.Point(p)) < 1e-9 for p in samples.positions)
    D = np.asarray(intrinsic_distances(region, samples, cache=False).matrix)
    # the inner distance is a shortest path: the triangle inequality holds to rounding
    _check_matrix(D, 1e-12)
    # between samples, at least the straight line (a path in the plane is never shorter)
    straight = np.linalg.norm(samples.positions[:, None] - samples.positions[None], axis=2)
    assert np.all(D >= straight - 1e-9 * D.max())


@SETTINGS
@given(meshes(), st.integers(10, 60), st.integers(0, 10_000))
def test_random_meshes(mesh, n, seed):
    samples = sample_shape(mesh, n, rng=seed)
    corners = mesh.vertices[mesh.faces[samples.face]]
    np.testing.assert_allclose(np.einsum("nk,nkd->nd", samples.barycentric, corners), samples.positions,
                               atol=1e-9 * np.ptp(mesh.vertices))
    assert np.all(samples.barycentric >= -1e-12) and np.allclose(samples.barycentric.sum(axis=1), 1)
    D = np.asarray(intrinsic_distances(mesh, samples, method="fmm", cache=False).matrix)
    # fast marching: the triangle inequality within its error (BENCHMARKS.md: max 0.3-0.6% of L_X
    # at 3,000 samples; coarse random meshes: 3%)
    _check_matrix(D, 0.03)
    straight = np.linalg.norm(samples.positions[:, None] - samples.positions[None], axis=2)
    # a path on the surface is never shorter than the straight line: fast marching may
    # underestimate where fronts meet on a coarse mesh (README), within the same 3%
    assert np.all(D >= straight - 0.03 * D.max())


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(polygons(), meshes()), st.integers(0, 10_000))
def test_detection_on_random_shapes_labels_in_range(shape, seed):
    from intrinsym import InputError

    try:
        res = detect(shape, n_samples=min(80, int(shape.sample_capacity())), rng=seed, cache=False)
    except InputError as exc:  # a shape may have too few symmetric pairs: said so, not a crash
        assert "symmetric pairs" in str(exc)
        return
    n = len(res.samples)
    assert ((res.voting.pairs >= 0) & (res.voting.pairs < n)).all()
    assert len(res.scale_labels) == len(res.voting.pairs) and (res.scale_labels >= 0).all()
    for sc in res.raw_scales:  # a raw scale's symmetries partition its points
        assert ((sc.pairs >= 0) & (sc.pairs < n)).all() and len(sc.labels) == len(sc.points)
        assert (sc.labels >= 0).all() and sc.labels.max() < len(sc.symmetries)
        np.testing.assert_array_equal(np.sort(np.concatenate([s.samples for s in sc.symmetries])), sc.points)
    for sc in res.scales:  # a compact scale's may overlap: its points are their union, each labelled
        assert ((sc.pairs >= 0) & (sc.pairs < n)).all() and len(sc.labels) == len(sc.points)
        assert (sc.labels >= 0).all() and sc.labels.max() < len(sc.symmetries)
        np.testing.assert_array_equal(np.unique(np.concatenate([s.samples for s in sc.symmetries])), sc.points)
