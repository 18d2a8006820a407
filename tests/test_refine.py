"""Refined self-maps (intrinsym.symmetries.refine): on point sets whose symmetry is known by construction."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.distance import cdist

from intrinsym.symmetries.maps import SelfMap, map_distortion
from intrinsym.symmetries.refine import candidates, refine_map, refine_scales


def _mirrored(seed, half=150):
    """Points of a planar set mirrored in x = 0 (Euclidean distances: the mirror is an exact isometry) and
    each point's mirror index."""
    rng = np.random.default_rng(seed)
    right = np.c_[rng.uniform(0.05, 1.0, half), rng.uniform(0.0, 1.0, half) ** 2]  # no symmetry in y
    pts = np.r_[right, right * [-1.0, 1.0]]
    mirror = np.r_[np.arange(half, 2 * half), np.arange(half)]
    return cdist(pts, pts), mirror


def _perturbed(D, mirror, share, rng):
    """The mirror with ``share`` of its images moved to one of their three nearest other samples."""
    tgt = mirror.copy()
    moved = rng.random(len(tgt)) < share
    near = np.argsort(D, axis=1)[:, 1:4]
    tgt[moved] = near[tgt[moved], rng.integers(0, 3, int(moved.sum()))]
    n = len(D)
    L = float(D.max())
    mean, p90 = map_distortion(D, np.arange(n), tgt, L)
    return SelfMap(source=np.arange(n), target=tgt, confidence=np.ones(n), voted=~moved, distortion_mean=mean,
                   distortion_p90=p90, involution_error=float("nan"), coverage=1.0, reach=1.0), moved


def _refined(D, f, radius):
    return refine_map(D, f, radius=radius, nbr=candidates(D, radius), n_anchors=64, eps=0.03, tol=0.0,
                      L=float(D.max()))


def test_a_perturbed_mirror_is_refined_back_to_the_mirror():
    D, mirror = _mirrored(0)
    f, moved = _perturbed(D, mirror, 0.4, np.random.default_rng(1))
    spacing = np.median(np.sort(D, axis=1)[:, 1])
    g = _refined(D, f, radius=4 * spacing)
    before, after = float(np.mean(f.target == mirror)), float(np.mean(g.target == mirror))
    assert before < 0.7 and after >= 0.97, (before, after)
    assert np.array_equal(g.source, f.source) and g.coverage == f.coverage and g.reach == f.reach
    assert g.distortion_mean < f.distortion_mean
    # a voted correspondence that moved is no longer marked voted; the ones left in place keep their mark
    assert not (g.voted & (g.target != f.target)).any() and (g.voted == (f.voted & (g.target == f.target))).all()
    assert ((g.confidence >= 0) & (g.confidence <= 1)).all()


def test_the_exact_mirror_stays_and_radius_zero_is_off():
    D, mirror = _mirrored(2)
    f, _ = _perturbed(D, mirror, 0.0, np.random.default_rng(0))
    spacing = np.median(np.sort(D, axis=1)[:, 1])
    assert _refined(D, f, radius=4 * spacing) is f  # nothing moves: the same map back
    g, _ = _perturbed(D, mirror, 0.5, np.random.default_rng(3))
    assert _refined(D, g, radius=0.0) is g
    assert refine_scales(D, (), radius=1.0, n_anchors=8, eps=0.03, tol=0.0, L=1.0) == ()


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), share=st.floats(0.0, 0.6))
def test_refinement_moves_an_image_only_within_its_radius_and_never_to_a_worse_fit(seed, share):
    D, mirror = _mirrored(seed, half=60)
    f, _ = _perturbed(D, mirror, share, np.random.default_rng(seed))
    spacing = np.median(np.sort(D, axis=1)[:, 1])
    radius = 3 * spacing
    g = refine_map(D, f, radius=radius, nbr=candidates(D, radius), n_anchors=32, rounds=1, eps=0.03, tol=0.0,
                   L=float(D.max()))
    assert (D[f.target, g.target] <= radius + 1e-12).all()
    # one round against fixed anchors: each new image fits those anchors at least as well as the old one
    from intrinsym.symmetries.maps import spread

    A = spread(D, f.source, 32)
    B = f.target[A]
    cost = lambda x, y: np.abs(D[x][:, A] - D[y][:, B]).mean(axis=1)  # noqa: E731
    assert (cost(f.source, g.target) <= cost(f.source, f.target) + 1e-12).all()


def test_candidates_are_the_nearest_samples_in_order():
    D, _ = _mirrored(4, half=40)
    nbr = candidates(D, 1.0, k=10)
    assert nbr.shape == (80, 10) and (nbr[:, 0] == np.arange(80)).all()
    rows = np.take_along_axis(D, nbr, axis=1)
    assert (np.diff(rows, axis=1) >= 0).all()
    assert np.allclose(rows[:, -1], np.sort(D, axis=1)[:, 9])


@pytest.mark.parametrize("radius", [-1.0, float("nan")])
def test_a_bad_refine_radius_is_an_input_error(radius):
    from intrinsym import InputError, resolve_parameters

    with pytest.raises(InputError, match="map_refine_radius must be 0 or a positive number"):
        resolve_parameters("mesh", map_refine_radius=radius)
