"""EMD-hat between 1D histograms with ground distance ``w |i - j|`` (numba).

The symmetry scale matrix (SSM) of Xu et al. 2012, Sec. 5, holds "the earth
mover's distance [Pele and Werman 2009] between the IDPs of the two
corresponding point pairs". IDPs are not normalised (each sums to a weighted
mean geodesic width), so the distance is Pele & Werman's EMD-hat
("Fast and robust earth mover's distances", ICCV 2009) for unnormalised
histograms ``P``, ``Q`` and ground distance matrix ``G``::

    EMD-hat(P, Q) = min_F sum_ij F_ij G_ij  +  alpha * |sum P - sum Q|

    F_ij >= 0,  sum_j F_ij <= P_i,  sum_i F_ij <= Q_j,
    sum_ij F_ij = min(sum P, sum Q)

i.e. all of the lighter histogram is matched and up to the excess of each
bin of the heavier one is left unmatched, at a penalty ``alpha`` per unit of
excess; ``alpha = max(G)`` by default (pyemd's ``extra_mass_penalty=-1``).

What ``pyemd.emd`` (1.1.0) computes
-----------------------------------
``pyemd.emd(first, second, distance_matrix)`` defaults to
``backend='pot'``: ``_pot_emd`` pre-flows ``min(P_i, Q_i)`` in place
(zero cost for a metric), solves the remaining partial transport of
``min(sum P', sum Q')`` mass exactly with POT's network simplex
(``ot.partial.partial_wasserstein``, double precision) and returns
``flow cost + max(G) * |sum P - sum Q|``: the flow cost *plus* the penalty,
not normalised by the moved mass. The legacy ``backend='cpp'``
(``emd_hat_gd_metric<double>``) gives the same quantity but rounds
``P, Q`` to integers with factor ``1e6 / max(sum P, sum Q)`` and ``G`` with
``1e6 / max(G)`` before an integer min-cost flow, so it differs from the
exact value by up to ~1e-6 relative. The ground distance is used as given
(no thresholding); edges equal to ``max(G)`` are routed via Pele's threshold
node at the same cost, which does not change the value.

The 1D algorithm
----------------
For ``G = w |i - j|`` take ``P`` the heavier side, excess
``E = sum P - sum Q``. After the in-place pre-flow let ``P' = (P - Q)^+``.
Unmatching ``r_k in [0, P'_k]`` of bin ``k`` (``sum r = E``) leaves an
equal-mass problem whose cost is ``w sum_k |F_k - R_k|`` over the ``l - 1``
edges between neighbouring bins, with ``F_k = sum_{i<=k} (P_i - Q_i)`` and
``R_k = sum_{i<=k} r_i``. Minimising over the non-decreasing ``R`` with
increments in ``[0, P'_k]`` and ``R_{l-1} = E`` is a dynamic program over
bins whose state is the carried unmatched mass ``R``; its value function
is convex piecewise linear, kept exactly as a list of (length, slope)
segments ("slope trick"): taking in bin ``k`` inserts a flat segment of
length ``P'_k`` at the minimum, and the edge cost ``|F_k - R|`` adds -1 to
the slopes left of ``F_k`` and +1 right of it (splitting one segment). At
most ``2 l`` segments, O(l^2) per pair, exact up to float rounding.

Ground distance in bin units or distance units
----------------------------------------------
The paper does not say. ``bin_width`` multiplies every ground distance and
therefore the penalty ``max(G)`` too, so EMD-hat is exactly proportional to
it: the choice only rescales the whole SSM. Default ``bin_width = 1`` (bin
units, ``G_ij = |i - j|``), the natural reading of a histogram EMD; pass
``L_X / n_bins`` for bin-centre distances in length units.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._threads import in_blocks
from ..errors import InputError

__all__ = [
    "emd_hat_1d",
    "emd_hat_1d_kernel",
    "emd_hat_matrix",
    "emd_hat_nearest",
    "ground_distance_matrix",
]


@njit(cache=True, nogil=True)
def emd_hat_1d_kernel(p, q, bin_width, extra_mass_penalty, seg_len, seg_slope):
    """EMD-hat of two 1D histograms, ground distance ``bin_width * |i - j|``.

    Unchecked numba kernel (callable from other jitted code); see
    :func:`emd_hat_1d` for the checked Python entry point.

    Parameters
    ----------
    p, q : (l,) float64
        Non-negative histograms (sums may differ).
    bin_width : float
        Ground distance between neighbouring bins, > 0.
    extra_mass_penalty : float
        Penalty per unit of excess mass; ``-1`` means ``max(G) =
        bin_width * (l - 1)`` (pyemd's default).
    seg_len, seg_slope : (>= 2 l + 1,) float64
        Workspace for the piecewise-linear value function (overwritten).

    Returns
    -------
    float
        ``min flow cost + penalty * |sum p - sum q|``.
    """
    n = p.shape[0]
    sp = 0.0
    sq = 0.0
    for k in range(n):
        sp += p[k]
        sq += q[k]
    # a: heavier histogram (may keep unmatched mass), b: lighter (fully matched)
    if sp >= sq:
        a = p
        b = q
        excess = sp - sq
    else:
        a = q
        b = p
        excess = sq - sp

    nseg = 0
    v0 = 0.0  # value of the DP function at R = 0, in units of bin_width
    F = 0.0  # prefix sum of (a - b): net flow over the edge k -> k+1 when R = 0
    for k in range(n):
        d = a[k] - b[k]
        F += d
        if d > 0.0:
            # infimal convolution with [0, d]: bin k may leave up to its
            # pre-flow surplus d unmatched; inserts a flat piece at the minimum
            pos = nseg
            for s in range(nseg):
                if seg_slope[s] >= 0.0:
                    pos = s
                    break
            for s in range(nseg, pos, -1):
                seg_len[s] = seg_len[s - 1]
                seg_slope[s] = seg_slope[s - 1]
            seg_len[pos] = d
            seg_slope[pos] = 0.0
            nseg += 1
        if k < n - 1:
            # cost |F - R| of the mass crossing edge k -> k+1
            v0 += abs(F)
            x = 0.0
            s = 0
            while s < nseg:
                ln = seg_len[s]
                if x + ln <= F:
                    seg_slope[s] -= 1.0
                elif x >= F:
                    seg_slope[s] += 1.0
                else:
                    # F inside this piece: split it
                    left = F - x
                    for t in range(nseg, s, -1):
                        seg_len[t] = seg_len[t - 1]
                        seg_slope[t] = seg_slope[t - 1]
                    nseg += 1
                    seg_len[s] = left
                    seg_len[s + 1] = ln - left
                    seg_slope[s] -= 1.0
                    seg_slope[s + 1] += 1.0
                    x += left
                    s += 1
                    ln = ln - left
                x += ln
                s += 1

    # evaluate the DP function at R = excess (all excess left unmatched)
    val = v0
    rem = excess
    for s in range(nseg):
        if rem <= 0.0:
            break
        t = seg_len[s]
        if t > rem:
            t = rem
        val += seg_slope[s] * t
        rem -= t

    pen = extra_mass_penalty
    if pen == -1.0:
        pen = bin_width * (n - 1)
    return bin_width * val + pen * excess


def _check_penalty(extra_mass_penalty):
    pen = float(extra_mass_penalty)
    if not np.isfinite(pen) or (pen < 0.0 and pen != -1.0):
        raise InputError(f"extra_mass_penalty must be >= 0 or -1 (= max ground distance), got {extra_mass_penalty!r}")
    return pen


def _check_bin_width(bin_width):
    w = float(bin_width)
    if not np.isfinite(w) or w <= 0.0:
        raise InputError(f"bin_width must be a finite number > 0, got {bin_width!r}")
    return w


def _check_hist(x, name, ndim):
    arr = np.asarray(x)
    if arr.ndim != ndim:
        shape = "(l,)" if ndim == 1 else "(M, l)"
        raise InputError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if arr.shape[-1] < 1:
        raise InputError(f"{name} must have at least one bin, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise InputError(f"{name} must be real numbers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got NaN or inf")
    if np.any(arr < 0.0):
        raise InputError(f"{name} must be non-negative, got minimum {arr.min()!r}")
    return arr


def ground_distance_matrix(n_bins, bin_width=1.0):
    """The ground distance ``G_ij = bin_width * |i - j|`` used here.

    Parameters
    ----------
    n_bins : int
        Number of bins ``l``.
    bin_width : float
        Distance between neighbouring bins.

    Returns
    -------
    (l, l) float64
        For comparison with generic EMD codes such as ``pyemd.emd``.
    """
    idx = np.arange(int(n_bins), dtype=np.float64)
    return np.abs(idx[:, None] - idx[None, :]) * _check_bin_width(bin_width)


def emd_hat_1d(p, q, bin_width=1.0, extra_mass_penalty=-1.0):
    """EMD-hat (Pele & Werman 2009) of two unnormalised 1D histograms.

    Equals ``pyemd.emd(p, q, ground_distance_matrix(l, bin_width),
    extra_mass_penalty)`` (pyemd 1.1.0, default POT backend) up to float
    rounding. Used for the SSM of Xu et al. 2012, Sec. 5.

    Parameters
    ----------
    p, q : (l,) array_like
        Non-negative finite histograms of equal length; sums may differ.
    bin_width : float, default 1.0
        Ground distance between neighbouring bins (``G_ij = bin_width |i-j|``).
        The result is proportional to it (see the module notes).
    extra_mass_penalty : float, default -1.0
        Cost per unit of ``|sum p - sum q|``; ``-1`` means ``max(G)``.

    Returns
    -------
    float
        Minimal cost of moving ``min(sum p, sum q)`` mass plus the penalty.

    Raises
    ------
    InputError
        Wrong shapes, negative / non-finite entries or parameters.
    """
    p = _check_hist(p, "p", 1)
    q = _check_hist(q, "q", 1)
    if p.shape != q.shape:
        raise InputError(f"p and q must have the same length, got {p.shape[0]} and {q.shape[0]}")
    w = _check_bin_width(bin_width)
    pen = _check_penalty(extra_mass_penalty)
    n = p.shape[0]
    seg_len = np.empty(2 * n + 1)
    seg_slope = np.empty(2 * n + 1)
    return float(emd_hat_1d_kernel(p, q, w, pen, seg_len, seg_slope))


def _emd_full(H, w, pen):
    out = np.zeros((H.shape[0], H.shape[0]))
    # fold rows i and m-1-i into one task so every task has m-1 pairs
    # (the upper triangle would otherwise load the first thread most)
    in_blocks(_emd_full_block, (H.shape[0] + 1) // 2, H, w, pen, out)
    return out


@njit(cache=True, nogil=True)
def _emd_full_block(H, w, pen, out, lo, hi):
    m, n = H.shape
    for t in range(lo, hi):
        seg_len = np.empty(2 * n + 1)
        seg_slope = np.empty(2 * n + 1)
        i = t
        for j in range(i + 1, m):
            v = emd_hat_1d_kernel(H[i], H[j], w, pen, seg_len, seg_slope)
            out[i, j] = v
            out[j, i] = v
        i2 = m - 1 - t
        if i2 != t:
            for j in range(i2 + 1, m):
                v = emd_hat_1d_kernel(H[i2], H[j], w, pen, seg_len, seg_slope)
                out[i2, j] = v
                out[j, i2] = v


def _emd_rows(H, rows, w, pen):
    out = np.empty((rows.shape[0], H.shape[0]))
    in_blocks(_emd_rows_block, rows.shape[0], H, rows, w, pen, out)
    return out


@njit(cache=True, nogil=True)
def _emd_rows_block(H, rows, w, pen, out, lo, hi):
    m, n = H.shape
    for a in range(lo, hi):
        seg_len = np.empty(2 * n + 1)
        seg_slope = np.empty(2 * n + 1)
        i = rows[a]
        for j in range(m):
            if j == i:
                out[a, j] = 0.0
            else:
                out[a, j] = emd_hat_1d_kernel(H[i], H[j], w, pen, seg_len, seg_slope)


def emd_hat_matrix(profiles, bin_width=1.0, *, rows=None, extra_mass_penalty=-1.0):
    """All-pairs EMD-hat between 1D profiles: the SSM of Xu et al. 2012, Sec. 5.

    Parameters
    ----------
    profiles : (M, l) array_like
        Non-negative finite histograms (e.g. IDPs), one per row.
    bin_width : float, default 1.0
        Ground distance between neighbouring bins; the matrix is
        proportional to it.
    rows : (R,) array_like of int, optional
        Compute only these rows (for building the matrix in pieces).
    extra_mass_penalty : float, default -1.0
        Cost per unit of mass difference; ``-1`` means ``max(G)``.

    Returns
    -------
    (M, M) float64, or (R, M) float64 when ``rows`` is given
        ``S[i, j] = EMD-hat(profiles[i], profiles[j])`` (Pele & Werman
        2009); symmetric with zero diagonal (``S[a, rows[a]] = 0``).

    Raises
    ------
    InputError
        Wrong shapes, negative / non-finite entries, rows out of range.
    """
    H = _check_hist(profiles, "profiles", 2)
    w = _check_bin_width(bin_width)
    pen = _check_penalty(extra_mass_penalty)
    m = H.shape[0]
    if rows is None:
        return _emd_full(H, w, pen)
    r = np.asarray(rows)
    if r.ndim != 1:
        raise InputError(f"rows must be a 1D array of row indices, got shape {r.shape}")
    if r.size and not np.issubdtype(r.dtype, np.integer):
        raise InputError(f"rows must be integers, got dtype {r.dtype}")
    r = r.astype(np.int64)
    if r.size and (r.min() < 0 or r.max() >= m):
        raise InputError(f"rows must lie in [0, {m}), got range [{r.min()}, {r.max()}]")
    return _emd_rows(H, r, w, pen)


def _emd_nearest(Q, R, order, sorted_mass, w, pen):
    best_idx = np.full(Q.shape[0], -1, np.int64)
    best_val = np.full(Q.shape[0], np.inf)
    in_blocks(_emd_nearest_block, Q.shape[0], Q, R, order, sorted_mass, w, pen, best_idx, best_val)
    return best_idx, best_val


@njit(cache=True, nogil=True)
def _emd_nearest_block(Q, R, order, sorted_mass, w, pen, best_idx, best_val, lo, hi):
    nq, n = Q.shape
    m = R.shape[0]
    for a in range(lo, hi):
        seg_len = np.empty(2 * n + 1)
        seg_slope = np.empty(2 * n + 1)
        mq = 0.0
        for k in range(n):
            mq += Q[a, k]
        hi = np.searchsorted(sorted_mass, mq)
        lo = hi - 1
        best = np.inf
        bi = -1
        while lo >= 0 or hi < m:
            # walk outwards by mass; EMD-hat >= pen * |mass difference| (the flow
            # cost is >= 0), so once the nearer side's bound exceeds the best
            # value found, no other reference can beat it
            b_lo = pen * (mq - sorted_mass[lo]) if lo >= 0 else np.inf
            b_hi = pen * (sorted_mass[hi] - mq) if hi < m else np.inf
            if b_lo <= b_hi:
                j = order[lo]
                bound = b_lo
                lo -= 1
            else:
                j = order[hi]
                bound = b_hi
                hi += 1
            # the slack covers the flow cost's rounding below 0
            if bound > best + 1e-9 * (1.0 + best):
                break
            v = emd_hat_1d_kernel(Q[a], R[j], w, pen, seg_len, seg_slope)
            if v < best or (v == best and j < bi):
                best = v
                bi = j
        best_idx[a] = bi
        best_val[a] = best


def emd_hat_nearest(queries, reference, bin_width=1.0, *, extra_mass_penalty=-1.0):
    """For each query profile, the reference profile nearest in EMD-hat.

    Exactly ``argmin`` over the rows of the query-reference EMD-hat matrix
    (the lowest reference index among ties), without computing all of it:
    references are visited by how close their mass is to the query's, and the
    search stops once ``penalty * |mass difference|``, a lower bound of
    EMD-hat, exceeds the best value found.

    Parameters
    ----------
    queries : (Mq, l) array_like
        Non-negative finite histograms.
    reference : (Mr, l) array_like, Mr >= 1
        Non-negative finite histograms with the same number of bins.
    bin_width, extra_mass_penalty : as in :func:`emd_hat_matrix`.

    Returns
    -------
    index : (Mq,) int64
        Row of ``reference`` nearest to each query.
    distance : (Mq,) float64
        ``EMD-hat(queries[a], reference[index[a]])``.

    Raises
    ------
    InputError
        Wrong shapes, negative / non-finite entries, an empty reference.
    """
    Q = _check_hist(queries, "queries", 2)
    R = _check_hist(reference, "reference", 2)
    if Q.shape[1] != R.shape[1]:
        raise InputError(f"queries and reference must have the same number of bins, got {Q.shape[1]} and {R.shape[1]}")
    if len(R) == 0:
        raise InputError("reference must hold at least one profile, got none")
    w = _check_bin_width(bin_width)
    pen = _check_penalty(extra_mass_penalty)
    if pen == -1.0:
        pen = w * (R.shape[1] - 1)
    mass = _row_sums(R)
    order = np.argsort(mass, kind="stable")
    return _emd_nearest(Q, R, order.astype(np.int64), mass[order], w, pen)


@njit(cache=True)
def _row_sums(H):
    # summed in the kernel's order, so the mass bound uses the same floats
    out = np.zeros(H.shape[0])
    for i in range(H.shape[0]):
        s = 0.0
        for k in range(H.shape[1]):
            s += H[i, k]
        out[i] = s
    return out
