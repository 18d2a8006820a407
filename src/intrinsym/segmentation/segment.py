"""A detection's symmetry-driven segmentation of the whole shape (Sec. 7, Fig. 16-17).

:func:`segment` puts :mod:`.hierarchy`'s cores on a shape: the elements are
the mesh's vertices (faces take the label most of their corners have) or the
region's pixels, the labels are each scale's symmetries on them, enhanced
where the result was (:mod:`intrinsym.outputs.labels`). On a mesh, a count below
the finest cut's is reached by merging the finest cut's segments by normalised
cut (:mod:`.normcut`); held out, that merge of the minima-rule segments with no
symmetry scores as well (BENCHMARKS.md, the segmentation section's ablation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .hierarchy import Hierarchy, build_hierarchy, cut

__all__ = ["STILL", "Segmentation", "segment"]

#: A sample a symmetry's best map moves less than this share of the map's median displacement is held
#: still by it. Each domain also gives the connected pieces of what its map moves and of what it holds
#: still as nodes: a body's mirror moves the limbs (a node each) and holds the torso's middle. Chosen on
#: the tuning meshes (docs/decisions.md); the displacement is measured between sample positions.
STILL = 0.1


@dataclass(frozen=True, eq=False)
class Segmentation:
    """The hierarchy of a detection's segments and a cut of it into ``count`` segments.

    Attributes
    ----------
    hierarchy : the :class:`~intrinsym.segmentation.hierarchy.Hierarchy` (nodes are element indices).
    labels : (E,) int64, each element's segment, 0 .. n - 1 (-1 outside, pixels only).
    count : the count asked for (None: the finest cut the hierarchy gives); ``n_segments`` is the count
        reached (fewer when the hierarchy and the minima-rule segments offer no more cuts).
    element : ``"vertex"`` or ``"pixel"`` (pixels: the raster flattened row by row, as in ShapeLabels).
    levels : (L, E) int64, level ``l`` of the hierarchy as a segmentation: the cut by the nodes of
        levels 1 .. l + 1, with no count (row ``L - 1`` is the finest).
    face_labels : (F,) int64 for meshes (the label most of a face's corners have), else None.
    """

    hierarchy: Hierarchy
    labels: np.ndarray
    count: int | None
    n_segments: int
    element: str
    levels: np.ndarray
    face_labels: np.ndarray | None = None

    def as_json(self) -> dict:
        """result.json's ``segmentation`` entry (docs/result-format.md)."""
        return {"count": self.count, "n_segments": self.n_segments, "element": self.element,
                "levels": [int(row.max(initial=-1)) + 1 for row in self.levels], **self.hierarchy.as_dict()}


def segment(shape, result, count: int | None = None, *, labels=None, still: float = STILL,
            merge: bool = True) -> Segmentation:
    """Cut ``count`` segments covering ``shape`` from the hierarchy of ``result``'s symmetries.

    Parameters
    ----------
    shape : the Mesh or Region2D the result was computed on.
    result : its :class:`~intrinsym.results.DetectionResult`.
    count : segments wanted (an integer >= 1); None: the finest cut the hierarchy gives (its last level).
    labels : its :class:`~intrinsym.outputs.labels.ShapeLabels` when already computed.
    still : see :data:`STILL` (0: domains only).
    merge : on a mesh, a ``count`` below the finest cut's is reached by merging the finest cut's segments
        by Golovinskiy & Funkhouser's normalised cut (:func:`~intrinsym.segmentation.normcut.merge_segments`);
        False: by carving the hierarchy's nodes top-down up to ``count`` (:func:`~.hierarchy.cut`).
    """
    from ..outputs.labels import elements, shape_labels

    if count is not None and (isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1):
        raise InputError(f"count must be a whole number of segments >= 1, got {count!r}")
    lab = shape_labels(shape, result) if labels is None else labels
    el = elements(shape, result.samples, lab.grid_step)
    weights, adjacency = el.weights, el.adjacency
    per = el.of_output(lab.best)
    segs = None if lab.segments is None else el.of_output(lab.segments)
    near = np.asarray(el.of_output(lab.nearest_sample), np.int64)
    moving, row_scale = _moving_and_still(result, per, near, still)
    tree = build_hierarchy(np.vstack([per, moving]) if len(moving) else per, adjacency, weights,
                           row_scale=np.r_[np.arange(len(per)), row_scale])
    images = [None] + [_image(result, near, tree.nodes[j], *tree.source[j]) for j in range(1, len(tree.nodes))]

    def cut_of(k, level=None):
        return el.on_output(cut(tree, k, adjacency, weights, segments=segs, images=images, max_level=level), -1)

    levels = np.array([cut_of(None, lv) for lv in range(1, max(int(tree.level.max()), 1) + 1)], np.int64)
    out = levels[-1] if count is None else None
    if out is None and el.faces is not None and merge:
        # a mesh: below the finest cut (every node and minima-rule segment that can be carved), its
        # segments merged by normalised cut (docs/decisions.md, "Segmentation: the count by merging")
        finest = cut_of(el.count)
        if int(count) < int(finest.max(initial=-1)) + 1:
            out = _merged(shape, el, finest, int(count))
    if out is None:
        out = cut_of(int(count))
    n = int(out.max(initial=-1)) + 1
    faces = el.face_labels(out)
    return Segmentation(tree, out, None if count is None else int(count), n, lab.element, levels, faces)


def _merged(shape, el, finest: np.ndarray, count: int) -> np.ndarray:
    """(E,) the vertex labels ``finest`` merged down to ``count`` segments over the mesh's dual graph."""
    from .normcut import face_graph, merge_segments

    faces = el.face_labels(finest)
    group = merge_segments(faces, face_graph(shape.vertices, el.faces), count)
    label_of = np.full(int(finest.max(initial=-1)) + 1, -1, np.int64)
    label_of[:len(group)] = group
    # a segment no face has most of its corners in (a few vertices along a border) joins the merged
    # segment of a face around one of its vertices
    corners, corner_label = np.asarray(el.faces).ravel(), np.repeat(faces, 3)
    for s in np.flatnonzero(label_of < 0):
        label_of[s] = group[corner_label[np.isin(corners, np.flatnonzero(finest == s))][0]]
    return label_of[finest]


def _image(result, near, elements, scale, symmetry):
    """The elements whose nearest sample is the image of one of ``elements``' nearest samples under the
    symmetry's best map (None without a map)."""
    f = result.scales[scale].symmetries[symmetry].map
    if f is None:
        return None
    img = f.image(len(result.samples.positions))
    own = near[elements]
    to = np.unique(img[own[own >= 0]])
    to = to[to >= 0]
    return np.flatnonzero(np.isin(near, to))


def _moving_and_still(result, per, near, still):
    """Label rows (as ``per``'s) of each symmetry's moving and still parts, and the scale of each row."""
    rows, scales = [], []
    if still <= 0:
        return np.zeros((0, per.shape[1]), per.dtype), np.zeros(0, np.int64)
    P = np.asarray(result.samples.positions, np.float64)
    reached = near >= 0
    for s, scale in enumerate(result.scales):
        for k, sym in enumerate(scale.symmetries):
            f = sym.map
            if f is None or len(f.source) == 0:
                continue
            moved = np.linalg.norm(P[f.source] - P[f.target], axis=1)
            far = np.zeros(len(P), bool)
            far[f.source[moved > still * np.median(moved)]] = True
            domain = per[s] == k
            on = far[np.maximum(near, 0)] & reached
            for part in (domain & on, domain & ~on):
                rows.append(np.where(part, k, -1).astype(per.dtype))
                scales.append(s)
    return (np.array(rows, per.dtype).reshape(-1, per.shape[1]), np.array(scales, np.int64))
