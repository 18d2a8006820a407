"""ZoomOut before the refinement (intrinsym.symmetries.zoomout): on a circle, whose heat-kernel basis and
mirror are known in closed form."""

from dataclasses import replace

import numpy as np
import pytest

from intrinsym import InputError, resolve_parameters
from intrinsym.symmetries import zoomout as spectral
from intrinsym.symmetries.maps import SelfMap, map_distortion
from intrinsym.symmetries.refine import candidates, refine_map, refine_scales, rescored

N = 240


def _circle(n=N):
    """Arc-length distances of n equally spaced points on a unit circle, their angles and the mirror in
    the x axis (theta -> -theta: an exact isometry)."""
    theta = 2 * np.pi * np.arange(n) / n
    gap = np.abs(theta[:, None] - theta[None, :])
    return np.minimum(gap, 2 * np.pi - gap), theta, (-np.arange(n)) % n


def _map(D, tgt, voted=None):
    n = len(D)
    mean, p90 = map_distortion(D, np.arange(n), tgt, float(D.max()))
    return SelfMap(source=np.arange(n), target=np.asarray(tgt, np.int64), confidence=np.ones(n),
                   voted=np.ones(n, bool) if voted is None else voted, distortion_mean=mean, distortion_p90=p90,
                   involution_error=float("nan"), coverage=1.0, reach=1.0)


def test_the_heat_basis_of_a_circle_is_its_fourier_basis():
    D, theta, _ = _circle()
    P = spectral.heat_basis(D, 7, sigma=0.3)
    assert np.ptp(P[:, 0]) <= 1e-9 * np.abs(P[:, 0]).max()  # the constant first
    for j, freq in ((1, 1), (3, 2), (5, 3)):  # then cos and sin of each frequency, in pairs
        F = np.c_[np.cos(freq * theta), np.sin(freq * theta)]
        pair = P[:, j:j + 2]
        fit = F @ np.linalg.lstsq(F, pair, rcond=None)[0]
        assert np.abs(fit - pair).max() <= 1e-8 * np.abs(pair).max(), freq


def _reflection_share(images):
    """Share of the samples whose image lies within one sample of where one reflection of the circle
    (i -> c - i, an exact isometry for every c) sends them, for the best c."""
    c = np.bincount((images + np.arange(N)) % N, minlength=N)
    return (c + np.roll(c, 1) + np.roll(c, -1)).max() / N


def _off(mirror, seed):
    """The mirror with every image moved by up to 8 samples (12 degrees) along the circle."""
    return (mirror + np.random.default_rng(seed).integers(-8, 9, N)) % N


def test_zoomout_takes_a_map_off_by_many_samples_back_to_a_reflection():
    # far beyond a local refinement's reach in places; the map ZoomOut fits in the low frequencies is a
    # reflection (of the circle's, the one nearest the noisy map)
    D, _, mirror = _circle()
    off = _off(mirror, 0)
    assert (off != mirror).mean() > 0.8 and _reflection_share(off) < 0.3
    images = spectral.zoomout(spectral.heat_basis(D, 30, sigma=0.3), np.arange(N), off, k0=5, k1=30, step=5)
    assert _reflection_share(images) >= 0.98


def test_a_zoom_is_taken_when_it_keeps_distances_better_refused_when_worse_and_a_partial_map_left_alone():
    D, _, mirror = _circle()
    L = float(D.max())
    f = _map(D, _off(mirror, 1))

    def refine(m):
        return rescored(D, m, m.target, eps=0.03, tol=0.0, L=L)

    good = spectral.zoomed_map(D, f, f, spectral.heat_basis(D, 40, 0.3), refine, k1=40, L=L, rescore=refine)
    assert good is not f and _reflection_share(good.target) >= 0.95
    assert good.distortion_mean < 0.2 * f.distortion_mean
    noise = np.random.default_rng(1).standard_normal((N, 12))  # a "basis" with no geometry: images scatter
    assert spectral.zoomed_map(D, f, f, noise, refine, k1=12, L=L, rescore=refine) is f
    part = replace(f, source=f.source[:N // 2], target=f.target[:N // 2], confidence=f.confidence[:N // 2],
                   voted=f.voted[:N // 2])
    basis = spectral.heat_basis(D, 12, 0.3)
    assert spectral.zoomed_map(D, part, part, basis, refine, k1=12, L=L, rescore=refine) is part


def test_refine_scales_with_zoomout_repairs_a_whole_map_that_the_refinement_alone_leaves_off():
    from intrinsym.results import Scale, Symmetry

    D, _, mirror = _circle()
    h = 2 * np.pi / N
    f = _map(D, _off(mirror, 2), voted=np.zeros(N, bool))
    sym = Symmetry(samples=np.arange(N), void=False, coverage=N, maps=(f,))
    scale = Scale(scale=1.0, pair_indices=np.zeros(0, np.int64), pairs=np.zeros((0, 2), np.int64),
                  points=np.arange(N), labels=np.zeros(N, np.int64), symmetries=(sym,))
    kw = dict(radius=3 * h, n_anchors=64, eps=0.03, tol=0.0, L=float(D.max()), h=h)
    alone = refine_scales(D, (scale,), **kw)[0].symmetries[0].maps[0]
    zoomed = refine_scales(D, (scale,), zoomout=30, **kw)[0].symmetries[0].maps[0]
    assert _reflection_share(alone.target) < 0.9
    assert _reflection_share(zoomed.target) >= 0.98
    assert zoomed.distortion_mean < alone.distortion_mean
    # off by default: the refinement alone
    direct = refine_map(D, f, radius=3 * h, nbr=candidates(D, 3 * h), n_anchors=64, eps=0.03, tol=0.0,
                        L=float(D.max()))
    assert np.array_equal(alone.target, direct.target)


@pytest.mark.parametrize("value", [-1, 2.5])
def test_a_bad_zoomout_is_an_input_error(value):
    with pytest.raises(InputError, match="map_zoomout must be a non-negative integer"):
        resolve_parameters("mesh", map_zoomout=value)
