"""Inner distance in the volume a mesh encloses, on a voxel grid (paper, Sec. 7).

For models of too many separate parts the paper "resort[s] to voxelization
and use[s] inner distance in the constructed volume". How is not said; here:

- the solid is built by :func:`intrinsym.shapes.prepare.voxel_solid`
  (surface voxels, gaps closed up to the fusing tolerance, cavities
  filled); each sample's voxel is added to it;
- the inner distance between two voxels is the shortest 26-connected path
  through the solid, each step its Euclidean length (``p``, ``p sqrt 2``,
  ``p sqrt 3``), by Dijkstra from each sample's voxel;
- between samples x and y it is ``max(|x - y|, path(x, y))``: never shorter
  than the straight line, and still a metric (the larger of two metrics).

Grid paths are longer than the straight segments they follow where these
run between the grid's 26 directions: in a solid box (convex, so the inner
distance is the Euclidean one) by 8% on average, at 32, 64 and 96 voxels
alike (docs/decisions.md); the tests bound it by 9% plus two voxel
diagonals.
"""

from __future__ import annotations

import numpy as np

from .._log import logger
from ..errors import InputError

__all__ = ["VolumeSolver"]


def _shifted(d: int, size: int) -> tuple[slice, slice]:
    """Slices of the cells i and i + d along an axis of ``size`` cells."""
    return slice(max(0, -d), size - max(0, d)), slice(max(0, d), size - max(0, -d))


def _grid_graph(solid: np.ndarray, pitch: float):
    """26-connected graph of the solid's voxels, with Euclidean step lengths."""
    import scipy.sparse as sp

    node = np.full(solid.shape, -1, np.int64)
    node[solid] = np.arange(int(solid.sum()))
    rows, cols, w = [], [], []
    steps = [(dx, dy, dz) for dx in (0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
             if (dx, dy, dz) > (0, 0, 0)]  # each undirected step once
    for dx, dy, dz in steps:
        sa, sb = zip(*(_shifted(d, size) for d, size in zip((dx, dy, dz), solid.shape)))
        a, b = node[sa], node[sb]
        ok = (a >= 0) & (b >= 0)
        rows.append(a[ok])
        cols.append(b[ok])
        w.append(np.full(int(ok.sum()), pitch * np.sqrt(dx * dx + dy * dy + dz * dz)))
    n = int(solid.sum())
    g = sp.coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return g.tocsr(), node


class VolumeSolver:
    """Inner distances in a voxelised volume (:class:`~intrinsym.shapes.prepare.Volume`) between samples.

    ``rows(idx)`` returns the distances from samples ``idx`` to all samples
    (the interface of :class:`~.geodesic3d.GeodesicSolver`).
    """

    method = "volume"

    def __init__(self, volume, samples):
        self.positions = np.asarray(samples.positions, np.float64)
        origin, pitch = np.asarray(volume.origin), float(volume.pitch)
        solid = np.array(volume.solid)
        ijk = np.clip(np.floor((self.positions - origin) / pitch).astype(np.int64), 0, np.array(solid.shape) - 1)
        # a sample's own voxel: next to a marked one (the surface was marked at p / 2)
        solid[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
        self.graph, node = _grid_graph(solid, pitch)
        self.sample_node = node[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
        self.pitch = pitch
        logger.info("volume: %d voxels of %.4g (%d x %d x %d grid)", int(solid.sum()), pitch, *solid.shape)

    def rows(self, idx) -> np.ndarray:
        from scipy.sparse.csgraph import dijkstra

        idx = np.asarray(idx, np.int64)
        d = dijkstra(self.graph, directed=False, indices=self.sample_node[idx])[:, self.sample_node]
        straight = np.linalg.norm(self.positions[idx, None, :] - self.positions[None, :, :], axis=2)
        out = np.maximum(d, straight)
        if not np.isfinite(out).all():
            # prepare_mesh checked that the solid is one piece; a sample's own voxel joins it
            raise InputError("a sample lies in a voxel apart from the solid; lower --voxel-resolution")
        return out
