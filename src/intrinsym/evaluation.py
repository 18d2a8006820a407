"""Scoring detected symmetries against regions known by construction."""

from __future__ import annotations

import numpy as np


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two sets of sample indices."""
    a, b = set(np.asarray(a).tolist()), set(np.asarray(b).tolist())
    return len(a & b) / len(a | b) if (a or b) else 1.0


def best_match(result, truth: np.ndarray, *, max_scale: float | None = None, include_void: bool = False):
    """The detected symmetry with the best IoU against ``truth`` (sample indices).

    Returns (iou, scale index, symmetry index); scales larger than
    ``max_scale`` are skipped when it is given.
    """
    best = (0.0, -1, -1)
    for k, sc in enumerate(result.scales):
        if max_scale is not None and sc.scale >= max_scale:
            continue
        for j, sym in enumerate(sc.symmetries):
            if sym.void and not include_void:
                continue
            v = iou(sym.samples, truth)
            if v > best[0]:
                best = (v, k, j)
    return best


def symmetric_feature_pairs(orbits) -> np.ndarray:
    """Ground-truth symmetric pairs of feature points from orbits (``.sym.info`` lines).

    Two entries: a reflection pair. One entry: a point on the axis, no
    pair. More: a rotational orbit, every two of whose points are related
    by some power of the rotation, so all of its pairs count.
    Returns (k, 2) int64 pairs of feature-point indices.
    """
    out = []
    for orbit in orbits:
        orbit = [int(v) for v in orbit]
        out += [(orbit[a], orbit[b]) for a in range(len(orbit)) for b in range(a + 1, len(orbit))]
    return np.array(out, np.int64).reshape(-1, 2)


def pair_recall(mesh, result, feature_vertices, feature_pairs, *, tolerance: float = 2.0, pairs=None) -> float:
    """Share of ground-truth symmetric feature pairs matched by a detected pair.

    A ground-truth pair of feature points (p, q) is matched when some
    detected sample pair (i, j) has i within ``tolerance`` sample spacings
    of p and j of q (or the other way round), distances measured
    intrinsically over the mesh (:func:`~intrinsym.outputs.labels.samples_within`).

    Parameters
    ----------
    mesh : the Mesh the result was computed on.
    result : its DetectionResult.
    feature_vertices : (F,) vertex index of each feature point.
    feature_pairs : (k, 2) indices into ``feature_vertices``.
    tolerance : in sample spacings h.
    pairs : (m, 2) sample pairs to score (default: all symmetric pairs Phi).
    """
    pairs = result.voting.pairs if pairs is None else pairs
    return pair_recalls(mesh, result, feature_vertices, feature_pairs, [pairs], tolerance=tolerance)[0]


def pair_recalls(mesh, result, feature_vertices, feature_pairs, pair_sets, *, tolerance: float = 2.0) -> list:
    """:func:`pair_recall` of each of several sets of sample pairs, the feature points' neighbourhoods found once."""
    from .outputs.labels import samples_within

    if len(feature_pairs) == 0:
        return [float("nan")] * len(pair_sets)
    near = samples_within(mesh, result.samples, np.asarray(feature_vertices), tolerance * result.samples.spacing)
    out = []
    for pairs in pair_sets:
        pairs = np.asarray(pairs).reshape(-1, 2)
        detected = {(int(a), int(b)) for a, b in pairs} | {(int(b), int(a)) for a, b in pairs}
        hits = sum(any((i, j) in detected for i in near[p] for j in near[q]) for p, q in np.asarray(feature_pairs))
        out.append(hits / len(feature_pairs))
    return out


def map_agreement(mesh, result, symmetry_map, pairs, *, tolerance: float = 2.0) -> float:
    """Share of sample pairs (i, j) that a dense ground-truth symmetry map confirms.

    ``symmetry_map[v]`` is the image of vertex v. Pair (i, j) agrees when
    sample j lies within ``tolerance`` sample spacings (over the mesh) of the
    image of sample i's nearest vertex.
    """
    from .outputs.labels import samples_within

    pairs = np.asarray(pairs).reshape(-1, 2)
    if len(pairs) == 0:
        return float("nan")
    images = np.asarray(symmetry_map)[np.asarray(result.samples.vertex)[pairs[:, 0]]]
    near = samples_within(mesh, result.samples, images, tolerance * result.samples.spacing)
    return float(np.mean([int(j) in s for (_, j), s in zip(pairs, near)]))
