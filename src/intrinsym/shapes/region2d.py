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
- polygon files: ``.json`` and ``.csv`` (see :func:`~intrinsym.shapes.region_io.load_region2d`).
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, Sequence

import numpy as np

from .._log import logger
from ..constants import ZERO_LENGTH_RTOL
from ..errors import InputError

__all__ = ["Region2D", "DEFAULT_SAMPLE_CAPACITY"]


def __getattr__(name: str):
    # the file readers and writers live in region_io (as the mesh's in mesh_io); their old names stay
    if name in ("load_region2d", "save_region2d", "image_mask"):
        from . import region_io

        return getattr(region_io, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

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
    #: samples when none are asked for (Sec. 7: 500 for 2D)
    default_samples: ClassVar[int] = 500
    #: what bounds the sample count (:meth:`sample_capacity`): one sample per ...
    sample_unit: ClassVar[str] = "foreground pixel"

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

        from .region_trace import _simplified_region, _trace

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
        from .region_io import image_mask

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

    def sample_points(self, m: int, rng: np.random.Generator):
        """:meth:`uniform_points`, with no face or barycentric coordinates (None, None): a region's samples
        are its points."""
        return self.uniform_points(m, rng), None, None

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
