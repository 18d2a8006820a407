"""Planar regions: the 2D shapes of the pipeline.

Sec. 3 of Xu et al. 2012 ("Overview: inner distances for 2D shapes") treats a
2D shape as a planar region enclosed by closed contours, and measures it with
the *inner distance* of Ling & Jacobs 2007 (the length of the shortest path
inside the region, :mod:`intrinsym.distances.inner2d`). A :class:`Region2D`
is that region as polygons: one outer ring and any number of holes.

Coordinates
-----------
Points are ``(x, y)``. For regions read from images ``x`` is the column and
``y`` the row, in pixels, exactly as in the file: the centre of pixel
``(row r, column c)`` is the point ``(c, r)``. Rings are oriented so that the
region is on their left in that frame: the outer ring has positive shoelace
area ("counter-clockwise"), holes negative ("clockwise"). (With ``y`` pointing
down in an image that looks clockwise on screen; only the sign matters.)

Sources
-------
- :meth:`Region2D.from_polygon`: rings given as coordinates (validated).
- :meth:`Region2D.from_mask`: a boolean image, True = foreground.
- :meth:`Region2D.from_image`: PNG, GIF, BMP; the background is the most
  frequent colour on the image border, so white-on-black (MPEG-7) and
  black-on-white (Kimia) silhouettes both load.
- polygon files: ``.json`` and ``.csv`` (see :func:`load_region2d`).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import ClassVar, Sequence

import numpy as np

from .._log import logger
from ..constants import ZERO_LENGTH_RTOL
from ..errors import InputError
from ._text import is_number

__all__ = ["Region2D", "load_region2d", "save_region2d", "DEFAULT_SAMPLE_CAPACITY"]

#: Samples a polygon that did not come from an image can hold. A polygon has
#: no natural resolution, so this is only a guard against absurd requests.
DEFAULT_SAMPLE_CAPACITY = 10**6

IMAGE_EXTENSIONS = (".png", ".gif", ".bmp")
POLYGON_EXTENSIONS = (".json", ".csv")


# ----------------------------------------------------------------------------
# ring helpers
# ----------------------------------------------------------------------------


def _signed_area(ring: np.ndarray) -> float:
    """Shoelace area of a closed ring given without its closing point."""
    x = ring[:, 0]
    y = ring[:, 1]
    # Centre first: keeps the products small for rings far from the origin.
    x = x - x.mean()
    y = y - y.mean()
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _fmt(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else str(float(v))


def _prefix(source: str | None) -> str:
    return f"{source}: " if source else ""


def _clean_ring(raw, name: str, source: str | None) -> np.ndarray:
    """Coordinates of one ring as a (k, 2) float array, duplicates removed."""
    pre = _prefix(source)
    try:
        arr = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"{pre}{name}: expected a sequence of (x, y) number pairs, got data numpy cannot read as numbers ({exc})"
        ) from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{pre}{name}: expected an array of shape (k, 2) of (x, y) points, got shape {arr.shape}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{pre}{name} point {i} is ({_fmt(arr[i, 0])}, {_fmt(arr[i, 1])}); expected finite coordinates"
        )
    if len(arr) == 0:
        raise InputError(f"{pre}{name}: has no points; expected at least 3 distinct points")
    # Duplicates are dropped exactly (not within a tolerance): near-duplicates
    # are harmless to the geometry code, and exact ones give zero-length edges.
    keep = np.ones(len(arr), dtype=bool)
    keep[1:] = np.any(arr[1:] != arr[:-1], axis=1)
    arr = arr[keep]
    while len(arr) > 1 and np.all(arr[-1] == arr[0]):
        arr = arr[:-1]
    if len(np.unique(arr, axis=0)) < 3:
        raise InputError(
            f"{pre}{name} has {len(np.unique(arr, axis=0))} distinct point(s); expected at least 3"
        )
    return arr


_LOCATION = re.compile(r"\[\s*([-+0-9.eE]+|nan|inf)\s+([-+0-9.eE]+|nan|inf)\s*\]")


def _validity_location(reason: str) -> str:
    m = _LOCATION.search(reason)
    if not m:
        return ""
    return f" at ({float(m.group(1))!r}, {float(m.group(2))!r})"


def _check_simple(ring: np.ndarray, name: str, source: str | None):
    """Shapely polygon of one ring, refusing zero area and self-intersections."""
    import shapely
    from shapely.geometry import Polygon

    pre = _prefix(source)
    lo = ring.min(axis=0)
    hi = ring.max(axis=0)
    diag2 = float(np.sum((hi - lo) ** 2))
    poly = Polygon(ring)
    area = abs(_signed_area(ring))
    # A bow-tie also has zero signed area; its convex hull tells it from a
    # genuinely flat ring.
    flat = diag2 == 0.0 or poly.convex_hull.area <= ZERO_LENGTH_RTOL * diag2
    if not flat and not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        where = _validity_location(reason)
        if reason.lower().startswith(("self-intersection", "ring self-intersection")):
            raise InputError(f"{pre}{name}: polygon self-intersects{where}; expected a simple ring")
        raise InputError(f"{pre}{name}: not a valid simple polygon ({reason}); expected a simple ring")
    if flat or area <= ZERO_LENGTH_RTOL * diag2:
        raise InputError(
            f"{pre}{name} encloses zero area ({area:.3g} for a bounding-box diagonal of {math.sqrt(diag2):.3g}); "
            "expected a ring around a region of positive area"
        )
    return poly


def _oriented(ring: np.ndarray, ccw: bool) -> np.ndarray:
    if (_signed_area(ring) > 0) != ccw:
        ring = ring[::-1]
    return np.ascontiguousarray(ring, dtype=np.float64)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


# ----------------------------------------------------------------------------
# the region
# ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Region2D:
    """A planar region: an outer polygon minus polygonal holes.

    Build one with :meth:`from_polygon`, :meth:`from_mask`, :meth:`from_image`
    or :func:`load_region2d`; the constructor itself only stores (and freezes)
    already validated rings.

    Attributes
    ----------
    outer : ndarray, shape (k, 2), float64
        Outer ring, counter-clockwise (positive shoelace area), first point
        not repeated at the end. Read-only.
    holes : tuple of ndarray, each shape (k_i, 2), float64
        Hole rings, clockwise. Read-only.
    source : str or None
        Where the region came from (a file path), for messages and outputs.
    pixel_count : int or None
        Number of foreground pixels, when the region came from an image.
    """

    outer: np.ndarray
    holes: tuple[np.ndarray, ...] = ()
    source: str | None = None
    pixel_count: int | None = None

    kind: ClassVar[str] = "region2d"
    dim: ClassVar[int] = 2

    def __post_init__(self):
        outer = _readonly(self.outer)
        if outer.ndim != 2 or outer.shape[1] != 2 or len(outer) < 3:
            raise InputError(f"outer ring: expected shape (k, 2) with k >= 3, got {outer.shape}")
        holes = tuple(_readonly(h) for h in self.holes)
        for i, h in enumerate(holes):
            if h.ndim != 2 or h.shape[1] != 2 or len(h) < 3:
                raise InputError(f"hole {i}: expected shape (k, 2) with k >= 3, got {h.shape}")
        object.__setattr__(self, "outer", outer)
        object.__setattr__(self, "holes", holes)
        if self.pixel_count is not None:
            object.__setattr__(self, "pixel_count", int(self.pixel_count))

    # -- construction -------------------------------------------------------

    @classmethod
    def from_polygon(cls, outer, holes: Sequence = (), *, source: str | None = None,
                     pixel_count: int | None = None) -> "Region2D":
        """Validate rings and build a region with normalised orientation.

        Parameters
        ----------
        outer : array_like, shape (k, 2)
            Outer boundary, either orientation; a repeated closing point and
            consecutive duplicate points are dropped.
        holes : sequence of array_like, each shape (k_i, 2)
            Hole boundaries, either orientation.
        source : str, optional
            Named at the start of every error message, and kept on the region.
        pixel_count : int, optional
            Foreground pixel count, for regions traced from images.

        Returns
        -------
        Region2D

        Raises
        ------
        InputError
            Fewer than 3 distinct points, a non-finite coordinate (the ring
            and point index are named), zero area, a self-intersecting ring
            (with the location), a hole not inside the outer ring, or
            overlapping holes.
        """
        from shapely.geometry import Polygon

        pre = _prefix(source)
        o = _clean_ring(outer, "outer ring", source)
        opoly = _check_simple(o, "outer ring", source)
        hs = []
        hpolys = []
        if isinstance(holes, np.ndarray) and holes.ndim == 2:
            raise InputError(f"{pre}holes: expected a sequence of rings, got one array of shape {holes.shape}")
        for i, h in enumerate(holes):
            name = f"hole {i}"
            hr = _clean_ring(h, name, source)
            hp = _check_simple(hr, name, source)
            if not opoly.contains(hp):
                raise InputError(f"{pre}{name} is not inside the outer boundary; expected holes strictly inside it")
            for j, other in enumerate(hpolys):
                if hp.intersection(other).area > 0 or hp.within(other) or other.within(hp):
                    raise InputError(f"{pre}holes {j} and {i} overlap; expected disjoint holes")
            hs.append(hr)
            hpolys.append(hp)
        o = _oriented(o, ccw=True)
        hs = [_oriented(h, ccw=False) for h in hs]
        full = Polygon(o, hs)
        if not full.is_valid:
            import shapely

            reason = shapely.is_valid_reason(full)
            raise InputError(
                f"{pre}rings do not form a valid region ({reason.split('[')[0].strip()}"
                f"{_validity_location(reason)}); expected holes that touch neither the outer ring nor each other "
                "along a line"
            )
        return cls(outer=o, holes=tuple(hs), source=source, pixel_count=pixel_count)

    @classmethod
    def from_mask(cls, mask, *, largest_blob: bool = False, source: str | None = None,
                  simplify: float = 0.5, min_hole_area: float = 4.0) -> "Region2D":
        """Trace the region of a boolean image.

        Foreground components are 8-connected (so background is 4-connected).
        The boundary is the level-0.5 contour of the padded mask
        (:func:`skimage.measure.find_contours` with ``fully_connected="high"``,
        matching 8-connected foreground; outer ring and holes from one run,
        so they never cross), simplified with shapely's topology-preserving
        Douglas-Peucker. Where a simplified edge would cut off a foreground
        pixel centre (or run exactly through it), the contour vertex farthest
        from that edge is put back, until every foreground pixel centre lies
        strictly inside the polygon; this costs 10-20% more vertices than the
        plain simplification on MPEG-7 silhouettes.

        Parameters
        ----------
        mask : array_like of bool, shape (rows, cols)
            True = foreground.
        largest_blob : bool
            With several 8-connected foreground blobs, keep the largest (by
            pixel count) instead of refusing the image.
        source : str, optional
            For messages and :attr:`source`.
        simplify : float
            Douglas-Peucker tolerance in pixels (0 = keep every contour
            vertex). The default keeps MPEG-7 silhouettes at a few hundred
            vertices (median 200, 90th percentile 700), which the
            inner-distance solver needs to be fast. The tolerance is absolute,
            so very small shapes lose relatively more area (a 4-pixel-high bar
            about 10%); pass 0 for those.
        min_hole_area : float
            Holes (background components not connected to the image border)
            with fewer pixels than this are filled, i.e. become part of the
            region: one-pixel specks are usually noise, and every hole adds
            reflex vertices to the inner-distance graph.

        Returns
        -------
        Region2D
            With :attr:`pixel_count` = number of foreground pixels of the kept
            blob. A single foreground pixel gives a valid region: the diamond
            with corners half a pixel from its centre (area 0.5).

        Raises
        ------
        InputError
            No foreground; no background (every pixel, or every pixel inside
            the 1-pixel border ring, is foreground); several blobs without
            ``largest_blob``; bad parameters.
        """
        from scipy import ndimage

        pre = _prefix(source)
        m = np.asarray(mask)
        if m.ndim != 2:
            raise InputError(f"{pre}expected a 2D mask (rows, cols), got an array of shape {m.shape}")
        m = m.astype(bool)
        if not (isinstance(simplify, (int, float)) and math.isfinite(simplify) and simplify >= 0):
            raise InputError(f"{pre}simplify must be a finite number >= 0 (pixels), got {simplify!r}")
        if not (isinstance(min_hole_area, (int, float)) and math.isfinite(min_hole_area) and min_hole_area >= 0):
            raise InputError(f"{pre}min_hole_area must be a finite number >= 0 (pixels), got {min_hole_area!r}")
        rows, cols = m.shape
        if not m.any():
            raise InputError(f"{pre}image has no foreground pixels; expected a shape that differs from the background")
        if m.all() or (rows > 2 and cols > 2 and m[1:-1, 1:-1].all()):
            raise InputError(
                f"{pre}foreground covers the whole {cols}x{rows} image inside its border; "
                "expected background around the shape to separate it from"
            )
        labels, count = ndimage.label(m, structure=np.ones((3, 3), dtype=bool))
        if count > 1:
            if not largest_blob:
                raise InputError(
                    f"{pre}image has {count} separate foreground blobs; pass largest_blob=True "
                    "(CLI: --largest-blob) to keep the largest"
                )
            sizes = np.bincount(labels.ravel())[1:]
            keep = int(np.argmax(sizes)) + 1
            logger.info("%skept the largest of %d blobs (%d of %d foreground pixels)",
                        pre, count, int(sizes[keep - 1]), int(sizes.sum()))
            m = labels == keep
        pixel_count = int(m.sum())

        # Pad so every contour closes inside the array and the outside is one
        # background component touching the border.
        padded = np.pad(m, 1, constant_values=False)
        bg_labels, nbg = ndimage.label(~padded)  # 4-connected: complement of 8-connected
        outside = bg_labels[0, 0]
        filled = padded.copy()
        hole_sizes = np.bincount(bg_labels.ravel(), minlength=nbg + 1)
        n_small = 0
        for lab in range(1, nbg + 1):
            if lab == outside:
                continue
            if hole_sizes[lab] < min_hole_area:
                filled[bg_labels == lab] = True
                n_small += 1
        if n_small:
            logger.info("%sfilled %d hole(s) smaller than %g pixels", pre, n_small, min_hole_area)

        outer, holes = _trace(filled)
        centres = np.argwhere(m)[:, ::-1].astype(np.float64)  # (x=col, y=row)
        region = _simplified_region(outer, holes, float(simplify), centres, source, pixel_count)
        return region

    @classmethod
    def from_image(cls, path, *, largest_blob: bool = False, simplify: float = 0.5,
                   min_hole_area: float = 4.0) -> "Region2D":
        """Read a PNG, GIF or BMP silhouette.

        The background colour is the most frequent value among the pixels of
        the image border (full colour tuples; palette images are converted to
        RGBA first); every pixel of another value is foreground. Animated
        images use their first frame.

        Parameters
        ----------
        path : str or PathLike
        largest_blob, simplify, min_hole_area
            As in :meth:`from_mask`.

        Returns
        -------
        Region2D
            With ``source = str(path)``.

        Raises
        ------
        InputError
            The file cannot be read as an image (named), or the mask is
            refused by :meth:`from_mask`.
        """
        src = str(path)
        mask = image_mask(path)
        return cls.from_mask(mask, largest_blob=largest_blob, source=src, simplify=simplify,
                             min_hole_area=min_hole_area)

    # -- geometry -----------------------------------------------------------

    @property
    def rings(self) -> list[np.ndarray]:
        """All rings, outer first, each (k, 2) read-only."""
        return [self.outer, *self.holes]

    @cached_property
    def polygon(self):
        """The region as a prepared :class:`shapely.geometry.Polygon`."""
        import shapely
        from shapely.geometry import Polygon

        poly = Polygon(self.outer, list(self.holes))
        shapely.prepare(poly)
        return poly

    @cached_property
    def area(self) -> float:
        """Area of the region (outer minus holes)."""
        return float(_signed_area(self.outer) + sum(_signed_area(h) for h in self.holes))

    @cached_property
    def bbox(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)``."""
        lo = self.outer.min(axis=0)
        hi = self.outer.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @property
    def extent(self) -> float:
        """Length of the bounding-box diagonal (the scale of the shape)."""
        x0, y0, x1, y1 = self.bbox
        return float(math.hypot(x1 - x0, y1 - y0))

    @property
    def n_vertices(self) -> int:
        return int(sum(len(r) for r in self.rings))

    def contains(self, points) -> np.ndarray:
        """Which points lie in the closed region (the boundary counts as inside).

        Parameters
        ----------
        points : array_like, shape (n, 2) or (2,)

        Returns
        -------
        ndarray of bool, shape (n,) (or a scalar bool array for one point)
        """
        import shapely

        p = np.asarray(points, dtype=np.float64)
        return shapely.intersects_xy(self.polygon, p[..., 0], p[..., 1])

    def uniform_points(self, m: int, rng: np.random.Generator) -> np.ndarray:
        """``m`` points drawn i.i.d. uniformly over the area.

        Rejection sampling in the bounding box, in vectorised batches sized
        from the acceptance rate, until ``m`` points are accepted.

        Parameters
        ----------
        m : int, >= 0
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (m, 2), float64
        """
        import shapely

        m = int(m)
        if m < 0:
            raise InputError(f"number of points must be >= 0, got {m}")
        x0, y0, x1, y1 = self.bbox
        lo = np.array([x0, y0])
        span = np.array([x1 - x0, y1 - y0])
        accept = max(self.area / max(span[0] * span[1], 1e-300), 1e-6)
        out = []
        have = 0
        while have < m:
            want = m - have
            batch = int(min(max(want / accept * 1.1 + 64, 64), 4_000_000))
            cand = lo + rng.random((batch, 2)) * span
            ok = shapely.contains_xy(self.polygon, cand[:, 0], cand[:, 1])
            got = cand[ok][:want]
            out.append(got)
            have += len(got)
        if not out:
            return np.empty((0, 2), dtype=np.float64)
        return np.concatenate(out, axis=0)

    def sample_capacity(self) -> int:
        """Most samples this shape can hold.

        The foreground pixel count for regions traced from images (more
        samples than pixels would resolve nothing the image has); otherwise
        :data:`DEFAULT_SAMPLE_CAPACITY` (10**6), since a polygon has no
        resolution of its own.
        """
        return int(self.pixel_count) if self.pixel_count is not None else DEFAULT_SAMPLE_CAPACITY

    def content_hash(self) -> str:
        """sha256 hex digest of the geometry (ring lengths and float64 coordinates)."""
        h = hashlib.sha256(b"region2d")
        for r in self.rings:
            h.update(np.int64(len(r)).astype("<i8").tobytes())
            h.update(np.ascontiguousarray(r, dtype="<f8").tobytes())
        return h.hexdigest()

    def describe(self) -> dict:
        """JSON-ready summary: kind, source, n_vertices, n_holes, area, bbox (, pixel_count)."""
        d = {
            "kind": self.kind,
            "source": self.source,
            "n_vertices": self.n_vertices,
            "n_holes": len(self.holes),
            "area": float(self.area),
            "bbox": [float(v) for v in self.bbox],
        }
        if self.pixel_count is not None:
            d["pixel_count"] = int(self.pixel_count)
        return d

    def __repr__(self) -> str:
        return (f"Region2D(source={self.source!r}, n_vertices={self.n_vertices}, "
                f"n_holes={len(self.holes)}, area={self.area:.6g})")


