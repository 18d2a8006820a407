"""Shapes the package builds itself, with symmetries known by construction.

They serve the demo and the tests (no data files needed). In the spirit of
the paper's Family and Ballet scenes (Fig. 1, 9): identical figures, each
mirror-symmetric, standing on a common base by one stem each, so every
figure is connected to the base the same way (no topological discrepancy,
Sec. 7 "Limitation").
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Point, box

from .region2d import Region2D


def _figure(x0: float, base_top: float):
    """One mirror-symmetric figure (axis x = x0): stem, torso, two arms, head."""
    parts = [
        box(x0 - 1.0, base_top - 0.5, x0 + 1.0, base_top + 6.0),      # stem (one leg)
        box(x0 - 2.5, base_top + 6.0, x0 + 2.5, base_top + 14.0),     # torso
        box(x0 - 9.0, base_top + 11.0, x0 + 9.0, base_top + 13.0),    # arms, stretched out
        box(x0 - 9.0, base_top + 13.0, x0 - 7.0, base_top + 17.0),    # left forearm, raised
        box(x0 + 7.0, base_top + 13.0, x0 + 9.0, base_top + 17.0),    # right forearm, raised
        Point(x0, base_top + 16.0).buffer(2.6, quad_segs=8),          # head
    ]
    return shapely.union_all(parts)


def figures_on_base(n_figures: int = 3, spacing: float = 24.0) -> Region2D:
    """A base bar with ``n_figures`` identical figures standing on it.

    Returns a :class:`Region2D` in arbitrary units (the base is about
    ``n_figures * spacing`` long and 4 high, each figure about 22 tall).
    The region has a mirror symmetry about the middle figure's axis, each
    figure has its own, and all figures are copies of one another.
    """
    if n_figures < 1:
        raise ValueError(f"need at least one figure, got {n_figures}")
    width = n_figures * spacing
    base = box(0.0, 0.0, width, 4.0)
    xs = spacing * (np.arange(n_figures) + 0.5)
    region = shapely.union_all([base] + [_figure(float(x), 4.0) for x in xs])
    region = shapely.simplify(region, 1e-9)
    outer = np.asarray(region.exterior.coords)[:-1]
    holes = [np.asarray(r.coords)[:-1] for r in region.interiors]
    return Region2D.from_polygon(outer, holes, source=f"figures_on_base(n_figures={n_figures})")
