"""Self-tuning spectral clustering (Zelnik-Manor & Perona 2004), array core.

This module follows L. Zelnik-Manor and P. Perona, *Self-Tuning Spectral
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
import math
import numbers
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numba
import numpy as np
import scipy.linalg
from numba import njit, prange
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigsh

from .._rng import as_generator
from ..errors import InputError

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
#: ``evrot.cpp``: at most this many sweeps over all angles.
DEFAULT_MAX_ITER = 200
#: ``evrot.cpp``: step of the gradient descent (``alpha = 1.0``).
DEFAULT_STEP = 1.0
#: ``evrot.cpp``: stop when the quality gained over two sweeps is below this.
DEFAULT_STOP_TOL = 1e-3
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
# validation
# --------------------------------------------------------------------------


@njit(cache=True)
def _scan_square(a, sym_rtol):
    """One pass over a square float array, a second for symmetry.

    Returns flat indices (or -1) of the first non-finite entry, the first
    negative entry and the first pair with ``|a_ij - a_ji| > sym_rtol *
    max|a|`` (not checked when ``sym_rtol < 0`` or an entry is not finite).
    """
    n = a.shape[0]
    bad_finite = -1
    bad_neg = -1
    bad_sym = -1
    scale = 0.0
    for i in range(n):
        for j in range(n):
            v = a[i, j]
            if not np.isfinite(v):
                if bad_finite < 0:
                    bad_finite = i * n + j
            else:
                if v < 0.0 and bad_neg < 0:
                    bad_neg = i * n + j
                if abs(v) > scale:
                    scale = abs(v)
    if bad_finite >= 0 or sym_rtol < 0.0:
        return bad_finite, bad_neg, bad_sym
    tol = sym_rtol * scale
    if not _any_asymmetric(a, tol):
        return bad_finite, bad_neg, bad_sym
    for i in range(n):  # the first offending pair, in row order, for the message
        for j in range(i + 1, n):
            if abs(a[i, j] - a[j, i]) > tol:
                return bad_finite, bad_neg, i * n + j
    return bad_finite, bad_neg, bad_sym


_TILE = 64  # a[i, j] against a[j, i] tile by tile: reading a column of a large matrix misses the cache


@njit(cache=True)
def _any_asymmetric(a, tol):
    n = a.shape[0]
    for bi in range(0, n, _TILE):
        for bj in range(bi, n, _TILE):
            for i in range(bi, min(bi + _TILE, n)):
                for j in range(max(bj, i + 1), min(bj + _TILE, n)):
                    if abs(a[i, j] - a[j, i]) > tol:
                        return True
    return False


def _as_square(x, name: str, copy: bool = True) -> np.ndarray:
    if hasattr(x, "toarray") and not isinstance(x, np.ndarray):
        raise InputError(f"{name} must be a dense (n, n) array, got a sparse {type(x).__name__}")
    try:
        a = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic array-likes
        raise InputError(f"{name} must be a dense (n, n) array, got {type(x).__name__}") from exc
    if a.dtype == np.bool_ or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"{name} must be a real numeric (n, n) array, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise InputError(f"{name} must be a square (n, n) array, got shape {a.shape}")
    if a.shape[0] < 2:
        raise InputError(f"{name} must have at least 2 points, got n={a.shape[0]}")
    out = np.ascontiguousarray(a, dtype=np.float64)
    if copy and not isinstance(x, (list, tuple)) and np.may_share_memory(out, a):
        out = out.copy()  # never modify the caller's array (unless it said so)
    return out


def _check_square(a: np.ndarray, name: str, sym_rtol: float | None) -> None:
    n = a.shape[0]
    bad_finite, bad_neg, bad_sym = _scan_square(a, -1.0 if sym_rtol is None else sym_rtol)
    if bad_finite >= 0:
        i, j = divmod(int(bad_finite), n)
        raise InputError(f"{name} must be finite, got {a[i, j]} at ({i}, {j})")
    if bad_neg >= 0:
        i, j = divmod(int(bad_neg), n)
        raise InputError(f"{name} must be non-negative, got {a[i, j]:.6g} at ({i}, {j})")
    if bad_sym >= 0:
        i, j = divmod(int(bad_sym), n)
        raise InputError(
            f"{name} must be symmetric (|a_ij - a_ji| <= {sym_rtol:g} * max|a|), "
            f"got a[{i},{j}]={a[i, j]:.6g} but a[{j},{i}]={a[j, i]:.6g}"
        )


def _as_int(value, name: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise InputError(f"{name} must be {rng}, got {v}")
    return v


def _as_float(value, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        what = "positive" if positive else "non-negative" if nonneg else "finite"
        raise InputError(f"{name} must be a finite {what} number, got {value!r}")
    return v


# --------------------------------------------------------------------------
# affinities (ZP Sec. 2)
# --------------------------------------------------------------------------


def _distance_matrix(dist, overwrite: bool = False) -> np.ndarray:
    d = _as_square(dist, "dist", copy=not overwrite)  # a private copy unless overwrite
    _check_square(d, "dist", None)
    _symmetrize_inplace(d)
    np.fill_diagonal(d, 0.0)
    return d


def local_scales(dist, K: int = 7) -> np.ndarray:
    """Local scale ``sigma_i = d(s_i, s_K)``, the distance to the K-th neighbour.

    ZP 2004 Sec. 2 (``scale_dist.cpp``): the distance from each point to its
    ``K``-th nearest neighbour, the point itself not counted (ZP use K = 7).

    Parameters
    ----------
    dist : array_like, shape (n, n)
        Non-negative finite distances. The diagonal is ignored and an
        asymmetric matrix (e.g. fast marching, where ``d(i, j)`` and
        ``d(j, i)`` differ by discretisation error) is symmetrised as
        ``(d + d^T) / 2``.
    K : int, default 7
        Neighbour rank, ``>= 1``; clamped to ``n - 1`` when there are fewer
        neighbours (as the sparse branch of ``scale_dist.cpp`` does).

    Returns
    -------
    sigma : ndarray, shape (n,)
        ``sigma_i >= 0``; zero when ``K`` other points coincide with ``s_i``.
    """
    d = _distance_matrix(dist)
    return _local_scales(d, _as_int(K, "K", 1))


def _local_scales(d: np.ndarray, K: int, groups=None) -> np.ndarray:
    n = d.shape[0]
    kk = min(K, n - 1)
    # each point its own group: the K-th neighbour, the point itself not counted
    if groups is None:
        return _kth_outside_group(d, np.arange(n), kk)
    others = _kth_outside_group(d, np.asarray(groups, np.int64), kk)
    missing = ~np.isfinite(others)
    if missing.any():  # fewer than K points outside the group: the plain scale
        others[missing] = _kth_outside_group(d, np.arange(n), kk)[missing]
    return others


def _kth_outside_group(d, g, k, block=256):
    """Row by row, the k-th smallest entry among columns of another group (inf if fewer).

    numpy's partition over blocks of rows: a numba kernel calling ``np.partition`` took 12-20 s
    to compile on a fresh install (issue 19) for no faster run.
    """
    n = d.shape[0]
    out = np.full(n, np.inf)
    for start in range(0, n, block):
        stop = min(start + block, n)
        vals = d[start:stop].copy()
        same = g[start:stop, None] == g[None, :]
        vals[same] = np.inf  # d is finite: the masked entries sort last
        enough = (n - same.sum(axis=1)) >= k
        if enough.any():
            out[start:stop][enough] = np.partition(vals[enough], k - 1, axis=1)[:, k - 1]
    return out


def local_scaling_affinity(dist, K: int = 7, groups=None, overwrite_dist: bool = False) -> np.ndarray:
    """ZP's locally scaled affinity ``A_ij = exp(-d_ij^2 / (sigma_i sigma_j))``.

    ZP 2004 Sec. 2, eq. (2), with ``sigma_i`` from :func:`local_scales`;
    ``A_ii = 0``.

    Parameters
    ----------
    dist : array_like, shape (n, n)
        Non-negative finite distances (diagonal ignored, symmetrised as in
        :func:`local_scales`).
    K : int, default 7
        Neighbour rank of the local scale.
    groups : array_like of int, shape (n,), optional
        Not in ZP: when given, ``sigma_i`` is the distance to the K-th
        nearest point of *another* group (points with fewer than K such
        points keep the plain scale). For points that are near-duplicates by
        construction (the pairs of one voted set share one IDP), the plain
        scale is ~0 and each group falls off the graph as its own component.
    overwrite_dist : bool, default False
        Build the affinity in ``dist``'s own memory (a float64 C-ordered
        array the caller no longer needs) instead of a copy.

    Returns
    -------
    A : ndarray, shape (n, n)
        Symmetric, entries in ``[0, 1]``, zero diagonal.

    Notes
    -----
    A zero scale (``K`` coincident neighbours) would make ``0/0``; it is
    raised to the smallest positive scale of the set (``scale_dist.cpp``
    floors ``sigma_i sigma_j`` at an absolute 0.004 instead, which depends on
    the units). If every scale is zero (all points coincide) all scales are 1.
    """
    d = _distance_matrix(dist, overwrite=overwrite_dist)
    sigma = _local_scales(d, _as_int(K, "K", 1), groups)
    positive = sigma[sigma > 0]
    floor = float(positive.min()) if positive.size else 1.0
    sigma = np.maximum(sigma, floor)
    _scaled_gaussian_inplace(d, sigma)  # in place: no second n x n array
    return d


@njit(cache=True, parallel=True)
def _scaled_gaussian_inplace(d, sigma):
    n = d.shape[0]
    for i in prange(n):
        for j in range(n):
            d[i, j] = 0.0 if i == j else np.exp(-(d[i, j] * d[i, j]) / (sigma[i] * sigma[j]))


def gaussian_affinity(dist, sigma: float) -> np.ndarray:
    """Affinity with one global width: ``A_ij = exp(-d_ij^2 / sigma^2)``.

    ZP 2004 eq. (1) (note: no factor 2; Ng-Jordan-Weiss write
    ``2 sigma^2``, i.e. their ``sigma`` is this one divided by ``sqrt 2``).

    Parameters
    ----------
    dist : array_like, shape (n, n)
        Non-negative finite distances (diagonal ignored, symmetrised as in
        :func:`local_scales`).
    sigma : float
        Positive width, in the units of ``dist``.

    Returns
    -------
    A : ndarray, shape (n, n)
        Symmetric, entries in ``[0, 1]``, zero diagonal.
    """
    s = _as_float(sigma, "sigma", positive=True)
    d = _distance_matrix(dist)
    a = d * d
    a *= -1.0 / (s * s)
    np.exp(a, out=a)
    np.fill_diagonal(a, 0.0)
    return a


# --------------------------------------------------------------------------
# the normalised affinity and its eigenvectors (ZP Sec. 3 / evecs.m)
# --------------------------------------------------------------------------


def _prepare_affinity(affinity, sym_rtol: float, overwrite: bool = False, check: bool = True) -> np.ndarray:
    """Validated float64 copy, symmetrised ``(A + A^T)/2``, zero diagonal."""
    a = _as_square(affinity, "affinity", copy=not overwrite)  # a private copy unless overwrite
    if check:
        _check_square(a, "affinity", sym_rtol)
    _symmetrize_inplace(a)
    np.fill_diagonal(a, 0.0)
    return a


@njit(cache=True)
def _symmetrize_inplace(a):
    n = a.shape[0]
    for bi in range(0, n, _TILE):  # tiled, as _any_asymmetric
        for bj in range(bi, n, _TILE):
            for i in range(bi, min(bi + _TILE, n)):
                for j in range(max(bj, i + 1), min(bj + _TILE, n)):
                    m = 0.5 * (a[i, j] + a[j, i])
                    a[i, j] = m
                    a[j, i] = m


def _normalize_inplace(a: np.ndarray) -> np.ndarray:
    """``a <- D^-1/2 a D^-1/2``; rows of zero sum stay zero. Returns the degrees."""
    deg = a.sum(axis=1)
    dinv = np.zeros_like(deg)
    pos = deg > 0
    dinv[pos] = 1.0 / np.sqrt(deg[pos])
    a *= dinv[:, None]
    a *= dinv[None, :]
    return deg


def normalized_affinity(affinity, *, symmetry_tol: float = 1e-8) -> np.ndarray:
    """``L = D^-1/2 A D^-1/2`` of ZP 2004 Sec. 3 (``evecs.m``).

    Parameters
    ----------
    affinity : array_like, shape (n, n)
        Symmetric non-negative affinity; the diagonal is set to zero first.
    symmetry_tol : float, default 1e-8
        Allowed ``|A_ij - A_ji|`` relative to ``max |A|``.

    Returns
    -------
    L : ndarray, shape (n, n)
        Symmetric with spectrum in ``[-1, 1]`` (the top eigenvalue is 1 with
        eigenvector ``D^1/2 1`` on a connected graph). A point with an all-zero
        row gets an all-zero row and column (``evecs.m`` adds ``eps`` to the
        degrees instead, which gives the same zeros).
    """
    a = _prepare_affinity(affinity, _as_float(symmetry_tol, "symmetry_tol", nonneg=True))
    _normalize_inplace(a)
    return a


@njit(cache=True)
def _components(lap, active, tol):
    """Connected components of the graph of ``L_ij > tol`` among ``active``
    points, every point also keeping its strongest edge (so no non-isolated
    point is cut off alone). Dense breadth-first search, ``O(n^2)``.
    Returns labels (-1 for inactive points) and their count."""
    n = lap.shape[0]
    best = np.full(n, -1, np.int64)
    for i in range(n):
        if not active[i]:
            continue
        mx = 0.0
        for j in range(n):
            if j != i and lap[i, j] > mx:
                mx = lap[i, j]
                best[i] = j
    comp = np.full(n, -1, np.int64)
    queue = np.empty(n, np.int64)
    c = 0
    for s in range(n):
        if not active[s] or comp[s] >= 0:
            continue
        head = 0
        tail = 1
        queue[0] = s
        comp[s] = c
        while head < tail:
            u = queue[head]
            head += 1
            for v in range(n):
                if comp[v] < 0 and active[v] and (lap[u, v] > tol or best[u] == v or best[v] == u):
                    comp[v] = c
                    queue[tail] = v
                    tail += 1
        c += 1
    return comp, c


def _sparse_if_worth_it(lap: np.ndarray, drop: float = 1e-12, max_share: float = 0.25):
    """``lap`` as CSR without its entries ``<= drop`` when few remain, else as it is.

    Locally scaled Gaussian affinities are mostly underflow-small: every
    Lanczos step is one product with ``lap``, and on the 3D scene's SSM (6,000
    pairs) those dense products took most of the clustering time. Dropping
    entries of at most ``1e-12`` changes ``lap @ x`` by at most
    ``1e-12 * sqrt(n) * |x|``, far below ARPACK's tolerance.
    """
    import scipy.sparse

    counts = _row_counts_above(lap, drop)
    if counts.sum() > max_share * lap.size:
        return lap
    indptr = np.zeros(len(lap) + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices, data = _csr_fill(lap, drop, indptr)
    return scipy.sparse.csr_matrix((data, indices, indptr), shape=lap.shape)


@njit(cache=True, parallel=True)
def _row_counts_above(a, drop):
    n = a.shape[0]
    counts = np.zeros(n, np.int64)
    for i in prange(n):
        c = 0
        for j in range(a.shape[1]):
            if a[i, j] > drop:
                c += 1
        counts[i] = c
    return counts


@njit(cache=True, parallel=True)
def _csr_fill(a, drop, indptr):
    indices = np.empty(indptr[-1], np.int64)
    data = np.empty(indptr[-1])
    for i in prange(a.shape[0]):
        k = indptr[i]
        for j in range(a.shape[1]):
            if a[i, j] > drop:
                indices[k] = j
                data[k] = a[i, j]
                k += 1
    return indices, data


def _arpack_top(
    lap: np.ndarray, m: int, rng: np.random.Generator, tol: float, max_rounds: int, check_restarts: int = 4
):
    """ARPACK's ``m`` largest eigenpairs, checked for missed multiplicity.

    Lanczos from one start vector sees a single direction of a multiple
    eigenspace: a graph that is connected only through underflowed
    affinities (``1e-300``) has eigenvalue 1 twice to machine precision and
    one ``eigsh`` run returns it once about half of the time. So the top
    eigenpair of the deflated operator ``P L P`` (``P = I - V V^T``) is
    computed too; while it exceeds the ``m``-th eigenvalue found, it is added
    and the set re-solved by Rayleigh-Ritz on ``[V, w]``.
    """
    size = lap.shape[0]
    lap = _sparse_if_worth_it(lap)
    v0 = rng.uniform(-1.0, 1.0, size)
    w, v = eigsh(lap, k=m, which="LA", v0=v0, ncv=min(size, max(2 * m + 1, 40)), tol=tol)
    order = np.argsort(-w, kind="stable")
    w, v = w[order], v[:, order]
    for _ in range(max_rounds):
        basis = v

        def matvec(x, basis=basis):
            x = np.ravel(x)
            y = x - basis @ (basis.T @ x)
            z = lap @ y
            return z - basis @ (basis.T @ z)

        op = LinearOperator((size, size), matvec=matvec, dtype=np.float64)
        r = rng.uniform(-1.0, 1.0, size)
        r -= basis @ (basis.T @ r)
        try:
            mu, u = eigsh(op, k=1, which="LA", v0=r, ncv=min(size, 20), tol=tol, maxiter=check_restarts)
        except ArpackNoConvergence:
            break  # a missed eigenvalue well above the rest converges fast
        if not mu[0] > w[-1] + max(1e-12, 10.0 * tol * abs(w[-1])):
            break  # nothing above the m-th eigenvalue beyond ARPACK's accuracy
        logger.debug("ARPACK missed an eigenvalue %.17g > %.17g; adding it", mu[0], w[-1])
        q, _ = np.linalg.qr(np.column_stack([v, u[:, 0]]))
        t = q.T @ (lap @ q)
        tw, tv = np.linalg.eigh(0.5 * (t + t.T))
        order = np.argsort(-tw, kind="stable")[:m]
        w, v = tw[order], q @ tv[:, order]
    return w, v


def _top_eigenpairs(lap: np.ndarray, m: int, rng: np.random.Generator, dense_limit: int, tol: float):
    """The ``m`` largest (algebraic) eigenpairs of the symmetric ``lap``.

    ARPACK (``eigsh``, ``which='LA'``, start vector ``v0`` drawn from ``rng``
    as scikit-image does, plus the multiplicity check of :func:`_arpack_top`)
    for more than ``dense_limit`` points; LAPACK (``scipy.linalg.eigh`` on
    the wanted index range) for small matrices, when ``m`` is not below the
    size, or when ARPACK fails to converge.
    Returns values (descending), vectors (columns), solver name.
    """
    size = lap.shape[0]
    m = min(m, size)
    if size > dense_limit and m < size - 1:
        try:
            w, v = _arpack_top(lap, m, rng, tol, max_rounds=m)
            return w, v, "arpack"
        except (ArpackNoConvergence, ArpackError) as exc:
            logger.warning("ARPACK failed on %d points (%s); falling back to dense eigh", size, exc)
    try:
        w, v = scipy.linalg.eigh(lap, subset_by_index=[size - m, size - 1])
    except np.linalg.LinAlgError as exc:
        # LAPACK's MRRR (evr) can fail on exactly repeated eigenvalues (a block
        # of identical points); the divide-and-conquer driver does not
        logger.warning("dense eigh (evr) failed on %d points (%s); using evd", size, exc)
        w, v = scipy.linalg.eigh(lap, driver="evd")
        w, v = w[size - m:], v[:, size - m:]
    return w[::-1].copy(), v[:, ::-1].copy(), "lapack"


def _spectral_embedding(lap, comp, n_comp, m, rng, dense_limit, tol):
    """Top-``m`` eigenpairs of the block-diagonal ``lap``, component by component.

    A graph with ``c`` components has eigenvalue 1 ``c`` times (and one
    whose parts are linked only by underflowed affinities has it ``c`` times
    to machine precision); Lanczos from one start vector sees one vector of
    a multiple eigenspace, so each component is solved on its own and the
    spectra are merged. ``comp`` comes from :func:`_components`, so
    the blocks left out between components are entries of ``L`` below the
    split tolerance, and the eigenpairs are those of ``L`` with them zeroed.
    """
    n = lap.shape[0]
    if n_comp == 1:
        idx = np.flatnonzero(comp >= 0)
        if idx.size == n:
            w, v, solver = _top_eigenpairs(lap, m, rng, dense_limit, tol)
            return w, v, solver
    parts, keys, solvers = [], [], set()
    for c in range(n_comp):
        idx = np.flatnonzero(comp == c)
        w, v, solver = _top_eigenpairs(lap[np.ix_(idx, idx)], m, rng, dense_limit, tol)
        solvers.add(solver)
        parts.append((idx, w, v))
        keys.extend((-round(float(w[t]), 10), c, t) for t in range(w.size))
    keys.sort()
    keys = keys[:m]
    w = np.empty(len(keys))
    v = np.zeros((n, len(keys)))
    for col, (_, c, t) in enumerate(keys):
        idx, wc, vc = parts[c]
        w[col] = wc[t]
        v[idx, col] = vc[:, t]
    return w, v, "+".join(sorted(solvers))


def _fix_signs(v: np.ndarray) -> np.ndarray:
    """Make the entry of largest magnitude of each column positive."""
    if v.size == 0:
        return v
    idx = np.argmax(np.abs(v), axis=0)
    s = np.sign(v[idx, np.arange(v.shape[1])])
    s[s == 0] = 1.0
    return v * s[None, :]


# --------------------------------------------------------------------------
# the rotation (ZP Sec. 3, evrot.cpp)
# --------------------------------------------------------------------------


def _angle_index(k):
    """The column pairs (i, j), i < j, of the k(k-1)/2 Givens angles, in evrot.cpp's order."""
    ik, jk = np.triu_indices(k, 1)
    return ik.astype(np.int64), jk.astype(np.int64)