# ----------------------------------------------------------------------------
# tracing
# ----------------------------------------------------------------------------



def image_mask(path) -> np.ndarray:
    """The foreground of an image file: every pixel unlike the border's most common colour.

    Raises :class:`InputError` when the file cannot be read as a 2D image.
    """
    from PIL import Image, UnidentifiedImageError

    src = str(path)
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("P", "PA"):
                im = im.convert("RGBA")
            elif im.mode == "1":
                im = im.convert("L")
            arr = np.array(im)
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError, EOFError) as exc:
        raise InputError(f"{src}: cannot read as an image ({type(exc).__name__}: {exc})") from None
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{src}: expected a 2D image, got pixel data of shape {arr.shape}")
    border = np.concatenate([arr[0], arr[-1], arr[:, 0], arr[:, -1]], axis=0)
    values, counts = np.unique(border, axis=0, return_counts=True)
    background = values[int(np.argmax(counts))]
    mask = np.any(arr != background, axis=-1)
    return mask


def _trace(padded: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Outer ring and hole rings of a padded, hole-filtered single-blob mask.

    All rings come from one marching-squares run, so the saddle cells are
    resolved the same way for the outer ring and the holes and the rings
    never cross. Returned in (x, y) = (col, row) of the unpadded image.
    """
    from skimage import measure

    contours = measure.find_contours(padded.astype(np.float64), 0.5, fully_connected="high")
    rings = []
    for c in contours:
        if len(c) < 4:
            continue
        ring = c[:-1, ::-1] - 1.0 if np.all(c[0] == c[-1]) else c[:, ::-1] - 1.0
        a = _signed_area(ring)
        if abs(a) > 0:
            rings.append((abs(a), ring))
    if not rings:  # pragma: no cover - a non-empty blob always has a contour
        raise InputError("could not trace any contour around the foreground")
    rings.sort(key=lambda t: -t[0])
    return rings[0][1], [r for _, r in rings[1:]]


# Marching-squares contours at level 0.5 pass at least 1/(2*sqrt(2)) pixel
# from every foreground pixel centre (at diagonal cuts), and Douglas-Peucker
# moves the boundary by at most its tolerance, so below this tolerance every
# centre stays inside.
_SAFE_TOLERANCE = 0.35


def _covered(poly, centres) -> np.ndarray:
    """Centres strictly inside: on the boundary would leave them no area around."""
    import shapely

    return shapely.contains_xy(poly, centres[:, 0], centres[:, 1])


def _ring_ok(poly, n_holes) -> bool:
    from shapely.geometry import Polygon

    return (isinstance(poly, Polygon) and not poly.is_empty and poly.is_valid
            and len(poly.interiors) == n_holes)


def _kept_masks(raw_rings, poly):
    """Which raw contour vertices a simplified polygon kept (it keeps a subset)."""
    simp = [np.asarray(poly.exterior.coords)[:-1], *[np.asarray(r.coords)[:-1] for r in poly.interiors]]
    masks = []
    for raw, sr in zip(raw_rings, simp):
        index = {tuple(p): i for i, p in enumerate(raw.tolist())}
        keep = np.zeros(len(raw), dtype=bool)
        for p in sr.tolist():
            i = index.get(tuple(p))
            if i is None:  # pragma: no cover - simplify keeps input vertices
                return None
            keep[i] = True
        masks.append(keep)
    return masks


def _refine(raw_rings, masks, lost) -> bool:
    """Put back, for each edge that cut off a pixel centre, the raw vertex farthest from it.

    Douglas-Peucker's own next split, applied only where a centre was lost,
    so the vertex count stays near that of the requested tolerance. Returns
    False when nothing could be added.
    """
    import shapely

    segs, owner = [], []
    for ri, (raw, keep) in enumerate(zip(raw_rings, masks)):
        idx = np.flatnonzero(keep)
        for k in range(len(idx)):
            i, j = idx[k], idx[(k + 1) % len(idx)]
            segs.append((raw[i], raw[j]))
            owner.append((ri, int(i), int(j)))
    tree = shapely.STRtree(shapely.linestrings(np.array(segs)))
    hit = {owner[int(e)] for e in np.atleast_1d(tree.nearest(shapely.points(lost)))}
    added = False
    for ri, i, j in hit:
        raw = raw_rings[ri]
        n = len(raw)
        chain = (np.arange(i + 1, j) if j > i else np.r_[np.arange(i + 1, n), np.arange(0, j)]).astype(int)
        if len(chain) == 0:
            continue
        a, b = raw[i], raw[j]
        d = b - a
        v = raw[chain] - a
        dist = np.abs(d[0] * v[:, 1] - d[1] * v[:, 0])
        masks[ri][chain[int(np.argmax(dist))]] = True
        added = True
    return added


def _simplified_region(outer, holes, tol, centres, source, pixel_count) -> Region2D:
    """Simplify the traced rings so that every foreground pixel centre stays strictly inside."""
    from shapely.geometry import Polygon

    raw_rings = [np.asarray(outer), *[np.asarray(h) for h in holes]]
    raw = Polygon(raw_rings[0], raw_rings[1:])
    poly = raw
    if tol > 0:
        cand = raw.simplify(tol, preserve_topology=True)
        masks = _kept_masks(raw_rings, cand) if _ring_ok(cand, len(holes)) else None
        poly = None
        for _ in range(64):
            if masks is None:
                break
            cand = Polygon(raw_rings[0][masks[0]], [r[m] for r, m in zip(raw_rings[1:], masks[1:])])
            if not _ring_ok(cand, len(holes)):
                break
            lost = ~_covered(cand, centres)
            if not lost.any():
                poly = cand
                break
            if not _refine(raw_rings, masks, centres[lost]):
                break
        if poly is None:
            # the guaranteed tolerance for the whole boundary, else none at all
            cand = raw.simplify(min(tol, _SAFE_TOLERANCE), preserve_topology=True)
            ok = _ring_ok(cand, len(holes)) and _covered(cand, centres).all()
            poly = cand if ok else raw
            logger.debug("%ssimplify tolerance %g left pixel centres outside; used %s",
                         _prefix(source), tol, min(tol, _SAFE_TOLERANCE) if ok else "none")
    o = np.asarray(poly.exterior.coords)[:-1]
    hs = [np.asarray(r.coords)[:-1] for r in poly.interiors]
    return Region2D.from_polygon(o, hs, source=source, pixel_count=pixel_count)


# ----------------------------------------------------------------------------
# polygon files
# ----------------------------------------------------------------------------


def _json_points(obj, what: str, src: str) -> np.ndarray:
    if not isinstance(obj, list):
        raise InputError(f"{src}: {what} must be a list of [x, y] points, got {type(obj).__name__}")
    for i, p in enumerate(obj):
        if (not isinstance(p, (list, tuple)) or len(p) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p)):
            raise InputError(f"{src}: {what} point {i} is {json.dumps(p)[:60]}; expected [x, y] with two numbers")
    return np.array(obj, dtype=np.float64).reshape(-1, 2)


def _read_json(path: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{src}: cannot read as UTF-8 text ({exc})") from None
    try:
        # NaN/Infinity literals are accepted here so from_polygon can name the point.
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{src}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if isinstance(data, list):
        return _json_points(data, "outer ring", src), []
    if isinstance(data, dict):
        if "outer" not in data:
            raise InputError(f"{src}: JSON object has no 'outer' key; expected {{\"outer\": [[x, y], ...], \"holes\": [...]}}")
        unknown = sorted(set(data) - {"outer", "holes"})
        if unknown:
            raise InputError(f"{src}: unknown key(s) {', '.join(map(repr, unknown))}; expected only 'outer' and 'holes'")
        outer = _json_points(data["outer"], "outer ring", src)
        holes_raw = data.get("holes", [])
        if not isinstance(holes_raw, list):
            raise InputError(f"{src}: 'holes' must be a list of rings, got {type(holes_raw).__name__}")
        holes = [_json_points(h, f"hole {i}", src) for i, h in enumerate(holes_raw)]
        return outer, holes
    raise InputError(
        f"{src}: expected a JSON list of [x, y] points or an object with 'outer' and 'holes', got {type(data).__name__}"
    )


def _read_csv(path: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{src}: cannot read as UTF-8 text ({exc})") from None
    rings: list[list[tuple[float, float]]] = []
    current: list[tuple[float, float]] = []
    seen_content = False
    for lineno, line in enumerate(io.StringIO(text), start=1):
        s = line.strip()
        if not s:
            if current:
                rings.append(current)
                current = []
            continue
        fields = next(csv.reader([s]))
        try:
            if len(fields) != 2:
                raise ValueError
            x, y = float(fields[0]), float(fields[1])
        except ValueError:
            if not seen_content and not any(is_number(f) for f in fields):
                seen_content = True  # the one optional header line
                continue
            raise InputError(f"{src}: line {lineno}: expected 'x,y' with two numbers, got {s[:60]!r}") from None
        seen_content = True
        current.append((x, y))
    if current:
        rings.append(current)
    if not rings:
        raise InputError(f"{src}: no coordinates found; expected rows of 'x,y'")
    arrs = [np.array(r, dtype=np.float64) for r in rings]
    return arrs[0], arrs[1:]


def load_region2d(path: str | os.PathLike, *, largest_blob: bool = False) -> Region2D:
    """Load a region from an image (.png .gif .bmp) or a polygon file (.json .csv).

    Polygon files:

    - ``.json``: either a list of ``[x, y]`` points (outer ring only) or
      ``{"outer": [[x, y], ...], "holes": [[[x, y], ...], ...]}``.
    - ``.csv``: one ``x,y`` row per point, an optional non-numeric header as
      the first line; rings are separated by blank lines, the first ring is
      the outer boundary and the others are holes.

    Parameters
    ----------
    path : str or PathLike
    largest_blob : bool
        For images with several foreground blobs, keep the largest.

    Returns
    -------
    Region2D
        With ``source = str(path)``.
    """
    p = Path(path)
    ext = p.suffix.lower()
    src = str(path)
    if ext in IMAGE_EXTENSIONS:
        if not p.is_file():
            raise InputError(f"{src}: no such file")
        return Region2D.from_image(p, largest_blob=largest_blob)
    if ext == ".json":
        if not p.is_file():
            raise InputError(f"{src}: no such file")
        outer, holes = _read_json(p)
    elif ext == ".csv":
        if not p.is_file():
            raise InputError(f"{src}: no such file")
        outer, holes = _read_csv(p)
    else:
        raise InputError(
            f"{src}: unknown extension {ext or '(none)'!r} for a 2D region; expected one of "
            f"{', '.join(IMAGE_EXTENSIONS + POLYGON_EXTENSIONS)}"
        )
    return Region2D.from_polygon(outer, holes, source=src)


def save_region2d(region: Region2D, path: str | os.PathLike) -> None:
    """Write a region as a polygon file (.json or .csv) that :func:`load_region2d` reads back.

    Coordinates are written with full float64 precision (``repr``), so the
    round trip is exact.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".json":
        data = {"outer": region.outer.tolist(), "holes": [h.tolist() for h in region.holes]}
        p.write_text(json.dumps(data), encoding="utf-8")
    elif ext == ".csv":
        blocks = []
        for r in region.rings:
            blocks.append("\n".join(f"{float(x)!r},{float(y)!r}" for x, y in r))
        p.write_text("x,y\n" + "\n\n".join(blocks) + "\n", encoding="utf-8")
    else:
        raise InputError(f"{p}: unknown extension {ext or '(none)'!r} for a polygon file; expected .json or .csv")
