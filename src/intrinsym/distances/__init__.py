"""Stage 3 of the pipeline: intrinsic distances between samples (paper, Sec. 3).

2D regions: the inner distance (shortest path inside the region, Ling & Jacobs
2007), exact for polygons. Meshes: geodesic distance, by exact MMP or by a
fast method (see :mod:`.geodesic3d`). The result is an n x n symmetric
matrix with zero diagonal, finite everywhere, plus ``L_X``, the largest
distance between samples (Sec. 5).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import singledispatch

import numpy as np

from .._log import logger, progress
from .._threads import using_threads
from .._resources import check_memory
from ..errors import InputError
from ..shapes import Mesh, Region2D
from . import cache as _cache
from .geodesic3d import METHODS, SYMMETRISE, GeodesicSolver

__all__ = ["DistanceMatrix", "DistanceOptions", "GeodesicSolver", "METHODS_3D", "distance_options",
           "intrinsic_distances", "make_solver", "prepared"]

DEFAULT_METHOD_3D = "fmm"
#: the 3D methods: the solvers' own, and fast marching on a copy coarsened to the sample count (:mod:`.coarse`)
METHODS_3D = METHODS + ("fmm-coarse",)
#: the solver method a 3D method runs on the full mesh (its symmetrising; bridged parts are always full)
_FULL_MESH = {"fmm-coarse": "fmm"}

#: rows computed per call to a solver: small enough for a smooth progress bar
ROW_CHUNK = 64


@dataclass(frozen=True, eq=False)
class DistanceMatrix:
    """Intrinsic distances between the samples of a shape.

    Attributes
    ----------
    matrix : (n, n) float64, symmetric, zero diagonal, finite.
    method : ``"inner"`` (2D) or the 3D method used.
    diameter : ``L_X = max matrix``, the geodesic diameter of the sample set.
    seconds : wall time spent computing (0 if it came from the cache).
    from_cache : whether the matrix was read from the on-disk cache.
    preparation : meshes: what pre-processing did
        (:meth:`~intrinsym.shapes.prepare.Preparation.describe`), else None.
    """

    matrix: np.ndarray
    method: str
    diameter: float
    seconds: float
    from_cache: bool = False
    preparation: dict | None = None

    def __post_init__(self) -> None:
        self.matrix.setflags(write=False)


def _no_distance(shape) -> InputError:
    return InputError(f"no intrinsic distance for shapes of kind {getattr(shape, 'kind', type(shape).__name__)!r}")


# Per kind of shape (its class; a point cloud registers its own): the options, the solver, the
# pre-processing, the method.

@dataclass(frozen=True)
class DistanceOptions:
    """What a kind of shape offers :func:`intrinsic_distances`: its methods (``method=``, besides
    "auto"), whether it takes pre-processing (``prepare=``), and its name in messages."""

    methods: tuple
    preprocessing: bool
    name: str


@singledispatch
def distance_options(shape) -> DistanceOptions:
    """The :class:`DistanceOptions` of ``shape``'s kind."""
    raise _no_distance(shape)


@distance_options.register
def _(shape: Region2D) -> DistanceOptions:
    return DistanceOptions(methods=("inner",), preprocessing=False, name="2D region")


@distance_options.register
def _(shape: Mesh) -> DistanceOptions:
    return DistanceOptions(methods=METHODS_3D, preprocessing=True, name="mesh")


@singledispatch
def make_solver(shape, samples, method: str | None = None, *, workers: int | None = None):
    """The distance solver for ``shape`` (precomputation done once); see ``rows``."""
    raise _no_distance(shape)


@make_solver.register
def _(shape: Region2D, samples, method: str | None = None, *, workers: int | None = None):
    if method not in (None, "auto", "inner", "exact"):
        raise InputError(f"2D regions use the exact inner distance; method {method!r} does not apply")
    from .inner2d import InnerDistanceSolver

    return InnerDistanceSolver(shape, samples.positions)


@make_solver.register
def _(shape: Mesh, samples, method: str | None = None, *, workers: int | None = None):
    m = DEFAULT_METHOD_3D if method in (None, "auto") else method
    if m == "fmm-coarse":
        from .coarse import coarse_mesh

        shape, samples = coarse_mesh(shape, samples) or (shape, samples)
    return GeodesicSolver(shape, samples, _FULL_MESH.get(m, m), workers=workers)


