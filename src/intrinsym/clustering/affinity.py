"""Affinities from distances (Zelnik-Manor & Perona 2004, Sec. 2): locally scaled and plain Gaussian.

Part of :mod:`intrinsym.clustering.spectral`'s algorithm (see its docstring for the sources).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._checks import _as_float, _as_int, _as_square, _check_square
from .eigen import _symmetrize_inplace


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


@njit(cache=True)
def _scaled_gaussian_inplace(d, sigma):
    n = d.shape[0]
    for i in range(n):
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