# A row whose largest squared entry is below this counts as a zero row (cost 1,
# no gradient): eigenvector entries that small are underflow noise, and
# ``mx * mval`` would underflow to 0 and divide by zero.
_TINY_ROW = 1e-150


def _givens(theta, k, a, b):
    """``U_a U_{a+1} ... U_{b-1}`` (``build_Uab`` of evrot.cpp, half-open)."""
    ik, jk = _angle_index(k)
    u = np.eye(k)
    _givens_into(theta, ik, jk, a, b, u)
    return u


@njit(cache=True)
def _givens_into(theta, ik, jk, a, b, u):
    """``u <- u U_a ... U_{b-1}`` in place."""
    k = u.shape[0]
    for t in range(a, b):
        c = math.cos(theta[t])
        s = math.sin(theta[t])
        i = ik[t]
        j = jk[t]
        for r in range(k):
            ui = u[r, i]
            uj = u[r, j]
            u[r, i] = c * ui - s * uj
            u[r, j] = s * ui + c * uj


@njit(cache=True)
def _cost(z):
    """``J = sum_ij z_ij^2 / max_j z_ij^2``; an all-zero row counts 1."""
    n, k = z.shape
    total = 0.0
    for r in range(n):
        mx = 0.0
        sq = 0.0
        for c in range(k):
            v = z[r, c] * z[r, c]
            sq += v
            if mx <= v:
                mx = v
        total += sq / mx if mx > _TINY_ROW else 1.0
    return total


