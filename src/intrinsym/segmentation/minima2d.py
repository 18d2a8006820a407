"""Over-segmenting a planar region by the minima rule and the short-cut rule.

The 2D half of the paper's segmentation enhancement (Xu et al. 2012, Sec. 7:
"over-segment the models using any shape segmentation method based on the
minima rule [Shamir 2008]"). A silhouette is cut into parts by straight
cuts:

1. **Minima rule** (Hoffman & Richards 1984, "Parts of recognition"): part
   boundaries pass through the negative minima of the contour's curvature.
   Each ring is resampled at uniform arc length, its turning angles are
   smoothed by a Gaussian of arc length ``smooth`` and divided by the
   spacing; the concave points are the local minima with
   ``curvature * smooth < -depth`` and a prominence of at least ``depth``
   (:func:`concave_points`, in :mod:`.concave2d`). ``curvature * smooth`` has
   no units, so a shape and its copy scaled by 10 have the same concave
   points when ``smooth`` scales with the shape (the default: a fraction of
   ``sqrt(area)``).
2. **Short-cut rule** (Singh, Seyranian & Hoffman 1999, "Parsing silhouettes:
   the short-cut rule"): among the cuts through those points, prefer the
   shortest (:func:`part_cuts`). The candidates are straight segments inside
   the region between two concave points, or from one concave point to the
   nearest boundary point across its part. A cut must be short against the
   contour it cuts off (``length <= max_cut_ratio * arc``), leave a concave
   end at an angle to the contour (so it crosses the part instead of running
   along its side), and have a concave end as wide as itself (the contour
   turns inwards by 45 degrees or more within half the cut's length of it).
   Cuts are accepted greedily, shortest first, never crossing an accepted one;
   a concave point carries several only when they fan out (a cross's inner
   corner carries two, one per arm).
3. The grid pixels inside the region, minus the pixels of the cuts, are
   labelled by 4-connected components; components smaller than ``min_area``
   of the region are flooded from their neighbours, and so are the cut
   pixels (:func:`region_segments`).

The rules beyond the two papers (the angle, the concave width, the single
cuts) were chosen by looking at MPEG-7, Kimia-99 and Tari-1000 silhouettes:
without them long cuts slice the body of a frog or a teddy into parallel
strips, and a cut from an armpit runs down the torso's side to the crotch.
Like :mod:`.minima3d`, the result is meant to be finer than the parts a
person would name (a horse's legs are cut at the body and again at the
knees); :mod:`.snap` only keeps a segment boundary where a symmetry's own
boundary comes near it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .concave2d import (CONCAVE_DEPTH, CONTOUR_SMOOTH, MIN_PIXEL_SMOOTH, Concavities, _concavities, _number,
                        _region_check, _smooth_default, _turns, concave_points)

__all__ = [
    "CONTOUR_SMOOTH",
    "CONCAVE_DEPTH",
    "MAX_CUT_RATIO",
    "MIN_CONTOUR_ANGLE",
    "MIN_CUT_ANGLE",
    "MIN_CUT_TURN",
    "MIN_PIXEL_SMOOTH",
    "MIN_SEGMENT_AREA",
    "Concavities",
    "concave_points",
    "part_cuts",
    "region_segments",
]

#: Longest cut, as a share of the shorter contour arc between its ends: a square protrusion has
#: 1/3, a semicircular bump 0.64. At 0.5 a cut halving the MPEG-7 ray's body (0.45) got through.
MAX_CUT_RATIO = 0.4
#: Least angle (radians) between a cut and the contour at a concave end: 45 degrees keeps a cut
#: across a stem meeting a leaf's edge at 45 degrees and refuses one running along a part's side
#: (armpit to crotch leaves the torso's side at about 20 degrees); 36 let long diagonals across an
#: elephant's body and a hand's palm through.
MIN_CONTOUR_ANGLE = math.pi / 4
#: Least angle (radians) between two cuts sharing a concave point: 60 degrees lets an inner corner
#: of a cross carry its two cuts (90 degrees apart) but not the diagonal between them (45).
MIN_CUT_ANGLE = math.pi / 3
#: Least net concave turning (radians) of the contour within half a cut's length of its concave
#: end (at least ``2 * smooth``): a long cut needs a concavity as wide as itself, so small wiggles
#: on the side of a wide body cut nothing across it.
MIN_CUT_TURN = math.pi / 4
#: Smallest segment, as a share of the region's area: smaller pieces (slivers between two cuts
#: ending close together, the tip of a shallow notch) join their neighbours.
MIN_SEGMENT_AREA = 0.01

# The contour direction at a point is the chord to the samples this many ``smooth`` away.
_TANGENT_REACH = 2.0
# MIN_CUT_TURN is summed over arc +-_TURN_WINDOW * cut length around a cut's concave end.
_TURN_WINDOW = 0.5
# A single cut counts this many times its length when ordering: a pair of concave points wins over
# a single up to 25% shorter beside it (which ends on the straight side next to a rounded concave
# corner: 5-6% shorter at a dumbbell's filleted neck or a star's inner vertex).
_SINGLE_PENALTY = 1.25
# A further cut at a concave point must fall in a wedge (between the contour and its cuts there)
# of at least 180 degrees less this: the cross's corners (180 after one cut) keep their second,
# an octagonal star's centre (135) is not cut again.
_REFLEX_SLACK = math.pi / 6
# Single cuts' ends tested for lying inside in batches, nearest first, growing from this size
# (the nearest foot is nearly always inside).
_BATCH = 4


# ----------------------------------------------------------------------------
# short-cut rule
# ----------------------------------------------------------------------------


def _angle(v: np.ndarray) -> np.ndarray:
    return np.arctan2(v[..., 1], v[..., 0])


def _crosses(p, q, A, B) -> np.ndarray:
    """Which segments A[i]B[i] properly cross pq (shared endpoints and touching do not count)."""

    def orient(a, b, c):
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])

    d1, d2 = orient(p, q, A), orient(p, q, B)
    d3, d4 = orient(A, B, p), orient(A, B, q)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


class _Contour:
    """All rings' samples, with what the cut rules need at each."""

    def __init__(self, region, smooth: float, depth: float):
        rings = [np.asarray(region.outer, np.float64), *[np.asarray(h, np.float64) for h in region.holes]]
        cons = [_concavities(r, smooth, depth, i > 0) for i, r in enumerate(rings)]
        self.points = np.concatenate([c.ring for c in cons])
        self.arc = np.concatenate([c.arc for c in cons])
        self.ring = np.concatenate([np.full(len(c.ring), i) for i, c in enumerate(cons)])
        self.lengths = np.array([c.length for c in cons])
        starts = np.cumsum([0] + [len(c.ring) for c in cons])[:-1]
        self.spacing = np.concatenate([np.full(len(c.ring), c.length / len(c.ring)) for c in cons])
        back, fwd = [], []
        for c in cons:
            k = max(1, int(round(_TANGENT_REACH * smooth / (c.length / len(c.ring)))))
            k = min(k, max(1, len(c.ring) // 4))
            back.append(np.roll(c.ring, k, axis=0) - c.ring)
            fwd.append(np.roll(c.ring, -k, axis=0) - c.ring)
        self.back = np.concatenate(back)
        self.fwd = np.concatenate(fwd)
        self.concave = np.concatenate([c.index + s for c, s in zip(cons, starts)]).astype(np.int64)
        # The interior at a sample spans counter-clockwise from the forward chord to the
        # backward one (the region is on the contour's left).
        self.phi = _angle(self.fwd)
        self.sector = np.mod(_angle(self.back) - self.phi, 2 * np.pi)
        # Per ring, the arc positions and cumulative turning over three laps: sums of turning
        # over an arc window are then two look-ups, the window wrapping round the ring.
        self._laps = []
        for c in cons:
            s3 = np.concatenate([c.arc - c.length, c.arc, c.arc + c.length])
            T3 = np.concatenate([[0.0], np.cumsum(np.tile(_turns(c.ring), 3))])
            self._laps.append((s3, T3))

    def turn_within(self, g: np.ndarray, half: np.ndarray) -> np.ndarray:
        """Net turning (radians, negative = concave) of the contour within arc ``half`` of samples g."""
        g, half = np.broadcast_arrays(np.asarray(g, np.int64), np.asarray(half, np.float64))
        out = np.zeros(g.shape)
        for r, (s3, T3) in enumerate(self._laps):
            on = self.ring[g] == r
            if not on.any():
                continue
            L = self.lengths[r]
            h = np.minimum(half[on], 0.5 * L)
            centre = self.arc[g[on]]
            lo = np.searchsorted(s3, centre - h, side="left")
            hi = np.searchsorted(s3, centre + h, side="right")
            out[on] = T3[hi] - T3[lo]
        return out

    def arc_between(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """The shorter contour arc between samples i and j; across rings, half the shorter perimeter.

        Two rings have no arc between them; a cut joining them cuts off at most about half the
        smaller ring, so that is what it must be short against.
        """
        ri, rj = self.ring[i], self.ring[j]
        d = np.abs(self.arc[j] - self.arc[i])
        L = self.lengths[ri]
        return np.where(ri == rj, np.minimum(d, L - d), 0.5 * np.minimum(L, self.lengths[rj]))

    def sector_ok(self, i: np.ndarray, direction: np.ndarray, min_angle: float) -> np.ndarray:
        """Whether cuts leaving samples i along ``direction`` keep ``min_angle`` from the contour."""
        t = np.mod(_angle(direction) - self.phi[i], 2 * np.pi)
        return (t >= min_angle) & (t <= self.sector[i] - min_angle)


def _inside(region, P: np.ndarray, Q: np.ndarray, trim: np.ndarray) -> np.ndarray:
    """Which segments PQ lie in the region, apart from ``trim`` at each end.

    The resampled ring cuts the region's corners by up to a sample spacing, so a cut between two
    samples next to corners may leave the region there by a hair; the ends are trimmed by
    1.5 spacings (at most a quarter of the cut) before the test.
    """
    import shapely

    if len(P) == 0:
        return np.zeros(0, bool)
    d = Q - P
    L = np.linalg.norm(d, axis=1, keepdims=True)
    t = np.minimum(trim[:, None], 0.25 * L) / np.maximum(L, 1e-300)
    a, b = P + t * d, Q - t * d
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    return shapely.covers(region.polygon, lines)


def _cuts(region, smooth: float, depth: float, max_cut_ratio: float, *,
          min_contour_angle: float = MIN_CONTOUR_ANGLE, min_angle: float = MIN_CUT_ANGLE,
          min_turn: float = MIN_CUT_TURN):
    C = _Contour(region, smooth, depth)
    conc = C.concave
    m = len(conc)
    if m == 0:
        return np.zeros((0, 2, 2)), C
    X = C.points
    cands = []  # (length, kind, a, b, p, q): kind 0 = two concave points, 1 = one

    # pairs of concave points
    if m >= 2:
        ia, ib = np.triu_indices(m, 1)
        ga, gb = conc[ia], conc[ib]
        v = X[gb] - X[ga]
        L = np.linalg.norm(v, axis=1)
        arc = C.arc_between(ga, gb)
        ok = (L > 0) & (L <= max_cut_ratio * arc)
        ok &= C.sector_ok(ga, v, min_contour_angle) & C.sector_ok(gb, -v, min_contour_angle)
        window = np.maximum(_TURN_WINDOW * L, _TANGENT_REACH * smooth)
        ok &= C.turn_within(ga, window) <= -min_turn
        ok &= C.turn_within(gb, window) <= -min_turn
        sel = np.flatnonzero(ok)
        trim = 1.5 * np.maximum(C.spacing[ga[sel]], C.spacing[gb[sel]])
        ins = _inside(region, X[ga[sel]], X[gb[sel]], trim)
        for k in sel[ins]:
            cands.append((float(L[k]), 0, int(ia[k]), int(ib[k]), int(ga[k]), int(gb[k])))

    # One concave point: the nearest boundary point across its part, i.e. the nearest local
    # minimum of the distance from it along the contour (the foot of a perpendicular).
    n_all = len(X)
    everything = np.arange(n_all)
    prev = everything - 1
    nxt = everything + 1
    for r in range(len(C.lengths)):
        idx = np.flatnonzero(C.ring == r)
        prev[idx[0]], nxt[idx[-1]] = idx[-1], idx[0]
    for a, g in enumerate(conc):
        v = X - X[g]
        L = np.linalg.norm(v, axis=1)
        Lq = np.round(L / smooth, 9)  # ties resolve alike at any scale (see _concavities)
        j = np.flatnonzero((Lq < Lq[prev]) & (Lq <= Lq[nxt]) & (L > 0))
        j = j[L[j] <= max_cut_ratio * C.arc_between(g, j)]
        j = j[C.sector_ok(g, v[j], min_contour_angle)]
        j = j[C.turn_within(g, np.maximum(_TURN_WINDOW * L[j], _TANGENT_REACH * smooth)) <= -min_turn]
        j = j[np.argsort(Lq[j], kind="stable")]
        start, size = 0, _BATCH
        while start < len(j):
            batch = j[start:start + size]
            start, size = start + size, 4 * size
            trim = 1.5 * np.maximum(C.spacing[g], C.spacing[batch])
            ins = _inside(region, np.repeat(X[g][None], len(batch), 0), X[batch], trim)
            if ins.any():
                q = int(batch[int(np.argmax(ins))])
                # An end within ``smooth`` of another concave point ends there for the angle rule.
                near = C.arc_between(np.full(m, q), conc)
                near[a] = np.inf
                b = int(np.argmin(near)) if near.min() <= smooth else -1
                cands.append((float(L[q]), 1, a, b, g, q))
                break

    # Shortest first, a single counted _SINGLE_PENALTY times longer: two concave points joined
    # are the minima rule's own cut, and one a little longer than a single beside it (which ends
    # on the straight side next to a rounded concave corner) should win.
    cands.sort(key=lambda c: (round(c[0] / smooth * (_SINGLE_PENALTY if c[1] else 1.0), 9), c[1], c[2], c[3]))
    P = np.zeros((0, 2))
    Q = np.zeros((0, 2))
    at: dict[int, list[float]] = {}

    def fits(point: int, direction: np.ndarray) -> bool:
        """Whether a new cut at concave point ``point`` keeps the angle rules with its cuts."""
        theta = float(_angle(direction))
        others = at.get(point, ())
        for other in others:
            if abs((theta - other + np.pi) % (2 * np.pi) - np.pi) < min_angle:
                return False
        if not others:
            return True
        # The cuts already there split the interior at the point into wedges; the new cut must
        # fall in a wedge that is still (nearly) reflex, i.e. the point is still concave in the
        # piece it would cut. An inner vertex of a star keeps its two cuts to its neighbours but
        # not a diagonal across the convex centre they leave.
        g = int(conc[point])
        rel = np.mod(np.array([theta, *others]) - C.phi[g], 2 * np.pi)
        if rel[0] > C.sector[g]:
            return True
        edges = np.sort(np.r_[0.0, rel[1:][rel[1:] <= C.sector[g]], C.sector[g]])
        k = int(np.searchsorted(edges, rel[0]))
        return edges[k] - edges[k - 1] >= np.pi - _REFLEX_SLACK

    for _, kind, a, b, ga, gb in cands:
        p, q = X[ga], X[gb]
        if kind == 1 and a in at:
            continue  # a concave point already cut needs no single cut
        if not fits(a, q - p) or (b >= 0 and not fits(b, p - q)):
            continue
        if len(P) and _crosses(p, q, P, Q).any():
            continue
        P = np.vstack([P, p])
        Q = np.vstack([Q, q])
        at.setdefault(a, []).append(float(_angle(q - p)))
        if b >= 0:
            at.setdefault(b, []).append(float(_angle(p - q)))
    return np.stack([P, Q], axis=1), C


def part_cuts(region, *, smooth: float | None = None, depth: float = CONCAVE_DEPTH,
              max_cut_ratio: float = MAX_CUT_RATIO) -> np.ndarray:
    """The part cuts of a region by the minima rule and the short-cut rule.

    Candidates (after Singh, Seyranian & Hoffman 1999, whose cuts pass through at least one
    negative curvature minimum): straight segments inside the region

    - between two concave points (:func:`concave_points`, outer ring and holes);
    - from one concave point to the nearest foot (a local minimum, along the contour, of the
      distance from it) that passes the rules below: the nearest point across its part.

    A candidate must be short against the contour it cuts off, ``length <= max_cut_ratio *
    arc`` (the shorter arc between its ends; between two rings, half the shorter perimeter);
    leave each concave end at least :data:`MIN_CONTOUR_ANGLE` from the contour there; and the
    contour must turn inwards by :data:`MIN_CUT_TURN` within half the cut's length of each
    concave end. Candidates are accepted shortest first (a single cut counted 1.25 times its
    length, so a pair of concave points wins over a slightly shorter single beside it),
    skipping one that crosses an accepted cut, one whose concave end already has a cut less than
    :data:`MIN_CUT_ANGLE` away or leaves it no nearly reflex wedge to cut, and a single cut from
    a concave point that already has a cut.

    Parameters
    ----------
    region : Region2D
    smooth : float, optional
        Contour smoothing (arc length); default ``CONTOUR_SMOOTH * sqrt(region.area)``, at least
        :data:`MIN_PIXEL_SMOOTH` for regions traced from images.
    depth : float
        Concavity threshold of :func:`concave_points` (no units).
    max_cut_ratio : float in (0, 1]
        Longest cut as a share of the contour arc it cuts off.

    Returns
    -------
    ndarray, shape (c, 2, 2)
        Cut ``i`` runs from ``cuts[i, 0]`` (a concave point) to ``cuts[i, 1]``, in (x, y), in
        the order accepted.

    Raises
    ------
    InputError
        Not a region, or a parameter out of range (named, with what was expected).
    """
    _region_check(region)
    sm = _smooth_default(region, smooth)
    dp = _number("depth", depth, low=0.0, expected="a number >= 0")
    ratio = _number("max_cut_ratio", max_cut_ratio, positive=True, high=1.0, expected="a number in (0, 1]")
    return _cuts(region, sm, dp, ratio)[0]


# ----------------------------------------------------------------------------
# rasterising
# ----------------------------------------------------------------------------


def _grid_args(origin, step, shape):
    try:
        o = np.asarray(origin, dtype=np.float64)
    except (TypeError, ValueError):
        o = None
    if o is None or o.shape != (2,) or not np.isfinite(o).all():
        raise InputError(f"origin: expected two finite numbers (x, y), got {origin!r}")
    st = _number("step", step, positive=True, expected="a positive pixel size")
    ok = isinstance(shape, (tuple, list)) and len(shape) == 2 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in shape)
    if not ok:
        raise InputError(f"shape: expected two positive integers (rows, cols), got {shape!r}")
    return (float(o[0]), float(o[1])), st, (int(shape[0]), int(shape[1]))


def _clip(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """The part of segment ab inside the box [lo, hi] (Liang-Barsky), or None."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for k in range(2):
        if d[k] == 0.0:
            if not lo[k] <= a[k] <= hi[k]:
                return None
            continue
        ta, tb = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    if t0 > t1:
        return None
    return a + t0 * d, a + t1 * d


def _draw_cuts(cuts: np.ndarray, origin, step: float, shape) -> np.ndarray:
    """Pixels of the cuts: 8-connected lines, which no 4-connected path crosses."""
    from skimage.draw import line

    rows, cols = shape
    blocked = np.zeros(shape, bool)
    o = np.asarray(origin)
    lo, hi = np.array([-2.0, -2.0]), np.array([cols + 1.0, rows + 1.0])
    for p, q in cuts:
        d = q - p
        d = d / max(float(np.linalg.norm(d)), 1e-300)
        # A pixel and a half past each end: the line's last pixels then lie outside the region,
        # so no 4-connected path of inside pixels slips round an end.
        part = _clip((p - 1.5 * step * d - o) / step, (q + 1.5 * step * d - o) / step, lo, hi)
        if part is None:
            continue
        a, b = part
        rr, cc = line(int(round(a[1])), int(round(a[0])), int(round(b[1])), int(round(b[0])))
        on = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        blocked[rr[on], cc[on]] = True
    return blocked


def _first_order(labels: np.ndarray) -> np.ndarray:
    """Labels 1..K renumbered 0..K-1 by their first pixel in raster order, 0 -> -1."""
    flat = labels.ravel()
    ids, first = np.unique(flat, return_index=True)
    keep = ids > 0
    ids, first = ids[keep], first[keep]
    lut = np.full(int(flat.max(initial=0)) + 1, -1, np.int32)
    lut[ids[np.argsort(first, kind="stable")]] = np.arange(len(ids), dtype=np.int32)
    return lut[labels]


def region_segments(region, origin, step, shape, *, smooth: float | None = None,
                    depth: float = CONCAVE_DEPTH, max_cut_ratio: float = MAX_CUT_RATIO,
                    min_area: float = MIN_SEGMENT_AREA, radius: float = CONTOUR_SMOOTH) -> np.ndarray:
    """Minima-rule over-segmentation of a region on a pixel grid.

    The region's pixels are cut along :func:`part_cuts` (Hoffman & Richards 1984's minima
    rule, Singh, Seyranian & Hoffman 1999's short-cut rule; Xu et al. 2012, Sec. 7) and
    labelled by 4-connected components. Components smaller than ``min_area * region.area``
    (the largest is always kept) and the pixels on the cuts are then flooded from the kept
    components through the region's pixels (breadth first, 4-connected), so a segment never
    reaches across a gap of background. Pixels the flood cannot reach (raster pixels of a thin
    part that touch the rest only diagonally) take the Euclidean nearest segment, so segments
    are 8-connected.

    Parameters
    ----------
    region : Region2D
    origin : (float, float)
        Centre (x, y) of pixel (row 0, column 0).
    step : float
        Pixel size: pixel (row r, column c) is centred at ``origin + (c, r) * step``.
    shape : (int, int)
        (rows, cols) of the grid.
    smooth : float, optional
        Contour smoothing (arc length); default ``radius * sqrt(region.area)``, so the
        segmentation does not depend on the shape's scale (for regions traced from images at
        least :data:`MIN_PIXEL_SMOOTH` pixels).
    depth : float
        Concavity threshold of :func:`concave_points` (no units).
    max_cut_ratio : float in (0, 1]
        Longest cut as a share of the contour arc it cuts off.
    min_area : float in [0, 1)
        Smallest segment as a share of the region's area.
    radius : float
        The default smoothing as a share of ``sqrt(region.area)`` (:data:`CONTOUR_SMOOTH`; the
        detector's ``minima_radius``).

    Returns
    -------
    ndarray of int32, shape (rows, cols)
        -1 at pixels whose centre is outside the region (:meth:`Region2D.contains`), else the
        segment 0..n-1; segments are numbered by their first pixel in raster order.

    Raises
    ------
    InputError
        Not a region; an origin not two finite numbers; a non-positive step; a shape not two
        positive integers; a parameter out of range.
    """
    from skimage.measure import label
    from skimage.segmentation import expand_labels, watershed

    _region_check(region)
    origin, step, shape = _grid_args(origin, step, shape)
    sm = _smooth_default(region, smooth, _number("radius", radius, positive=True, expected="a positive share"))
    dp = _number("depth", depth, low=0.0, expected="a number >= 0")
    ratio = _number("max_cut_ratio", max_cut_ratio, positive=True, high=1.0, expected="a number in (0, 1]")
    ma = _number("min_area", min_area, low=0.0, below=1.0, expected="a share of the area in [0, 1)")

    rows, cols = shape
    xs = origin[0] + step * np.arange(cols)
    ys = origin[1] + step * np.arange(rows)
    X, Y = np.meshgrid(xs, ys)
    inside = region.contains(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(shape)
    if not inside.any():
        return np.full(shape, -1, np.int32)

    cuts = _cuts(region, sm, dp, ratio)[0]
    free = inside & ~_draw_cuts(cuts, origin, step, shape)
    lab = label(free, connectivity=1)
    if lab.max() == 0:
        lab = label(inside, connectivity=1)
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    small = sizes * step * step < ma * region.area
    small[0] = False
    small[int(np.argmax(sizes))] = False
    lab[small[lab]] = 0
    # A flat landscape floods breadth first: each pixel joins the segment nearest through the
    # region, never one across a gap of background.
    lab = watershed(np.zeros(shape), markers=lab, mask=inside, connectivity=1)
    lost = inside & (lab == 0)
    if lost.any():
        grown = expand_labels(lab, distance=float(rows + cols))
        lab[lost] = grown[lost]
    lab[~inside] = 0
    return _first_order(lab)