@singledispatch
def prepared(shape, prepare=None):
    """What :func:`intrinsic_distances` runs on for ``prepare`` (options or a
    :class:`~intrinsym.shapes.prepare.Preparation`): a mesh's pre-processing, checked (Sec. 7); None
    for a region, which refuses pre-processing options."""
    raise _no_distance(shape)


@prepared.register
def _(shape: Region2D, prepare=None):
    if prepare:
        raise InputError("pre-processing options apply to meshes; 2D regions are always one region")
    return None


@prepared.register
def _(shape: Mesh, prepare=None):
    from ..shapes.prepare import Preparation, prepare_mesh

    prep = prepare if isinstance(prepare, Preparation) else prepare_mesh(shape, **(prepare or {}))
    if prep.input_hash != shape.content_hash():
        raise InputError("the preparation given was made of another mesh; call prepare_mesh(shape) on this one")
    return prep


@singledispatch
def _method(shape, method, prep) -> tuple[str, str]:
    """The method's name (the cache's and result's) and how its rows are symmetrised."""
    raise _no_distance(shape)


@_method.register
def _(shape: Region2D, method, prep) -> tuple[str, str]:
    return "inner", "min"


@_method.register
def _(shape: Mesh, method, prep) -> tuple[str, str]:
    name = DEFAULT_METHOD_3D if method in (None, "auto") else method
    if name not in METHODS_3D:
        raise InputError(f"unknown 3D distance method {name!r}; expected one of {', '.join(METHODS_3D)}")
    if prep.voxelize:
        if method not in (None, "auto"):
            logger.warning("--method %s does not apply to a voxelised volume: its inner distance is used", method)
        name = "volume"
    return name, SYMMETRISE.get(_FULL_MESH.get(name, name), "min")


def _symmetric(rows: np.ndarray, how: str, cut_gap: float | None = None) -> np.ndarray:
    """Symmetrise and repair a full row matrix (inf between parts stays).

    ``how`` "mean": the average of the two directions, except where they differ by more than
    ``cut_gap`` (fast marching: one mean edge of the marched mesh), which takes the larger. There the
    front of one direction met itself (a cut locus) and its update combined the two sides' virtual
    sources into one nearer than either: an underestimate, by up to 3.2% of L_X on a 40K-vertex
    sphere, while the other direction is right (docs/decisions.md, "The cut locus").
    """
    D = np.array(rows, dtype=np.float64)
    if how == "mean":
        D = 0.5 * (D + D.T)
        if cut_gap is not None:
            with np.errstate(invalid="ignore"):  # inf - inf between parts
                gap = rows - rows.T  # one n x n temporary (n = 10,000: 0.8 GB), made absolute in place
                apart = np.abs(gap, out=gap) > cut_gap
            del gap
            D[apart] = np.maximum(rows[apart], rows.T[apart])
        # a one-sided inf (a source the front never left) must not poison the mean
        bad = ~np.isfinite(D)
        if bad.any():
            D[bad] = np.minimum(rows, rows.T)[bad]
    else:
        # Kirsanov's code sometimes leaves a vertex unreached (inf); the other
        # direction reaches it (NOTES.md), hence the entrywise minimum
        D = np.minimum(D, D.T)
    np.fill_diagonal(D, 0.0)
    return D


def _check_connected(D: np.ndarray) -> np.ndarray:
    if not np.isfinite(D).all():
        i, j = np.argwhere(~np.isfinite(D))[0]
        raise InputError(
            f"samples {i} and {j} are not connected on the shape (distance is infinite); "
            "the shape must be one connected piece"
        )
    return D