@njit(cache=True, inline="always")
def _row_factors(pt, i, j, a, b, c, d, f1, f2, mx, sq):
    """``f1 = a P_i + b P_j``, ``f2 = c P_i + d P_j`` row by row (``pt`` = P transposed); zero ``mx``, ``sq``.

    ``a * p + (-b) * q`` is ``a * p - b * q`` exactly, so the callers' signs
    go into the coefficients.
    """
    for r in range(pt.shape[1]):
        pi = pt[i, r]
        pj = pt[j, r]
        f1[r] = a * pi + b * pj
        f2[r] = c * pi + d * pj
        mx[r] = 0.0
        sq[r] = 0.0


@njit(cache=True)
def _coord_grad(pt, sd, zt, i, j, c, s, ai, aj, mx, mcol, sq, az):
    """``dJ/dtheta_d`` for the Givens angle ``d`` on columns ``(i, j)``.

    ``Z = P U_d S_d`` with ``P = X U_0..U_{d-1}`` and ``S_d = U_{d+1}..``;
    ``A = P (dU_d/dtheta) S_d`` (``buildA``/``gradU``), and, with ``m_r``
    the column of the largest ``Z_rc^2`` and ``M_r = Z_{r m_r}`` (signed),
    ``dJ = 2 sum_rc (A_rc Z_rc / M_r^2 - A_{r m_r} Z_rc^2 / M_r^3)``
    (``evqualitygrad``). ``P dU_d`` has two non-zero columns, so ``A`` is a
    rank-two product and costs ``O(n k)``.

    ``pt``, ``zt`` are ``P`` and ``Z`` transposed, (k, n): the loops over
    rows vectorise, and each row's sums still run over the columns in order,
    so the value is bit for bit that of a row-by-row loop (1.5x faster at
    k = 10, n = 1,500). ``ai`` .. ``az``: (n,) workspace.
    """
    k, n = zt.shape
    _row_factors(pt, i, j, -s, -c, c, -s, ai, aj, mx, sq)
    for r in range(n):
        mcol[r] = 0
        az[r] = 0.0
    for col in range(k):
        si = sd[i, col]
        sj = sd[j, col]
        zc = zt[col]
        for r in range(n):
            zz = zc[r]
            v = zz * zz
            sq[r] += v
            az[r] += (ai[r] * si + aj[r] * sj) * zz
            if mx[r] <= v:
                mx[r] = v
                mcol[r] = col
    total = 0.0
    for r in range(n):
        if mx[r] > _TINY_ROW:
            m = mcol[r]
            am = ai[r] * sd[i, m] + aj[r] * sd[j, m]
            total += az[r] / mx[r] - am * sq[r] / (mx[r] * zt[m, r])
    return 2.0 * total


