"""Geodesic distances between samples of a triangle mesh (paper, Sec. 3 and 7).

Samples lie inside faces. They are first inserted into the mesh as vertices
(each face that holds samples is re-triangulated, with its own flat metric, so
the surface is unchanged); distances between samples are then distances
between vertices of this refined mesh, which every method below computes
from vertex sources:

``exact``
    MMP as implemented by Surazhsky et al. 2005 (Kirsanov's code, through
    ``tvb-gdist``): the paper's choice. Slow (seconds per source at 50K
    vertices); rows are spread over worker processes.
``fmm``
    Fast marching with point-source updates (:mod:`.fmm`) on the intrinsic
    Delaunay triangulation of the refined mesh (:mod:`.intrinsic`), compiled
    and run in parallel threads over sources; the matrix is symmetrised by
    averaging ``D`` and ``D.T``, which halves the worst error (BENCHMARKS.md), and
    by the larger of the two where they differ by more than an edge (a cut locus).
    The default: it meets the accuracy bar against ``exact`` at a fraction
    of the heat method's error.
``heat``
    The heat method (Crane et al. 2013) on the robust Laplacian of Sharp &
    Crane 2020, through ``potpourri3d``; symmetrised by averaging.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
import multiprocessing as mp

import numpy as np
from scipy.spatial import Delaunay

from .._log import logger
from ..errors import InputError
from .intrinsic import intrinsic_delaunay
from .fmm import DEFAULT_REACH, corner_incidence, fmm_distance_rows, free_vertices, opposite_edge_lengths2

METHODS = ("fmm", "exact", "heat")

#: how each method turns its row matrix into a symmetric one
SYMMETRISE = {"fmm": "mean", "heat": "mean", "exact": "min"}


def insert_points(vertices: np.ndarray, faces: np.ndarray, face: np.ndarray, bary: np.ndarray):
    """Insert surface points as new vertices, re-triangulating their faces.

    Parameters
    ----------
    vertices : (V, 3) float64. faces : (F, 3) int64.
    face : (n,) face of each point. bary : (n, 3) barycentric coordinates,
        strictly inside the face.

    Returns
    -------
    new_vertices : (V + n, 3); point i is vertex ``V + i``.
    new_faces : triangles of the refined mesh, same orientation as the input.
    point_vertex : (n,) int64 vertex id of each point.

    A face holding k points is split by a Delaunay triangulation of its three
    corners and the k points in the face's own isometric 2D frame, so the new
    triangles are as well shaped as the points allow and the surface (hence
    every geodesic distance) is exactly that of the input.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    face = np.asarray(face, np.int64)
    bary = np.asarray(bary, np.float64)
    nV = len(V)
    pts = np.einsum("ij,ijk->ik", bary, V[F[face]])
    new_V = np.vstack([V, pts])
    point_vertex = nV + np.arange(len(face), dtype=np.int64)

    keep = np.ones(len(F), bool)
    keep[face] = False
    pieces = [F[keep]]
    order = np.argsort(face, kind="stable")
    fs = face[order]
    starts = np.flatnonzero(np.r_[True, fs[1:] != fs[:-1]])
    ends = np.r_[starts[1:], len(fs)]
    single = starts[ends - starts == 1]
    # one point in a face: the 1-to-3 split, vectorised
    if len(single):
        idx = order[single]
        f = F[face[idx]]
        p = point_vertex[idx]
        pieces.append(np.stack([f[:, 0], f[:, 1], p], 1))
        pieces.append(np.stack([f[:, 1], f[:, 2], p], 1))
        pieces.append(np.stack([f[:, 2], f[:, 0], p], 1))
    for s, e in zip(starts, ends):
        if e - s == 1:
            continue
        idx = order[s:e]
        fi = face[idx[0]]
        corners = V[F[fi]]
        e1 = corners[1] - corners[0]
        e2 = corners[2] - corners[0]
        u = e1 / np.linalg.norm(e1)
        nrm = np.cross(e1, e2)
        w = np.cross(nrm / np.linalg.norm(nrm), u)
        local = np.array([[0.0, 0.0], [e1 @ u, 0.0], [e2 @ u, e2 @ w]])
        xy = np.vstack([local, bary[idx] @ local])
        tri = Delaunay(xy).simplices
        a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
        cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        tri = np.where((cross < 0)[:, None], tri[:, [0, 2, 1]], tri)
        ids = np.r_[F[fi], point_vertex[idx]]
        pieces.append(ids[tri])
    return new_V, np.vstack(pieces).astype(np.int64), point_vertex


# ---------------------------------------------------------------- backends
# Worker processes keep one backend each (a C++ solver cannot be pickled).
_WORKER: dict = {}


