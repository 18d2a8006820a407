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


def _partial(D, mirror, keep):
    """The mirror on the samples ``keep`` only, every row confident."""
    src = np.flatnonzero(keep)
    mean, p90 = map_distortion(D, src, mirror[src], float(D.max()))
    return SelfMap(source=src, target=mirror[src], confidence=np.ones(len(src)), voted=np.ones(len(src), bool),
                   distortion_mean=mean, distortion_p90=p90, involution_error=0.0, coverage=float(keep.mean()),
                   reach=float(keep.mean()))


def _with_tail(seed, half=150, tail=60, jitter=0.0):
    """:func:`_mirrored`'s set with a strip on the right side only (x in [1.3, 2.5]), which no isometry of the
    set mirrors; the mirror index of the strip's points is -1. ``jitter``: each point moved by up to that
    much (the mirror then a near-isometry only)."""
    rng = np.random.default_rng(seed)
    right = np.c_[rng.uniform(0.05, 1.0, half), rng.uniform(0.0, 1.0, half) ** 2]
    strip = np.c_[rng.uniform(1.3, 2.5, tail), rng.uniform(0.0, 1.0, tail)]
    pts = np.r_[right, right * [-1.0, 1.0], strip]
    pts = pts + rng.uniform(-jitter, jitter, pts.shape)
    mirror = np.r_[np.arange(half, 2 * half), np.arange(half), np.full(tail, -1)]
    return cdist(pts, pts), mirror, pts


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_partial_mirror_grown_again_becomes_the_mirror_and_stops_where_the_isometry_ends(seed):
    from intrinsym.symmetries.maps import neighbours
    from intrinsym.symmetries.refine import regrown_map

    D, mirror, pts = _with_tail(seed)
    body = mirror >= 0
    f = _partial(D, mirror, body & (pts[:, 1] < 0.1))  # the mirror on the bottom of the body only
    g = regrown_map(D, f, np.flatnonzero(body), nbr=neighbours(D), eps=0.03, tol=0.0, L=float(D.max()))
    assert f.reach < 0.35
    mapped = np.zeros(len(D), bool)
    mapped[g.source] = True
    assert mapped[body].mean() >= 0.95, mapped[body].mean()  # grown over the whole body ...
    assert not mapped[~body].any()  # ... and not onto the strip, which has no mirror image
    assert (g.target == mirror[g.source]).mean() >= 0.99  # the exact mirror, found by distances alone
    assert np.array_equal(g.target[np.isin(g.source, f.source)], f.target)  # the old rows as they were
    assert g.coverage >= 0.95 and g.distortion_p90 < 1e-9
    assert regrown_map(D, g, np.flatnonzero(body), nbr=neighbours(D), eps=0.03, tol=0.0, L=float(D.max())) is g


def test_refine_scales_grows_again_only_maps_of_the_whole_that_stay_near_isometries():
    from intrinsym.results import Scale, Symmetry

    D, mirror, pts = _with_tail(3, jitter=0.004)
    body = mirror >= 0
    L = float(D.max())
    spacing = np.median(np.sort(D, axis=1)[:, 1])

    def reach(keep, domain, **kw):
        f = _partial(D, mirror, keep)
        sym = Symmetry(samples=np.flatnonzero(domain), void=False, coverage=10, maps=(f,))
        scales = (Scale(scale=1.0, pair_indices=np.arange(1), pairs=np.zeros((1, 2), np.int64),
                        points=np.zeros(0, np.int64), labels=np.zeros(0, np.int64), symmetries=(sym,)),)
        g = refine_scales(D, scales, radius=2 * spacing, n_anchors=32, eps=0.03, tol=0.01, L=L,
                          **kw)[0].symmetries[0].maps[0]
        assert np.isin(f.source, g.source).all() and (D[g.target, mirror[g.source]] <= 2 * spacing).all()
        return len(g.source) / len(D)

    most, bottom = body & (pts[:, 1] < 0.6), body & (pts[:, 1] < 0.3)
    assert bottom.mean() < 0.5 <= most.mean() < 0.9 * body.mean()
    assert reach(most, body) == most.mean()  # off by default
    on = dict(regrow=0.5, max_distortion=0.03, max_involution=0.03)
    assert reach(most, body, **on) >= 0.95 * body.mean()  # a map of the whole: grown over the body
    assert reach(most, bottom, **on) == most.mean()  # of a symmetry of under half the samples: not
    assert reach(bottom, body, **on) == bottom.mean()  # a map of under half the samples: not
    # a grown map that fails the near-isometry test is not kept: the map stays as refined
    assert reach(most, body, **dict(on, max_distortion=1e-4)) == most.mean()