@njit(cache=True)
def _trial_cost(pt, sd, zt, i, j, dc, ds, di, dj, mx, sq):
    """``J`` of ``Z + [P (U_d(theta') - U_d(theta))] S_d`` without forming it.

    Transposed as :func:`_coord_grad`. Leaves the rank-two update's row
    factors in ``di``, ``dj``.
    """
    k, n = zt.shape
    _row_factors(pt, i, j, dc, -ds, ds, dc, di, dj, mx, sq)
    for col in range(k):
        si = sd[i, col]
        sj = sd[j, col]
        zc = zt[col]
        for r in range(n):
            zz = zc[r] + di[r] * si + dj[r] * sj
            v = zz * zz
            sq[r] += v
            if mx[r] <= v:
                mx[r] = v
    total = 0.0
    for r in range(n):
        total += sq[r] / mx[r] if mx[r] > _TINY_ROW else 1.0
    return total


def _evrot(x, max_iter, step, stop_tol, adaptive):
    """Coordinate gradient descent over the Givens angles (``evrot.cpp``).

    Each sweep visits every angle ``d`` in order, steps
    ``theta_d -= eta_d * dQ`` with ``dQ = (dJ/dtheta_d) / (n k)`` (the
    ``2*dJ/ndata/dim`` of the original, i.e. minus the gradient of
    ``Q = 1 - (J/n - 1)/k``) and keeps the step only if ``Q`` increases.
    ``eta_d = step`` throughout in the original; with ``adaptive`` it is
    doubled after an accepted step and halved after a rejected one (kept in
    ``[1e-4, 1e4] * step``). Stops after ``max_iter`` sweeps or when, from
    the third sweep on, ``Q`` gained less than ``stop_tol`` over the last
    two sweeps. Per angle the cost is ``O(n k)``: ``Z`` is updated by rank
    two, and recomputed as ``X G(theta)`` at each sweep's start.
    Returns theta, Z = X G(theta), Q, sweeps.

    The sweeps are numba kernels (:func:`_suffixes`, :func:`_sweep`) and the rest numpy: in one
    kernel, its matrix product, slice copies and ``np.eye`` took ~6 s of a fresh install's
    compiling (issue 19); the values are the same bit for bit.
    """
    n, k = x.shape
    nang = k * (k - 1) // 2
    ik, jk = _angle_index(k)
    theta = np.zeros(nang)
    q = 1.0 - (_cost(x) / n - 1.0) / k
    it = 0
    if nang == 0:
        return theta, x.copy(), q, it
    q_old1 = q
    q_old2 = q
    suffix = np.empty((nang, k, k))
    suffix[nang - 1] = np.eye(k)
    eta = np.full(nang, float(step))
    work = np.empty((5, n))
    mcol = np.empty(n, np.int64)
    while it < max_iter:
        it += 1
        _suffixes(theta, ik, jk, suffix)
        # fresh Z and P each sweep (no drift from the rank-two updates); transposed (see _coord_grad)
        zt = np.ascontiguousarray((x @ _givens(theta, k, 0, nang)).T)
        pt = np.ascontiguousarray(x.T)
        q = _sweep(pt, zt, suffix, theta, eta, ik, jk, q, float(step), bool(adaptive), work, mcol)
        if it > 2 and q - q_old2 < stop_tol:
            break
        q_old2 = q_old1
        q_old1 = q
    z = x @ _givens(theta, k, 0, nang)
    q = 1.0 - (_cost(z) / n - 1.0) / k
    return theta, z, q, it


