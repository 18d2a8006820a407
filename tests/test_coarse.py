"""Fast marching on a copy coarsened to the sample count (``method="fmm-coarse"``, issue 19): accurate
where it is used, and not used where the copy would change the surface."""

import logging

import numpy as np
import pytest
from conftest import icosphere

from intrinsym import Mesh, intrinsic_distances, sample_shape
from intrinsym.distances import coarse
from intrinsym.distances.coarse import _topology, coarse_mesh


def _sphere_samples(subdivisions, n):
    V, F = icosphere(subdivisions)
    mesh = Mesh.from_arrays(V, F)
    return mesh, sample_shape(mesh, n, rng=0)


def test_on_a_fine_sphere_the_copy_is_used_and_meets_the_accuracy_bar(caplog):
    mesh, s = _sphere_samples(6, 120)  # 40,962 vertices; the copy 10,000 (the floor)
    with caplog.at_level(logging.INFO, logger="intrinsym"):
        d = intrinsic_distances(mesh, s, method="fmm-coarse", cache=False)
    import re

    copied = int(re.search(r"marching on (\d+) vertices instead of 40962", caplog.text).group(1))
    assert abs(copied - coarse.MIN_VERTICES) <= 10  # the simplifier stops within a collapse or two of it
    P = s.positions / np.linalg.norm(s.positions, axis=1, keepdims=True)
    E = np.arccos(np.clip(P @ P.T, -1, 1))  # great circles between the samples where they are
    err = np.abs(d.matrix - E) / np.pi
    # the bar fast marching on the full mesh is held to (test_geodesic.py::test_sphere_great_circles)
    assert err.max() <= 0.015 and err.mean() <= 0.005, (err.max(), err.mean())
    assert d.method == "fmm-coarse" and np.array_equal(d.matrix, d.matrix.T)


def test_the_moved_samples_lie_on_the_copy_inside_their_faces():
    mesh, s = _sphere_samples(6, 120)
    surface, moved = coarse_mesh(mesh, s)
    assert abs(len(surface.vertices) - coarse.MIN_VERTICES) <= 10 and len(moved) == len(s)
    assert (moved.barycentric >= coarse._INSIDE / 1.03).all()  # floored, then normalised
    assert np.allclose(moved.barycentric.sum(axis=1), 1.0)
    corners = surface.vertices[surface.faces[moved.face]]
    assert np.allclose(np.einsum("ij,ijk->ik", moved.barycentric, corners), moved.positions)
    # a sample moves about the copy's depth below the sphere, far less than the spacing
    assert np.linalg.norm(moved.positions - s.positions, axis=1).max() < 0.25 * s.spacing


def test_a_mesh_already_that_coarse_is_marched_whole():
    mesh, s = _sphere_samples(4, 200)  # 2,562 vertices < 1.5 x 10,000
    assert coarse_mesh(mesh, s) is None
    full = intrinsic_distances(mesh, s, method="fmm", cache=False).matrix
    assert np.array_equal(intrinsic_distances(mesh, s, method="fmm-coarse", cache=False).matrix, full)


def test_the_topology_of_a_sphere_a_torus_and_two_parts():
    import trimesh

    V, F = icosphere(2)
    assert _topology(V, F) == (1, 2, 2)
    torus = trimesh.creation.torus(1.0, 0.3)
    assert _topology(np.asarray(torus.vertices), np.asarray(torus.faces))[:2] == (1, 0)
    F2 = np.vstack([F, F + len(V)])
    assert _topology(np.vstack([V, V + 3.0]), F2)[:2] == (2, 4)


def _fin(V, F):
    """A third face on the first face's first edge, with a new vertex: parts and Euler characteristic kept."""
    a, b = F[0, 0], F[0, 1]
    return np.vstack([V, 0.5 * (V[a] + V[b]) * 1.01]), np.vstack([F, [[b, a, len(V)]]])


@pytest.mark.parametrize("broken, why", [
    (lambda V, F: (V, F[: len(F) // 2]), "parts and Euler characteristic"),  # half a sphere: a boundary
    (lambda V, F: (V + 0.5, F), "a sample moved"),  # the copy in the wrong place
    (lambda V, F: _fin(V, F), "an edge in 3 faces"),
])
def test_a_copy_that_changes_the_surface_is_refused(monkeypatch, caplog, broken, why):
    import fast_simplification

    real = fast_simplification.simplify
    monkeypatch.setattr(fast_simplification, "simplify", lambda V, F, **kw: broken(*real(V, F, **kw)))
    mesh, s = _sphere_samples(6, 120)
    with caplog.at_level(logging.INFO, logger="intrinsym"):
        assert coarse_mesh(mesh, s) is None
    assert why in caplog.text and "marching on the full mesh" in caplog.text
