"""Symmetry labels on the whole shape: every mesh vertex, every pixel inside a region.

The detector labels its samples (Sec. 6: each symmetry is a set of
samples). Each vertex (3D) or pixel (2D) takes the label of its nearest
sample in *intrinsic* terms: a multi-source Dijkstra over the mesh's edges
(3D) or over the 8-connected grid of pixels inside the region (2D), the
samples joined to it by straight segments inside their face or pixel. A
Euclidean nearest sample would be wrong where two parts of the shape come
close without touching (a hand resting on a hip, two legs of a silhouette):
the straight segment leaves the shape and the label jumps across. The graph
distance overestimates the geodesic (at most 8% on the 8-connected grid, by
the edge lengths' spread on a mesh), which moves the cell borders between
samples by a fraction of a sample spacing, never across a gap.

Those labels are the samples' cells: a boundary runs wherever two samples'
cells meet, up to a few spacings off the crease a person would cut at, with
specks of one symmetry inside another. The paper's segmentation enhancement
(Sec. 7) snaps them to a minima-rule over-segmentation of the shape
(:mod:`intrinsym.segmentation`); both are kept (``labels`` and
``enhanced``).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import cached_property, singledispatch

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from .._threads import default_threads
from ..errors import InputError
from ..shapes import Mesh, Region2D

__all__ = ["Elements", "ShapeLabels", "elements", "face_labels", "sample_labels", "samples_within", "shape_labels"]

logger = logging.getLogger("intrinsym")

#: Label of an element whose nearest sample is in no symmetry of the scale.
NOT_IN_SCALE = -1
#: Label of a grid pixel outside the region (2D rasters only).
OUTSIDE = -2


@dataclass(frozen=True, eq=False)
class ShapeLabels:
    """Each scale's symmetries on every element of the shape.

    Attributes
    ----------
    element : ``"vertex"`` (meshes) or ``"pixel"`` (regions).
    nearest_sample : (E,) int64, the intrinsically nearest sample of each
        element, -1 where no sample reaches it (a vertex of a mesh component
        without samples; a pixel outside the region). Pixels are the raster
        flattened row by row.
    labels : (n_scales, E) int32: the index of the element's symmetry in
        ``result.scales[s].symmetries``, :data:`NOT_IN_SCALE` or, for pixels,
        :data:`OUTSIDE`.
    grid_origin, grid_step, grid_shape : pixels only: pixel (row r, column c)
        is centred at ``grid_origin + (c, r) * grid_step``.
    segments : (E,) int32, the minima-rule over-segmentation (Sec. 7;
        :mod:`intrinsym.segmentation`), -1 outside; None when not enhanced.
    enhanced : (n_scales, E) int32, ``labels`` snapped to ``segments`` (the
        paper's segmentation enhancement); None when not enhanced.
    frame : the elements' :class:`~intrinsym.outputs.transfer.DenseFrame`, for
        precise dense maps; None when the labels were not built on the shape.
    """

    element: str
    nearest_sample: np.ndarray
    labels: np.ndarray
    grid_origin: tuple | None = None
    grid_step: float | None = None
    grid_shape: tuple | None = None
    segments: np.ndarray | None = None
    enhanced: np.ndarray | None = None
    frame: object = None

    @property
    def best(self) -> np.ndarray:
        """The labels to show: ``enhanced`` when there are, else ``labels``."""
        return self.labels if self.enhanced is None else self.enhanced

    def raster(self, scale: int, *, enhanced: bool = False) -> np.ndarray:
        """The labels of one scale as a (rows, columns) image (pixels only; ``enhanced``: the snapped ones)."""
        if self.element != "pixel":
            raise ValueError("raster() is for 2D regions; mesh labels are per vertex")
        return (self.best if enhanced else self.labels)[scale].reshape(self.grid_shape)

    def pixel_centres(self) -> np.ndarray:
        """(rows * cols, 2): the centre of every pixel of the raster, row by row (pixels only)."""
        if self.element != "pixel":
            raise ValueError("pixel_centres() is for 2D regions; mesh labels are per vertex")
        return _pixel_centres(self.grid_origin, self.grid_step, self.grid_shape)


def sample_labels(result) -> np.ndarray:
    """(n_scales, n_samples) int32: each sample's symmetry index per scale (-1: in none)."""
    n = len(result.samples.positions)
    out = np.full((len(result.scales), n), NOT_IN_SCALE, np.int32)
    for s, scale in enumerate(result.scales):
        for k, sym in enumerate(scale.symmetries):
            out[s, sym.samples] = k
    return out


def face_labels(faces: np.ndarray, vertex_labels: np.ndarray) -> np.ndarray:
    """A face's label: the one most of its corners have (the first corner's on a three-way tie).

    Colours by face keep the borders between symmetries crisp; colours by
    vertex would be blended across each border face into colours of no
    symmetry.
    """
    L = np.asarray(vertex_labels)[np.asarray(faces)]
    out = L[:, 0].copy()
    two = (L[:, 1] == L[:, 2]) & (L[:, 1] != L[:, 0])
    out[two] = L[two, 1]
    return out


def _nearest(graph, sources: np.ndarray, limit: float = np.inf) -> np.ndarray:
    """Each node's nearest node among ``sources`` (-1: none within ``limit``)."""
    if len(sources) == 0:
        return np.full(graph.shape[0], -1, np.int64)
    _, _, nearest = dijkstra(graph, directed=False, indices=sources, min_only=True, return_predecessors=True,
                             limit=limit)
    return nearest.astype(np.int64)


def _mesh_graph(mesh, samples):
    """The mesh's edges plus one node per sample (index V + s), joined to its face's corners."""
    V, F, edges = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64), mesh.edges
    n_v, n_s = len(V), len(samples.positions)
    # sample s is node n_v + s, joined to its face's corners by straight segments in the face
    s_nodes = np.repeat(n_v + np.arange(n_s), 3)
    corners = F[np.asarray(samples.face)].ravel()
    P = np.asarray(samples.positions, np.float64)
    rows = np.concatenate([edges[:, 0], s_nodes])
    cols = np.concatenate([edges[:, 1], corners])
    w = np.concatenate([np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1),
                        np.linalg.norm(np.repeat(P, 3, axis=0) - V[corners], axis=1)])
    # csgraph treats a stored 0 as no edge: coincident points get a tiny positive length
    w = np.maximum(w, 1e-12 * max(float(np.ptp(V, axis=0).max()), 1.0))
    graph = sp.coo_matrix((w, (rows, cols)), shape=(n_v + n_s, n_v + n_s)).tocsr()
    return graph, n_v, None


