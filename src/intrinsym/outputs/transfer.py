"""Self-maps on the whole shape, and moving a function along one (the user-facing use of a self-map).

A symmetry's map says which *sample* goes where
(:class:`~intrinsym.symmetries.maps.SelfMap`). On the whole shape, an
element (vertex or pixel) goes where its intrinsically nearest sample goes:
to the element of that sample's image (a mesh sample's nearest vertex, the
pixel holding a region's sample). The error this adds is at most the
distance to the nearest sample, about half a sample spacing, on each side.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def _sample_elements(result, labels) -> np.ndarray:
    """The element of each sample: its nearest vertex (meshes) or the pixel holding it (regions)."""
    if labels.element == "vertex":
        return np.asarray(result.samples.vertex, np.int64)
    P = np.asarray(result.samples.positions, np.float64)
    rows, cols = labels.grid_shape
    c = np.clip(np.rint((P[:, 0] - labels.grid_origin[0]) / labels.grid_step).astype(np.int64), 0, cols - 1)
    r = np.clip(np.rint((P[:, 1] - labels.grid_origin[1]) / labels.grid_step).astype(np.int64), 0, rows - 1)
    return r * cols + c


def dense_map(result, labels, selfmap) -> np.ndarray:
    """(E,) int64: each element's image under ``selfmap`` (an element index), -1 where the map does not reach."""
    image = selfmap.image(len(result.samples.positions))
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
