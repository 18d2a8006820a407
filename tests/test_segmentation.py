"""The segmentation enhancement (Sec. 7): minima-rule segments of meshes, and snapping domains to them."""

import numpy as np
import pytest
import scipy.sparse as sp

from intrinsym.segmentation.minima3d import concavity, flood, mesh_segments
from intrinsym.segmentation.snap import boundary_elements, snap_labels


def revolution(profile, n_z=90, n_theta=48, z_range=(-2.0, 2.0)):
    """A closed surface of revolution about z: radius ``profile(z)``, poles at the ends of ``z_range``."""
    z = np.linspace(*z_range, n_z)[1:-1]
    t = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    r = profile(z)
    ring = np.stack([np.outer(r, np.cos(t)), np.outer(r, np.sin(t)), np.repeat(z[:, None], n_theta, 1)], -1)
    V = np.vstack([ring.reshape(-1, 3), [[0, 0, z_range[0]], [0, 0, z_range[1]]]])
    m = len(z)
    idx = np.arange(m * n_theta).reshape(m, n_theta)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, d = idx[1:], np.roll(idx[1:], -1, axis=1)
    F = [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    south, north = len(V) - 2, len(V) - 1
    F.append(np.stack([np.full(n_theta, south), np.roll(idx[0], -1), idx[0]], -1))
    F.append(np.stack([np.full(n_theta, north), idx[-1], np.roll(idx[-1], -1)], -1))
    return V, np.vstack(F).astype(np.int64)


def bulbs(z):
    """Two round bulbs joined by a neck at z = 0 (radius 1 at the bulbs, 0.35 at the neck)."""
    env = np.sqrt(np.clip(4.0 - z**2, 0.0, None)) / 2.0
    return env * (1.0 - 0.65 * np.exp(-z**2 / 0.08))


def ellipsoid(z):
    return 0.6 * np.sqrt(np.clip(4.0 - z**2, 0.0, None))


def partition(labels):
    """A partition as a set of frozensets of element indices (labels' names do not matter)."""
    return {frozenset(np.flatnonzero(labels == k).tolist()) for k in np.unique(labels)}


def test_revolution_is_outward_oriented():
    V, F = revolution(ellipsoid)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    assert np.sum(n * V[F].mean(1)) > 0  # outward normals: the curvature signs below mean what they say


def test_concave_neck_has_concavity_and_convex_shape_none():
    V, F = revolution(bulbs)
    c = concavity(V, F)
    neck = np.abs(V[:, 2]) < 0.1
    bulb = np.abs(np.abs(V[:, 2]) - 1.0) < 0.3
    assert np.median(c[neck]) > 5 * max(np.median(c[bulb]), 1e-9)
    V, F = revolution(ellipsoid)
    assert np.percentile(concavity(V, F), 99) < 0.7  # below the crease threshold everywhere


def test_convex_shape_is_one_segment():
    V, F = revolution(ellipsoid)
    assert mesh_segments(V, F).max() == 0


def test_bulbs_split_at_the_neck():
    V, F = revolution(bulbs)
    lab = mesh_segments(V, F)
    z = V[:, 2]
    top, bottom = lab[np.argmax(z)], lab[np.argmin(z)]
    assert top != bottom
    # the boundary between the bulbs' segments lies at the neck
    assert np.all(lab[z > 0.4] == top) and np.all(lab[z < -0.4] == bottom)
    assert set(np.unique(lab)) == {top, bottom}


def test_segments_do_not_depend_on_scale_or_rotation():
    V, F = revolution(bulbs)
    lab = mesh_segments(V, F)
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    assert partition(mesh_segments(10.0 * V @ q.T, F)) == partition(lab)


def test_flood_stops_at_the_ridge():
    # a path 0-1-...-9 with a ridge at node 6: the markers at the ends meet there
    n = 10
    A = sp.diags([np.ones(n - 1), np.ones(n - 1)], [-1, 1], shape=(n, n)).tocsr()
    height = np.array([0, 1, 2, 3, 4, 5, 9, 5, 1, 0], float)
    markers = np.full(n, -1)
    markers[0], markers[9] = 0, 1
    out = flood(A, height, markers)
    assert out[:6].tolist() == [0] * 6 and out[7:].tolist() == [1] * 3
    assert out[6] in (0, 1)
    # a node no marker can reach keeps -1
    B = sp.csr_matrix(([1.0] * 4, ([0, 1, 1, 2], [1, 0, 2, 1])), shape=(4, 4))  # node 3 is isolated
    assert flood(B, np.zeros(4), np.array([0, -1, -1, -1]))[3] == -1


def path_graph(n, step=1.0):
    return sp.diags([np.full(n - 1, step), np.full(n - 1, step)], [-1, 1], shape=(n, n)).tocsr()


def test_snap_moves_a_nearby_boundary_onto_the_segments():
    # 20 elements on a line, segments [0, 10) and [10, 20); the raw boundary is at 12
    seg = np.repeat([0, 1], 10)
    raw = np.where(np.arange(20) < 12, 5, -1)
    out = snap_labels(raw[None], seg, path_graph(20), reach=3.0)[0]
    assert out.tolist() == np.where(np.arange(20) < 10, 5, -1).tolist()


def test_snap_keeps_a_boundary_no_segment_edge_is_near():
    seg = np.repeat([0, 1], 10)
    raw = np.where(np.arange(20) < 15, 5, -1)  # 5 from the segment edge: beyond a reach of 3
    assert snap_labels(raw[None], seg, path_graph(20), reach=3.0)[0].tolist() == raw.tolist()
    # reach is a length along the adjacency: the same boundary with edges of 0.5 is 2.5 away
    out = snap_labels(raw[None], seg, path_graph(20, 0.5), reach=3.0)[0]
    assert out.tolist() == np.where(np.arange(20) < 10, 5, -1).tolist()


def test_snap_removes_a_speck_and_keeps_elements_in_no_segment():
    seg = np.zeros(30, int)
    seg[25:] = -1
    raw = np.full(30, 2)
    raw[8:10] = 7  # a speck of another symmetry inside one segment
    raw[26] = 7  # in no segment: never changed
    out = snap_labels(raw[None], seg, path_graph(30), reach=3.0)[0]
    assert np.all(out[:25] == 2) and out[26] == 7


def test_snap_weights_decide_the_majority():
    seg = np.zeros(6, int)
    raw = np.array([1, 1, 1, 1, 0, 0])
    heavy = np.array([1, 1, 1, 1, 10, 10], float)
    assert np.all(snap_labels(raw[None], seg, path_graph(6), reach=10.0)[0] == 1)
    assert np.all(snap_labels(raw[None], seg, path_graph(6), reach=10.0, weights=heavy)[0] == 0)


def test_snap_each_scale_on_its_own():
    seg = np.repeat([0, 1], 10)
    raw = np.stack([np.where(np.arange(20) < 12, 0, 1), np.where(np.arange(20) < 8, 3, 4)])
    out = snap_labels(raw, seg, path_graph(20), reach=3.0)
    assert out[0].tolist() == np.repeat([0, 1], 10).tolist()
    assert out[1].tolist() == np.repeat([3, 4], 10).tolist()


def test_boundary_elements_both_sides():
    lab = np.array([0, 0, 1, 1, 1])
    assert boundary_elements(lab, path_graph(5)).tolist() == [1, 2]


def test_snap_rejects_mismatched_segments():
    with pytest.raises(ValueError, match=r"segments: expected shape \(5,\)"):
        snap_labels(np.zeros((1, 5), int), np.zeros(4, int), path_graph(5), reach=1.0)


@pytest.fixture(scope="module")
def scene_result():
    from intrinsym.pipeline import detect
    from intrinsym.shapes.generate import figures_on_base_mesh

    mesh = figures_on_base_mesh(2, voxel=1.0)
    return mesh, detect(mesh, n_samples=400, rng=0, cache=False)


def test_enhanced_labels_change_only_near_raw_boundaries_and_whole_segments(scene_result):
    from scipy.sparse.csgraph import dijkstra

    from intrinsym.outputs.labels import _mesh_graph, shape_labels

    mesh, res = scene_result
    lab = shape_labels(mesh, res)
    assert lab.enhanced is not None and lab.segments.min() >= 0 and lab.segments.max() >= 1
    graph, n_v, _ = _mesh_graph(mesh, res.samples)
    A = graph[:n_v, :n_v]
    reach = res.parameters["snap_reach"] * float(res.samples.spacing)
    changed_any = False
    for k in range(len(res.scales)):
        changed = lab.enhanced[k] != lab.labels[k]
        if not changed.any():
            continue
        changed_any = True
        d = dijkstra(A, directed=False, indices=boundary_elements(lab.labels[k], A), min_only=True)
        assert np.all(d[changed] <= reach + 1e-9)
        # a segment that changed now holds one label
        for s in np.unique(lab.segments[changed]):
            assert len(np.unique(lab.enhanced[k][lab.segments == s])) == 1
    assert changed_any  # the scene's raw boundaries are not all on creases already


def test_enhance_off_keeps_only_the_raw_labels(scene_result, tmp_path):
    import dataclasses

    from intrinsym.outputs import write_result
    from intrinsym.outputs.labels import shape_labels

    mesh, res = scene_result
    off = dataclasses.replace(res, parameters={**res.parameters, "enhance": False})
    lab = shape_labels(mesh, off)
    assert lab.enhanced is None and lab.segments is None
    np.testing.assert_array_equal(lab.labels, shape_labels(mesh, res).labels)  # raw labels do not depend on it
    write_result(off, tmp_path / "out", shape=mesh)
    assert "vertex_enhanced_labels" not in np.load(tmp_path / "out" / "result.npz").files


def test_detector_defaults_are_the_modules_own():
    # DEFAULTS keeps literals (importing these modules with pipeline.py would cost every command ~0.3 s)
    from intrinsym.pipeline import DEFAULTS
    from intrinsym.segmentation import minima2d, minima3d, snap

    assert (DEFAULTS["minima_radius"], DEFAULTS["minima_depth"], DEFAULTS["minima_min_area"]) == (
        minima3d.MINIMA_RADIUS, minima3d.MINIMA_DEPTH, minima3d.MINIMA_MIN_AREA)
    assert DEFAULTS["minima_radius"] == minima2d.CONTOUR_SMOOTH
    assert (DEFAULTS["contour_depth"], DEFAULTS["contour_min_area"]) == (minima2d.CONCAVE_DEPTH,
                                                                         minima2d.MIN_SEGMENT_AREA)
    assert DEFAULTS["snap_reach"] == snap.SNAP_REACH