def _grid(region, step):
    x0, y0, x1, y1 = region.bbox
    if step is None:
        # image regions: the image's own pixels (centres at whole coordinates); polygons: 400 across
        step = 1.0 if region.pixel_count is not None else max(x1 - x0, y1 - y0) / 400.0
    ox, oy = np.floor(x0 / step) * step, np.floor(y0 / step) * step
    cols = int(np.ceil((x1 - ox) / step)) + 1
    rows = int(np.ceil((y1 - oy) / step)) + 1
    return (float(ox), float(oy)), float(step), (rows, cols)


def _pixel_centres(origin, step, grid_shape) -> np.ndarray:
    """(rows * cols, 2): the centres of a raster's pixels, row by row."""
    rows, cols = grid_shape
    cx, cy = np.meshgrid(origin[0] + step * np.arange(cols), origin[1] + step * np.arange(rows))
    return np.stack([cx.ravel(), cy.ravel()], axis=1)


def _region_graph(region, samples, step):
    """The 8-connected graph of the grid pixels inside, plus one node per sample (index n_inside + s)."""
    origin, step, (rows, cols) = _grid(region, step)
    inside = region.contains(_pixel_centres(origin, step, (rows, cols)))
    node = np.full(rows * cols, -1, np.int64)
    node[inside] = np.arange(int(inside.sum()))
    grid_node = node.reshape(rows, cols)
    r_list, c_list, w_list = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):  # 8-connected, each edge once
        a = grid_node[0:rows - dr, max(0, -dc):cols - max(0, dc)]
        b = grid_node[dr:rows, max(0, dc):cols - max(0, -dc)]
        ok = (a >= 0) & (b >= 0)
        r_list.append(a[ok])
        c_list.append(b[ok])
        w_list.append(np.full(int(ok.sum()), step * np.hypot(dr, dc)))
    n_in, P = int(inside.sum()), np.asarray(samples.positions, np.float64)
    # each sample joins the inside pixels among the 2 x 2 whose centres surround it
    c0 = np.floor((P[:, 0] - origin[0]) / step).astype(np.int64)
    r0 = np.floor((P[:, 1] - origin[1]) / step).astype(np.int64)
    for dr in (0, 1):
        for dc in (0, 1):
            rr, cc = np.clip(r0 + dr, 0, rows - 1), np.clip(c0 + dc, 0, cols - 1)
            nd = grid_node[rr, cc]
            ok = nd >= 0
            centre = np.stack([origin[0] + step * cc, origin[1] + step * rr], axis=1)
            r_list.append(n_in + np.flatnonzero(ok))
            c_list.append(nd[ok])
            w_list.append(np.maximum(np.linalg.norm(P[ok] - centre[ok], axis=1), 1e-12 * step))
    n_s = len(P)
    graph = sp.coo_matrix((np.concatenate(w_list), (np.concatenate(r_list), np.concatenate(c_list))),
                          shape=(n_in + n_s, n_in + n_s)).tocsr()
    return graph, n_in, (inside, origin, step, (rows, cols))


