"""Inner distance in the volume a mesh encloses, on a voxel grid (paper, Sec. 7).

For models of too many separate parts the paper "resort[s] to voxelization
and use[s] inner distance in the constructed volume". How is not said; here:

- the solid is built by :func:`intrinsym.shapes.prepare.voxel_solid`
  (surface voxels, gaps closed up to the fusing tolerance, cavities
  filled); each sample's voxel is added to it;
- the inner distance between two voxels is the shortest path through the
  solid whose steps go up to ``REACH`` = 2 voxels along each axis (49
  directions, such as (2, 1, 0) and (2, 2, 1), besides the 13 of the
  26-neighbourhood), each step its Euclidean length and allowed when the
  box of voxels it spans is solid, by Dijkstra from each sample's voxel;
- between samples x and y it is ``max(|x - y|, path(x, y))``: never shorter
  than the straight line, and still a metric (the larger of two metrics).

Grid paths are longer than the straight segments they follow where these
run between the grid's directions. In a solid box (convex, so the inner
distance is the Euclidean one; 200 samples, pairs farther apart than 0.2)
26-neighbour paths were 8.2% longer on average at 32, 48 and 64 voxels
alike; with steps of 2 voxels, 2.9%, 2.6% and 2.4%, for 2.1, 1.7 and 1.6
times the time (docs/decisions.md).
"""

from __future__ import annotations

import numpy as np

from .._log import logger
from ..errors import InputError

__all__ = ["VolumeSolver"]


def _shifted(d: int, size: int) -> tuple[slice, slice]:
    """Slices of the cells i and i + d along an axis of ``size`` cells."""
    return slice(max(0, -d), size - max(0, d)), slice(max(0, d), size - max(0, -d))


#: longest step of the grid graph, in voxels along each axis (see the module docstring)
REACH = 2


def _steps(reach: int) -> list[tuple[int, int, int]]:
    """Each undirected grid step up to ``reach`` voxels per axis once, without multiples of shorter ones."""
    r = range(-reach, reach + 1)
    return [d for d in ((a, b, c) for a in r for b in r for c in r)
            if d > (0, 0, 0) and np.gcd.reduce(np.abs(d)) == 1]


def _grid_graph(solid: np.ndarray, pitch: float, reach: int = REACH):
    """The solid's voxels joined by steps up to ``reach`` voxels, each of its Euclidean length.

    A step is an edge when every voxel of the box it spans is solid (a
    conservative line of sight: the segment between the two centres stays
    inside those voxels).
    """
    import scipy.sparse as sp

    node = np.full(solid.shape, -1, np.int64)
    node[solid] = np.arange(int(solid.sum()))
    rows, cols, w = [], [], []
    for d in _steps(reach):
        sa, sb = zip(*(_shifted(k, size) for k, size in zip(d, solid.shape)))
        a, b = node[sa], node[sb]
        ok = (a >= 0) & (b >= 0)
        lo, hi = np.minimum(d, 0), np.maximum(d, 0)
        for o in np.ndindex(*(hi - lo + 1)):
            o = np.asarray(o) + lo
            if o.any() and (o != d).any():
                ok &= solid[tuple(slice(x.start + k, x.stop + k) for x, k in zip(sa, o))]
        rows.append(a[ok])
        cols.append(b[ok])
        w.append(np.full(int(ok.sum()), pitch * float(np.linalg.norm(d))))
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
