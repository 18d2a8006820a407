"""Minima-rule over-segmentation of planar regions: concave points, short cuts, label images."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from intrinsym.errors import InputError
from intrinsym.shapes.region2d import Region2D
from intrinsym.segmentation.minima2d import (
    CONTOUR_SMOOTH,
    concave_points,
    part_cuts,
    region_segments,
)


# ----------------------------------------------------------------------------
# shapes and grids
# ----------------------------------------------------------------------------


def ellipse(a=2.0, b=1.0, n=200):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[a * np.cos(t), b * np.sin(t)]


def dumbbell():
    """Two unit disks 0.2 apart joined by a bar 0.4 high, the concave corners rounded (r 0.25).

    The neck's top and bottom are concave arcs centred on x = 0.
    """
    from shapely.geometry import Point, box
    from shapely.geometry.polygon import orient

    u = Point(-1.1, 0).buffer(1, 64).union(Point(1.1, 0).buffer(1, 64)).union(box(-1.1, -0.2, 1.1, 0.2))
    u = orient(u.buffer(0.25, 32).buffer(-0.25, 32))
    return np.asarray(u.exterior.coords)[:-1]


def plus(a=1.0):
    """A cross of five a x a squares: the centre and four arms."""
    h = a / 2
    return np.array([(-h, -3 * h), (h, -3 * h), (h, -h), (3 * h, -h), (3 * h, h), (h, h), (h, 3 * h),
                     (-h, 3 * h), (-h, h), (-3 * h, h), (-3 * h, -h), (-h, -h)])


def star(k=5, R=1.0, r=0.38):
    t = np.arange(2 * k) * np.pi / k + np.pi / 2
    rad = np.where(np.arange(2 * k) % 2 == 0, R, r)
    return np.c_[rad * np.cos(t), rad * np.sin(t)]


def rectangle_with_dent(depth, w=4.0, h=1.0, dent_width=1.0):
    """A w x h rectangle with a V notch of the given depth pushed down into its top edge at x = w/2."""
    c = w / 2
    return np.array([(0, 0), (w, 0), (w, h), (c + dent_width / 2, h), (c, h - depth), (c - dent_width / 2, h), (0, h)])


def frame():
    """A 3 x 3 square with a 2 x 2 square hole: a frame 0.5 wide."""
    outer = np.array([(0, 0), (3, 0), (3, 3), (0, 3)], float)
    hole = np.array([(0.5, 0.5), (0.5, 2.5), (2.5, 2.5), (2.5, 0.5)], float)
    return outer, [hole]


def grid(region, n=300):
    """A grid of about n pixels across the region, offset so no pixel centre sits on an edge."""
    x0, y0, x1, y1 = region.bbox
    step = max(x1 - x0, y1 - y0) / (n - 6)
    origin = (x0 - 2.63 * step, y0 - 2.71 * step)
    shape = (int(math.ceil((y1 - origin[1]) / step)) + 3, int(math.ceil((x1 - origin[0]) / step)) + 3)
    return origin, step, shape


def label_at(lab, origin, step, shape, x, y):
    return int(lab[int(round((y - origin[1]) / step)), int(round((x - origin[0]) / step))])


def same_partition(a, b) -> bool:
    """Whether two label images split the pixels alike, whatever the numbers."""
    if not np.array_equal(a < 0, b < 0):
        return False
    pairs = np.unique(np.stack([a[a >= 0], b[b >= 0]], axis=1), axis=0)
    return len(pairs) == len(np.unique(pairs[:, 0])) == len(np.unique(pairs[:, 1]))


def segments(region, n=300, **kw):
    g = grid(region, n)
    return region_segments(region, *g, **kw), g


# ----------------------------------------------------------------------------
# concave points (minima rule)
# ----------------------------------------------------------------------------


def test_convex_ring_has_no_concave_points_and_one_segment():
    ring = ellipse()
    region = Region2D.from_polygon(ring)
    assert len(concave_points(ring, smooth=0.05).index) == 0
    lab, _ = segments(region)
    assert lab.max() == 0 and (lab == 0).sum() > 0
    assert len(part_cuts(region)) == 0


def test_cross_concave_points_are_its_four_inner_corners():
    ring = plus()
    c = concave_points(ring, smooth=CONTOUR_SMOOTH * math.sqrt(5.0))
    found = c.ring[c.index]
    corners = np.array([(0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5), (0.5, -0.5)])
    assert len(found) == 4
    d = np.linalg.norm(found[:, None] - corners[None], axis=2)
    assert np.all(d.min(axis=0) < 0.02)  # each corner found, within a resampling step or two
    # the indices point into the resampled ring, whose curvature is negative there
    assert np.all(c.curvature[c.index] < 0)
    assert np.isclose(c.length, 12.0)


def test_a_hole_turns_the_other_way():
    # the corners of a square are convex for a region inside it and concave for one around it
    square = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    assert len(concave_points(square, smooth=0.02).index) == 0
    assert len(concave_points(square, smooth=0.02, hole=True).index) == 4
    # the given orientation does not matter, only the side the region is on
    assert len(concave_points(square[::-1], smooth=0.02, hole=True).index) == 4


def test_concave_points_are_scale_free():
    ring = star()
    a = concave_points(ring, smooth=0.02)
    b = concave_points(10 * ring, smooth=0.2)
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_allclose(10 * a.ring, b.ring, atol=1e-9)
    np.testing.assert_allclose(a.curvature, 10 * b.curvature, rtol=1e-9, atol=1e-9)


def test_concave_points_do_not_depend_on_the_ring_start():
    ring = star()
    a = concave_points(ring, smooth=0.02)
    b = concave_points(np.roll(ring, 3, axis=0), smooth=0.02)
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.ring, b.ring)


def test_depth_is_the_threshold_on_scale_free_concavity():
    ring = rectangle_with_dent(0.5)
    c = concave_points(ring, smooth=0.04)
    assert len(c.index) == 1
    peak = -c.curvature[c.index[0]] * 0.04
    assert len(concave_points(ring, smooth=0.04, depth=0.99 * peak).index) == 1
    assert len(concave_points(ring, smooth=0.04, depth=1.01 * peak).index) == 0


# ----------------------------------------------------------------------------
# segments (short-cut rule, rasterising)
# ----------------------------------------------------------------------------


def test_dumbbell_is_cut_at_its_neck():
    region = Region2D.from_polygon(dumbbell())
    lab, g = segments(region)
    assert lab.max() == 1
    left, right = label_at(lab, *g, -1.1, 0.0), label_at(lab, *g, 1.1, 0.0)
    assert {left, right} == {0, 1}
    # along the axis the label changes once, near the neck's middle (the disks have radius 1)
    origin, step, _ = g
    row = lab[int(round(-origin[1] / step))]
    xs = origin[0] + step * np.arange(len(row))
    inside = row >= 0
    change = np.flatnonzero(np.diff(row[inside]) != 0)
    assert len(change) == 1
    assert abs(xs[inside][change[0]]) < 0.15
    cuts = part_cuts(region)
    assert len(cuts) == 1
    assert np.all(np.abs(cuts[0, :, 0]) < 0.15)
    assert cuts[0, 0, 1] * cuts[0, 1, 1] < 0  # from the neck's top to its bottom


def test_cross_is_its_centre_and_four_arms():
    region = Region2D.from_polygon(plus())
    lab, g = segments(region)
    assert lab.max() == 4
    centres = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
    assert sorted(label_at(lab, *g, x, y) for x, y in centres) == [0, 1, 2, 3, 4]
    # the cuts are the centre square's four sides (the short cuts), not its diagonals
    cuts = part_cuts(region)
    assert len(cuts) == 4
    np.testing.assert_allclose(np.linalg.norm(cuts[:, 1] - cuts[:, 0], axis=1), 1.0, atol=0.02)


def test_star_is_its_centre_and_its_points():
    region = Region2D.from_polygon(star())
    lab, g = segments(region)
    assert lab.max() == 5
    t = np.arange(5) * 2 * np.pi / 5 + np.pi / 2
    tips = [label_at(lab, *g, 0.8 * math.cos(a), 0.8 * math.sin(a)) for a in t]
    assert sorted(tips + [label_at(lab, *g, 0.0, 0.0)]) == [0, 1, 2, 3, 4, 5]


def test_every_segment_is_one_connected_piece_and_covers_the_region():
    region = Region2D.from_polygon(star())
    lab, (origin, step, shape) = segments(region)
    X, Y = np.meshgrid(origin[0] + step * np.arange(shape[1]), origin[1] + step * np.arange(shape[0]))
    inside = region.contains(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(shape)
    np.testing.assert_array_equal(lab >= 0, inside)
    for k in range(lab.max() + 1):
        # 8-connected: the raster of a thin star point can hang on by a corner
        _, n = ndimage.label(lab == k, structure=np.ones((3, 3)))
        assert n == 1


def test_segments_are_numbered_by_their_first_pixel():
    region = Region2D.from_polygon(plus())
    lab, _ = segments(region)
    flat = lab.ravel()
    first = [int(np.flatnonzero(flat == k)[0]) for k in range(lab.max() + 1)]
    assert first == sorted(first)


def test_frame_with_a_hole():
    outer, holes = frame()
    region = Region2D.from_polygon(outer, holes)
    lab, g = segments(region)
    assert label_at(lab, *g, 1.5, 1.5) == -1  # the hole
    # each of the hole's four (concave) corners cuts the frame once: four pieces of the ring
    assert lab.max() == 3
    for k in range(4):
        _, n = ndimage.label(lab == k, structure=np.ones((3, 3)))
        assert n == 1


@pytest.mark.parametrize("rings", [lambda: (star(), []), lambda: (dumbbell(), []), frame],
                         ids=["star", "dumbbell", "frame"])
def test_partition_does_not_depend_on_where_the_ring_starts(rings):
    outer, holes = rings()
    a = Region2D.from_polygon(outer, holes)
    b = Region2D.from_polygon(np.roll(outer, 2, axis=0), [np.roll(h, 1, axis=0) for h in holes])
    g = grid(a)
    la, lb = region_segments(a, *g), region_segments(b, *g)
    assert la.max() >= 1
    assert same_partition(la, lb)


def test_shallow_dent_is_no_part_and_a_deep_notch_is():
    # the shallow dent's bottom turns by 11 degrees (below the default depth at any scale)
    shallow = Region2D.from_polygon(rectangle_with_dent(0.05))
    assert len(concave_points(shallow.outer, smooth=CONTOUR_SMOOTH * math.sqrt(shallow.area)).index) == 0
    lab, _ = segments(shallow)
    assert lab.max() == 0
    deep = Region2D.from_polygon(rectangle_with_dent(0.5))
    lab, g = segments(deep)
    assert lab.max() == 1
    assert label_at(lab, *g, 1.0, 0.5) != label_at(lab, *g, 3.0, 0.5)


@pytest.mark.parametrize("make", [plus, star, dumbbell], ids=["plus", "star", "dumbbell"])
def test_scaled_shape_on_a_scaled_grid_gives_the_same_partition(make):
    ring = make()
    a = Region2D.from_polygon(ring)
    b = Region2D.from_polygon(10.0 * ring)
    origin, step, shape = grid(a)
    la = region_segments(a, origin, step, shape)
    lb = region_segments(b, (10.0 * origin[0], 10.0 * origin[1]), 10.0 * step, shape)
    assert la.max() >= 1
    assert same_partition(la, lb)
    np.testing.assert_allclose(part_cuts(b), 10.0 * part_cuts(a), atol=1e-6)  # same cuts, same order


def test_smaller_max_cut_ratio_keeps_the_arms_on():
    # the cross's arm cuts are 1/3 of the arc they cut off (its diagonals 0.24); below both no
    # cut is short enough
    region = Region2D.from_polygon(plus())
    assert segments(region, max_cut_ratio=0.2)[0].max() == 0
    assert segments(region, max_cut_ratio=0.35)[0].max() == 4


def test_small_segments_join_their_neighbours():
    # a cross whose right arm is 0.6 long: 13% of the area, the other arms 22%
    h = 0.5
    ring = np.array([(-h, -3 * h), (h, -3 * h), (h, -h), (h + 0.6, -h), (h + 0.6, h), (h, h), (h, 3 * h),
                     (-h, 3 * h), (-h, h), (-3 * h, h), (-3 * h, -h), (-h, -h)])
    region = Region2D.from_polygon(ring)
    assert segments(region, max_cut_ratio=0.5, min_area=0.1)[0].max() == 4
    lab, g = segments(region, max_cut_ratio=0.5, min_area=0.15)
    assert lab.max() == 3
    assert label_at(lab, *g, 0.8, 0.0) == label_at(lab, *g, 0.0, 0.0)  # the stub joined the centre
    assert label_at(lab, *g, -1.0, 0.0) != label_at(lab, *g, 0.0, 0.0)


def test_an_eight_pointed_star_on_a_fine_grid_is_its_centre_and_points():
    region = Region2D.from_polygon(star(k=8, r=0.5))
    lab = region_segments(region, *grid(region, 300))
    assert lab.max() == 8  # eight points and the centre


def test_a_grid_over_part_of_the_region_labels_that_part():
    # the grid covers only the left disk of the dumbbell; the cut is found on the whole region
    # and lies off the grid, so its pixels inside form one segment
    region = Region2D.from_polygon(dumbbell())
    origin, step, shape = (-2.2, -1.1), 0.02, (111, 90)
    lab = region_segments(region, origin, step, shape)
    X, Y = np.meshgrid(origin[0] + step * np.arange(shape[1]), origin[1] + step * np.arange(shape[0]))
    inside = region.contains(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(shape)
    assert inside.sum() > 5000
    np.testing.assert_array_equal(lab, np.where(inside, 0, -1))


# ----------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cross():
    return Region2D.from_polygon(plus())


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        (dict(step=0.0), r"step: expected a positive pixel size, got 0\.0"),
        (dict(step=-1.0), r"step: expected a positive pixel size, got -1\.0"),
        (dict(step=float("nan")), r"step: expected a positive pixel size, got nan"),
        (dict(shape=(30,)), r"shape: expected two positive integers \(rows, cols\), got \(30,\)"),
        (dict(shape=(30.5, 40)), r"shape: expected two positive integers \(rows, cols\), got \(30\.5, 40\)"),
        (dict(shape=(0, 40)), r"shape: expected two positive integers"),
        (dict(shape="ab"), r"shape: expected two positive integers \(rows, cols\), got 'ab'"),
        (dict(origin=(0.0,)), r"origin: expected two finite numbers \(x, y\), got \(0\.0,\)"),
        (dict(origin=(0.0, float("inf"))), r"origin: expected two finite numbers"),
        (dict(smooth=-0.1), r"smooth: expected a positive arc length \(or None for the default\), got -0\.1"),
        (dict(depth=-1), r"depth: expected a number >= 0, got -1"),
        (dict(max_cut_ratio=0), r"max_cut_ratio: expected a number in \(0, 1\], got 0"),
        (dict(max_cut_ratio=1.5), r"max_cut_ratio: expected a number in \(0, 1\], got 1\.5"),
        (dict(min_area=1.0), r"min_area: expected a share of the area in \[0, 1\), got 1\.0"),
    ],
)
def test_bad_grid_and_parameters(cross, kwargs, pattern):
    args = dict(origin=(-2.0, -2.0), step=0.05, shape=(80, 80))
    args.update(kwargs)
    with pytest.raises(InputError, match=pattern):
        region_segments(cross, args.pop("origin"), args.pop("step"), args.pop("shape"), **args)


def test_bad_region_and_ring():
    with pytest.raises(InputError, match=r"region: expected a Region2D, got ndarray"):
        region_segments(plus(), (0, 0), 1.0, (10, 10))
    with pytest.raises(InputError, match=r"ring: expected an array of shape \(k, 2\) with k >= 3, got shape \(4, 3\)"):
        concave_points(np.zeros((4, 3)), smooth=1.0)
    with pytest.raises(InputError, match=r"ring: expected finite coordinates"):
        concave_points([(0, 0), (1, 0), (np.nan, 1)], smooth=1.0)
    with pytest.raises(InputError, match=r"smooth: expected a positive arc length, got 0"):
        concave_points(plus(), smooth=0)
    with pytest.raises(InputError, match=r"ring: expected a ring around a positive area"):
        concave_points([(0, 0), (1, 1), (2, 2)], smooth=0.1)


@pytest.mark.parametrize("seed", range(6))
def test_find_peaks_is_scipys(seed):
    from scipy.signal import find_peaks as scipy_find_peaks

    from intrinsym.segmentation.concave2d import find_peaks

    rng = np.random.default_rng(seed)
    # smooth bumps, plateaus (rounded values), noise and a ramp at the ends
    x = np.convolve(rng.normal(size=400), np.ones(9) / 9, mode="same")
    x = np.round(x, 1) if seed % 2 else x
    x[:5] = np.linspace(-1, 1, 5)
    for height, prom in ((0.0, 1e-12), (0.1, 0.1), (-1.0, 0.3)):
        want = scipy_find_peaks(x, height=height, prominence=prom)[0]
        np.testing.assert_array_equal(find_peaks(x, height=height, prominence=prom), want)
    assert len(scipy_find_peaks(x, height=0.0, prominence=1e-12)[0]) > 5  # the case is not empty
