"""Self-maps on the whole shape, and moving a function along one (the user-facing use of a self-map).

A symmetry's map says which *sample* goes where
(:class:`~intrinsym.symmetries.maps.SelfMap`). On the whole shape an
element (vertex or pixel) x in the cell of sample s goes by the map's
local isometry around s: with s_i = s and the samples whose cells touch s's
(its first ring, intrinsic: cells meet along the shape) and t_i = f(s_i),
the orthogonal Q (reflections allowed) and centroids c_s, c_t that fit
t_i ~ Q (s_i - c_s) + c_t best (Kabsch's least squares), x goes to the
element nearest to Q (x - c_s) + c_t (descent over the elements' graph from
f(s)'s element). The fit uses straight positions only within a ring of
samples, where the map is an isometry of the plane (2D) or of the tangent
plane (3D) to first order. A t_i outside the second ring of f(s) (a seam of
the map) is left out, and a cell with fewer than ``MIN_RING`` usable images
keeps f(s)'s element. Without this step the map on the elements is the
samples' map quantised to their cells, up to about half a spacing off on
each side; the samples' own map is unchanged.

A map leaves out the samples it finds no image for with confidence; most are
single samples among mapped ones, or a tip (of a leg, a handle, a nose)
beyond its last confident row. A *pocket*, a connected set of unmapped
samples (over the samples' first rings) of at most ``POCKET`` of the
samples, is filled on the whole shape from around it, wave after wave: a
pocket sample next to mapped ones goes by their local isometry (the fit
above on its mapped first ring, images outside the second ring of its
nearest neighbour's image left out) to the sample nearest the fitted image
there; with fewer than ``MIN_RING`` of them, to that neighbour's image. A
larger unmapped part (the rest of the shape beyond a limb's map, another
copy) is not a pocket and stays unmapped. Only the dense maps are filled:
the samples' map, its rows and scores are the detection's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .._threads import in_blocks
from ..errors import InputError

#: Fewest usable neighbour images for the fit (2 points leave a mirror ambiguity in the plane).
MIN_RING = 3
#: Most steps of the descent to the nearest element (each one element; a cell is a few elements across).
MAX_STEPS = 64
#: Largest pocket of unmapped samples a dense map fills from around it, as a share of the samples
#: (docs/decisions.md: "Pockets"; 0 fills none).
POCKET = 0.01


@dataclass(frozen=True, eq=False)
class DenseFrame:
    """What every map's fit on one shape's elements shares (built by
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
    # fresh copies: writable whatever the caller's arrays are (one compiled specialisation of the kernel)
    X, S = np.array(positions, np.float64), np.array(samples, np.float64)
    inside = np.flatnonzero(near >= 0)
    d = np.linalg.norm(X[inside] - S[near[inside]], axis=1)
    order = np.lexsort((d, near[inside]))
    first = np.r_[True, near[inside][order][1:] != near[inside][order][:-1]] if len(inside) else np.zeros(0, bool)
    st[near[inside][order][first]] = inside[order][first]
    A.sort_indices()
    cell = inside[np.argsort(near[inside], kind="stable")]
    cell_ptr = np.r_[0, np.cumsum(np.bincount(near[inside], minlength=n))].astype(np.int64)
    return DenseFrame(X, near, S,
                      R.indptr.astype(np.int64), R.indices.astype(np.int64), A.indptr.astype(np.int64),
                      A.indices.astype(np.int64), st, output, of_output, cell_ptr, cell.astype(np.int64))


@njit(cache=True, nogil=True, inline="always")
def _product(A, B, out, ta, tb):
    """out <- op(A) op(B) for small square matrices, op the transpose where ``ta``/``tb``."""
    d = out.shape[0]
    for i in range(d):
        for j in range(d):
            acc = 0.0
            for k in range(d):
                acc += (A[k, i] if ta else A[i, k]) * (B[j, k] if tb else B[k, j])
            out[i, j] = acc


@njit(cache=True, nogil=True)
def _orthogonal_fit(C, Q, M, V, U):
    """Q <- the orthogonal matrix nearest to C (the polar factor U V^T of C = U S V^T; d = 2 or 3): V and
    S^2 by cyclic Jacobi on C^T C, u_i = C v_i / s_i, and in 3D a missing third column u_1 x u_2 (a patch
    of a surface fits in its plane; the normal's sign is free to first order). False when C has rank
    below d - (d == 3): collinear ring points leave the reflection undetermined. Written out: with
    np.linalg.svd per cell the dense maps of the KIDS meshes took 1.7-3x as long."""
    d = C.shape[0]
    _product(C, C, M, True, False)
    for i in range(d):
        for j in range(d):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(30):
        off = 0.0
        for i in range(d):
            for j in range(i + 1, d):
                off += M[i, j] * M[i, j]
        if off <= 1e-30 * (M[0, 0] * M[0, 0] + M[d - 1, d - 1] * M[d - 1, d - 1] + 1e-300):
            break
        for p in range(d):
            for q in range(p + 1, d):
                if M[p, q] == 0.0:
                    continue
                theta = (M[q, q] - M[p, p]) / (2.0 * M[p, q])
                tt = (1.0 if theta >= 0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(tt * tt + 1.0)
                sn = tt * c
                for k in range(d):  # M <- J^T M J, V <- V J
                    mkp = M[k, p]
                    mkq = M[k, q]
                    M[k, p] = c * mkp - sn * mkq
                    M[k, q] = sn * mkp + c * mkq
                for k in range(d):
                    mpk = M[p, k]
                    mqk = M[q, k]
                    M[p, k] = c * mpk - sn * mqk
                    M[q, k] = sn * mpk + c * mqk
                for k in range(d):
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = c * vkp - sn * vkq
                    V[k, q] = sn * vkp + c * vkq
    big = 0.0
    for i in range(d):
        big = max(big, M[i, i])
    if big <= 0.0:
        return False
    rank = 0
    miss = -1
    for i in range(d):
        if M[i, i] > 1e-10 * big:
            rank += 1
            sv = np.sqrt(M[i, i])
            for k in range(d):
                acc = 0.0
                for j in range(d):
                    acc += C[k, j] * V[j, i]
                U[k, i] = acc / sv
        else:
            miss = i
    if rank < d:
        if d != 3 or rank != 2:
            return False
        a = (miss + 1) % 3
        b = (miss + 2) % 3
        U[0, miss] = U[1, a] * U[2, b] - U[2, a] * U[1, b]
        U[1, miss] = U[2, a] * U[0, b] - U[0, a] * U[2, b]
        U[2, miss] = U[0, a] * U[1, b] - U[1, a] * U[0, b]
    _product(U, V, Q, False, True)
    return True


@njit(cache=True, nogil=True, inline="always")
def _scratch(ring_ptr, d):
    """Work arrays of a ring's fit: ring members and images (a sample and its ring), centroids, matrices."""
    most = 1
    for s in range(len(ring_ptr) - 1):
        most = max(most, ring_ptr[s + 1] - ring_ptr[s] + 1)
    return (np.empty(most, np.int64), np.empty(most, np.int64), np.empty(d), np.empty(d), np.empty((d, d)),
            np.empty((d, d)), np.empty((d, d)), np.empty((d, d)), np.empty((d, d)), np.empty(d))


@njit(cache=True, nogil=True, inline="always")
def _sq(X, a, y):
    """|X[a] - y|^2."""
    c = 0.0
    for k in range(X.shape[1]):
        c += (X[a, k] - y[k]) ** 2
    return c


@njit(cache=True, nogil=True, inline="always")
def _stamp_second_ring(ring_ptr, ring, r, stamp, key):
    """stamp[x] <- key for r, its first ring and theirs."""
    stamp[r] = key
    for q in range(ring_ptr[r], ring_ptr[r + 1]):
        a = ring[q]
        stamp[a] = key
        for q2 in range(ring_ptr[a], ring_ptr[a + 1]):
            stamp[ring[q2]] = key


@njit(cache=True, nogil=True, inline="always")
def _ring_fit(P, src, t, m, cs, ct, C, Q, M, V, U):
    """Kabsch's fit of P[src[:m]] onto P[t[:m]]: centroids cs, ct and the orthogonal Q (False: none)."""
    d = P.shape[1]
    for k in range(d):
        cs[k] = 0.0
        ct[k] = 0.0
        for i in range(m):
            cs[k] += P[src[i], k] / m
            ct[k] += P[t[i], k] / m
    for j in range(d):
        for k in range(d):
            C[j, k] = 0.0
            for i in range(m):
                C[j, k] += (P[t[i], j] - ct[j]) * (P[src[i], k] - cs[k])
    return _orthogonal_fit(C, Q, M, V, U)


@njit(cache=True, nogil=True)
def _fitted(X, P, cell_ptr, cell, ring_ptr, ring, adj_ptr, adj, start, img, min_ring, max_steps, out, lo, hi):
    # cells lo..hi (sample s's elements: cell[cell_ptr[s]:cell_ptr[s + 1]]): the ring's orthogonal fit
    # y = Q (x - c_s) + c_t (Kabsch, reflections allowed), then each element of the cell to the element
    # nearest to its fitted image, by descent from where the previous one's ended (blocks of whole cells:
    # the same result on any number of threads)
    n, d = P.shape
    stamp = np.full(n, -1, np.int64)
    src, t, cs, ct, C, Q, M, V, U, y = _scratch(ring_ptr, d)
    for s0 in range(lo, hi):
        t0 = img[s0]
        if t0 < 0 or start[t0] < 0:
            continue
        _stamp_second_ring(ring_ptr, ring, t0, stamp, s0)
        m = 0
        for q in range(ring_ptr[s0] - 1, ring_ptr[s0 + 1]):
            s = s0 if q < ring_ptr[s0] else ring[q]
            if img[s] >= 0 and stamp[img[s]] == s0:
                t[m] = img[s]
                src[m] = s
                m += 1
        w = start[t0]
        fit = m >= min_ring and _ring_fit(P, src, t, m, cs, ct, C, Q, M, V, U)
        if not fit:  # too few images, or collinear ones: the cell keeps f(s0)'s element
            for e in range(cell_ptr[s0], cell_ptr[s0 + 1]):
                out[cell[e]] = w
            continue
        for e in range(cell_ptr[s0], cell_ptr[s0 + 1]):
            v = cell[e]
            for j in range(d):
                acc = ct[j]
                for k in range(d):
                    acc += Q[j, k] * (X[v, k] - cs[k])
                y[j] = acc
            c = _sq(X, w, y)
            for _ in range(max_steps):
                arg = -1
                for q in range(adj_ptr[w], adj_ptr[w + 1]):
                    u2 = adj[q]
                    cu = _sq(X, u2, y)
                    if cu < c:
                        c = cu
                        arg = u2
                if arg < 0:
                    break
                w = arg
            out[v] = w


def filled_image(image, frame: DenseFrame, pocket: float = POCKET) -> np.ndarray:
    """The samples' ``image`` (-1: unmapped) with its pockets filled from around them (module text): the
    unmapped samples in connected sets of at most ``pocket`` of the samples, over ``frame``'s rings."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    img = np.array(image, np.int64)
    n = len(img)
    un = np.flatnonzero(img < 0)
    most = int(pocket * n)
    if most < 1 or len(un) == 0 or len(un) == n:
        return img
    R = sp.csr_matrix((np.ones(len(frame.ring)), frame.ring, frame.ring_ptr), shape=(n, n))
    _, label = connected_components(R[un][:, un], directed=False)
    todo = np.zeros(n, bool)
    todo[un[np.bincount(label)[label] <= most]] = True
    if todo.any():
        _fill_pockets(frame.samples, frame.ring_ptr, frame.ring, img, todo, MIN_RING)
    return img


@njit(cache=True, nogil=True)
def _fill_pockets(P, ring_ptr, ring, img, todo, min_ring):
    # waves: each sample of ``todo`` with a mapped first-ring neighbour goes by the orthogonal fit of its
    # mapped ring (those whose images lie within the second ring of its nearest one's image r) to the
    # sample nearest to the fitted image among r's second ring; every wave reads the images as they were
    # at its start (the result does not depend on the order of the samples)
    n, d = P.shape
    stamp = np.full(n, -1, np.int64)
    new = np.full(n, -1, np.int64)
    src, t, cs, ct, C, Q, M, V, U, y = _scratch(ring_ptr, d)
    key = 0
    while True:
        for s in range(n):
            if not todo[s]:
                continue
            near = -1
            best = np.inf
            for q in range(ring_ptr[s], ring_ptr[s + 1]):
                a = ring[q]
                if img[a] >= 0:
                    dd = _sq(P, a, P[s])
                    if dd < best:
                        best = dd
                        near = a
            if near < 0:
                continue
            r = img[near]
            key += 1
            _stamp_second_ring(ring_ptr, ring, r, stamp, key)
            m = 0
            for q in range(ring_ptr[s], ring_ptr[s + 1]):
                a = ring[q]
                if img[a] >= 0 and stamp[img[a]] == key:
                    src[m] = a
                    t[m] = img[a]
                    m += 1
            for k in range(d):
                y[k] = P[r, k]
            if m >= min_ring:
                if _ring_fit(P, src, t, m, cs, ct, C, Q, M, V, U):
                    for j in range(d):
                        acc = ct[j]
                        for k in range(d):
                            acc += Q[j, k] * (P[s, k] - cs[k])
                        y[j] = acc
            pick = r
            best = np.inf
            for q in range(ring_ptr[r] - 1, ring_ptr[r + 1]):
                a = r if q < ring_ptr[r] else ring[q]
                for q2 in range(ring_ptr[a] - 1, ring_ptr[a + 1]):
                    b = a if q2 < ring_ptr[a] else ring[q2]
                    dd = _sq(P, b, y)
                    if dd < best:
                        best = dd
                        pick = b
            new[s] = pick
        made = 0
        for s in range(n):
            if new[s] >= 0:
                img[s] = new[s]
                todo[s] = False
                new[s] = -1
                made += 1
        if made == 0:
            return


def _sample_elements(result, labels) -> np.ndarray:
    """The element of each sample: its nearest vertex (meshes) or the pixel holding it (regions)."""
    if labels.element == "vertex":
        return np.asarray(result.samples.vertex, np.int64)
    P = np.asarray(result.samples.positions, np.float64)
    rows, cols = labels.grid_shape
    c = np.clip(np.rint((P[:, 0] - labels.grid_origin[0]) / labels.grid_step).astype(np.int64), 0, cols - 1)
    r = np.clip(np.rint((P[:, 1] - labels.grid_origin[1]) / labels.grid_step).astype(np.int64), 0, rows - 1)
    return r * cols + c


def dense_map(result, labels, selfmap, *, precise: bool = True, pocket: float = POCKET) -> np.ndarray:
    """(E,) int64: each element's image under ``selfmap`` (an element index), -1 where the map does not reach.

    ``precise`` (and ``labels`` built by :func:`~intrinsym.outputs.labels.shape_labels`, which holds the
    elements' frame): the image by the map's local isometry fitted on the first ring of samples around
    the element's nearest one (module text); otherwise the element of its nearest sample's image. Both
    reach the same elements. With the frame, the map's pockets of unmapped samples (at most ``pocket`` of
    the samples each; 0: none) are filled first (:func:`filled_image`).
    """
    image = selfmap.image(len(result.samples.positions))
    frame = getattr(labels, "frame", None)
    if frame is not None and pocket > 0:
        image = filled_image(image, frame, pocket)
    if precise and frame is not None:
        out = np.full(len(frame.near), -1, np.int64)
        in_blocks(_fitted, len(frame.samples), frame.positions, frame.samples, frame.cell_ptr, frame.cell,
                  frame.ring_ptr, frame.ring, frame.adj_ptr, frame.adj, frame.start,
                  np.ascontiguousarray(image, np.int64), MIN_RING, MAX_STEPS, out)
        full = np.full(len(frame.of_output), -1, np.int64)
        full[frame.output] = np.where(out >= 0, frame.output[np.maximum(out, 0)], -1)
        # the rest by their nearest sample's image (elements of no sample, as a region's outside pixels: none)
        rest = np.flatnonzero((full < 0) & (np.asarray(labels.nearest_sample) >= 0))
        full[rest] = _cell_map(result, labels, image, rest)
        return full
    return _cell_map(result, labels, image)


def _cell_map(result, labels, image, elements=None):
    """Each element (of ``elements``; default: all) to the element of its nearest sample's image."""
    near = np.asarray(labels.nearest_sample, np.int64)
    if elements is not None:
        near = near[elements]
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
