"""Symmetry labels carried from the samples to every vertex and pixel (intrinsic nearest sample)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from intrinsym import Mesh, Region2D
from intrinsym.outputs.labels import NOT_IN_SCALE, OUTSIDE, sample_labels, shape_labels


def _result(positions, scales, face=None, spacing=100.0):
    """The parts of a DetectionResult the labels read: samples and each scale's symmetries."""
    syms = [SimpleNamespace(symmetries=tuple(SimpleNamespace(samples=np.asarray(s)) for s in scale))
            for scale in scales]
    return SimpleNamespace(samples=SimpleNamespace(positions=np.asarray(positions, float), spacing=spacing,
                                                   face=None if face is None else np.asarray(face)),
                           scales=tuple(syms))


def test_sample_labels_index_the_symmetries_of_each_scale():
    res = _result(np.zeros((5, 2)), [[[0, 1], [3]], [[4]]])
    np.testing.assert_array_equal(sample_labels(res), [[0, 0, NOT_IN_SCALE, 1, NOT_IN_SCALE],
                                                       [NOT_IN_SCALE] * 4 + [0]])


def test_pixels_take_the_intrinsically_nearest_sample_not_the_one_across_a_gap():
    # a U: two prongs 0.2 apart, joined at the bottom; sample 1 (right prong) is the Euclidean
    # nearest to the left prong's inner edge, sample 0 (left prong, far above) the intrinsic one
    u = Region2D.from_polygon([(0, 0), (2.2, 0), (2.2, 10), (1.2, 10), (1.2, 1), (1.0, 1), (1.0, 10), (0, 10)])
    res = _result([(0.5, 9.0), (1.7, 5.0)], [[[0], [1]]])
    lab = shape_labels(u, res, grid_step=0.05)
    ox, oy = lab.grid_origin
    def at(x, y):
        return lab.raster(0)[int(round((y - oy) / lab.grid_step)), int(round((x - ox) / lab.grid_step))]
    assert at(0.95, 5.0) == 0 and at(1.25, 5.0) == 1
    # the centres of pixel (row r, column c) are origin + (c, r) * step, row by row
    P = lab.pixel_centres().reshape(*lab.grid_shape, 2)
    assert P[7, 3] == pytest.approx((ox + 3 * lab.grid_step, oy + 7 * lab.grid_step))
    assert at(1.1, 5.0) == OUTSIDE  # the gap
    # grid centres on the boundary count as inside (the region is closed): a little over area / step^2
    assert u.area / 0.05**2 <= (lab.raster(0) != OUTSIDE).sum() <= 1.1 * u.area / 0.05**2
    # every inside pixel of the left prong's upper part is sample 0's
    assert np.all(lab.raster(0)[int((3 - oy) / 0.05):int((9.9 - oy) / 0.05), 2:int((0.95 - ox) / 0.05)] == 0)


