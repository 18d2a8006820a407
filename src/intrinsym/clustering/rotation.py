"""The eigenvector rotation of Zelnik-Manor & Perona 2004 (Sec. 3, ``evrot.cpp``): Givens angles
found by coordinate gradient descent on the alignment cost, with an adaptive step and a CPQR start
(Damle, Minden & Ying 2019). Part of :mod:`intrinsym.clustering.spectral`'s algorithm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
from numba import njit

from ..errors import InputError
from ._checks import _as_float, _as_int

#: ``evrot.cpp``: at most this many sweeps over all angles.
DEFAULT_MAX_ITER = 200
#: ``evrot.cpp``: step of the gradient descent (``alpha = 1.0``).
DEFAULT_STEP = 1.0
#: ``evrot.cpp``: stop when the quality gained over two sweeps is below this.
DEFAULT_STOP_TOL = 1e-3


@lru_cache(maxsize=None)
def _angle_index(k):
    """The column pairs (i, j), i < j, of the k(k-1)/2 Givens angles, in evrot.cpp's order.

    Cached: the sweeps ask for it twice each (17,000 calls, 1.4 s of np.triu_indices in a 3D run's
    SCM); the arrays are only read."""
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
