"""Each part's map searched again on the part's own distances (intrinsym.symmetries.own): on planar samples,
whose distances are Euclidean and whose mirrors are known in closed form."""

import numpy as np
import pytest

from intrinsym import resolve_parameters
from intrinsym.pipeline import part_voter
from intrinsym.results import Scale, Symmetry
from intrinsym.symmetries.maps import SelfMap, map_distortion
from intrinsym.symmetries.own import own_maps
from intrinsym.symmetries.refine import rescored

H = 0.25  # the grids' spacing


def _scene():
    """An isosceles trapezoid of grid samples (the part: its mirror x -> -x is an isometry, its flip
    y -> 1.5 - y is not) and, apart from it, a long strip (the rest: the part holds under half)."""
    g = np.arange(-2.0, 2.0 + 1e-9, H)
    part = np.array([(x, y) for y in np.arange(0.0, 1.5 + 1e-9, H) for x in g if abs(x) <= 2.0 - 0.5 * y])
    rest = np.array([(x, y) for x in np.arange(6.0, 16.0 + 1e-9, H) for y in np.arange(0.0, 1.0 + 1e-9, H)])
    X = np.r_[part, rest]
    D = np.linalg.norm(X[:, None] - X[None, :], axis=2)
    return D, X, np.arange(len(part))


def _nearest(X, dom, Y):
    return dom[np.argmin(np.linalg.norm(X[dom][None, :, :] - Y[:, None, :], axis=2), axis=1)]


def _as_map(D, dom, target):
    mean, p90 = map_distortion(D, dom, target, float(D.max()))
    return SelfMap(source=dom, target=np.asarray(target, np.int64), confidence=np.ones(len(dom)),
                   voted=np.ones(len(dom), bool), distortion_mean=mean, distortion_p90=p90,
                   involution_error=float("nan"), coverage=1.0, reach=len(dom) / len(D))


def _scales(D, dom, f):
    sym = Symmetry(samples=dom, void=False, coverage=len(dom), maps=(f,))
    return (Scale(scale=1.0, pair_indices=np.zeros(0, np.int64), pairs=np.zeros((0, 2), np.int64), points=dom,
                  labels=np.zeros(len(dom), np.int64), symmetries=(sym,)),)


def _run(D, scales, margin=0.85, seed=0):
    p = resolve_parameters("region2d", n_samples=len(D))
    L = float(D.max())
    return own_maps(D, scales, part_voter(p, len(D), seed), p=p, h=H, margin=margin,
                    rescore=lambda f: rescored(D, f, f.target, eps=p["eps_d"], tol=p["tol"] * H, L=L))


def _mirror_share(X, f, dom):
    """Share of the part's samples the map sends within one spacing of their mirror image."""
    img = f.image(len(X))[dom]
    ok = img >= 0
    want = X[dom] * np.array([-1.0, 1.0])
    return float(np.mean(ok & (np.linalg.norm(X[np.maximum(img, 0)] - want, axis=1) <= H + 1e-9)))


def test_a_part_reported_with_a_worse_map_gets_its_own_mirror():
    D, X, dom = _scene()
    flip = _nearest(X, dom, np.c_[X[dom, 0], 1.5 - X[dom, 1]])  # a near-isometry at best: the sides slant
    old = _as_map(D, dom, flip)
    assert _mirror_share(X, old, dom) < 0.2
    new = _run(D, _scales(D, dom, old))[0].symmetries[0].maps[0]
    assert new is not old
    assert _mirror_share(X, new, dom) >= 0.9
    assert new.distortion_mean < 0.85 * old.distortion_mean
    assert set(new.source.tolist()) <= set(dom.tolist()) and set(new.target.tolist()) <= set(dom.tolist())
    assert new.reach == pytest.approx(len(new.source) / len(D))