@dataclass(frozen=True, eq=False)
class Elements:
    """What labels cover on a shape, per kind: a mesh's vertices, or the grid pixels inside a region.

    Attributes
    ----------
    name : ``"vertex"`` or ``"pixel"`` (:attr:`ShapeLabels.element`).
    graph : sparse, the elements (0..count-1) then one node per sample, joined where they touch.
    count : the elements.
    grid : pixels only: (inside, origin, step, (rows, cols)): which raster pixels are elements.
    faces : vertices only: the mesh's faces (labels by face, :func:`face_labels`).
    """

    name: str
    graph: object
    count: int
    grid: tuple | None = None
    faces: np.ndarray | None = None
    shape: object = None

    @property
    def adjacency(self):
        """The graph between elements only."""
        return self.graph[:self.count, :self.count]

    @property
    def inside(self) -> np.ndarray | None:
        """Pixels: the raster pixels that are elements; None for vertices (all are)."""
        return None if self.grid is None else self.grid[0]

    @cached_property
    def weights(self) -> np.ndarray | None:
        """Each element's share of the area (None: all alike, as the pixels of one grid)."""
        if self.faces is None:
            return None
        from ..segmentation.minima3d import vertex_areas

        return vertex_areas(self.shape.faces, self.shape.face_areas, self.count)

    def on_output(self, a: np.ndarray | None, fill: int) -> np.ndarray | None:
        """Per-element values (last axis) on the output's elements: pixels on the whole raster, ``fill``
        outside; vertices as they are."""
        if a is None or self.grid is None:
            return a
        inside, _, _, (rows, cols) = self.grid
        out = np.full(np.shape(a)[:-1] + (rows * cols,), fill, np.asarray(a).dtype)
        out[..., inside] = a
        return out

    def of_output(self, a: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`on_output`: per-element values from the output's."""
        return a if self.grid is None else a[..., self.grid[0]]

    def face_labels(self, labels: np.ndarray) -> np.ndarray | None:
        """Vertices: a label per face (:func:`face_labels`); pixels: None."""
        return None if self.faces is None else face_labels(self.faces, labels)


@singledispatch
def elements(shape, samples, grid_step: float | None = None) -> Elements:
    """The :class:`Elements` of ``shape`` joined to ``samples`` (one dispatch per kind of shape)."""
    raise InputError(f"no labels on the whole shape for shapes of kind {getattr(shape, 'kind', type(shape).__name__)!r}")


@elements.register
def _(shape: Mesh, samples, grid_step: float | None = None) -> Elements:
    graph, n_v, _ = _mesh_graph(shape, samples)
    return Elements("vertex", graph, n_v, faces=np.asarray(shape.faces), shape=shape)


@elements.register
def _(shape: Region2D, samples, grid_step: float | None = None) -> Elements:
    graph, n_in, grid = _region_graph(shape, samples, grid_step)
    return Elements("pixel", graph, n_in, grid=grid, shape=shape)


@singledispatch
def over_segmentation(shape, el: Elements, p: dict) -> np.ndarray:
    """The minima-rule over-segmentation of the shape on its elements (Sec. 7; :mod:`intrinsym.segmentation`)."""
    raise InputError(f"no over-segmentation for shapes of kind {getattr(shape, 'kind', type(shape).__name__)!r}")


@over_segmentation.register
def _(shape: Mesh, el: Elements, p: dict) -> np.ndarray:
    from ..segmentation import minima3d

    return minima3d.mesh_segments(shape.vertices, shape.faces, radius=p.get("minima_radius", minima3d.MINIMA_RADIUS),
                                  depth=p.get("minima_depth", minima3d.MINIMA_DEPTH),
                                  min_area=p.get("minima_min_area", minima3d.MINIMA_MIN_AREA))


@over_segmentation.register
def _(shape: Region2D, el: Elements, p: dict) -> np.ndarray:
    from ..segmentation import minima2d

    inside, origin, step, grid_shape = el.grid
    segments = minima2d.region_segments(shape, origin, step, grid_shape,
                                        radius=p.get("minima_radius", minima2d.CONTOUR_SMOOTH),
                                        depth=p.get("contour_depth", minima2d.CONCAVE_DEPTH),
                                        min_area=p.get("contour_min_area", minima2d.MIN_SEGMENT_AREA))
    return segments.ravel()[inside]


def shape_labels(shape, result, *, grid_step: float | None = None, radius: float = 1.5) -> ShapeLabels:
    """Transfer each scale's symmetries from the samples to the whole shape.

    An element takes, per scale, the symmetry of the scale's intrinsically
    nearest sample when that sample lies within ``radius`` sample spacings
    (graph distance); otherwise it is in no symmetry of the scale. Nearest
    among the scale's own samples, not among all: a scale's samples are
    interleaved with others, and the nearest of all would speckle each
    symmetry with holes one sample wide.

    Parameters
    ----------
    shape : the Mesh or Region2D the result was computed on.
    result : its :class:`~intrinsym.results.DetectionResult`.
    grid_step : 2D only: pixel size in the region's coordinates (default:
        1 for regions traced from images, so the labels are the image's
        own pixels; 1/400 of the larger bounding-box side otherwise).
    radius : reach of a scale's samples, in sample spacings h.
    """
    per_sample = sample_labels(result)
    el = elements(shape, result.samples, grid_step)
    graph, n_el = el.graph, el.count
    n_s = len(result.samples.positions)

    def on_elements(source_nodes):
        # node indices of the nearest source -> sample indices, per element
        near = source_nodes[:n_el]
        return np.where(near >= 0, near - n_el, -1)

    limit = radius * float(result.samples.spacing)
    jobs = [(n_el + np.arange(n_s), np.inf)] + [(n_el + np.flatnonzero(per_sample[k] >= 0), limit)
                                                 for k in range(len(result.scales))]
    # scipy's Dijkstra releases the GIL: one search a thread (each the same as alone)
    with ThreadPoolExecutor(max_workers=min(default_threads(), len(jobs))) as pool:
        found = [on_elements(f) for f in pool.map(lambda job: _nearest(graph, *job), jobs)]
    nearest = found[0]
    labels = np.full((len(result.scales), n_el), NOT_IN_SCALE, np.int32)
    for k, near in enumerate(found[1:]):
        labels[k, near >= 0] = per_sample[k, near[near >= 0]]
    segments, enhanced = _enhance(shape, result, labels, el)
    grid = {} if el.grid is None else dict(grid_origin=el.grid[1], grid_step=el.grid[2], grid_shape=el.grid[3])
    out = ShapeLabels(el.name, el.on_output(nearest, -1), el.on_output(labels, OUTSIDE), **grid,
                      segments=el.on_output(segments, -1), enhanced=el.on_output(enhanced, OUTSIDE))
    return replace(out, frame=_frame(el, nearest, result, out))


def _frame(el: Elements, nearest, result, labels: ShapeLabels):
    """The elements' :class:`~intrinsym.outputs.transfer.DenseFrame` (every dense map's fit)."""
    from .transfer import _sample_elements, dense_frame

    if el.grid is None:
        X, output, n_out = np.asarray(el.shape.vertices, np.float64), np.arange(el.count), el.count
    else:
        inside, origin, step, (rows, cols) = el.grid
        output = np.flatnonzero(inside)
        X, n_out = _pixel_centres(origin, step, (rows, cols))[output], rows * cols
    has = el.grid is not None or hasattr(result.samples, "vertex")
    return dense_frame(X, nearest, np.asarray(result.samples.positions, np.float64), el.adjacency, output, n_out,
                       start=_sample_elements(result, labels) if has else None)


def _enhance(shape, result, labels, el: Elements):
    """The over-segmentation and the snapped labels (Sec. 7), or (None, None) when ``enhance`` is off."""
    from ..segmentation import snap

    p = getattr(result, "parameters", None) or {}
    if not p.get("enhance", True) or labels.shape[0] == 0:
        return None, None
    t = time.perf_counter()
    segments = over_segmentation(shape, el, p)
    reach = p.get("snap_reach", snap.SNAP_REACH) * float(result.samples.spacing)
    enhanced = snap.snap_labels(labels, segments, el.adjacency, reach=reach, weights=el.weights)
    logger.info("segmentation enhancement: %d minima-rule segments, %.1f%% of the labels snapped (%.1f s)",
                int(segments.max(initial=-1)) + 1, 100.0 * float(np.mean(enhanced != labels)),
                time.perf_counter() - t)
    return segments.astype(np.int32), enhanced.astype(np.int32)


def samples_within(mesh, samples, vertices: np.ndarray, radius: float) -> list[set]:
    """For each vertex, the samples within ``radius`` of it (graph distance over the mesh, as above)."""
    graph, n_v, _ = _mesh_graph(mesh, samples)
    dist = dijkstra(graph, directed=False, indices=np.asarray(vertices, np.int64), limit=radius)
    dist = np.atleast_2d(dist)[:, n_v:]
    return [set(np.flatnonzero(np.isfinite(row)).tolist()) for row in dist]
