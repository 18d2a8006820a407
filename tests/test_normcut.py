"""Golovinskiy & Funkhouser's normalised-cut merging (intrinsym.segmentation.normcut), on graphs and meshes
built by hand, and the segmentation's count reached by it."""

import numpy as np
import pytest

from intrinsym.segmentation.normcut import agglomerate, crease_cost, face_graph, merge_segments


def _hinge(beta, up):
    """Two triangles on the edge (0,0,0)-(1,0,0), the second folded by ``beta`` about it: towards the
    first face's normal (+z, a concave valley) when ``up``, away from it (a convex ridge) if not."""
    s = 1.0 if up else -1.0
    V = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -np.cos(beta), s * np.sin(beta)]])
    return V, np.array([[0, 1, 2], [1, 0, 3]])


def test_a_concave_crease_costs_its_length_times_the_weight_and_a_convex_one_its_length():
    beta = np.pi / 3
    for up, expected in [(True, (1 - beta / np.pi) ** 10), (False, 1.0)]:
        g = face_graph(*_hinge(beta, up))
        assert g.n_faces == 2 and g.pairs.tolist() in ([[0, 1]], [[1, 0]])
        assert g.edge_length == pytest.approx([1.0])
        assert g.normal_angle == pytest.approx([beta])
        assert bool(g.convex[0]) is (not up)
        assert g.cut_cost == pytest.approx([expected], rel=1e-9)
        assert sorted(g.edges[0].tolist()) == [0, 1]
    assert crease_cost(np.array([2.0]), np.array([0.0]), np.array([True])) == pytest.approx([2.0])


def _partition(labels):
    return sorted(tuple(np.flatnonzero(labels == v).tolist()) for v in np.unique(labels))


def test_agglomerate_keeps_the_cheap_cuts():
    # a row of six equal nodes; the edges 1-2 and 3-4 are cheap creases: three segments of two
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]])
    cost = np.array([1.0, 0.01, 1.0, 0.01, 1.0])
    labels = agglomerate(6, pairs, cost, np.ones(6), 3)
    assert _partition(labels) == [(0, 1), (2, 3), (4, 5)] and sorted(set(labels.tolist())) == [0, 1, 2]
    # a repeated pair adds up: a second cheap edge beside 1-2 leaves the answer
    assert _partition(agglomerate(6, np.r_[pairs, [[2, 1]]], np.r_[cost, 0.01], np.ones(6), 3)) == \
        _partition(labels)
    # count at or above the nodes: nothing merges; two components cannot become one
    assert agglomerate(6, pairs, cost, np.ones(6), 6).tolist() == list(range(6))
    assert sorted(set(agglomerate(4, np.array([[0, 1], [2, 3]]), np.ones(2), np.ones(4), 1).tolist())) == [0, 1]


def test_agglomerate_weighs_the_cut_by_area():
    # a big node 0 and a small node 2 beside node 1, equal cut costs: merging the small one with 1
    # lowers sum cut/area more than merging the big one would
    labels = agglomerate(3, np.array([[0, 1], [1, 2]]), np.array([1.0, 1.0]), np.array([100.0, 1.0, 1.0]), 2)
    assert labels[1] == labels[2] != labels[0]


def test_merge_segments_merges_whole_segments_and_marks_labels_no_face_has():
    # a strip of 8 triangles in a plane, labels by pairs of faces; label 3 names no face
    V = np.array([[x, y, 0.0] for x in range(5) for y in (0, 1)])
    F = np.array([t for x in range(4) for t in ([2 * x, 2 * x + 2, 2 * x + 1], [2 * x + 1, 2 * x + 2, 2 * x + 3])])
    g = face_graph(V, F)
    faces = np.array([0, 0, 1, 1, 2, 2, 4, 4])
    group = merge_segments(faces, g, 3)
    assert group[3] == -1 and len(group) == 5
    assert sorted(set(group[[0, 1, 2, 4]].tolist())) == [0, 1, 2]
    # flat, unit cuts between the four unit-area segments in a row (cut/area 1, 2, 2, 1): merging the
    # middle two saves 3, an end one with its neighbour 2; the middle pair goes first
    assert group[1] == group[2] and len({group[0], group[1], group[4]}) == 3


def test_a_count_below_the_finest_cut_merges_its_segments_whole():
    from intrinsym import detect
    from intrinsym.outputs import shape_labels
    from intrinsym.segmentation.segment import segment
    from intrinsym.shapes.generate import figure_index, figures_on_base_mesh

    mesh = figures_on_base_mesh(3)
    res = detect(mesh, n_samples=600, rng=0, cache=False)
    lab = shape_labels(mesh, res)
    finest = segment(mesh, res, len(mesh.vertices), labels=lab)
    assert finest.n_segments > 4  # the merge is what reaches 4 below
    seg = segment(mesh, res, 4, labels=lab)
    assert seg.n_segments == 4 and set(np.unique(seg.labels)) == {0, 1, 2, 3}
    # every finest segment lies in one merged segment
    for s in np.unique(finest.labels):
        assert len(np.unique(seg.labels[finest.labels == s])) == 1
    # the figures stand on the base along concave creases: each is a segment of its own
    fig = figure_index(mesh.vertices, voxel=0.6)
    main = [np.bincount(seg.labels[fig == f], minlength=4) for f in (1, 2, 3)]
    assert len({int(c.argmax()) for c in main}) == 3
    # without the merge, the nodes are carved top-down up to the count
    assert segment(mesh, res, 4, labels=lab, merge=False).n_segments == 4