def _grid_mesh(n, z=0.0, x0=0.0):
    xs = np.linspace(0, 1, n)
    X, Y = np.meshgrid(xs + x0, xs)
    V = np.stack([X.ravel(), Y.ravel(), np.full(n * n, z)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return V, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def _inside_face(V, F, f):
    return V[F[f]].mean(axis=0)


def test_vertices_take_the_nearest_sample_on_their_own_sheet():
    # two parallel sheets 0.1 apart, not connected: sheet 2's sample is the Euclidean nearest to part
    # of sheet 1, but no vertex of sheet 1 may take it
    V1, F1 = _grid_mesh(12)
    V2, F2 = _grid_mesh(12, z=0.1)
    mesh = Mesh.from_arrays(np.vstack([V1, V2]), np.vstack([F1, F2 + len(V1)]))
    f_a, f_b = 5, len(F1) + len(F1) - 5
    P = [_inside_face(mesh.vertices, mesh.faces, f) for f in (f_a, f_b)]
    res = _result(P, [[[0], [1]]], face=[f_a, f_b])
    lab = shape_labels(mesh, res)
    np.testing.assert_array_equal(lab.labels[0, :len(V1)], 0)
    np.testing.assert_array_equal(lab.labels[0, len(V1):], 1)


def test_on_a_flat_mesh_the_graph_nearest_sample_is_nearly_the_euclidean_one():
    V, F = _grid_mesh(30)
    mesh = Mesh.from_arrays(V, F)
    rng = np.random.default_rng(0)
    faces = rng.choice(len(F), 25, replace=False)
    P = np.array([_inside_face(V, F, f) for f in faces])
    res = _result(P, [[list(range(25))]], face=faces)
    lab = shape_labels(mesh, res)
    d = np.linalg.norm(V[:, None] - P[None], axis=2)
    # graph paths overestimate: a vertex may take a sample a little farther than its Euclidean nearest
    # (cell borders shift), never by more than an edge or two (edges 1/29; samples about 0.2 apart)
    excess = d[np.arange(len(V)), lab.nearest_sample] - d.min(axis=1)
    assert excess.max() < 2.0 / 29 and (excess == 0).mean() > 0.8
    np.testing.assert_array_equal(lab.labels[0], 0)
    # a vertex of a component no sample lies on is in no symmetry
    V2, F2 = _grid_mesh(4, z=3.0)
    lone = Mesh.from_arrays(np.vstack([V, V2]), np.vstack([F, F2 + len(V)]))
    lab2 = shape_labels(lone, res)
    assert np.all(lab2.nearest_sample[len(V):] == -1) and np.all(lab2.labels[0, len(V):] == NOT_IN_SCALE)


def test_a_scale_fills_between_its_own_samples_up_to_its_radius():
    # a strip with samples every 1.0 along it; the scale holds every other one (x = 0, 2, 4, 6)
    strip = Region2D.from_polygon([(-0.5, -0.5), (10.5, -0.5), (10.5, 0.5), (-0.5, 0.5)])
    xs = np.arange(11.0)
    res = _result(np.stack([xs, np.zeros(11)], 1), [[[0, 2, 4, 6]]], spacing=1.0)
    lab = shape_labels(strip, res, grid_step=0.1, radius=1.5)
    row = lab.raster(0)[int(round(0.5 / 0.1))]  # the pixels along y = 0
    x = lab.grid_origin[0] + 0.1 * np.arange(len(row))
    inside = row != OUTSIDE
    # no holes at the odd samples between the scale's own; in no symmetry beyond 1.5 h of x = 6
    assert np.all(row[inside & (x <= 7.4)] == 0)
    assert np.all(row[inside & (x >= 7.6)] == NOT_IN_SCALE)
    # the nearest sample of all is kept too: the odd samples own their pixels there
    near = lab.nearest_sample.reshape(lab.grid_shape)[int(round(0.5 / 0.1))]
    assert near[np.argmin(np.abs(x - 3.0))] == 3


def test_raster_is_for_regions_only():
    V, F = _grid_mesh(5)
    lab = shape_labels(Mesh.from_arrays(V, F), _result([_inside_face(V, F, 0)], [[[0]]], face=[0]))
    with pytest.raises(ValueError, match="2D regions"):
        lab.raster(0)
    with pytest.raises(ValueError, match="2D regions"):
        lab.pixel_centres()


def test_written_result_keeps_labels_and_coloured_meshes_that_load_back(tmp_path):
    import trimesh

    from intrinsym.pipeline import detect
    from intrinsym.outputs import write_result
    from intrinsym.outputs.colors import REST, VOID, label_colors
    from intrinsym.shapes.generate import figures_on_base_mesh

    mesh = figures_on_base_mesh(2, voxel=1.0)
    res = detect(mesh, n_samples=400, rng=0, cache=False)
    write_result(res, tmp_path / "out", shape=mesh)
    arrays = np.load(tmp_path / "out" / "result.npz")
    labels, enhanced = arrays["vertex_labels"], arrays["vertex_enhanced_labels"]
    assert labels.shape == enhanced.shape == (len(res.scales), len(mesh.vertices))
    again = shape_labels(mesh, res)
    np.testing.assert_array_equal(labels, again.labels)
    np.testing.assert_array_equal(enhanced, again.enhanced)
    np.testing.assert_array_equal(arrays["vertex_segments"], again.segments)
    for k, scale in enumerate(res.scales):
        ply = trimesh.load(tmp_path / "out" / "meshes" / f"scale_{k:02d}.ply", process=False)
        np.testing.assert_allclose(ply.vertices, mesh.vertices, atol=1e-6)
        data = ply.metadata["_ply_raw"]["vertex"]["data"]
        np.testing.assert_array_equal(np.asarray(data["label"]).ravel(), labels[k])
        np.testing.assert_array_equal(np.asarray(data["enhanced_label"]).ravel(), enhanced[k])
        colors = np.asarray(ply.visual.vertex_colors)[:, :3]  # the enhanced labels are the ones shown
        np.testing.assert_array_equal(colors, label_colors(enhanced[k], [s.void for s in scale.symmetries]))
        # as many distinct symmetry colours as non-void symmetries that own a vertex
        owned = {int(v) for v in np.unique(enhanced[k]) if v >= 0 and not scale.symmetries[v].void}
        distinct = {tuple(c) for c in np.unique(colors, axis=0)} - {tuple(REST), tuple(VOID)}
        assert len(distinct) == len(owned)


def test_no_enhance_flag_writes_only_the_raw_labels(tmp_path):
    from intrinsym.cli import main

    assert main(["demo", "--out", str(tmp_path / "d"), "-n", "200", "-q", "--no-enhance"]) == 0
    files = np.load(tmp_path / "d" / "result.npz").files
    assert "pixel_labels" in files and "pixel_enhanced_labels" not in files and "pixel_segments" not in files


def test_demo_result_holds_pixel_labels(tmp_path):
    from intrinsym.cli import main

    assert main(["demo", "--out", str(tmp_path / "d"), "-n", "200", "-q"]) == 0
    arrays = np.load(tmp_path / "d" / "result.npz")
    rows, cols = arrays["pixel_grid_shape"]
    lab = arrays["pixel_labels"]
    assert lab.shape[1] == rows * cols and lab.min() == OUTSIDE
    assert not (tmp_path / "d" / "meshes").exists()  # coloured meshes are for meshes
    # the pixel under a sample takes that sample, unless that pixel's centre lies outside (samples
    # reach the boundary, farthest-point sampling puts many there)
    pos, near = arrays["positions"], arrays["pixel_nearest_sample"]
    (ox, oy), step = arrays["pixel_grid_origin"], float(arrays["pixel_grid_step"])
    under = np.round((pos[:, 1] - oy) / step).astype(int) * cols + np.round((pos[:, 0] - ox) / step).astype(int)
    inside = near[under] >= 0
    assert inside.mean() > 0.8
    np.testing.assert_array_equal(near[under][inside], np.arange(len(pos))[inside])
    # the enhanced labels: outside where the raw ones are, each pixel in a minima-rule segment, and the
    # raw boundary moved only where segments are: a segment that changed holds one label now
    enh, seg = arrays["pixel_enhanced_labels"], arrays["pixel_segments"]
    np.testing.assert_array_equal(enh == OUTSIDE, lab == OUTSIDE)
    np.testing.assert_array_equal(seg < 0, lab[0] == OUTSIDE)
    assert seg.max() >= 3  # the three figures on the base are cut from it at least
    for k in range(len(lab)):
        for s in np.unique(seg[enh[k] != lab[k]]):
            assert len(np.unique(enh[k][seg == s])) == 1


def test_pair_recall_counts_ground_truth_pairs_a_detected_pair_matches():
    from intrinsym.evaluation import pair_recall, symmetric_feature_pairs
    from intrinsym.outputs.labels import samples_within

    V, F = _grid_mesh(21)
    mesh = Mesh.from_arrays(V, F)
    faces = np.arange(0, len(F), 37)
    P = np.array([_inside_face(V, F, f) for f in faces])
    # orbits: a reflection pair, a point on the axis, a 3-orbit (3 pairs)
    # feature points on a corner of some samples' faces: a sample is then within one edge (0.05)
    feature = F[faces[[0, 5, 10, 15, 20, 21]], 0]
    gt = symmetric_feature_pairs([[0, 1], [2], [3, 4, 5]])
    np.testing.assert_array_equal(gt, [[0, 1], [3, 4], [3, 5], [4, 5]])
    near = samples_within(mesh, SimpleNamespace(positions=P, face=faces), feature, 0.12)
    # within the radius, and only those: graph paths are at least Euclidean, at most ~sqrt(2) longer on a grid
    for f, s in zip(feature, near):
        d = np.linalg.norm(P - V[f], axis=1)
        assert s <= set(np.flatnonzero(d <= 0.12 + 1e-12)) and set(np.flatnonzero(d <= 0.12 / 1.5)) <= s
    a, b = next(iter(near[0])), next(iter(near[1]))
    c, e = next(iter(near[3])), next(iter(near[5]))
    res = _result(P, [], face=faces, spacing=0.06)
    res.voting = SimpleNamespace(pairs=np.array([[min(a, b), max(a, b)], [e, c]]))
    assert pair_recall(mesh, res, feature, gt, tolerance=2.0) == pytest.approx(2 / 4)
    assert pair_recall(mesh, res, feature, gt, tolerance=2.0, pairs=np.zeros((0, 2), int)) == 0.0
    # several sets at once: the same scores, in order
    from intrinsym.evaluation import pair_recalls

    sets = [res.voting.pairs, np.zeros((0, 2), int), res.voting.pairs[:1]]
    assert pair_recalls(mesh, res, feature, gt, sets, tolerance=2.0) == pytest.approx([2 / 4, 0.0, 1 / 4])


def test_map_agreement_confirms_the_pairs_a_dense_map_maps():
    from intrinsym.evaluation import map_agreement

    n = 21
    V, F = _grid_mesh(n)
    mesh = Mesh.from_arrays(V, F)
    idx = np.arange(n * n).reshape(n, n)
    mirror = idx[:, ::-1].ravel()  # x -> 1 - x on the grid
    # samples on grid vertices, in mirror pairs (vertex v and mirror[v]), each on a face around its vertex
    left = idx[2:19:4, 2:9:3].ravel()
    verts = np.concatenate([left, mirror[left]])
    faces = np.array([np.flatnonzero((F == v).any(axis=1))[0] for v in verts])
    res = _result(V[verts], [], face=faces, spacing=0.06)
    res.samples.vertex = verts
    k = len(left)
    good = np.stack([np.arange(k), np.arange(k) + k], 1)
    assert map_agreement(mesh, res, mirror, good, tolerance=2.0) == 1.0
    assert map_agreement(mesh, res, mirror, good[:, ::-1], tolerance=2.0) == 1.0
    # a sample paired with its neighbour's mirror image, 3 or more grid steps (>= 0.15 = 2.5 h) away: not confirmed
    shifted = np.stack([np.arange(k - 1), np.arange(1, k) + k], 1)
    assert map_agreement(mesh, res, mirror, shifted, tolerance=2.0) == 0.0


def test_colours_of_labels():
    from intrinsym.outputs.colors import COLOURS, PALETTE, REST, VOID, colour_index, label_colors

    labels = np.array([[-1, 0, 1, 2, 2 + len(PALETTE)], [-2, 0, 1, 1, 5]])
    np.testing.assert_array_equal(colour_index(labels, [False, True, False]),
                                  [[0, 2, 1, 4, 4], [0, 2, 1, 1, 7]])
    c = label_colors(labels, [False, True, False])
    assert c.shape == labels.shape + (3,)
    np.testing.assert_array_equal(c[0, 0], REST)
    np.testing.assert_array_equal(c[0, 2], VOID)
    np.testing.assert_array_equal(c[0, 4], PALETTE[2])
    np.testing.assert_array_equal(label_colors(labels, []), COLOURS[colour_index(labels, [])])
    assert colour_index(labels, [])[0, 2] == 3  # no void flags: every symmetry its palette colour
