"""Self-tuning spectral clustering (Zelnik-Manor & Perona 2004), array core: the driver.

Its steps live beside it: affinities from distances in :mod:`.affinity`, the normalised affinity
and its eigenvectors (steps 1-2) in :mod:`.eigen`, the rotation and its quality (steps 3-4) in
:mod:`.rotation`; this module chooses ``k`` and assigns the labels (steps 3-5, ``cluster_rotate.m``).

The algorithm follows L. Zelnik-Manor and P. Perona, *Self-Tuning Spectral
Clustering*, NIPS 17 (2004), and their reference Matlab/C code
(``cluster_rotate.m``, ``evecs.m``, ``evrot.cpp``, ``scale_dist.cpp``,
Zelnik-Manor 2005), which is the definition used wherever the paper is terse:

1. ``A`` with zero diagonal, ``D = diag(row sums)``,
   ``L = D^-1/2 A D^-1/2`` (``evecs.m``).
2. The ``k_max`` largest eigenvectors ``V`` of ``L``.
3. For each ``k`` from ``k_min`` to ``k_max``: ``X`` = the first ``k``
   eigenvectors, incremental as in ``cluster_rotate.m`` (``X = [Z_{k-1},
   V[:, k-1]]``: the previous rotated result plus the next eigenvector);
   ``Z = X R`` with ``R`` a product of ``k(k-1)/2`` Givens rotations of the
   *columns* of ``X``; the angles are found by the coordinate gradient
   descent of ``evrot.cpp`` on ``J = sum_ij Z_ij^2 / M_i^2``,
   ``M_i = max_j |Z_ij|`` (paper Sec. 3, eq. 3), with the analytic
   gradient of ``evqualitygrad``.
4. The alignment *quality* of ``k`` is ``evqual``'s
   ``Q = 1 - (J/n - 1)/k`` (``J`` ranges over ``[n, n k]``, so ``Q``
   over ``[1/k, 1]``; ``Q = 1`` exactly when every row of ``Z`` has one
   non-zero entry). The chosen ``k`` is the largest one whose quality is
   within ``tie_tolerance`` (``1e-3`` in ``cluster_rotate.m``) of the best.
5. ``labels_i = argmax_j Z_ij^2`` (``cluster_assign``).

Departures from the reference code, all documented where they happen:

* eigenvectors come from ARPACK (the dense Matlab branch uses a full SVD),
  to a relative residual ``eigen_tol = 1e-6``, with a check for missed
  multiplicity (a deflated run);
* the graph is split into connected components (ignoring entries of ``L``
  below ``split_tol = 1e-10``) before the eigen-solve: Lanczos cannot see
  the multiplicity of the eigenvalue 1 that a disconnected graph has, and
  affinities that underflow (``exp(-d^2/sigma^2)`` far apart) make such
  graphs common;
* isolated points (all-zero rows) are set aside and each given a cluster of
  its own; clusters are renumbered by first appearance;
* the minimisation of the same cost, with the same gradient, is made more
  reliable by two options, both on by default and both off to reproduce
  ``evrot.cpp`` exactly: a per-angle adaptive step (``adaptive_step``;
  the original's fixed step 1 converges so slowly for ``k >= 5`` that its
  stopping rule fires far from the minimum) and a second start from the
  rotation of Damle, Minden & Ying 2019 (``cpqr_start``; the better of the
  two minima is kept). On noisy block-diagonal affinities with 2-8 blocks
  (35 cases) the original settings recover the number of blocks in 19
  cases, the defaults in all 35.
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numba
import numpy as np

from .._rng import as_generator
from ._checks import _as_float, _as_int
from .affinity import gaussian_affinity, local_scales, local_scaling_affinity
from .eigen import (_components, _fix_signs, _normalize_inplace, _prepare_affinity, _spectral_embedding,
                    normalized_affinity)
from .rotation import (DEFAULT_MAX_ITER, DEFAULT_STEP, DEFAULT_STOP_TOL, _cpqr_rotation, _rotate, alignment_quality,
                       givens_rotation, rotate_eigenvectors, rotation_cost, rotation_cost_gradient)

__all__ = [
    "SpectralClustering",
    "alignment_quality",
    "gaussian_affinity",
    "givens_rotation",
    "local_scales",
    "local_scaling_affinity",
    "normalized_affinity",
    "rotate_eigenvectors",
    "rotation_cost",
    "rotation_cost_gradient",
    "self_tuning_spectral_clustering",
]

logger = logging.getLogger("intrinsym")

#: ``cluster_rotate.m``: the largest k whose quality is within this of the best.
DEFAULT_TIE_TOLERANCE = 1e-3
#: Components of at most this many points are solved with dense LAPACK.
DEFAULT_DENSE_LIMIT = 200
#: Entries of ``L`` at most this are ignored when splitting into components.
DEFAULT_SPLIT_TOL = 1e-10
#: ARPACK's relative residual tolerance (0 would mean machine precision).
DEFAULT_EIGEN_TOL = 1e-6
#: Number of clusters tried at most when ``k_max`` is not given.
DEFAULT_K_MAX = 10


# --------------------------------------------------------------------------
# the result
# --------------------------------------------------------------------------


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SpectralClustering:
    """Result of :func:`self_tuning_spectral_clustering` (arrays read-only).

    Attributes
    ----------
    labels : ndarray, shape (n,), int64
        Cluster of each point, ``0 .. k-1``, numbered by first appearance
        (point 0 is in cluster 0, the first point not in cluster 0 starts
        cluster 1, ...).
    k : int
        Number of clusters in ``labels`` (``labels.max() + 1``), isolated
        points included.
    k_rotation : int
        Number of eigenvectors of the chosen rotation (the ``k`` picked by
        the quality search, or the fixed ``k``), among the non-isolated
        points. Equals ``k - len(isolated)`` unless some rotated column won
        no point (then ``k`` is smaller).
    qualities : mapping int -> float
        ZP alignment quality ``Q = 1 - (J/n' - 1)/k`` for every ``k`` tried
        (``n'`` = number of non-isolated points); 1 is perfect, ``1/k`` the
        worst.
    costs : mapping int -> float
        The rotation cost ``J = sum_ij Z_ij^2 / max_j Z_ij^2`` of every ``k``
        tried, in ``[n', n' k]`` (``n'`` at the optimum).
    iterations : mapping int -> int
        Sweeps over all angles the descent took for every ``k`` tried.
    eigenvalues : ndarray, shape (m,)
        The ``m = k_max`` (or ``k``) largest eigenvalues of ``L``, descending.
    eigenvectors : ndarray, shape (n, m)
        Matching unit eigenvectors (zero on isolated points), signs fixed so
        the entry of largest magnitude is positive.
    rotated : ndarray, shape (n, k_rotation)
        ``Z = eigenvectors[:, :k_rotation] @ rotation`` (zero on isolated
        points); ``labels`` are its row-wise ``argmax Z_ij^2``.
    rotation : ndarray, shape (k_rotation, k_rotation)
        Orthogonal matrix of the chosen ``k`` (the incremental rotations
        composed, so it applies to the raw eigenvectors).
    isolated : ndarray, shape (n_isolated,), int64
        Points whose affinity row is all zero; each has a cluster of its own.
    n_components : int
        Connected components among non-isolated points of the graph with
        edges ``L_ij > split_tol`` (plus each point's strongest edge).
    eigen_solver : str
        ``"arpack"``, ``"lapack"`` or ``"arpack+lapack"`` (mixed over
        components); ``"lapack"`` also when ARPACK fell back (logged).
    """

    labels: np.ndarray
    k: int
    k_rotation: int
    qualities: Mapping[int, float]
    costs: Mapping[int, float]
    iterations: Mapping[int, int]
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray = field(repr=False)
    rotated: np.ndarray = field(repr=False)
    rotation: np.ndarray = field(repr=False)
    isolated: np.ndarray = field(repr=False)
    n_components: int = 1
    eigen_solver: str = "lapack"


# --------------------------------------------------------------------------
# the driver (cluster_rotate.m)
# --------------------------------------------------------------------------


def _first_appearance(raw: np.ndarray) -> np.ndarray:
    _, first, inverse = np.unique(raw, return_index=True, return_inverse=True)
    rank = np.empty(first.size, np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inverse.reshape(-1)]


def self_tuning_spectral_clustering(
    affinity,
    *,
    k: int | None = None,
    k_max: int | None = None,
    k_min: int = 2,
    tie_tolerance: float = DEFAULT_TIE_TOLERANCE,
    rng: "np.random.Generator | int | None" = None,
    symmetry_tol: float = 1e-8,
    max_iter: int = DEFAULT_MAX_ITER,
    step: float = DEFAULT_STEP,
    stop_tol: float = DEFAULT_STOP_TOL,
    adaptive_step: bool = True,
    cpqr_start: bool = True,
    dense_limit: int = DEFAULT_DENSE_LIMIT,
    split_tol: float = DEFAULT_SPLIT_TOL,
    eigen_tol: float = DEFAULT_EIGEN_TOL,
    overwrite_affinity: bool = False,
    check_affinity: bool = True,
) -> SpectralClustering:
    """Cluster by rotating eigenvectors; choose the number of clusters (ZP 2004).

    Zelnik-Manor & Perona, *Self-Tuning Spectral Clustering*, NIPS 2004,
    Sec. 3-4, as implemented by their ``cluster_rotate.m`` / ``evrot.cpp``:
    ``L = D^-1/2 A D^-1/2``; ``V`` = its ``k_max`` largest eigenvectors;
    for ``k = k_min .. k_max`` the columns of ``X = [Z_{k-1}, V[:, k-1]]``
    (``X = V[:, :k_min]`` at first) are rotated by Givens angles to minimise
    ``J = sum_ij Z_ij^2 / max_j Z_ij^2``; the quality
    ``Q_k = 1 - (J/n - 1)/k`` is compared and the LARGEST ``k`` with
    ``Q_k >= max Q - tie_tolerance`` wins; ``labels = argmax_j Z_ij^2``.

    Parameters
    ----------
    affinity : array_like, shape (n, n)
        Dense, symmetric (within ``symmetry_tol``), non-negative, finite;
        ``n >= 2``. The diagonal is ignored (set to zero) and the matrix is
        symmetrised as ``(A + A^T)/2``.
    k : int, optional
        Fixed number of clusters in ``[1, n]``: skip the search and rotate
        ``V[:, :k]`` directly (as ``cluster_rotate(A, k)`` does); ``k_max``
        and ``k_min`` are then ignored.
    k_max : int, optional
        Largest number of clusters tried, in ``[2, n]``; default
        ``min(10, n)``.
    k_min : int, default 2
        Smallest number tried, in ``[1, k_max]``. The original drops 1
        (``setdiff(group_num, 1)``). With ``k_min = 1`` note that ``Q_1 = 1``
        by definition, so one cluster wins unless some ``k >= 2`` has
        ``Q_k >= 1 - tie_tolerance``.
    tie_tolerance : float, default 1e-3
        ``cluster_rotate.m``'s ``max(Quality) - Quality <= 0.001``.
    rng : Generator, int or None
        Draws ARPACK's start vectors (:func:`intrinsym._rng.as_generator`).
        Components of at most ``dense_limit`` points use LAPACK and no
        randomness.
    symmetry_tol : float, default 1e-8
        Allowed ``|A_ij - A_ji|`` relative to ``max |A|``.
    max_iter, step, stop_tol
        The descent's sweeps (200), step (1.0) and stopping gain of the
        quality over two sweeps (1e-3), as in ``evrot.cpp``.
    adaptive_step : bool, default True
        Per-angle step doubled after an accepted step, halved after a
        rejected one; False keeps ``evrot.cpp``'s fixed step.
    cpqr_start : bool, default True
        For every ``k`` also descend from the rotation of Damle, Minden &
        Ying (2019) applied to ``V[:, :k]`` and keep the start that reaches
        the higher quality (the incremental start wins ties). False (with
        ``adaptive_step=False``) reproduces ``cluster_rotate.m``. With more
        than one numba thread these descents run in a second thread beside
        the incremental ones, with the same results.
    dense_limit : int, default 200
        Components with at most this many points are solved by LAPACK
        ``eigh``; larger ones by ARPACK ``eigsh`` (``which='LA'``), falling
        back to ``eigh`` if ARPACK does not converge.
    split_tol : float, default 1e-10
        Entries of ``L`` at most this do not connect points when the graph
        is split into components (each point keeps its strongest edge).
    eigen_tol : float, default 1e-6
        ARPACK's relative residual tolerance (``0`` = machine precision).
        Eigenvectors of well-separated eigenvalues come out far more
        accurate than this; halving the work against ``0`` on dense spectra.
    overwrite_affinity : bool, default False
        Allow a float64 C-contiguous ``affinity`` to be used as working
        memory (as scipy's ``overwrite_a``): no private n x n copy.
    check_affinity : bool, default True
        False skips the scan for non-finite, negative and asymmetric
        entries (as scipy's ``check_finite=False``), for callers that built
        the affinity themselves; the matrix is still symmetrised. A full
        scan costs about as much as one ARPACK run on a 4,500-point scale.

    Returns
    -------
    SpectralClustering

    Raises
    ------
    InputError
        Affinity not a real square array, ``n < 2``, not finite, negative
        entries, not symmetric; ``k``, ``k_max``, ``k_min`` out of range;
        bad tolerances.

    Notes
    -----
    *Eigenvectors.* ZP's paper takes the largest eigenvectors; ``evecs.m``
    uses ``eigs(L, k, 1)`` (nearest 1) for sparse input and a full SVD
    (largest ``|lambda|``) for dense input. Here the largest algebraic
    eigenvalues are used, which agrees with both except when ``L`` has
    eigenvalues near -1 (nearly bipartite graphs).

    *Components.* The graph with edges ``L_ij > split_tol`` (plus every
    point's strongest edge) is split into connected components and each is
    solved on its own: eigenvalue 1 has the multiplicity of the number of
    components, which one Lanczos run does not resolve, and affinities that
    underflow or nearly so make that multiplicity hold to machine precision
    even when ``A > 0`` is connected (measured: one ``eigsh`` run missed an
    eigenvalue in 16 of 30 seeds on 5 locally scaled Gaussian blobs). The
    entries dropped between components are at most ``split_tol`` each. The
    spectra are merged, eigenvalues rounded to 1e-10 and component order
    breaking ties. Inside a component, a deflated ARPACK run checks for a
    missed eigenvalue and adds it (Rayleigh-Ritz). With more components than
    ``k_max``, the points of the components left out have all-zero
    eigenvector rows; they count 1 in ``J`` and go to the first rotated
    column (a warning is logged).

    *Isolated points* (all-zero rows) are set aside before everything else:
    ``k``, ``k_min`` and ``k_max`` bound the clusters of the other ``n'``
    points (clamped to ``n'``), quality uses ``n'``, and each isolated point
    then gets a cluster of its own, so ``k`` of the result counts them too.
    If every point is isolated, every point is its own cluster.

    *Minimisation.* ``J`` is not convex and the original's descent is slow
    (fixed step 1 on ``dJ/(n k)``) and stops early; ``adaptive_step`` and
    ``cpqr_start`` change how well ``J`` is minimised, not what ``J``,
    ``Q`` or the choice of ``k`` are.

    *Labels* are renumbered by first appearance; a rotated column that wins
    no point leaves no label, so ``k`` can be below ``k_rotation``.
    """
    a = _prepare_affinity(affinity, _as_float(symmetry_tol, "symmetry_tol", nonneg=True),
                          overwrite=bool(overwrite_affinity), check=bool(check_affinity))
    n = a.shape[0]
    if k is not None:
        k_fixed = _as_int(k, "k", 1, n)
    else:
        k_fixed = None
        k_max = min(DEFAULT_K_MAX, n) if k_max is None else _as_int(k_max, "k_max", 2, n)
        k_min = _as_int(k_min, "k_min", 1, k_max)
    tie = _as_float(tie_tolerance, "tie_tolerance", nonneg=True)
    max_iter = _as_int(max_iter, "max_iter", 0)
    step = _as_float(step, "step", positive=True)
    stop_tol = _as_float(stop_tol, "stop_tol", nonneg=True)
    dense_limit = _as_int(dense_limit, "dense_limit", 1)
    split_tol = _as_float(split_tol, "split_tol", nonneg=True)
    eigen_tol = _as_float(eigen_tol, "eigen_tol", nonneg=True)
    gen = as_generator(rng)

    deg = _normalize_inplace(a)
    lap = a  # the copy is now L
    isolated = np.flatnonzero(deg <= 0)
    active = deg > 0
    n_act = int(active.sum())

    if n_act == 0:  # every point isolated: each its own cluster
        logger.warning("affinity has no non-zero entry: every point is its own cluster")
        labels = np.arange(n, dtype=np.int64)
        return SpectralClustering(
            labels=_frozen(labels), k=n, k_rotation=0,
            qualities=MappingProxyType({}), costs=MappingProxyType({}), iterations=MappingProxyType({}),
            eigenvalues=_frozen(np.zeros(0)), eigenvectors=_frozen(np.zeros((n, 0))),
            rotated=_frozen(np.zeros((n, 0))), rotation=_frozen(np.zeros((0, 0))),
            isolated=_frozen(isolated.astype(np.int64)), n_components=0, eigen_solver="none",
        )
    if isolated.size:
        logger.info("%d isolated point(s) (all-zero affinity rows) get clusters of their own", isolated.size)

    if k_fixed is not None:
        k_lo = k_hi = min(k_fixed, n_act)
    else:
        k_hi = min(k_max, n_act)
        k_lo = min(k_min, k_hi)
    if k_hi < (k_fixed if k_fixed is not None else k_max):
        logger.info("only %d non-isolated points: at most %d clusters tried", n_act, k_hi)

    comp, n_comp = _components(lap, active, split_tol)
    if n_comp > k_hi:
        logger.warning(
            "graph has %d connected components but at most %d clusters are tried; "
            "the points of components left out of the eigenvectors join the first cluster",
            n_comp, k_hi,
        )
    w, v, solver = _spectral_embedding(lap, comp, n_comp, k_hi, gen, dense_limit, eigen_tol)
    del lap, a
    v = _fix_signs(v)
    v_full = np.ascontiguousarray(v[active])
    # points of components left out of the eigenvectors have all-zero rows; the
    # rotation cost divides by each row's largest entry, so rotate the others only
    nonzero = np.any(v_full != 0, axis=1)
    v_act = np.ascontiguousarray(v_full[nonzero])

    qualities: dict[int, float] = {}
    costs: dict[int, float] = {}
    iterations: dict[int, int] = {}
    rotated_k: dict[int, np.ndarray] = {}
    rotation_k: dict[int, np.ndarray] = {}
    def cpqr_descent(kk):
        r0 = _cpqr_rotation(v_act[:, :kk])
        return r0, _rotate(np.ascontiguousarray(v_act[:, :kk] @ r0), max_iter, step, stop_tol, adaptive_step)

    # The CPQR starts depend on V only, not on the incremental chain: their
    # descents run ahead in a second thread (the descent releases the GIL)
    # while the chain descends in this one, and the chain waits for k's
    # before it picks k's winner, the start of k + 1. The same results as
    # one after the other in about half the time on two cores.
    cpqr_ks = list(range(max(k_lo, 2), k_hi + 1)) if cpqr_start else []
    pool = ThreadPoolExecutor(max_workers=1) if len(cpqr_ks) > 1 and numba.get_num_threads() > 1 else None
    ahead = {}
    try:
        if pool is not None:
            ahead = {kk: pool.submit(cpqr_descent, kk) for kk in cpqr_ks}
        for kk in range(k_lo, k_hi + 1):
            if kk == k_lo:
                x = v_act[:, :kk]
                embed = np.eye(kk)
            else:  # cluster_rotate.m: Vcurr = [Vr{g-1}, V(:, group_num(g))]
                x = np.column_stack([rotated_k[kk - 1], v_act[:, kk - 1]])
                embed = np.eye(kk)
                embed[: kk - 1, : kk - 1] = rotation_k[kk - 1]
            res = _rotate(np.ascontiguousarray(x), max_iter, step, stop_tol, adaptive_step)
            rot = embed @ res.rotation  # applies to v_act[:, :kk]
            if kk in cpqr_ks:
                r0, res2 = ahead[kk].result() if kk in ahead else cpqr_descent(kk)
                if res2.quality > res.quality:  # the incremental start wins ties
                    res = res2
                    rot = r0 @ res2.rotation
            rotated_k[kk] = res.rotated
            rotation_k[kk] = rot
            qualities[kk] = res.quality
            costs[kk] = res.cost
            iterations[kk] = res.iterations
    finally:
        if pool is not None:
            for f in ahead.values():  # after an error: no descent left running
                f.cancel()
            pool.shutdown()

    best = max(qualities.values())
    chosen = max(kk for kk, q in qualities.items() if best - q <= tie)
    z_act = np.zeros((len(v_full), chosen))
    z_act[nonzero] = rotated_k[chosen]
    zero_rows = ~nonzero
    if zero_rows.any():
        logger.warning("%d point(s) have all-zero eigenvector rows; they join the first cluster", int(zero_rows.sum()))

    raw = np.empty(n, np.int64)
    raw[active] = np.argmax(z_act * z_act, axis=1)
    raw[isolated] = chosen + np.arange(isolated.size)
    labels = _first_appearance(raw)
    rotated = np.zeros((n, chosen))
    rotated[active] = z_act
    eigvecs = v
    return SpectralClustering(
        labels=_frozen(labels),
        k=int(labels.max()) + 1,
        k_rotation=int(chosen),
        qualities=MappingProxyType(qualities),
        costs=MappingProxyType(costs),
        iterations=MappingProxyType(iterations),
        eigenvalues=_frozen(w),
        eigenvectors=_frozen(eigvecs),
        rotated=_frozen(rotated),
        rotation=_frozen(rotation_k[chosen]),
        isolated=_frozen(isolated.astype(np.int64)),
        n_components=int(n_comp),
        eigen_solver=solver,
    )