def _make_backend(method, V, F, targets, heat_t_coef):
    if method == "exact":
        import gdist

        V32 = np.ascontiguousarray(V, np.float64)
        F32 = np.ascontiguousarray(F, np.int32)
        t32 = np.ascontiguousarray(targets, np.int32)

        def rows(sources):
            return np.stack(
                [gdist.compute_gdist(V32, F32, np.array([s], np.int32), t32) for s in sources]
            )

        return rows
    if method == "heat":
        import potpourri3d as pp3d

        solver = pp3d.MeshHeatMethodDistanceSolver(V, F, t_coef=heat_t_coef, use_robust=True)
        return lambda sources: np.stack([solver.compute_distance(int(s))[targets] for s in sources])
    raise ValueError(method)


def _worker_init(method, V, F, targets, heat_t_coef):
    _WORKER["rows"] = _make_backend(method, V, F, targets, heat_t_coef)


def _worker_rows(sources):
    return _WORKER["rows"](sources)


class GeodesicSolver:
    """Distance rows between the samples of a mesh; keeps the precomputation.

    Parameters
    ----------
    mesh : :class:`~intrinsym.shapes.Mesh`.
    samples : :class:`~intrinsym.sampling.Samples` of that mesh.
    method : ``"fmm"`` (default), ``"exact"`` or ``"heat"``.
    workers : threads (fmm) or processes (exact, heat); default: all cores.
    heat_t_coef : time step factor of the heat method (t = coef * h^2).

    ``rows(idx)`` returns the distances from samples ``idx`` to all samples,
    so a matrix can be computed in independent pieces (later: on Dask).
    """

    def __init__(self, mesh, samples, method: str = "fmm", *, workers: int | None = None,
                 heat_t_coef: float = 1.0):
        if method not in METHODS:
            raise InputError(f"unknown 3D distance method {method!r}; expected one of {', '.join(METHODS)}")
        if samples.face is None or samples.barycentric is None:
            raise InputError("mesh samples must carry their faces and barycentric coordinates")
        self.method = method
        self.n = len(samples)
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.heat_t_coef = float(heat_t_coef)
        #: rows of both directions that differ by more than this are a cut locus (fmm only; see
        #: ``intrinsic_distances``' symmetrising): the marched mesh's mean edge length
        self.cut_gap = float(mesh.mean_edge_length) if method == "fmm" else None
        V, F, self.sample_vertex = insert_points(mesh.vertices, mesh.faces, samples.face, samples.barycentric)
        self.vertices, self.faces = V, F
        logger.debug("refined mesh: %d vertices, %d faces", len(V), len(F))
        self._pool = None
        self._local = None
        if method == "fmm":
            # fast marching runs on the intrinsic Delaunay triangulation of the
            # refined mesh: same metric, no slivers (see .intrinsic)
            self._free = free_vertices(V, F)
            faces, lengths, flips = intrinsic_delaunay(F, np.sqrt(opposite_edge_lengths2(V, F)))
            logger.debug("intrinsic Delaunay: %d flips", flips)
            self._incidence = corner_incidence(faces, lengths**2, len(V))

    def rows(self, idx) -> np.ndarray:
        """(len(idx), n) distances from the samples ``idx`` to every sample."""
        idx = np.asarray(idx, np.int64)
        sources = self.sample_vertex[idx]
        if self.method == "fmm":
            return fmm_distance_rows(*self._incidence, self._free, DEFAULT_REACH, sources,
                                     self.sample_vertex, threads=self.workers)
        # exact MMP (pygeodesic's C++) is known to assert or crash on some
        # meshes: it always runs in worker processes, so a crash is an error
        # message, not a dead run
        if self.workers == 1 and self.method != "exact":
            if self._local is None:
                self._local = _make_backend(self.method, self.vertices, self.faces, self.sample_vertex,
                                            self.heat_t_coef)
            return self._local(sources)
        if self._pool is None:
            # fork: spawn would re-import the caller's main module, which breaks
            # scripts without a __main__ guard; the children run only the C++
            # backends, never numba's thread pool, so forking is safe here
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=mp.get_context("fork"), initializer=_worker_init,
                initargs=(self.method, self.vertices, self.faces, self.sample_vertex, self.heat_t_coef))
        parts = np.array_split(sources, self.workers)
        try:
            return np.vstack(list(self._pool.map(_worker_rows, [p for p in parts if len(p)])))
        except BrokenProcessPool:
            broken, self._pool = self._pool, None
            broken.shutdown(wait=False, cancel_futures=True)
            raise InputError(f"the {self.method} geodesic code crashed on this mesh (its worker process died); "
                             "try --method fmm") from None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
