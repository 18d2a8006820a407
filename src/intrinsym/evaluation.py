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
