"""Intrinsic distance profiles (IDP) of symmetric point pairs (array core).

Xu et al. 2012, *Multi-Scale Partial Intrinsic Symmetry Detection*, Sec. 5.
For a symmetric pair ``{p, q}`` with supporting set ``Sigma`` (the largest
voted set containing it, Sec. 4), every supporting pair ``{s, t}`` of
``Sigma`` falls into one of ``l`` uniform bins over ``[0, L_X]`` by its
pair-to-pair distance::

    d({p,q},{s,t}) = min((d(p,s) + d(q,t)) / 2, (d(p,t) + d(q,s)) / 2)

and the profile is the Gaussian-weighted geodesic width per bin::

    mu(b_i) = sum_{st in b_i} w_st d(s,t) / sum_{all st} w_st,
    w_st    = exp(-(d({p,q},{s,t}) / (sigma_b L_X))^2)

so the bins sum to the weighted mean width of the set. The pair ``{p, q}``
itself is one of its own supporting pairs (pair distance 0, weight 1, bin
0) and is counted, as the text reads literally.

Also the two scalar signatures of Sec. 5 "Alternatives to IDP", kept for the
ablation: the (unweighted) mean width of the supporting pairs and the width
``d(p, q)`` of the pair itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import InputError

__all__ = [
    "intrinsic_distance_profiles",
    "mean_width_signature",
    "width_signature",
]

#: Number of bins ``l`` (Sec. 5: "fixed at l = 10").
DEFAULT_N_BINS = 10
#: Gaussian width ``sigma_b`` as a fraction of ``L_X`` (Sec. 5: 0.2).
DEFAULT_SIGMA_B = 0.2


@njit(cache=True, inline="always")
def _pair_distance(D, p, q, s, t):
    """d({p, q}, {s, t}) of Sec. 5: the better of the two matchings' mean distances."""
    d1 = 0.5 * (D[p, s] + D[q, t])
    d2 = 0.5 * (D[p, t] + D[q, s])
    return d1 if d1 < d2 else d2


@njit(cache=True)
def _idp_kernel(D, pairs, support, set_ptr, set_pairs, L, n_bins, sigma_b):
    m = pairs.shape[0]
    out = np.zeros((m, n_bins))
    inv_h2 = 1.0 / (sigma_b * L) ** 2
    for i in range(m):
        p = pairs[i, 0]
        q = pairs[i, 1]
        g = support[i]
        lo = set_ptr[g]
        hi = set_ptr[g + 1]
        # smallest pair distance first: the weights are rescaled by
        # exp(+dmin^2 / h^2), which cancels in the ratio but keeps them from
        # underflowing to 0/0 when sigma_b is small and {p,q} is not in its set
        dmin = np.inf
        for k in range(lo, hi):
            dp = _pair_distance(D, p, q, set_pairs[k, 0], set_pairs[k, 1])
            if dp < dmin:
                dmin = dp
        den = 0.0
        for k in range(lo, hi):
            dp = _pair_distance(D, p, q, set_pairs[k, 0], set_pairs[k, 1])
            b = int(np.floor(dp / L * n_bins))
            if b >= n_bins:
                b = n_bins - 1  # d = L_X (and any d > L when L is given) -> last bin
            elif b < 0:
                b = 0
            w = np.exp(-(dp * dp - dmin * dmin) * inv_h2)
            out[i, b] += w * D[set_pairs[k, 0], set_pairs[k, 1]]
            den += w
        for b in range(n_bins):
            out[i, b] /= den
    return out


@njit(cache=True)
def _mean_width_kernel(D, support, set_ptr, set_pairs):
    m = support.shape[0]
    out = np.empty((m, 1))
    for i in range(m):
        g = support[i]
        acc = 0.0
        for k in range(set_ptr[g], set_ptr[g + 1]):
            acc += D[set_pairs[k, 0], set_pairs[k, 1]]
        out[i, 0] = acc / (set_ptr[g + 1] - set_ptr[g])
    return out


