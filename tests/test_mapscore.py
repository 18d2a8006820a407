"""bench/mapscore.py (scores of self-maps) and bench/fmap_baseline.py, on meshes symmetric by construction.

The sphere is an icosphere, whose subdivision is symmetric under x -> -x vertex for vertex, so the
mirror map is exact. On the unit sphere the geodesic between a point at angle b from the plane
x = 0 and its mirror image is 2 b = 2 arcsin|x|, the area is 4 pi and the diameter pi: every
expected score below is worked from those (the polyhedral sphere's geodesics are ~0.5% shorter and
the heat method adds up to ~0.003 sqrt(area), hence the tolerances and the margins kept from the
thresholds).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.mapscore import (MeshGeodesics, dense_map_error, feature_orbit_accuracy,  # noqa: E402
                            orbit_mates)

trimesh = pytest.importorskip("trimesh")
from scipy.spatial import cKDTree  # noqa: E402

from intrinsym.shapes.mesh import Mesh  # noqa: E402

SQRT_AREA = np.sqrt(4 * np.pi)  # of the unit sphere
#: the heat method's absolute error on this sphere, in units of sqrt(area), is up to ~0.003 (it
#: shortens short geodesics: 0.020 for an arc of 0.023): far below the 0.05 and 0.1 thresholds
HEAT_ATOL = 0.005


def mirror_of(V: np.ndarray) -> np.ndarray:
    d, idx = cKDTree(V).query(V * [-1.0, 1.0, 1.0])
    assert d.max() < 1e-12  # exactly mirrored by construction
    return idx.astype(np.int64)


@pytest.fixture(scope="module")
def sphere():
    s = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    V = np.asarray(s.vertices, np.float64)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    mesh = Mesh.from_arrays(V, np.asarray(s.faces))
    return mesh, mirror_of(V), MeshGeodesics(mesh)


def angle(V, a, b):
    return float(np.arccos(np.clip(V[a] @ V[b], -1.0, 1.0)))


def pair_with_identity_error(V, target):
    """A vertex whose mirror-pair geodesic 2 arcsin|x| is closest to ``target`` * sqrt(area)."""
    e = 2 * np.arcsin(np.abs(V[:, 0])) / SQRT_AREA
    e[V[:, 0] <= 0] = np.inf
    v = int(np.argmin(np.abs(e - target)))
    return v, e[v]


@pytest.fixture(scope="module")
def features(sphere):
    """Four mirror pairs with identity errors about 0.03, 0.075, 0.2, 0.4 sqrt(area); one point on the plane."""
    mesh, mir, _ = sphere
    V = mesh.vertices
    fv, orbits, expected = [], [], []
    for target, lo, hi in ((0.03, 0.01, 0.045), (0.075, 0.06, 0.09), (0.2, 0.15, 0.25), (0.4, 0.3, 0.5)):
        v, e = pair_with_identity_error(V, target)
        assert lo < e < hi  # margins from the thresholds 0.05 and 0.1 kept
        orbits.append([len(fv), len(fv) + 1])
        fv += [v, int(mir[v])]
        expected += [e, e]
    axis = int(np.flatnonzero(np.abs(V[:, 0]) < 1e-12)[0])
    assert mir[axis] == axis
    orbits.append([len(fv)])
    fv.append(axis)
    expected.append(0.0)
    return np.array(fv, np.int64), orbits, np.array(expected)


def test_orbit_mates_follow_the_sym_info_rules():
    mates = orbit_mates([[0, 1], [2], [3, 4, 5]], 7)
    assert mates == [{1}, {0}, {2}, {4, 5}, {3, 5}, {3, 4}, set()]
    with pytest.raises(ValueError, match="feature point 9"):
        orbit_mates([[0, 9]], 3)


def test_true_mirror_scores_one_and_identity_what_the_arcs_give(sphere, features):
    mesh, mir, geo = sphere
    fv, orbits, expected = features
    r = feature_orbit_accuracy(mesh, [mir], fv, orbits, geodesics=geo)
    assert r["n_scored"] == 9 and r["n_unscored"] == 0
    for t in (0.05, 0.1):
        assert r["thresholds"][t]["per_map"] == [1.0]
        assert r["thresholds"][t]["single_best"] == {"share": 1.0, "map": 0}
        assert r["thresholds"][t]["best_of"] == 1.0
    assert np.all(r["errors"] == 0.0)
    # identity: the pair at 0.03 and the on-plane point pass at 0.05; the pair at 0.075 too at 0.1
    assert r["thresholds"][0.05]["identity"] == pytest.approx(3 / 9)
    assert r["thresholds"][0.1]["identity"] == pytest.approx(5 / 9)
    np.testing.assert_allclose(r["identity_errors"], expected, rtol=0.03, atol=HEAT_ATOL)


def test_a_map_off_by_a_known_geodesic_passes_at_0_1_and_fails_at_0_05(sphere, features):
    mesh, mir, geo = sphere
    V = mesh.vertices
    fv, orbits, _ = features
    m = mir.copy()
    offsets = []
    for p in range(len(fv)):
        mate = mir[fv[p]]  # the true image of every feature point (the on-plane point's is itself)
        ang = np.arccos(np.clip(V @ V[mate], -1.0, 1.0))
        w = int(np.argmin(np.abs(ang - 0.075 * SQRT_AREA)))  # 0.075 sqrt(area) from the true image
        m[fv[p]] = w
        offsets.append(ang[w] / SQRT_AREA)
    assert 0.065 < min(offsets) and max(offsets) < 0.085
    r = feature_orbit_accuracy(mesh, [m], fv, orbits, geodesics=geo)
    assert r["thresholds"][0.05]["per_map"] == [0.0]
    assert r["thresholds"][0.1]["per_map"] == [1.0]
    np.testing.assert_allclose(r["errors"][0], offsets, rtol=0.03, atol=HEAT_ATOL)


def test_unmapped_is_wrong_and_best_of_combines_maps(sphere, features):
    mesh, mir, geo = sphere
    fv, orbits, _ = features
    first = mir.copy()
    first[fv[[0, 8]]] = -1  # one end of the 0.03 pair, and the on-plane point
    r = feature_orbit_accuracy(mesh, [first], fv, orbits, geodesics=geo)
    for t in (0.05, 0.1):
        assert r["thresholds"][t]["per_map"] == [pytest.approx(7 / 9)]
    assert np.isinf(r["errors"][0, [0, 8]]).all()
    # a map right on points 0-3 only, one right on 4-8 only
    a, b = np.full_like(mir, -1), np.full_like(mir, -1)
    a[fv[:4]] = mir[fv[:4]]
    b[fv[4:]] = mir[fv[4:]]
    r = feature_orbit_accuracy(mesh, [a, b], fv, orbits, geodesics=geo)
    t = r["thresholds"][0.05]
    assert t["per_map"] == [pytest.approx(4 / 9), pytest.approx(5 / 9)]
    assert t["single_best"] == {"share": pytest.approx(5 / 9), "map": 1}
    assert t["best_of"] == 1.0


def test_rotational_orbit_mates_exclude_the_point_itself(sphere):
    mesh, _, geo = sphere
    V = mesh.vertices
    dirs = [[np.cos(a), np.sin(a), 0.3] for a in 2 * np.pi * np.arange(3) / 3]
    orbit = np.array([int(np.argmax(V @ (np.array(d) / np.linalg.norm(d)))) for d in dirs], np.int64)
    assert min(angle(V, orbit[i], orbit[j]) for i in range(3) for j in range(i)) / SQRT_AREA > 0.5
    identity = np.arange(len(V), dtype=np.int64)
    turn = identity.copy()
    turn[orbit] = orbit[[1, 2, 0]]
    back = identity.copy()
    back[orbit] = orbit[[2, 0, 1]]
    r = feature_orbit_accuracy(mesh, [identity, turn, back], orbit, [[0, 1, 2]], geodesics=geo)
    for t in (0.05, 0.1):
        assert r["thresholds"][t]["identity"] == 0.0
        assert r["thresholds"][t]["per_map"] == [0.0, 1.0, 1.0]
    # the same three points as on-axis points: now the identity is right
    r = feature_orbit_accuracy(mesh, [identity], orbit, [[0], [1], [2]], geodesics=geo)
    assert r["thresholds"][0.05]["identity"] == 1.0


def test_bad_maps_are_rejected(sphere, features):
    mesh, mir, geo = sphere
    fv, orbits, _ = features
    with pytest.raises(ValueError, match="shape"):
        feature_orbit_accuracy(mesh, [mir[:-1]], fv, orbits, geodesics=geo)
    bad = mir.copy()
    bad[3] = len(mir)
    with pytest.raises(ValueError, match="maps vertex 3"):
        dense_map_error(mesh, bad, mir, geodesics=geo)
    with pytest.raises(ValueError, match="integer"):
        dense_map_error(mesh, mir.astype(float), mir, geodesics=geo)


def test_dense_error_of_truth_is_zero_and_of_identity_the_mean_mirror_arc(sphere):
    mesh, mir, geo = sphere
    V = mesh.vertices
    r = dense_map_error(mesh, mir, mir, n_probe=500, rng=1, diameter=np.pi, geodesics=geo)
    assert r["mean"] == r["median"] == r["p90"] == 0.0 and r["unmapped_share"] == 0.0
    assert r["n_probe"] == 500 and len(np.unique(r["probes"])) == 500
    identity = np.arange(len(V), dtype=np.int64)
    r = dense_map_error(mesh, identity, mir, n_probe=500, rng=1, diameter=np.pi, geodesics=geo)
    arcs = 2 * np.arcsin(np.abs(V[r["probes"], 0])) / np.pi  # d(v, mirror v) / diameter
    assert r["mean"] == pytest.approx(arcs.mean(), rel=0.03)
    assert r["median"] == pytest.approx(np.median(arcs), rel=0.03)
    assert r["p90"] == pytest.approx(np.percentile(arcs, 90), rel=0.03)
    # the diameter estimated by farthest-point sweeps: pi (a little less on the polyhedron)
    r2 = dense_map_error(mesh, identity, mir, n_probe=500, rng=1, geodesics=geo)
    assert r2["diameter_estimated"] and r2["diameter"] == pytest.approx(np.pi, rel=0.02)


def test_dense_error_reports_unmapped_apart_and_as_half_a_diameter(sphere):
    mesh, mir, geo = sphere
    m = mir.copy()
    m[::2] = -1
    r = dense_map_error(mesh, m, mir, n_probe=10_000, diameter=np.pi, geodesics=geo)
    assert r["n_probe"] == len(mir)  # more probes asked than vertices: all of them
    assert r["unmapped_share"] == pytest.approx(0.5, abs=1e-3)
    assert r["mean"] == 0.0
    assert r["mean_unmapped_as_half"] == pytest.approx(0.5 * r["unmapped_share"])


def test_fmap_baseline_finds_the_mirror_of_a_bumpy_egg():
    pytest.importorskip("pyFM")
    from bench.fmap_baseline import reflection_map

    s = trimesh.creation.icosphere(subdivisions=3)
    P = np.asarray(s.vertices, np.float64)
    x, y, z = P.T
    # symmetric under x -> -x only: every other reflection or rotation is broken by the y, z, yz terms
    V = P * (1 + 0.25 * y + 0.15 * z + 0.2 * y * z + 0.1 * x**2)[:, None] * [1.0, 1.5, 0.8]
    mesh = Mesh.from_arrays(V, s.faces)
    mir = mirror_of(V)
    m = reflection_map(mesh)
    assert m.shape == (len(V),) and m.dtype == np.int64
    geo = MeshGeodesics(mesh)
    L = geo.diameter()
    got = dense_map_error(mesh, m, mir, n_probe=len(V), diameter=L, geodesics=geo)
    ident = dense_map_error(mesh, np.arange(len(V), dtype=np.int64), mir, n_probe=len(V), diameter=L,
                            geodesics=geo)
    assert ident["mean"] > 0.2  # what a map that found nothing would score
    assert got["mean"] < 0.01 and got["p90"] < 0.02  # measured: the mirror exactly, 0.0
    assert np.mean(m == mir) > 0.9


def _bent_egg(rng):
    """An icosphere bent so that x -> -x is its only mirror, vertex for vertex, then rotated and moved."""
    s = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    V = np.asarray(s.vertices, np.float64)
    x, y, z = V.T
    W = np.c_[x, 1.5 * (y + 0.3 * y ** 2), 2.0 * (z + 0.2 * z ** 2)]
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return W, Q, np.asarray(s.faces)


def test_plane_mirror_finds_the_one_mirror_of_a_moved_bent_egg():
    from bench.mapscore import plane_mirror

    W, Q, F = _bent_egg(np.random.default_rng(3))
    mesh = Mesh.from_arrays(W @ Q.T + [4.0, -2.0, 7.0], F)
    m, info = plane_mirror(mesh)
    np.testing.assert_array_equal(m, mirror_of(W))
    assert abs(abs(np.dot(info["normal"], Q[:, 0])) - 1.0) < 1e-9  # the rotated x axis
    assert info["residual_mean"] < 1e-9 and info["residual_p90"] < 1e-9


def test_plane_mirror_of_a_mesh_with_no_mirror_reports_its_residual():
    from bench.mapscore import plane_mirror

    W, Q, F = _bent_egg(np.random.default_rng(4))
    W[:, 0] += 0.4 * np.clip(W[:, 0], 0, None) ** 2  # one side swollen: no plane maps the mesh onto itself
    mesh = Mesh.from_arrays(W @ Q.T, F)
    _, info = plane_mirror(mesh)
    assert info["residual_mean"] > 0.01