def test_a_part_whose_map_is_its_mirror_keeps_it():
    D, X, dom = _scene()
    mirror = _nearest(X, dom, X[dom] * np.array([-1.0, 1.0]))
    old = _as_map(D, dom, mirror)
    assert _mirror_share(X, old, dom) == 1.0
    out = _run(D, _scales(D, dom, old))
    assert out[0].symmetries[0].maps[0] is old


def test_the_whole_and_the_margin_off_are_left_alone():
    D, X, dom = _scene()
    flip = _nearest(X, dom, np.c_[X[dom, 0], 1.5 - X[dom, 1]])
    old = _as_map(D, dom, flip)
    # a margin of 0: no map can keep distances below 0 times another's
    assert _run(D, _scales(D, dom, old), margin=0.0)[0].symmetries[0].maps[0] is old
    # a domain of over half the samples is the whole, not a part
    every = np.arange(len(D))
    whole = _as_map(D, every, every[::-1])
    assert _run(D, _scales(D, every, whole))[0].symmetries[0].maps[0] is whole


def test_the_step_runs_in_a_detection_and_can_be_turned_off():
    from intrinsym import InputError, detect
    from intrinsym.shapes.generate import figures_on_base

    shape = figures_on_base(2)
    on = detect(shape, n_samples=200, rng=0, cache=False)
    off = detect(shape, n_samples=200, rng=0, cache=False, own_map_margin=0)
    assert "own" in on.timings and "own" not in off.timings
    # the step changes maps only: the same scales and domains either way
    assert [len(sc.symmetries) for sc in on.scales] == [len(sc.symmetries) for sc in off.scales]
    for a, b in zip(on.scales, off.scales):
        for s, t in zip(a.symmetries, b.symmetries):
            assert np.array_equal(s.samples, t.samples)
    # measured in 2D only (docs/decisions.md): meshes go without it unless asked
    assert resolve_parameters("mesh", n_samples=3000)["own_map_margin"] == 0.0
    with pytest.raises(InputError, match="own_map_margin"):
        detect(shape, n_samples=200, rng=0, cache=False, own_map_margin=-1)


def _rectangle_scene():
    """A 4 x 3 rectangle of grid samples (the part: its mirrors x -> -x and y -> 3 - y and the half turn
    are isometries) and the strip apart from it (the part holds under half)."""
    part = np.array([(x, y) for y in np.arange(0.0, 3.0 + 1e-9, H) for x in np.arange(-2.0, 2.0 + 1e-9, H)])
    rest = np.array([(x, y) for x in np.arange(6.0, 24.0 + 1e-9, H) for y in np.arange(0.0, 1.0 + 1e-9, H)])
    X = np.r_[part, rest]
    return np.linalg.norm(X[:, None] - X[None, :], axis=2), X, np.arange(len(part))


def test_a_part_with_two_mirrors_reported_with_one_gets_the_other_too():
    from intrinsym.symmetries.compact import consistent

    D, X, dom = _rectangle_scene()
    old = _as_map(D, dom, _nearest(X, dom, X[dom] * np.array([-1.0, 1.0])))
    maps = _run(D, _scales(D, dom, old))[0].symmetries[0].maps
    assert maps[0] is old  # exact: nothing keeps the distances better
    flip, turn = np.c_[X[dom, 0], 3.0 - X[dom, 1]], np.c_[-X[dom, 0], 3.0 - X[dom, 1]]

    def share(f, want):  # of the part's samples sent within one spacing of where ``want`` puts them
        img = f.image(len(X))[dom]
        return float(np.mean((img >= 0) & (np.linalg.norm(X[np.maximum(img, 0)] - want, axis=1) <= H + 1e-9)))

    assert share(old, flip) < 0.2 and share(old, turn) < 0.2  # (the centre lines are fixed by two)
    assert max(share(f, flip) for f in maps[1:]) >= 0.9
    assert max(share(f, turn) for f in maps[1:]) >= 0.9
    p = resolve_parameters("region2d", n_samples=len(D))
    assert all(consistent(f, p["map_max_distortion"], p["map_max_involution"]) for f in maps[1:])
    assert len(maps) <= p["max_maps"]
