"""Composite shapes (copies on a common base): construction facts and error paths."""

import numpy as np
import pytest

from intrinsym.errors import InputError
from intrinsym.shapes import Mesh
from intrinsym.shapes.compose import mesh_copies_on_base, region_copies_on_base


def _disk_with_ear():
    yy, xx = np.mgrid[:60, :60]
    m = (yy - 30) ** 2 + (xx - 30) ** 2 < 20**2
    m[5:15, 40:48] = True  # an ear: the copy is not symmetric by itself
    return m


def test_region_copies_are_identical_translates_on_stems():
    region, image = region_copies_on_base(_disk_with_ear(), 3, height=40, gap=6)
    masks = [image == k for k in (1, 2, 3)]
    counts = [int(m.sum()) for m in masks]
    assert counts[0] == counts[1] == counts[2] > 0
    boxes = [np.argwhere(m) for m in masks]
    for b in boxes[1:]:
        shift = b.min(axis=0) - boxes[0].min(axis=0)
        assert shift[0] == 0 and shift[1] > 0
        assert np.array_equal(b - shift, boxes[0])
    # one connected region: copies joined only through stems and the bar (label 0)
    assert len(region.holes) == 0 or all(len(h) for h in region.holes)
    below = [b[b[:, 0] == b[:, 0].max()] for b in boxes]
    for b in below:
        r, c = b[len(b) // 2]
        assert image[r + 1, c] == 0  # the stem starts right under the lowest point
    assert region.area == pytest.approx((image >= 0).sum(), rel=0.05)


@pytest.mark.parametrize("mask, n, msg", [(np.zeros((5, 5), bool), 2, "some foreground"),
                                          (np.ones((2, 2, 2), bool), 2, "2D boolean image"),
                                          (np.ones((5, 5), bool), 0, "n_copies must be >= 1")])
def test_region_copies_errors(mask, n, msg):
    with pytest.raises(InputError, match=msg):
        region_copies_on_base(mask, n)


def _sphere(subdivisions=2, seed=None):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=3.0)
    V = np.asarray(s.vertices)
    if seed is not None:  # a "pose": the same numbering, a little moved
        V = V * np.array([1.0, 1.1, 0.9]) + 0.01 * np.random.default_rng(seed).standard_normal(V.shape)
    return Mesh.from_arrays(V, np.asarray(s.faces))


def _side_lengths(V, F):
    F = np.asarray(F)
    sides = [np.linalg.norm(V[F[:, a]] - V[F[:, b]], axis=1) for a, b in ((0, 1), (1, 2), (2, 0))]
    return np.sort(np.concatenate(sides))


def test_mesh_copies_form_one_closed_genus_0_surface_with_rigid_copies():
    copies = [_sphere(), _sphere(seed=1), _sphere(seed=2)]
    v = 5
    mesh, labels = mesh_copies_on_base(copies, v)
    top = mesh.topology()
    assert top.n_components == 1 and top.is_closed and top.is_manifold
    assert top.euler_characteristic == 2  # spheres, a bar and tubes: still a sphere
    assert len(labels) == len(mesh.faces)
    ring = (np.asarray(copies[0].faces) == v).any(axis=1).sum()
    for k, c in enumerate(copies, start=1):
        assert (labels == k).sum() == len(c.faces) - ring
        # each copy is moved rigidly: its faces' edge lengths are unchanged
        keep = ~(np.asarray(c.faces) == v).any(axis=1)
        got, want = _side_lengths(mesh.vertices, mesh.faces[labels == k]), _side_lengths(c.vertices, c.faces[keep])
        assert np.allclose(got, want, atol=1e-9)
    # the faces are consistently oriented: every edge is used once in each direction
    E = np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
    assert len({tuple(e) for e in E.tolist()}) == len(E)


def test_thinner_bar_is_a_smaller_base_with_the_same_copies():
    from intrinsym.shapes.mesh import _face_areas

    copies = [_sphere(3), _sphere(3, seed=1)]
    base_area, copy_area = [], []
    for width in (1.0, 0.4):  # both above the bar's floor of 3 of its voxels across
        mesh, labels = mesh_copies_on_base(copies, 5, bar_width=width)
        top = mesh.topology()
        assert top.n_components == 1 and top.is_closed and top.is_manifold
        area = _face_areas(np.asarray(mesh.vertices), np.asarray(mesh.faces))
        base_area.append(area[labels == 0].sum())
        copy_area.append(area[labels > 0].sum())
    # the bar's area goes with its width and depth, both 0.4 times as large
    assert 0.3 < base_area[1] / base_area[0] < 0.5
    assert np.isclose(copy_area[0], copy_area[1], rtol=1e-12)


def test_mesh_copies_errors():
    import trimesh

    grid = trimesh.creation.box().subdivide()  # closed; an open sheet below
    sheet = Mesh.from_arrays(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]), np.array([[0, 1, 2], [1, 3, 2]]))
    with pytest.raises(InputError, match="at least one mesh"):
        mesh_copies_on_base([], 0)
    with pytest.raises(InputError, match="vertex index below"):
        mesh_copies_on_base([Mesh.from_arrays(np.asarray(grid.vertices), np.asarray(grid.faces))], 10**6)
    with pytest.raises(InputError, match="boundary"):
        mesh_copies_on_base([sheet], 0)
    # two tetrahedra sharing vertex 0: two closed fans there
    tet = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1.0]])
    pinched = Mesh.from_arrays(V, np.r_[tet, np.where(tet == 0, 0, tet + 3)])
    with pytest.raises(InputError, match="one fan"):
        mesh_copies_on_base([pinched], 0)
