"""Snapping symmetry domains to an over-segmentation (Sec. 7, "segmentation enhancement").

The paper merges "the segments with the corresponding symmetry clusters"
and says no more. Taken literally (each segment joins the symmetry holding
most of it), a domain whose true boundary crosses a segment far from any
crease would move to that segment's edge, as far as the segment is wide;
the raw boundary is imperfect by about a sample cell (Sec. 7: "the cluster
boundaries may be imperfect"), not by a part. So a segment is snapped only
when its disagreement is that small:

- each segment's *majority* label (most of its area, per scale) is found;
- when every element of the segment with another label lies within
  ``reach`` of the raw labels' boundary, the whole segment takes the
  majority label: the boundary moves onto the segment's edge;
- otherwise the segment keeps its raw labels: no segment boundary is near.

The cores take arrays: a label per element and scale, a segment per element,
and the elements' adjacency with its edge lengths, so mesh vertices and
region pixels share them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

__all__ = ["SNAP_REACH", "boundary_elements", "snap_labels"]

#: Reach of the snapping, in sample spacings: a raw boundary moves at most this far.
SNAP_REACH = 3.0


def boundary_elements(labels: np.ndarray, adjacency) -> np.ndarray:
    """Indices of the elements with a neighbour of another label (both sides of every boundary)."""
    A = sp.coo_matrix(adjacency)
    differ = labels[A.row] != labels[A.col]
    return np.unique(np.concatenate([A.row[differ], A.col[differ]])).astype(np.int64)


def _majority(segments: np.ndarray, labels: np.ndarray, weights: np.ndarray, n_seg: int) -> np.ndarray:
    """Each segment's label of largest weight (ties: the smaller label)."""
    lo = int(labels.min())
    width = int(labels.max()) - lo + 1
    key = segments.astype(np.int64) * width + (labels - lo)
    w = np.bincount(key, weights, minlength=n_seg * width).reshape(n_seg, width)
    return np.argmax(w, axis=1) + lo


def snap_labels(labels, segments, adjacency, *, reach: float, weights=None) -> np.ndarray:
    """Snap each scale's labels to the segments (see the module's docstring).

    Parameters
    ----------
    labels : (S, E) int, each element's symmetry per scale (any integers;
        -1 "in no symmetry" is a label like the others).
    segments : (E,) int, each element's segment, -1 for elements in none
        (never changed).
    adjacency : (E, E) sparse, symmetric, the elements' neighbours with the
        edge lengths (the distance ``reach`` is measured along it).
    reach : how far a boundary may move, in the adjacency's length units.
    weights : (E,) float, each element's area (default: all equal).

    Returns
    -------
    (S, E) array of the labels' dtype: the enhanced labels.
    """
    labels = np.atleast_2d(np.asarray(labels))
    segments = np.asarray(segments, np.int64)
    E = labels.shape[1]
    if segments.shape != (E,):
        raise ValueError(f"segments: expected shape ({E},), got {segments.shape}")
    w = np.ones(E) if weights is None else np.asarray(weights, np.float64)
    A = sp.csr_matrix(adjacency)
    inside = segments >= 0
    n_seg = int(segments.max(initial=-1)) + 1
    out = labels.copy()
    if n_seg == 0:
        return out
    seg_in = segments[inside]
    for s in range(labels.shape[0]):
        lab = labels[s]
        edge = boundary_elements(lab, A)
        if len(edge) == 0:
            continue
        near = dijkstra(A, directed=False, indices=edge, min_only=True, limit=reach) <= reach
        major = _majority(seg_in, lab[inside], w[inside], n_seg)
        minority = lab[inside] != major[seg_in]
        # a segment snaps when none of its minority elements is far from the raw boundary
        far = np.bincount(seg_in[minority & ~near[inside]], minlength=n_seg) > 0
        snap = ~far[seg_in]
        row = out[s, inside]
        row[snap] = major[seg_in[snap]]
        out[s, inside] = row
    return out
