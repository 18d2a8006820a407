"""The compact result (symmetries/compact.py) on symmetries whose maps are known by construction.

The shape is a segment of 90 samples (x = 0, 1, ..., 89; d = |x - y|), three "objects" of 30 samples
side by side like a Family scene's figures. Its isometries: the whole segment's mirror x -> 89 - x
(which maps the middle object onto itself), each object's own mirror, and translations between objects.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intrinsym.results import Scale, Symmetry
from intrinsym.symmetries.compact import _further, compact_scales, consistent, explained, extent
from intrinsym.symmetries.maps import SelfMap, involution_error, map_distortion

N = 90
X = np.arange(N, dtype=np.float64)
D = np.abs(X[:, None] - X[None, :])
OBJECTS = [np.arange(30 * k, 30 * k + 30) for k in range(3)]


def _map(source, target, dist=D):
    source, target = np.asarray(source, np.int64), np.asarray(target, np.int64)
    L = dist.max()
    mean, p90 = map_distortion(dist, source, target, L)
    return SelfMap(source=source, target=target, confidence=np.ones(len(source)), voted=np.ones(len(source), bool),
                   distortion_mean=mean, distortion_p90=p90, involution_error=involution_error(dist, source, target, L),
                   coverage=1.0, reach=len(source) / N)


def _sym(samples, *maps, void=False):
    return Symmetry(samples=np.asarray(samples, np.int64), void=void, coverage=len(samples), maps=tuple(maps))


def _scale(width, *syms):
    pts = np.unique(np.concatenate([s.samples for s in syms]))
    pairs = np.stack([pts[: len(pts) // 2], pts[len(pts) // 2:][: len(pts) // 2]], axis=1)
    return Scale(scale=width, pair_indices=np.arange(len(pairs)) + int(width) * 1000, pairs=pairs, points=pts,
                 labels=np.zeros(len(pts), np.int64), symmetries=tuple(syms))


WHOLE = _map(np.arange(N), N - 1 - np.arange(N))


def _own(k):
    o = OBJECTS[k]
    return _map(o, o[::-1])


def _compact(scales, **kw):
    kw = {"h": 1.0, "max_distortion": 0.03, "max_involution": 0.03, **kw}
    return compact_scales(D, scales, **kw)


def test_the_maps_scores_by_construction():
    assert WHOLE.distortion_p90 == 0 and WHOLE.involution_error == 0 and consistent(WHOLE, 0.0, 0.0)
    shift = _map(OBJECTS[0], np.r_[OBJECTS[0][1:], OBJECTS[1][:1]])  # x -> x + 1 and back is not x -> x
    assert shift.involution_error == pytest.approx(2 / 89) and not consistent(shift, 0.0, 0.01)
    np.testing.assert_array_equal(extent(_own(1)), OBJECTS[1])
    assert explained(D, [WHOLE.image(N)], _own(1), 1.0) == 1.0  # the middle mirror is the whole one's
    assert explained(D, [WHOLE.image(N)], _own(0), 1.0) == 0.0


def test_one_isometry_found_at_two_scales_is_one_symmetry():
    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)), _scale(20.0, _sym(np.arange(5, 85), WHOLE)))
    out = _compact(raw, near=None)
    assert len(out) == 1 and len(out[0].symmetries) == 1
    assert out[0].symmetries[0].raw == ((0, 0), (1, 0))


def test_the_middle_objects_mirror_stays_its_own_level_inside_the_scenes():
    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)),
           _scale(15.0, *[_sym(o, WHOLE if k == 1 else _own(k)) for k, o in enumerate(OBJECTS)]))
    out = _compact(raw, near=0.5)
    assert [len(sc.symmetries) for sc in out] == [1, 3]
    for s in out[1].symmetries:
        # each object's domain is the object itself (the middle one's map is the scene's, clipped near
        # its cluster), inside the scene's symmetry
        assert any(np.array_equal(s.samples, o) for o in OBJECTS) and s.parent == (0, 0)
    # without the clipping, the middle mirror's domain is the whole scene: a repeat of the scene level
    out = _compact(raw, near=None, invariant=False)
    assert sorted(len(s.samples) for s in out[1].symmetries) == [30, 30]
    assert (1, 1) in out[0].symmetries[0].raw
    # where the scene's mirror then swaps the outer objects' mirrors, the middle object comes back as the
    # part the scene's mirror maps onto itself
    out = _compact(raw, near=None)
    assert sorted(len(s.samples) for s in out[1].symmetries) == [30, 30, 30]
    assert any(np.array_equal(s.samples, OBJECTS[1]) and s.raw == ((0, 0), (1, 1)) for s in out[1].symmetries)


def test_inconsistent_maps_and_void_symmetries_are_dropped():
    rng = np.random.default_rng(0)
    junk = _map(OBJECTS[0], rng.permutation(OBJECTS[0]))
    assert not consistent(junk, 0.03 + 1 / 89, 0.03 + 1 / 89)
    raw = (_scale(40.0, _sym(OBJECTS[0], junk), _sym(OBJECTS[2], _own(2), void=True), _sym(OBJECTS[1])),
           _scale(10.0, _sym(OBJECTS[1], _own(1))))
    out = _compact(raw)
    assert len(out) == 1 and [s.raw for s in out[0].symmetries] == [((1, 0),)]
    assert _compact(raw[:1]) == ()


def test_alike_widths_are_one_level_and_the_hierarchy_follows_domains():
    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)), _scale(15.0, _sym(OBJECTS[0], _own(0))),
           _scale(12.0, _sym(OBJECTS[2], _own(2))))
    out = _compact(raw, level_ratio=1.3, invariant=False)
    assert len(out) == 2 and [s.raw for s in out[1].symmetries] == [((1, 0),), ((2, 0),)]
    assert out[1].scale == pytest.approx(np.median(D[out[1].pairs[:, 0], out[1].pairs[:, 1]]))
    assert len(_compact(raw, level_ratio=1.2)) == 3


def test_the_transpositions_of_three_copies_stay_one_symmetry():
    # three copies hanging from a bar: within a copy |x - y|, across copies down to the bar, along it
    # (30 apart) and up: swapping two copies point for point is an isometry, an involution of each pair
    pos = X % 30
    copy = (X // 30).astype(int)
    T = np.where(copy[:, None] == copy[None, :], np.abs(pos[:, None] - pos[None, :]),
                 pos[:, None] + pos[None, :] + 30.0 * np.abs(copy[:, None] - copy[None, :]))
    t01 = _map(np.r_[OBJECTS[0], OBJECTS[1]], np.r_[OBJECTS[1], OBJECTS[0]], T)
    t12 = _map(np.r_[OBJECTS[1], OBJECTS[2]], np.r_[OBJECTS[2], OBJECTS[1]], T)
    assert t01.distortion_p90 == 0 and t01.involution_error == 0
    out = compact_scales(T, (_scale(30.0, _sym(np.arange(N), t01, t12)),), h=1.0, max_distortion=0.03,
                         max_involution=0.03)
    assert len(out[0].symmetries) == 1 and len(out[0].symmetries[0].maps) == 2
    np.testing.assert_array_equal(out[0].symmetries[0].samples, np.arange(N))


def test_a_nested_transposition_that_moves_what_the_best_map_holds_in_place_joins_it():
    # copies hanging from a bar: the scene's mirror swaps copies 0 and 2 and holds copy 1 in place; the
    # transposition 1 <-> 2 lies inside its extent, but carries copy 1, which the mirror keeps at home, to
    # another copy: both maps are one symmetry of three parts. The extent rule alone left it out.
    pos = X % 30
    copy = (X // 30).astype(int)
    T = np.where(copy[:, None] == copy[None, :], np.abs(pos[:, None] - pos[None, :]),
                 pos[:, None] + pos[None, :] + 30.0 * np.abs(copy[:, None] - copy[None, :]))
    mirror = _map(np.arange(N), np.r_[OBJECTS[2], OBJECTS[1], OBJECTS[0]], T)
    t12 = _map(np.r_[OBJECTS[1], OBJECTS[2]], np.r_[OBJECTS[2], OBJECTS[1]], T)
    assert mirror.distortion_p90 == 0 and mirror.involution_error == 0 and t12.distortion_p90 == 0
    out = compact_scales(T, (_scale(60.0, _sym(np.arange(N), mirror, t12)),), h=1.0, max_distortion=0.03,
                         max_involution=0.03)
    assert len(out[0].symmetries) == 1
    assert [m.target.tolist() for m in out[0].symmetries[0].maps] == [mirror.target.tolist(), t12.target.tolist()]
    # half of t12's rows (copy 1's) move further than twice what the mirror moves them (not at all)
    assert _further(T, [mirror.image(N)], t12, 2.0) == pytest.approx(0.5)
    assert _further(T, [mirror.image(N)], mirror, 2.0) == 0.0


def test_a_map_nested_in_the_best_one_is_left_out_of_its_symmetry():
    # the scene's mirror first, then object 0's own mirror (inside its extent, another isometry)
    out = _compact((_scale(30.0, _sym(np.arange(N), WHOLE, _own(0))),))
    assert len(out[0].symmetries) == 1 and out[0].symmetries[0].maps == (WHOLE,)


def test_the_fused_mirrors_of_three_copies_are_split_into_one_symmetry_each():
    # three copies hanging from a bar by their middles: mirroring every copy about its own middle at once
    # is an isometry of the whole, one map whose three parts never meet (the SCM's fused clusters)
    pos = X % 30
    copy = (X // 30).astype(int)
    T = np.where(copy[:, None] == copy[None, :], np.abs(pos[:, None] - pos[None, :]),
                 np.abs(pos[:, None] - 14.5) + np.abs(pos[None, :] - 14.5)
                 + 30.0 * np.abs(copy[:, None] - copy[None, :]))
    fused = _map(np.arange(N), np.concatenate([o[::-1] for o in OBJECTS]), T)
    assert fused.distortion_p90 == 0 and fused.involution_error == 0
    raw = (_scale(20.0, _sym(np.arange(N), fused)),)
    out = compact_scales(T, raw, h=1.0, max_distortion=0.03, max_involution=0.03)
    assert len(out) == 1 and len(out[0].symmetries) == 3
    for s in out[0].symmetries:
        k = int(copy[s.samples[0]])
        np.testing.assert_array_equal(s.samples, OBJECTS[k])
        np.testing.assert_array_equal(s.map.target, OBJECTS[k][::-1])  # each copy onto itself, mirrored
        assert s.map.distortion_p90 == 0 and s.map.coverage == 1.0 and s.raw == ((0, 0),)
    # not split when asked not to
    out = compact_scales(T, raw, h=1.0, max_distortion=0.03, max_involution=0.03, min_part=None)
    assert len(out[0].symmetries) == 1


def _copies_on_a_bar():
    """Three copies of 30 samples hung by their middles (half a spacing down) from a bar of 90 samples, at
    14.5 + 30 k, between two bar samples: a tree, so distances add along it."""
    pos, copy = X % 30, (X // 30).astype(int)
    attach = 14.5 + 30.0 * np.arange(3)
    up = np.abs(pos - 14.5) + 0.5  # a copy's sample to the bar
    T = np.zeros((2 * N, 2 * N))
    T[:N, :N] = np.where(copy[:, None] == copy[None, :], np.abs(pos[:, None] - pos[None, :]),
                         up[:, None] + up[None, :] + np.abs(attach[copy][:, None] - attach[copy][None, :]))
    T[N:, N:] = D
    T[:N, N:] = up[:, None] + np.abs(attach[copy][:, None] - X[None, :])
    T[N:, :N] = T[:N, N:].T
    return T, copy


def test_the_fused_mirrors_of_copies_on_a_base_held_still_are_split():
    # one map mirrors every copy about its middle and holds the bar still: an isometry of the whole, whose
    # parts meet only on the bar, where it is the identity (a thin base: 2D Family scenes)
    T, copy = _copies_on_a_bar()
    every = np.arange(2 * N)
    fused = _map(every, np.r_[np.concatenate([o[::-1] for o in OBJECTS]), N + X.astype(np.int64)], T)
    assert fused.distortion_p90 == 0 and fused.involution_error == 0
    out = compact_scales(T, (_scale(20.0, _sym(every, fused)),), h=1.0, max_distortion=0.03, max_involution=0.03)
    assert len(out) == 1 and len(out[0].symmetries) == 3
    for s in out[0].symmetries:  # each copy alone; the bar, held still, is no part of any
        np.testing.assert_array_equal(s.samples, OBJECTS[int(copy[s.samples[0]])])
    # the scene's mirror factors the same way (outer copies swapped over the bar, the middle one onto
    # itself, joined where the map holds its axis still) but its factors' widths differ: it stays whole
    whole = _map(every, np.r_[N - 1 - X.astype(np.int64), 2 * N - 1 - X.astype(np.int64)], T)
    assert whole.distortion_p90 == 0
    out = compact_scales(T, (_scale(60.0, _sym(every, whole)),), h=1.0, max_distortion=0.03, max_involution=0.03,
                         near=None)
    assert len(out[0].symmetries) == 1
    np.testing.assert_array_equal(out[0].symmetries[0].samples, every)


def test_a_mirror_grown_beyond_its_domain_as_the_identity_is_still_its_domains_mirror():
    # copy 0's own mirror, grown along the shape (maps.py's reach="shape") where it is the identity: the
    # rest hangs from the copy's axis, so holding it still keeps every distance. Most rows are held
    # still, but the copy's own ones move: its mirror, not the identity (the 2D three-figure scene's
    # first figure, whose mirror went for an arm-to-leg map before)
    T, copy = _copies_on_a_bar()
    every = np.arange(2 * N)
    grown = _map(every, np.r_[OBJECTS[0][::-1], np.arange(30, 2 * N)], T)
    assert grown.distortion_p90 == 0 and grown.involution_error == 0
    arm = _map(OBJECTS[0][:8], OBJECTS[0][:8] + 1, T)  # a small consistent map of a part of the copy
    out = compact_scales(T, (_scale(10.0, _sym(OBJECTS[0], arm, grown)),), h=1.0, max_distortion=0.03,
                         max_involution=1.0)
    assert len(out) == 1 and len(out[0].symmetries) == 1
    best = out[0].symmetries[0].maps[0]
    sel = np.isin(best.source, OBJECTS[0])
    np.testing.assert_array_equal(best.target[sel], 29 - best.source[sel])
    dom = out[0].symmetries[0].samples
    assert set(OBJECTS[0]) <= set(dom) and not np.isin(dom, OBJECTS[1:]).any()  # the bar near it may join


def test_the_identity_is_no_symmetry():
    still = _map(OBJECTS[0], OBJECTS[0])
    assert still.distortion_p90 == 0 and still.involution_error == 0  # an isometry, and an involution
    out = _compact((_scale(40.0, _sym(OBJECTS[0], still)), _scale(10.0, _sym(OBJECTS[1], _own(1)))))
    assert len(out) == 1 and [s.raw for s in out[0].symmetries] == [((1, 0),)]
    # a mirror whose rows move samples by a spacing or less (each sample and its neighbour swapped) too
    nudge = _map(OBJECTS[2], OBJECTS[2].reshape(-1, 2)[:, ::-1].ravel())
    assert _compact((_scale(40.0, _sym(OBJECTS[2], nudge)),)) == ()


def test_one_objects_mirror_is_carried_by_the_scenes_map_to_the_object_it_maps_to():
    # object 0's own mirror found, object 2's not: the scene's mirror g maps object 0 onto object 2, so
    # g f g^-1 (y -> 149 - y) is object 2's own mirror
    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)), _scale(15.0, _sym(OBJECTS[0], _own(0))))
    out = _compact(raw, near=0.5, invariant=False)
    assert len(out) == 2 and len(out[1].symmetries) == 2
    carried = next(s for s in out[1].symmetries if s.samples[0] == 60)
    np.testing.assert_array_equal(carried.samples, OBJECTS[2])
    np.testing.assert_array_equal(carried.map.target, 149 - carried.map.source)
    assert carried.map.distortion_p90 == 0 and carried.parent == (0, 0) and carried.raw == ((1, 0),)
    # the middle object is mapped onto itself, not apart: nothing is carried there; and not when asked not to
    alone = _compact(raw, near=0.5, invariant=False)
    assert not any(np.isin(s.samples, OBJECTS[1]).any() for s in alone[1].symmetries)
    assert len(_compact(raw, near=0.5, transport=False, invariant=False)[1].symmetries) == 1


def test_the_part_a_permutation_of_objects_maps_onto_itself_is_one_more_object():
    # the scene's mirror swaps objects 0 and 2, each with its own mirror: it permutes objects, and the
    # middle object, which it maps onto itself at their width, gets the scene's mirror restricted to it
    # (found in no scale of its own: its pairs are the scene's)
    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)), _scale(15.0, _sym(OBJECTS[0], _own(0)), _sym(OBJECTS[2], _own(2))))
    out = _compact(raw, near=0.5)
    assert [len(sc.symmetries) for sc in out] == [1, 3]
    middle = next(s for s in out[1].symmetries if s.samples[0] == 30)
    np.testing.assert_array_equal(middle.samples, OBJECTS[1])
    np.testing.assert_array_equal(middle.map.target, 89 - middle.map.source)
    assert middle.map.distortion_p90 == 0 and middle.parent == (0, 0) and middle.raw == ((0, 0),)
    assert [len(sc.symmetries) for sc in _compact(raw, near=0.5, invariant=False)] == [1, 2]
    # no two objects swapped (one object's mirror only, transport off): no permutation, nothing added
    one = (raw[0], _scale(15.0, _sym(OBJECTS[0], _own(0))))
    assert [len(sc.symmetries) for sc in _compact(one, near=0.5, transport=False)] == [1, 1]
    # the part is where the mirror moves samples at most twice the swapped ones' width: swapping the ends
    # 0-9 and 80-89 (own mirrors of median width 5) leaves 40-49 (|x - (89 - x)| <= 10), not the middle 30
    ends = [np.arange(10), np.arange(80, 90)]
    narrow = (raw[0], _scale(15.0, *[_sym(e, _map(e, e[::-1])) for e in ends]))
    out = _compact(narrow, near=0.5, transport=False, min_part=5)
    assert [len(sc.symmetries) for sc in out] == [1, 3]
    np.testing.assert_array_equal(out[1].symmetries[2].samples, np.arange(40, 50))
    # and nothing when that part has fewer than min_part samples
    assert [len(sc.symmetries) for sc in _compact(narrow, near=0.5, transport=False, min_part=11)] == [1, 2]


def test_a_symmetry_is_carried_by_its_parents_maps_only():
    # object 0's mirror lies in a symmetry of objects 0 and 1 (x -> 59 - x), which lies in the scene's:
    # only its parent's map carries it, onto object 1, where the parent itself already is (IoU 1/2), so
    # nothing is added; the scene's map would have carried it to object 2
    pair = _map(np.r_[OBJECTS[0], OBJECTS[1]], 59 - np.r_[OBJECTS[0], OBJECTS[1]])
    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)), _scale(30.0, _sym(np.r_[OBJECTS[0], OBJECTS[1]], pair)),
           _scale(10.0, _sym(OBJECTS[0], _own(0))))
    out = _compact(raw, near=0.5)
    assert [len(sc.symmetries) for sc in out] == [1, 1, 1]
    assert out[2].symmetries[0].parent == (1, 0)


def test_repeats_left_after_the_maps_are_refined_are_merged():
    from dataclasses import replace

    from intrinsym.symmetries.compact import merge_repeats

    # the scene's mirror reported twice (IoU 80/90, the same map on the common rows), object 0's mirror
    # inside the second: the second goes into the first, its raw listed there, the child's parent follows
    inner = np.arange(5, 85)
    scales = (_scale(60.0, replace(_sym(np.arange(N), WHOLE), raw=((0, 0),))),
              _scale(20.0, replace(_sym(inner, _map(inner, 89 - inner)), raw=((3, 0),), parent=(0, 0))),
              _scale(15.0, replace(_sym(OBJECTS[0], _own(0)), raw=((5, 1),), parent=(1, 0))))
    out = merge_repeats(D, scales, h=1.0)
    assert [len(sc.symmetries) for sc in out] == [1, 1]
    assert out[0].symmetries[0].raw == ((0, 0), (3, 0))
    # the first scale takes the merged one's pairs in (the feature-point recall of its pairs counts them)
    np.testing.assert_array_equal(out[0].pair_indices, np.r_[scales[1].pair_indices, scales[0].pair_indices])
    assert {tuple(p) for p in out[0].pairs} == {tuple(p) for p in np.r_[scales[0].pairs, scales[1].pairs]}
    np.testing.assert_array_equal(out[1].pair_indices, scales[2].pair_indices)
    assert out[1].symmetries[0].parent == (0, 0) and out[1].scale == 15.0
    np.testing.assert_array_equal(out[1].points, OBJECTS[0])
    # a map of the same domain that is another isometry (a shift of the objects) is no repeat
    shift = _map(np.arange(60), np.arange(30, 90))
    other = (scales[0], _scale(20.0, replace(_sym(np.arange(N), shift), raw=((3, 0),))))
    assert [len(sc.symmetries) for sc in merge_repeats(D, other, h=1.0)] == [1, 1]
    assert merge_repeats(D, scales[:1], h=1.0) == scales[:1]


def test_the_mirror_on_most_of_a_later_larger_domain_is_merged_into_it():
    from dataclasses import replace

    from intrinsym.symmetries.compact import merge_repeats

    # the scene's mirror on 70 of its 90 samples reported at a larger width than the whole scene's (the
    # body's mirror at a small width holding the limbs' maps of larger ones, TOSCA michael0): IoU 0.78,
    # below repeat_iou, but inside it and more than half of it, the same map: one symmetry, the larger
    inner = np.arange(10, 80)
    scales = (_scale(60.0, replace(_sym(inner, _map(inner, 89 - inner)), raw=((1, 0),), parent=(1, 0))),
              _scale(20.0, replace(_sym(np.arange(N), WHOLE), raw=((4, 0),))),
              _scale(15.0, replace(_sym(OBJECTS[1], WHOLE), raw=((6, 0),), parent=(1, 0))))
    out = merge_repeats(D, scales, h=1.0)
    assert [len(sc.symmetries) for sc in out] == [1, 1]
    assert out[0].scale == 20.0 and out[0].symmetries[0].raw == ((4, 0), (1, 0))
    np.testing.assert_array_equal(out[0].symmetries[0].samples, np.arange(N))
    # the middle object's own mirror is the scene's restricted to a third of it: an object, no repeat
    np.testing.assert_array_equal(out[1].symmetries[0].samples, OBJECTS[1])
    assert out[1].symmetries[0].parent == (0, 0)
    # off, or with another map on the inner domain (a shift of the objects), nothing merges
    assert [len(sc.symmetries) for sc in merge_repeats(D, scales, h=1.0, contained=False)] == [1, 1, 1]
    shift = _map(np.arange(10, 60), np.arange(40, 90))
    other = (replace(scales[0], symmetries=(replace(scales[0].symmetries[0], maps=(shift,)),)),) + scales[1:]
    assert [len(sc.symmetries) for sc in merge_repeats(D, other, h=1.0)] == [1, 1, 1]


def test_halves_of_a_mirror_are_the_two_sides_of_its_axis():
    from intrinsym.symmetries.compact import halves

    A, B = halves(D, WHOLE)  # the most moved sample is an end (0 -> 89): the sides of 44.5
    np.testing.assert_array_equal(A, np.arange(45))
    np.testing.assert_array_equal(B, np.arange(45, N))
    odd = np.abs(X[:89, None] - X[None, :89])  # 89 samples: the middle one, 44, is its own image, in neither
    A, B = halves(odd, _map(np.arange(89), 88 - np.arange(89), odd))
    assert 44 not in A and 44 not in B and len(A) == len(B) == 44


def test_a_half_is_detected_again_where_no_smaller_symmetry_holds_it():
    # only the scene's mirror was found; a detection on each half finds that half's outer object's own
    # mirror, the half's symmetry with the most voted pairs below the scene's width (at that width, a
    # piece of the scene's: left out; a limb's mirror with fewer pairs: too); the scene's mirror then swaps
    # the two objects' mirrors, and the middle object is the part it maps onto itself (step 6)
    calls = []

    def redetect(P):
        calls.append(P)
        k = 0 if P[0] == 0 else 2
        piece = _map(OBJECTS[k], N - 1 - OBJECTS[k])  # the scene's mirror on this half: width >= 30
        limb = OBJECTS[k][:20]  # a part's own mirror, with fewer voted pairs than the object's
        return [(OBJECTS[k], [piece], 30), (limb, [_map(limb, limb[::-1])], 5), (OBJECTS[k], [_own(k)], 15)]

    raw = (_scale(60.0, _sym(np.arange(N), WHOLE)),)
    out = _compact(raw, near=None, redetect=redetect)
    np.testing.assert_array_equal(calls[0], np.arange(45))
    np.testing.assert_array_equal(calls[1], np.arange(45, N))
    assert len(out) == 2 and len(out[0].symmetries) == 1
    objects = sorted(out[1].symmetries, key=lambda s: s.samples[0])
    assert [s.samples.tolist() for s in objects] == [o.tolist() for o in OBJECTS]
    for s, k in zip(objects, range(3)):
        np.testing.assert_array_equal(s.map.image(N)[OBJECTS[k]], OBJECTS[k][::-1])  # each its own mirror
        assert s.parent == (0, 0)
    assert objects[0].raw == () and objects[0].coverage == 15  # found by the half's detection, not raw
    # where smaller symmetries already hold the halves, nothing runs and nothing changes
    calls.clear()
    held = raw + (_scale(15.0, *[_sym(o, _own(k)) for k, o in enumerate(OBJECTS) if k != 1]),)
    with_step = _compact(held, near=None, redetect=redetect)
    assert calls == []
    assert [[s.samples.tolist() for s in sc.symmetries] for sc in with_step] == \
        [[s.samples.tolist() for s in sc.symmetries] for sc in _compact(held, near=None)]


def _interval_symmetry(lo, size, kind, raw):
    dom = np.arange(lo, min(N, lo + size))
    if kind == 0:  # the segment's mirror on this domain (its images may lie outside it)
        m = _map(dom, N - 1 - dom)
    elif kind == 1:  # the domain's own mirror
        m = _map(dom, dom[::-1])
    else:  # a shift by an object's length, where it stays on the segment
        src = dom[dom + 30 < N] if (dom + 30 < N).any() else dom
        m = _map(src, np.minimum(src + 30, N - 1))
    return Symmetry(samples=dom, void=False, coverage=len(dom), maps=(m,), raw=(raw,))


# few places and sizes, so that domains nest and repeat (a repeat of a container merged into a third one)
@given(st.lists(st.lists(st.tuples(st.sampled_from([0, 5, 10, 30]), st.sampled_from([30, 50, 60, 75, 90]),
                                   st.integers(0, 2)), min_size=1, max_size=3), min_size=1, max_size=4))
@settings(max_examples=60, deadline=None)
def test_merging_repeats_keeps_every_raw_symmetry_once_and_is_done_in_one_pass(spec):
    from intrinsym.symmetries.compact import merge_repeats

    scales = tuple(_scale(100.0 - 10 * k, *[_interval_symmetry(lo, size, kind, (k, j))
                                           for j, (lo, size, kind) in enumerate(syms)])
                   for k, syms in enumerate(spec))
    out = merge_repeats(D, scales, h=1.0)
    # nothing lost, nothing counted twice: every raw symmetry stands in exactly one reported one
    raws = [r for sc in out for s in sc.symmetries for r in s.raw]
    assert sorted(raws) == sorted(r for sc in scales for s in sc.symmetries for r in s.raw)
    kept = {(s.samples.tobytes(), s.maps[0].target.tobytes()) for sc in out for s in sc.symmetries}
    assert kept <= {(s.samples.tobytes(), s.maps[0].target.tobytes()) for sc in scales for s in sc.symmetries}
    for sc in out:
        assert sc.symmetries  # no empty scale left
        for s in sc.symmetries:
            if s.parent is not None:
                k, j = s.parent
                assert 0 <= k < len(out) and 0 <= j < len(out[k].symmetries)
    # what is left repeats nothing: a second pass merges nothing
    again = merge_repeats(D, out, h=1.0)
    assert [len(sc.symmetries) for sc in again] == [len(sc.symmetries) for sc in out]
