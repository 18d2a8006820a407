"""Self-maps on the whole shape, and moving a function along one (the user-facing use of a self-map).

A symmetry's map says which *sample* goes where
(:class:`~intrinsym.symmetries.maps.SelfMap`). On the whole shape an
element (vertex or pixel) x starts where its intrinsically nearest sample s
goes, at the element of f(s), and then moves to the element y that keeps its
distances to the samples around it: with s_i = s and the samples whose cells
touch s's (its first ring, intrinsic: cells meet along the shape), r_i their
straight distances to x and t_i = f(s_i),

    y = argmin_y  sum_i (|y - t_i| - r_i)^2

(local trilateration; greedy descent over the elements' graph from f(s)'s
element). Straight distances are used only within a ring of samples, where
they are the intrinsic ones to first order. A t_i outside the second ring of
f(s) (a seam of the map) is left out, and an element with fewer than
``MIN_RING`` usable images keeps f(s)'s element. Without this step the map
on the elements is the samples' map quantised to their cells, up to about
half a spacing off on each side; the samples' own map is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .._threads import in_blocks
from ..errors import InputError

#: Fewest usable neighbour images for the trilateration (2 points leave a mirror ambiguity in the plane).
MIN_RING = 3
#: Most steps of the descent (each one element; a cell is a few elements across).
MAX_STEPS = 64


@dataclass(frozen=True, eq=False)
class DenseFrame:
    """What every map's trilateration on one shape's elements shares (built by
    :func:`~intrinsym.outputs.labels.shape_labels`; element indices are the shape's own, before the raster).

    ``positions`` (E, d) of the elements, ``near`` (E,) each one's nearest sample (-1: none),
    ``samples`` (n, d) the samples' positions, ``ring_ptr``/``ring`` the samples' first rings
    (CSR: samples whose cells share a graph edge), ``adj_ptr``/``adj`` the elements' graph (CSR),
    ``start`` (n,) the element each sample's image starts from, ``output`` (E,) each element's index
    on the output (the raster for pixels), ``of_output`` the inverse (-1 outside), and
    ``cell_ptr``/``cell`` each sample's elements (CSR).
    """

    positions: np.ndarray
    near: np.ndarray
    samples: np.ndarray
    ring_ptr: np.ndarray
    ring: np.ndarray
    adj_ptr: np.ndarray
    adj: np.ndarray
    start: np.ndarray
    output: np.ndarray
    of_output: np.ndarray
    cell_ptr: np.ndarray
    cell: np.ndarray


def dense_frame(positions, near, samples, adjacency, output, n_output, start=None) -> DenseFrame:
    """A :class:`DenseFrame` from the elements' ``positions``, nearest samples ``near``, the samples'
    ``samples`` positions, the elements' sparse ``adjacency``, each element's ``output`` index among
    ``n_output``, and optionally an element (output index) for samples whose cell is empty."""
    import scipy.sparse as sp

    near = np.ascontiguousarray(near, np.int64)
    n = len(samples)
    A = sp.csr_matrix(adjacency)
    A = ((A + A.T) != 0).tocsr()
    a, b = A.nonzero()
    cross = (near[a] >= 0) & (near[b] >= 0) & (near[a] != near[b])
    R = sp.coo_matrix((np.ones(int(cross.sum())), (near[a[cross]], near[b[cross]])), shape=(n, n)).tocsr()
    R = ((R + R.T) > 0).tocsr()
    R.sort_indices()
    of_output = np.full(n_output, -1, np.int64)
    output = np.ascontiguousarray(output, np.int64)
    of_output[output] = np.arange(len(output))
    # each sample's image starts at the element of its cell nearest to it; a sample with an empty cell at
    # ``start``'s (its nearest vertex, the pixel holding it), when that is an element
    st = np.full(n, -1, np.int64)
    if start is not None:
        given = np.asarray(start, np.int64)
        st = np.where(given >= 0, of_output[np.clip(given, 0, n_output - 1)], -1)
    X = np.asarray(positions, np.float64)
    el = np.flatnonzero(near >= 0)
    d = np.linalg.norm(X[el] - np.asarray(samples, np.float64)[near[el]], axis=1)
    order = np.lexsort((d, near[el]))
    first = np.r_[True, near[el][order][1:] != near[el][order][:-1]] if len(el) else np.zeros(0, bool)
    st[near[el][order][first]] = el[order][first]
    A.sort_indices()
    inside = np.flatnonzero(near >= 0)
    cell = inside[np.argsort(near[inside], kind="stable")]
    cell_ptr = np.r_[0, np.cumsum(np.bincount(near[inside], minlength=n))].astype(np.int64)
    # fresh copies: writable whatever the caller's arrays are (one compiled specialisation of the kernel)
    return DenseFrame(np.array(positions, np.float64), near, np.array(samples, np.float64),
                      R.indptr.astype(np.int64), R.indices.astype(np.int64), A.indptr.astype(np.int64),
                      A.indices.astype(np.int64), st, output, of_output, cell_ptr, cell.astype(np.int64))


@njit(cache=True, nogil=True)
def _ring_cost(X, P, w, t, r, m):
    c = 0.0
    for i in range(m):
        dd = 0.0
        for k in range(X.shape[1]):
            e = X[w, k] - P[t[i], k]
            dd += e * e
        e = np.sqrt(dd) - r[i]
        c += e * e
    return c


@njit(cache=True, nogil=True)
def _trilaterated(X, P, cell_ptr, cell, ring_ptr, ring, adj_ptr, adj, start, img, min_ring, max_steps, out, lo, hi):
    # cells lo..hi (sample s's elements: cell[cell_ptr[s]:cell_ptr[s + 1]]); within a cell each element's
    # descent starts where the previous one's ended, so a block of whole cells gives the same result on
    # any number of threads
    n = P.shape[0]
    stamp = np.full(n, -1, np.int64)
    most = 1
    for s in range(n):
        most = max(most, ring_ptr[s + 1] - ring_ptr[s] + 1)
    t = np.empty(most, np.int64)
    r = np.empty(most)
    src = np.empty(most, np.int64)
    for s0 in range(lo, hi):
        t0 = img[s0]
        if t0 < 0 or start[t0] < 0:
            continue
        stamp[t0] = s0  # f(s0)'s second ring: the images that may enter
        for q in range(ring_ptr[t0], ring_ptr[t0 + 1]):
            a = ring[q]
            stamp[a] = s0
            for q2 in range(ring_ptr[a], ring_ptr[a + 1]):
                stamp[ring[q2]] = s0
        m = 0
        for q in range(ring_ptr[s0] - 1, ring_ptr[s0 + 1]):
            s = s0 if q < ring_ptr[s0] else ring[q]
            if img[s] >= 0 and stamp[img[s]] == s0:
                t[m] = img[s]
                src[m] = s
                m += 1
        w = start[t0]
        for e in range(cell_ptr[s0], cell_ptr[s0 + 1]):
            v = cell[e]
            if m < min_ring:
                out[v] = start[t0]
                continue
            for i in range(m):
                dd = 0.0
                for k in range(X.shape[1]):
                    d = X[v, k] - P[src[i], k]
                    dd += d * d
                r[i] = np.sqrt(dd)
            c = _ring_cost(X, P, w, t, r, m)
            for _ in range(max_steps):
                best = c
                arg = -1
                for q in range(adj_ptr[w], adj_ptr[w + 1]):
                    u = adj[q]
                    cu = _ring_cost(X, P, u, t, r, m)
                    if cu < best:
                        best = cu
                        arg = u
                if arg < 0:
                    break
                w = arg
                c = best
            out[v] = w


def _sample_elements(result, labels) -> np.ndarray:
    """The element of each sample: its nearest vertex (meshes) or the pixel holding it (regions)."""
    if labels.element == "vertex":
        return np.asarray(result.samples.vertex, np.int64)
    P = np.asarray(result.samples.positions, np.float64)
    rows, cols = labels.grid_shape
    c = np.clip(np.rint((P[:, 0] - labels.grid_origin[0]) / labels.grid_step).astype(np.int64), 0, cols - 1)
    r = np.clip(np.rint((P[:, 1] - labels.grid_origin[1]) / labels.grid_step).astype(np.int64), 0, rows - 1)
    return r * cols + c


def dense_map(result, labels, selfmap, *, precise: bool = True) -> np.ndarray:
    """(E,) int64: each element's image under ``selfmap`` (an element index), -1 where the map does not reach.

    ``precise`` (and ``labels`` built by :func:`~intrinsym.outputs.labels.shape_labels`, which holds the
    elements' frame): the image trilaterated from the element's first ring of samples (module text);
    otherwise the element of its nearest sample's image. Both reach the same elements.
    """
    image = selfmap.image(len(result.samples.positions))
    frame = getattr(labels, "frame", None)
    if precise and frame is not None:
        out = np.full(len(frame.near), -1, np.int64)
        in_blocks(_trilaterated, len(frame.samples), frame.positions, frame.samples, frame.cell_ptr, frame.cell,
                  frame.ring_ptr, frame.ring, frame.adj_ptr, frame.adj, frame.start,
                  np.ascontiguousarray(image, np.int64), MIN_RING, MAX_STEPS, out)
        full = np.full(len(frame.of_output), -1, np.int64)
        full[frame.output] = np.where(out >= 0, frame.output[np.maximum(out, 0)], -1)
        return np.where(full >= 0, full, _cell_map(result, labels, image))
    return _cell_map(result, labels, image)


def _cell_map(result, labels, image):
    """Each element to the element of its nearest sample's image."""
    near = np.asarray(labels.nearest_sample, np.int64)
    to = np.where(near >= 0, image[np.maximum(near, 0)], -1)
    return np.where(to >= 0, _sample_elements(result, labels)[np.maximum(to, 0)], -1)


def dense_maps(result, labels) -> tuple[np.ndarray, np.ndarray]:
    """Every map of every symmetry on the whole shape, for result.npz.

    Returns ``keys`` (k, 3) int32, (scale, symmetry, map) of each, and
    ``maps`` (k, E) int32, each element's image (-1: none).
    """
    keys, maps = [], []
    for s, scale in enumerate(result.scales):
        for j, sym in enumerate(scale.symmetries):
            for m, f in enumerate(sym.maps):
                keys.append((s, j, m))
                maps.append(dense_map(result, labels, f).astype(np.int32))
    E = len(labels.nearest_sample)
    return np.array(keys, np.int32).reshape(-1, 3), (np.stack(maps) if maps else np.zeros((0, E), np.int32))


def _the_map(result, symmetry, map_index):
    try:
        s, j = (int(v) for v in symmetry)
    except (TypeError, ValueError):
        raise InputError(f"symmetry must be (scale index, symmetry index), got {symmetry!r}") from None
    if not 0 <= s < len(result.scales):
        raise InputError(f"no scale {s}: the result has {len(result.scales)} (0 to {len(result.scales) - 1})")
    syms = result.scales[s].symmetries
    if not 0 <= j < len(syms):
        raise InputError(f"no symmetry {j} in scale {s}: it has {len(syms)}")
    maps = syms[j].maps
    if not maps:
        why = "it is void" if syms[j].void else "no consistent map was found for it"
        raise InputError(f"symmetry {j} of scale {s} has no map ({why})")
    if not 0 <= int(map_index) < len(maps):
        raise InputError(f"symmetry {j} of scale {s} has {len(maps)} map(s), got map {map_index!r}")
    return maps[int(map_index)]


def transfer(result, values, symmetry, *, shape=None, map_index: int = 0, fill=np.nan) -> np.ndarray:
    """Move a function along a symmetry's self-map: ``out[x] = values[f(x)]``.

    For a reflection this is the other side's values on each side (paint one
    hand, get the other hand painted); for a symmetry of several parts,
    ``map_index`` picks one of its maps (one transposition of parts).

    Parameters
    ----------
    result : a :class:`~intrinsym.results.DetectionResult` (from
        :func:`intrinsym.detect` or :func:`intrinsym.outputs.read_result`).
    values : (n_samples, ...) per sample, or, with ``shape``, (V, ...) per
        vertex of the mesh or (pixels, ...) per pixel of the region's label
        raster (``result.npz``'s ``pixel_labels`` layout); finite numbers.
    symmetry : (scale index, symmetry index) as in ``result.scales``.
    shape : the Mesh or Region2D the result was computed on, for values on
        the whole shape.
    map_index : which of the symmetry's maps (default its best, 0).
    fill : the value where the map does not reach (outside the symmetry's
        domain, or where no image was found with confidence).

    Returns
    -------
    float64 array shaped like ``values``.
    """
    f = _the_map(result, symmetry, map_index)
    try:
        vals = np.asarray(values, np.float64)
    except (TypeError, ValueError):
        raise InputError("values must be numbers, one (or one row) per sample, vertex or pixel") from None
    if vals.ndim == 0:
        raise InputError("values must be an array with one entry per sample, vertex or pixel, got a scalar")
    if not np.isfinite(vals).all():
        raise InputError(f"values must be finite, got {int((~np.isfinite(vals)).sum())} NaN or infinite entries")
    if shape is None:
        n, what = len(result.samples.positions), "samples"
        image = f.image(n)
    else:
        from .labels import shape_labels

        labels = shape_labels(shape, result)
        n, what = len(labels.nearest_sample), f"{labels.element}s"
        image = dense_map(result, labels, f)
    if len(vals) != n:
        raise InputError(f"values has {len(vals)} entries; expected one per {what[:-1]} ({n})")
    out = np.full(vals.shape, fill, np.float64)
    ok = image >= 0
    out[ok] = vals[image[ok]]
    return out