def _check_D(D):
    arr = np.asarray(D)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise InputError(f"D must be a square (n, n) distance matrix, got shape {arr.shape}")
    if arr.shape[0] < 1:
        raise InputError("D must hold at least one sample, got shape (0, 0)")
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise InputError(f"D must be real numbers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError("D must be finite, got NaN or inf")
    if arr.min() < 0.0:
        raise InputError(f"D must be non-negative, got minimum {arr.min()!r}")
    return arr


def _check_index(x, name, shape_text, ndim, width, upper, upper_text):
    arr = np.asarray(x)
    if arr.ndim != ndim or (width is not None and arr.shape[1] != width):
        raise InputError(f"{name} must have shape {shape_text}, got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"{name} must be integers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if arr.size and (arr.min() < 0 or arr.max() >= upper):
        raise InputError(f"{name} must lie in [0, {upper}) ({upper_text}), got range [{arr.min()}, {arr.max()}]")
    return arr


def _check_sets(set_ptr, set_pairs, n):
    ptr = np.asarray(set_ptr)
    if ptr.ndim != 1 or ptr.shape[0] < 1:
        raise InputError(f"set_ptr must have shape (S+1,), got shape {ptr.shape}")
    if not np.issubdtype(ptr.dtype, np.integer):
        raise InputError(f"set_ptr must be integers, got dtype {ptr.dtype}")
    ptr = np.ascontiguousarray(ptr, dtype=np.int64)
    sp = _check_index(set_pairs, "set_pairs", "(total, 2)", 2, 2, n, "sample indices")
    if ptr[0] != 0 or ptr[-1] != sp.shape[0]:
        raise InputError(f"set_ptr must run from 0 to len(set_pairs) = {sp.shape[0]}, got {ptr[0]} .. {ptr[-1]}")
    if np.any(np.diff(ptr) < 0):
        raise InputError("set_ptr must be non-decreasing")
    return ptr, sp


def _check_support(support, m, ptr):
    n_sets = ptr.shape[0] - 1
    sup = _check_index(support, "support", "(M,)", 1, None, max(n_sets, 0), "set indices")
    if sup.shape[0] != m:
        raise InputError(f"support must have one entry per pair, got {sup.shape[0]} for {m} pairs")
    if n_sets == 0 and m:
        raise InputError("support refers to sets but set_ptr describes none")
    if m:
        sizes = (ptr[1:] - ptr[:-1])[sup]
        if np.any(sizes == 0):
            bad = int(np.flatnonzero(sizes == 0)[0])
            raise InputError(f"pair {bad} has an empty supporting set {int(sup[bad])}")
    return sup


def intrinsic_distance_profiles(
    D,
    pairs,
    support,
    set_ptr,
    set_pairs,
    *,
    L=None,
    n_bins=DEFAULT_N_BINS,
    sigma_b=DEFAULT_SIGMA_B,
):
    """Intrinsic distance profiles of symmetric pairs (Xu et al. 2012, Sec. 5).

    Parameters
    ----------
    D : (n, n) array_like
        Intrinsic distances between samples (symmetric, zero diagonal;
        symmetry is assumed, not checked).
    pairs : (M, 2) array_like of int
        Sample-index pairs ``{p, q}`` (the symmetric pairs Phi).
    support : (M,) array_like of int
        For each pair, the index of its supporting set (the largest voted set
        containing it). Not checked to contain the pair.
    set_ptr : (S+1,) array_like of int
        CSR offsets: set ``g`` is ``set_pairs[set_ptr[g]:set_ptr[g+1]]``.
    set_pairs : (total, 2) array_like of int
        Sample-index pairs of all sets, concatenated.
    L : float, optional
        The diameter ``L_X``; default ``D.max()``. Pair distances ``>= L``
        go to the last bin.
    n_bins : int, default 10
        Number of uniform bins ``l`` over ``[0, L]``.
    sigma_b : float, default 0.2
        Gaussian width, as a fraction of ``L``.

    Returns
    -------
    (M, n_bins) float64
        ``mu[i, b]``: weighted width of the supporting pairs in bin ``b``
        divided by the total weight; each row sums to the weighted mean width
        of the set. The pair itself, a member of its own set at distance 0,
        contributes ``d(p, q)`` with weight 1 to bin 0.

    Notes
    -----
    The weights are computed relative to the nearest supporting pair,
    ``exp(-(d^2 - d_min^2) / (sigma_b L)^2)``: a common factor that cancels in
    the ratio (``d_min = 0`` when the pair is in its set, giving the paper's
    weights exactly) but keeps a small ``sigma_b`` from turning the profile
    into 0/0. Cost O(sum of the supporting-set sizes), parallel over pairs.

    Raises
    ------
    InputError
        Shapes, index ranges, empty sets referenced, ``n_bins < 1``,
        ``sigma_b <= 0``, ``L <= 0`` or non-finite values.
    """
    D = _check_D(D)
    n = D.shape[0]
    pr = _check_index(pairs, "pairs", "(M, 2)", 2, 2, n, "sample indices")
    ptr, sp = _check_sets(set_ptr, set_pairs, n)
    sup = _check_support(support, pr.shape[0], ptr)
    if isinstance(n_bins, bool) or not isinstance(n_bins, (int, np.integer)) or n_bins < 1:
        raise InputError(f"n_bins must be an integer >= 1, got {n_bins!r}")
    sb = float(sigma_b)
    if not np.isfinite(sb) or sb <= 0.0:
        raise InputError(f"sigma_b must be a finite number > 0, got {sigma_b!r}")
    Lx = float(D.max()) if L is None else float(L)
    if not np.isfinite(Lx) or Lx <= 0.0:
        raise InputError(f"L (the diameter L_X) must be a finite number > 0, got {Lx!r}")
    if pr.shape[0] == 0:
        return np.zeros((0, int(n_bins)))
    return _idp_kernel(D, pr, sup, ptr, sp, Lx, int(n_bins), sb)


def mean_width_signature(D, pairs, support, set_ptr, set_pairs):
    """Mean geodesic width of the supporting pairs (Sec. 5, "Alternatives to IDP").

    Parameters
    ----------
    D, pairs, support, set_ptr, set_pairs
        As for :func:`intrinsic_distance_profiles`.

    Returns
    -------
    (M, 1) float64
        Unweighted mean of ``d(s, t)`` over the supporting set of each pair
        (``pairs`` only fixes M and is range-checked).
    """
    D = _check_D(D)
    n = D.shape[0]
    pr = _check_index(pairs, "pairs", "(M, 2)", 2, 2, n, "sample indices")
    ptr, sp = _check_sets(set_ptr, set_pairs, n)
    sup = _check_support(support, pr.shape[0], ptr)
    if pr.shape[0] == 0:
        return np.zeros((0, 1))
    return _mean_width_kernel(D, sup, ptr, sp)


def width_signature(D, pairs):
    """Geodesic width ``d(p, q)`` of each pair (Sec. 5, "Alternatives to IDP").

    Parameters
    ----------
    D : (n, n) array_like
        Intrinsic distances between samples.
    pairs : (M, 2) array_like of int
        Sample-index pairs.

    Returns
    -------
    (M, 1) float64
    """
    D = _check_D(D)
    pr = _check_index(pairs, "pairs", "(M, 2)", 2, 2, D.shape[0], "sample indices")
    return D[pr[:, 0], pr[:, 1]].reshape(-1, 1).astype(np.float64)