def _with_bridge_ends(samples, bridges):
    """The samples followed by the distinct ends of the bridges, and each bridge's two end nodes.

    Ends are extra sources (one distance row each), so an end shared by
    several bridges (the original of a vertex split into several copies) is
    one node.
    """
    from ..sampling import Samples

    face = bridges.face.ravel()
    bary = bridges.barycentric.reshape(-1, 3)
    key = np.concatenate([face[:, None].astype(np.float64), bary], axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    ends = np.asarray(inverse, np.int64).reshape(-1, 2)
    nodes = Samples(positions=np.vstack([samples.positions, bridges.positions.reshape(-1, 3)[first]]),
                    spacing=samples.spacing,
                    face=np.concatenate([samples.face, face[first]]),
                    barycentric=np.vstack([samples.barycentric, bary[first]]))
    return nodes, ends


def _compute(solver, n_rows: int, name: str) -> np.ndarray:
    rows = np.empty((n_rows, n_rows))
    try:
        with progress(n_rows, f"distances ({name})", unit="row") as bar:
            for start in range(0, n_rows, ROW_CHUNK):
                idx = np.arange(start, min(n_rows, start + ROW_CHUNK))
                rows[idx] = solver.rows(idx)
                bar.update(len(idx))
    finally:
        close = getattr(solver, "close", None)
        if close is not None:
            close()
    return rows


def intrinsic_distances(shape, samples, *, method: str | None = None, workers: int | None = None,
                        cache: bool = True, cache_dir=None, prepare=None) -> DistanceMatrix:
    """All-pairs intrinsic distances between ``samples`` of ``shape``.

    Parameters
    ----------
    shape : a Mesh or Region2D.
    samples : its :class:`~intrinsym.sampling.Samples`.
    method : 3D only: ``"fmm"`` (default), ``"fmm-coarse"`` (fast marching on a copy simplified to
        the sample count, :mod:`.coarse`), ``"exact"``, ``"heat"``.
    workers : cores to use (default: all).
    cache : read and write the on-disk cache (see :mod:`.cache`).
    cache_dir : cache folder (default :func:`~.cache.default_cache_dir`).
    prepare : meshes: pre-processing options (:data:`~intrinsym.shapes.prepare.PREPARE_DEFAULTS`:
        repair of non-manifold vertices, fusing of close parts, voxelising),
        or a :class:`~intrinsym.shapes.prepare.Preparation` of ``shape`` already made.
    """
    shape_hash = shape.content_hash()
    prep = prepared(shape, prepare)
    name, how = _method(shape, method, prep)
    described = prep.describe() if prep is not None else None
    directory = cache_dir if cache_dir is not None else _cache.default_cache_dir()
    key = _cache.cache_key(shape_hash, samples.content_hash(),
                           {"method": name, **(prep.key() if prep is not None else {})})
    if cache:
        hit = _cache.load(directory, key)
        if hit is not None and hit.shape == (len(samples), len(samples)):
            logger.info("distances read from cache %s", directory)
            return DistanceMatrix(hit, name, float(hit.max()), 0.0, from_cache=True, preparation=described)
    t0 = time.perf_counter()
    with using_threads(workers):
        D = _solved(shape, samples, name, how, prep, workers)
    D = _check_connected(D)
    seconds = time.perf_counter() - t0
    if cache:
        _cache.store(directory, key, D)
    return DistanceMatrix(D, name, float(D.max()), seconds, preparation=described)


def _solved(shape, samples, name, how, prep, workers):
    """The symmetric distance matrix of ``samples`` by method ``name`` (:func:`intrinsic_distances`)."""
    n = len(samples)
    if prep is not None and prep.voxelize:
        from .volume import VolumeSolver

        check_memory(n, 2, "the distance matrix")
        D = _symmetric(_compute(VolumeSolver(prep.volume, samples), n, name), "min")
    elif prep is not None and len(prep.bridges):
        from .bridged import bridged_distances

        nodes, ends = _with_bridge_ends(samples, prep.bridges)
        check_memory(len(nodes), 2, "the distance matrix")  # samples and bridge ends
        logger.info("%d bridges: %d extra distance sources", len(prep.bridges), len(nodes) - n)
        # bridged parts are marched at full resolution (their ends are exact points of the mesh)
        solver = GeodesicSolver(prep.mesh, nodes, _FULL_MESH.get(name, name), workers=workers)
        D_all = _symmetric(_compute(solver, len(nodes), name), how, solver.cut_gap)
        D = bridged_distances(D_all, n, ends, prep.bridges.length)
    else:
        check_memory(n, 2, "the distance matrix")  # the rows and their symmetric average
        solver = make_solver(shape, samples, name, workers=workers)
        D = _symmetric(_compute(solver, n, name), how, getattr(solver, "cut_gap", None))
    return D
