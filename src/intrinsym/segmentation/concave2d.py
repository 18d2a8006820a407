"""Concave points of a planar contour: the minima rule, step 1 of :mod:`.minima2d`.

Part boundaries pass through the negative minima of the contour's curvature (Hoffman & Richards
1984, "Parts of recognition"; the minima rule the paper's Sec. 7 over-segments by). Each ring is
resampled at uniform arc length, its turning angles are smoothed by a Gaussian of arc length
``smooth`` and divided by the spacing; the concave points are the local minima with
``curvature * smooth < -depth`` and a prominence of at least ``depth`` (:func:`concave_points`).
``curvature * smooth`` has no units, so a shape and its copy scaled by 10 have the same concave
points when ``smooth`` scales with the shape (the default: a fraction of ``sqrt(area)``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..shapes.region2d import _signed_area

__all__ = ["CONCAVE_DEPTH", "CONTOUR_SMOOTH", "MIN_PIXEL_SMOOTH", "Concavities", "concave_points", "find_peaks"]

#: Default Gaussian smoothing of the contour, as a fraction of ``sqrt(area)``: 2% is 2-5 pixels on
#: MPEG-7 silhouettes, enough to remove the tracing's pixel steps while keeping finger-wide necks.
CONTOUR_SMOOTH = 0.02
#: Least default smoothing (pixels) of a region traced from an image (``pixel_count`` set): below
#: 2 pixels the traced contour's steps make concave points on small silhouettes (Kimia's 80-pixel
#: shapes have ``CONTOUR_SMOOTH * sqrt(area)`` = 1 pixel; their hands lost the fingers' cuts in
#: clutter). Polygons have no pixels and keep the scale-free default.
MIN_PIXEL_SMOOTH = 2.0
#: A concave point needs ``curvature * smooth < -depth``: at the default a corner must turn by
#: about 15 degrees within the smoothing width (a smoothed corner of turn phi reaches
#: ``phi / sqrt(2 pi)``), so the staircase of a traced contour and shallow dents make no parts.
CONCAVE_DEPTH = 0.1
# Resampling spacing in units of ``smooth``: the Gaussian then spans 4 samples per sigma.
_SAMPLES_PER_SMOOTH = 4
# Bounds on the samples per ring: a coarse ring still has a curvature profile, a very long one
# (tiny ``smooth``) does not cost more than the rest of the pipeline.
_RING_SAMPLES = (64, 20000)


class Concavities(NamedTuple):
    """A resampled ring, its smoothed curvature and its concave points.

    Attributes
    ----------
    ring : ndarray, shape (n, 2)
        The ring resampled at uniform arc length, oriented with the region on its left (outer
        ring counter-clockwise, holes clockwise), starting at the given ring's lexicographically
        smallest vertex (so the samples do not depend on where the given ring starts).
    arc : ndarray, shape (n,)
        Arc length of each sample from the first.
    length : float
        Perimeter of the ring.
    curvature : ndarray, shape (n,)
        Smoothed signed curvature (1/length units): positive convex, negative concave.
    index : ndarray of int64, shape (m,)
        The concave points: indices into ``ring``, increasing.
    """

    ring: np.ndarray
    arc: np.ndarray
    length: float
    curvature: np.ndarray
    index: np.ndarray


# ----------------------------------------------------------------------------
# validation (public functions only)
# ----------------------------------------------------------------------------


def _number(name: str, value, *, expected: str, positive: bool = False, low: float | None = None,
            high: float | None = None, below: float | None = None) -> float:
    """A finite real within the bounds (``low``/``high`` inclusive, ``below`` exclusive)."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    ok = ok and math.isfinite(v)
    if ok:
        ok = ((not positive or v > 0) and (low is None or v >= low) and (high is None or v <= high)
              and (below is None or v < below))
    if not ok:
        raise InputError(f"{name}: expected {expected}, got {value!r}")
    return v


def _ring_array(ring) -> np.ndarray:
    try:
        r = np.asarray(ring, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"ring: expected an array of (x, y) points, got {type(ring).__name__}") from None
    if r.ndim != 2 or r.shape[1] != 2 or len(r) < 3:
        raise InputError(f"ring: expected an array of shape (k, 2) with k >= 3, got shape {r.shape}")
    if not np.isfinite(r).all():
        raise InputError("ring: expected finite coordinates, got NaN or infinity")
    return r


def _region_check(region) -> None:
    if not all(hasattr(region, a) for a in ("outer", "holes", "polygon", "contains", "area")):
        raise InputError(f"region: expected a Region2D, got {type(region).__name__}")


def _smooth_default(region, smooth, radius: float = CONTOUR_SMOOTH) -> float:
    if smooth is None:
        sm = radius * math.sqrt(region.area)
        if getattr(region, "pixel_count", None) is not None:
            # traced from an image: its coordinates are pixels, whose staircase is no concavity
            sm = max(sm, MIN_PIXEL_SMOOTH)
        return sm
    return _number("smooth", smooth, positive=True, expected="a positive arc length (or None for the default)")


# ----------------------------------------------------------------------------
# minima rule
# ----------------------------------------------------------------------------


