"""Colours of symmetries, shared by every output (PLY, figures, the report).

Symmetry k of a scale gets ``PALETTE[k % len(PALETTE)]`` (matplotlib's
"tab20" order, so neighbours in the list differ strongly); void symmetries
are mid grey, the rest of the shape light grey. No plotting library is
imported here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["COLOURS", "PALETTE", "REST", "VOID", "colour_index", "label_colors"]

#: tab20, dark shades first then light ones (RGB, 0-255).
PALETTE = np.array([
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
    (227, 119, 194), (188, 189, 34), (23, 190, 207), (174, 199, 232), (255, 187, 120), (152, 223, 138),
    (255, 152, 150), (197, 176, 213), (196, 156, 148), (247, 182, 210), (219, 219, 141), (158, 218, 229),
], np.uint8)
#: A void symmetry (Sec. 6: covered by too few of the scale's pairs).
VOID = np.array((128, 128, 128), np.uint8)
#: An element in no symmetry of the scale.
REST = np.array((225, 225, 225), np.uint8)


#: The colour table of :func:`colour_index`: the rest, void, then the palette.
COLOURS = np.vstack([REST, VOID, PALETTE])


def colour_index(labels: np.ndarray, void) -> np.ndarray:
    """Row of :data:`COLOURS` for each symmetry label: 0 the rest (negative), 1 void (``void[k]``),
    2 + (k mod len(PALETTE)) symmetry k."""
    labels = np.asarray(labels)
    void = np.asarray(void, bool)
    out = np.zeros(labels.shape, np.int64)
    sym = labels >= 0
    out[sym] = 2 + labels[sym] % len(PALETTE)
    if void.size:
        known = sym & (labels < void.size)
        out[known & void[np.where(known, labels, 0)]] = 1
    return out


def label_colors(labels: np.ndarray, void) -> np.ndarray:
    """(..., 3) uint8 colours of symmetry labels (negative: the rest; ``void[k]``: grey)."""
    return COLOURS[colour_index(labels, void)]