@njit(cache=True, nogil=True)
def _suffixes(theta, ik, jk, suffix):
    """Suffix products ``S_d = U_{d+1} ... U_{nang-1}`` at the sweep's start angles (``S_{nang-1} = I``
    is set by the caller): the angles after d have not moved yet when d is visited."""
    nang, k, _ = suffix.shape
    for d in range(nang - 2, -1, -1):
        c = math.cos(theta[d + 1])
        s = math.sin(theta[d + 1])
        i = ik[d + 1]
        j = jk[d + 1]
        for r in range(k):
            for col in range(k):
                suffix[d, r, col] = suffix[d + 1, r, col]
        for col in range(k):
            si = suffix[d + 1, i, col]
            sj = suffix[d + 1, j, col]
            suffix[d, i, col] = c * si + s * sj
            suffix[d, j, col] = -s * si + c * sj


@njit(cache=True, nogil=True)
def _sweep(pt, zt, suffix, theta, eta, ik, jk, q, step, adaptive, work, mcol):
    """One sweep of :func:`_evrot` over every angle in order; updates theta, eta, P and Z; returns Q."""
    k, n = zt.shape
    nang = theta.shape[0]
    w1 = work[0]
    w2 = work[1]
    w3 = work[2]
    w4 = work[3]
    w5 = work[4]
    for d in range(nang):
        i = ik[d]
        j = jk[d]
        c = math.cos(theta[d])
        s = math.sin(theta[d])
        sd = suffix[d]
        dq = _coord_grad(pt, sd, zt, i, j, c, s, w1, w2, w3, mcol, w4, w5) / (n * k)
        t_new = theta[d] - eta[d] * dq
        c_new = math.cos(t_new)
        s_new = math.sin(t_new)
        dc = c_new - c
        ds = s_new - s
        q_new = 1.0 - (_trial_cost(pt, sd, zt, i, j, dc, ds, w1, w2, w3, w4) / n - 1.0) / k
        if q_new > q:
            theta[d] = t_new
            q = q_new
            for col in range(k):  # Z += (rank two), with the trial's row factors in w1, w2
                si = sd[i, col]
                sj = sd[j, col]
                zc = zt[col]
                for r in range(n):
                    zc[r] += w1[r] * si + w2[r] * sj
            c = c_new
            s = s_new
            if adaptive:
                eta[d] = min(eta[d] * 2.0, step * 1e4)
        elif adaptive:
            eta[d] = max(eta[d] * 0.5, step * 1e-4)
        pi_row = pt[i]  # P <- P U_d
        pj_row = pt[j]
        for r in range(n):
            pi = pi_row[r]
            pj = pj_row[r]
            pi_row[r] = c * pi - s * pj
            pj_row[r] = s * pi + c * pj
    return q