def _resample(ring: np.ndarray, hole: bool, spacing: float):
    if (_signed_area(ring) > 0) == hole:
        ring = ring[::-1]
    start = int(np.lexsort((ring[:, 1], ring[:, 0]))[0])
    ring = np.roll(ring, -start, axis=0)
    closed = np.vstack([ring, ring[:1]])
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    length = float(cum[-1])
    n = int(np.clip(math.ceil(length / spacing), *_RING_SAMPLES))
    s = np.arange(n) * (length / n)
    pts = np.stack([np.interp(s, cum, closed[:, 0]), np.interp(s, cum, closed[:, 1])], axis=1)
    return pts, s, length


def _turns(pts: np.ndarray) -> np.ndarray:
    """Signed turning angle at each vertex of a closed ring (positive = left = convex)."""
    out = np.roll(pts, -1, axis=0) - pts
    into = np.roll(out, 1, axis=0)
    return np.arctan2(into[:, 0] * out[:, 1] - into[:, 1] * out[:, 0], np.sum(into * out, axis=1))


def find_peaks(x: np.ndarray, *, height: float, prominence: float) -> np.ndarray:
    """The peaks of ``x`` with ``x >= height`` and a prominence of at least ``prominence``.

    The same indices as ``scipy.signal.find_peaks(x, height=height, prominence=prominence)[0]``
    (local maxima, a flat peak at its middle sample rounded down; prominence: the peak's height
    over the higher of the lowest points on either side before a higher sample or the end),
    which tests/test_minima2d.py checks. Here because importing ``scipy.signal`` costs a command
    about 1.5 s on this machine, for a loop over a few thousand samples.
    """
    x = np.asarray(x, np.float64)
    n = len(x)
    out = []
    i = 1
    while i < n - 1:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < n - 1 and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                peak = (i + ahead - 1) // 2
                if x[peak] >= height:
                    left = x[peak]
                    j = peak
                    while j >= 0 and x[j] <= x[peak]:
                        left = min(left, x[j])
                        j -= 1
                    right = x[peak]
                    j = peak
                    while j < n and x[j] <= x[peak]:
                        right = min(right, x[j])
                        j += 1
                    if x[peak] - max(left, right) >= prominence:
                        out.append(peak)
                i = ahead
        i += 1
    return np.asarray(out, np.int64)


def _concavities(ring: np.ndarray, smooth: float, depth: float, hole: bool) -> Concavities:
    from scipy.ndimage import gaussian_filter1d

    pts, s, length = _resample(ring, hole, smooth / _SAMPLES_PER_SMOOTH)
    n = len(pts)
    h = length / n
    turn = _turns(pts)
    # Smoothing the turning angle (not the coordinates) keeps the ring's total turning, so the
    # curvature of a corner is spread over the Gaussian and not lost.
    kappa = gaussian_filter1d(turn, smooth / h, mode="wrap") / h
    # Rounded so that near-ties (a corner half-way between two samples) resolve the same way
    # for a scaled or rotated copy of the ring, whatever the last bits of the arithmetic.
    concavity = np.round(-kappa * smooth, 9)
    # Three copies: peaks and prominences of a periodic signal without edge effects.
    peaks = find_peaks(np.tile(concavity, 3), height=depth, prominence=max(depth, 1e-12))
    idx = np.unique(peaks[(peaks >= n) & (peaks < 2 * n)] - n).astype(np.int64)
    return Concavities(pts, s, length, kappa, idx)


def concave_points(ring, *, smooth: float, depth: float = CONCAVE_DEPTH, hole: bool = False) -> Concavities:
    """The negative curvature minima of a closed contour (the minima rule).

    Hoffman & Richards 1984: part boundaries pass through the contour's negative minima of
    curvature. The ring is resampled at uniform arc length (spacing ``smooth / 4``, 64 to 20000
    samples), its turning angles are smoothed by a Gaussian of standard deviation ``smooth``
    (arc length) and divided by the spacing. A concave point is a local minimum of that
    curvature with ``curvature * smooth < -depth`` whose prominence (``scipy.signal.find_peaks``
    on ``-curvature * smooth``) is at least ``depth`` too, so a uniformly concave ring (a round
    hole) has none and one concavity gives one point.

    Parameters
    ----------
    ring : array_like, shape (k, 2)
        A closed ring of (x, y) points, either orientation, the first point not repeated.
    smooth : float
        Gaussian standard deviation, in arc length (the ring's units).
    depth : float
        Least ``-curvature * smooth`` of a concave point (no units: scale-free).
    hole : bool
        Whether the ring bounds a hole (the region is outside it). Fixes which turns are
        concave: the ring is oriented with the region on its left.

    Returns
    -------
    Concavities
        The resampled ring (oriented, starting at the lexicographically smallest vertex), the
        arc lengths, the perimeter, the smoothed curvature and the concave points' indices
        into the resampled ring.

    Raises
    ------
    InputError
        A ring not of shape (k, 2) with k >= 3 or not finite, a non-positive ``smooth``, a
        negative ``depth``.
    """
    r = _ring_array(ring)
    sm = _number("smooth", smooth, positive=True, expected="a positive arc length")
    dp = _number("depth", depth, low=0.0, expected="a number >= 0")
    if _signed_area(r) == 0.0:
        raise InputError("ring: expected a ring around a positive area, got one of zero area")
    return _concavities(r, sm, dp, bool(hole))
