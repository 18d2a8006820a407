import numpy as np
import pytest
from conftest import grid_mesh, icosphere
from scipy.spatial import cKDTree

from intrinsym import InputError, Mesh, Region2D, sample_shape
from intrinsym.sampling import farthest_point_sampling


def _square():
    return Region2D.from_polygon([[0, 0], [10, 0], [10, 10], [0, 10]])


def test_exact_count_and_reproducible():
    r = _square()
    a = sample_shape(r, 137, rng=3)
    b = sample_shape(r, 137, rng=3)
    c = sample_shape(r, 137, rng=4)
    assert len(a) == 137
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.allclose(a.positions, c.positions)
    assert r.contains(a.positions).all()


def test_blue_noise_spacing_beats_iid():
    # farthest-point samples keep a minimum gap of the order of the spacing
    # h = sqrt(area/n); i.i.d. uniform points come much closer (~h/sqrt(n)).
    r = _square()
    s = sample_shape(r, 400, rng=0)
    nearest = cKDTree(s.positions).query(s.positions, k=2)[0][:, 1]
    iid = np.random.default_rng(0).uniform(0, 10, (400, 2))
    nearest_iid = cKDTree(iid).query(iid, k=2)[0][:, 1]
    assert nearest.min() > 0.7 * s.spacing
    assert nearest.min() > 10 * nearest_iid.min()
    # and the covering radius is small: every point of the square is near a sample
    probe = np.random.default_rng(1).uniform(0, 10, (20000, 2))
    assert cKDTree(s.positions).query(probe)[0].max() < 1.2 * s.spacing


def test_mesh_samples_know_face_barycentric_and_vertex():
    V, F = icosphere(3)
    m = Mesh.from_arrays(V, F)
    s = sample_shape(m, 300, rng=1)
    recon = np.einsum("ij,ijk->ik", s.barycentric, m.vertices[m.faces[s.face]])
    np.testing.assert_allclose(recon, s.positions, atol=1e-12)
    assert (s.barycentric > 0).all()
    corners = m.vertices[m.faces[s.face]]
    nearest = m.faces[s.face, np.argmin(np.linalg.norm(corners - s.positions[:, None], axis=2), axis=1)]
    np.testing.assert_array_equal(s.vertex, nearest)
    # uniform over the area: the hemispheres get about half each
    assert abs((s.positions[:, 2] > 0).mean() - 0.5) < 0.06


def test_fps_distinct_and_greedy():
    pts = np.random.default_rng(0).normal(size=(500, 3))
    idx = farthest_point_sampling(pts, 50, first=7)
    assert idx[0] == 7 and len(set(idx.tolist())) == 50
    # the second choice is the farthest point from the first
    assert idx[1] == np.argmax(np.linalg.norm(pts - pts[7], axis=1))


@pytest.mark.parametrize("n, pattern", [(1, "at least 2"), (0, "at least 2"), (-5, "at least 2"),
                                        (2.5, "integer"), ("10", "integer")])
def test_bad_sample_counts(n, pattern):
    with pytest.raises(InputError, match=pattern):
        sample_shape(_square(), n, rng=0)


def test_more_samples_than_the_mesh_holds():
    V, F = grid_mesh(5, 5)
    with pytest.raises(InputError, match="at most 25"):
        sample_shape(Mesh.from_arrays(V, F), 26, rng=0)


def test_bad_rng():
    with pytest.raises(InputError, match="rng must be"):
        sample_shape(_square(), 10, rng="seed")
    with pytest.raises(InputError, match="non-negative"):
        sample_shape(_square(), 10, rng=-1)


def test_farthest_point_order_of_a_distance_matrix():
    from intrinsym.sampling.farthest import farthest_point_order

    rng = np.random.default_rng(2)
    P = rng.normal(size=(60, 3))
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    order = farthest_point_order(D, 7)
    assert order[0] == 7 and sorted(order.tolist()) == list(range(60))
    for k in range(1, 60):  # each next one the farthest from those before
        d = D[order[:k]].min(axis=0)
        assert d[order[k]] == d.max()