def _as_vectors(x, name: str = "X") -> np.ndarray:
    a = np.asarray(x)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(f"{name} must be a non-empty (n, k) array, got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)) or a.dtype == np.bool_:
        raise InputError(f"{name} must be a real numeric array, got dtype {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite, got NaN or inf")
    return a


def _as_theta(theta, k: int) -> np.ndarray:
    t = np.ascontiguousarray(np.asarray(theta, dtype=np.float64)).reshape(-1)
    if t.size != k * (k - 1) // 2:
        raise InputError(f"theta must have k(k-1)/2 = {k * (k - 1) // 2} angles for k={k}, got {t.size}")
    return t


def givens_rotation(theta, k: int) -> np.ndarray:
    """The rotation ``R = U_0 U_1 ... U_{K-1}`` of ``K = k(k-1)/2`` Givens angles.

    Angle ``t`` acts on the column pair ``(i, j)``, ``i < j``, in row-major
    order of the upper triangle, with ``U[i,i] = U[j,j] = cos``,
    ``U[i,j] = sin``, ``U[j,i] = -sin`` (``build_Uab`` of ``evrot.cpp``).

    Parameters
    ----------
    theta : array_like, shape (k(k-1)/2,)
    k : int

    Returns
    -------
    R : ndarray, shape (k, k)
        Orthogonal, determinant 1; ``Z = X @ R`` rotates the columns of ``X``.
    """
    k = _as_int(k, "k", 1)
    t = _as_theta(theta, k)
    return _givens(t, k, 0, t.size)


def rotation_cost(z) -> float:
    """ZP's alignment cost ``J = sum_i sum_j Z_ij^2 / M_i^2``, ``M_i = max_j |Z_ij|``.

    ZP 2004 eq. (3). ``J`` is in ``[n, n k]`` and equals ``n`` exactly when
    every row has a single non-zero entry. An all-zero row counts 1.

    Parameters
    ----------
    z : array_like, shape (n, k)
    """
    return float(_cost(_as_vectors(z, "Z")))


def alignment_quality(z) -> float:
    """``Q = 1 - (J/n - 1)/k`` (``evqual`` of ``evrot.cpp``), in ``[1/k, 1]``.

    Parameters
    ----------
    z : array_like, shape (n, k)
    """
    a = _as_vectors(z, "Z")
    n, k = a.shape
    return float(1.0 - (_cost(a) / n - 1.0) / k)


def rotation_cost_gradient(x, theta) -> np.ndarray:
    """Analytic gradient ``dJ/dtheta`` of ``J(X R(theta))`` (``evqualitygrad``).

    The same kernel the descent uses, one angle at a time. ``J`` is not
    differentiable where a row's maximum is tied.

    Parameters
    ----------
    x : array_like, shape (n, k)
    theta : array_like, shape (k(k-1)/2,)

    Returns
    -------
    grad : ndarray, shape (k(k-1)/2,)
        ``dJ/dtheta_t`` (the descent divides it by ``n k``).
    """
    a = _as_vectors(x)
    n, k = a.shape
    t = _as_theta(theta, k)
    ik, jk = _angle_index(k)
    z = a @ _givens(t, k, 0, t.size)
    grad = np.empty(t.size)
    zt = np.ascontiguousarray(z.T)
    work = [np.empty(n) for _ in range(5)]
    mcol = np.empty(n, np.int64)
    for d in range(t.size):
        pt = np.ascontiguousarray((a @ _givens(t, k, 0, d)).T)
        sd = _givens(t, k, d + 1, t.size)
        grad[d] = _coord_grad(pt, sd, zt, ik[d], jk[d], math.cos(t[d]), math.sin(t[d]), work[0], work[1], work[2],
                              mcol, work[3], work[4])
    return grad


@dataclass(frozen=True)
class _Rotation:
    rotated: np.ndarray
    rotation: np.ndarray
    theta: np.ndarray
    quality: float
    cost: float
    iterations: int


def rotate_eigenvectors(
    x,
    *,
    max_iter: int = DEFAULT_MAX_ITER,
    step: float = DEFAULT_STEP,
    stop_tol: float = DEFAULT_STOP_TOL,
    adaptive_step: bool = True,
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Rotate the columns of ``X`` towards the canonical axes (``evrot.cpp``).

    Parameters
    ----------
    x : array_like, shape (n, k)
        Eigenvectors as columns.
    max_iter, step, stop_tol
        Sweeps, step size and stopping gain of the descent (the original's
        200, 1.0 and 1e-3).
    adaptive_step : bool, default True
        Per-angle step doubled on success and halved on failure; False is
        ``evrot.cpp``'s fixed step.

    Returns
    -------
    Z : ndarray, shape (n, k)
        ``X @ R``.
    R : ndarray, shape (k, k)
        Orthogonal rotation of the columns.
    quality : float
        ``Q`` of ``Z`` (:func:`alignment_quality`).
    sweeps : int
        Sweeps the descent took.
    """
    a = _as_vectors(x)
    r = _rotate(
        a,
        _as_int(max_iter, "max_iter", 0),
        _as_float(step, "step", positive=True),
        _as_float(stop_tol, "stop_tol", nonneg=True),
        bool(adaptive_step),
    )
    return r.rotated, r.rotation, r.quality, r.iterations


def _cpqr_rotation(x: np.ndarray) -> np.ndarray:
    """Starting rotation of Damle, Minden & Ying (2019), *Simple, direct and
    efficient multi-way spectral clustering*, Inf. Inference 8(1): QR with
    column pivoting of ``X^T`` picks ``k`` rows of ``X`` far from each
    other's span, and ``R0 = U V^T`` (polar factor of those rows,
    transposed) sends them close to the ``k`` axes. Shape (k, k)."""
    k = x.shape[1]
    _, piv = scipy.linalg.qr(x.T, mode="r", pivoting=True)
    u, _, vt = np.linalg.svd(x[piv[:k]].T)
    return u @ vt


def _rotate(x: np.ndarray, max_iter: int, step: float, stop_tol: float, adaptive: bool) -> _Rotation:
    n, k = x.shape
    theta, z, q, it = _evrot(np.ascontiguousarray(x), max_iter, step, stop_tol, adaptive)
    r = _givens(theta, k, 0, theta.size)
    return _Rotation(z, r, theta, float(q), float(_cost(z)), int(it))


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
