"""The normalised affinity ``L = D^-1/2 A D^-1/2`` and its leading eigenvectors (ZP Sec. 3, ``evecs.m``).

Connected components first, ARPACK (or LAPACK on small components) with a check for missed
multiplicity, a sparse ``L`` where most affinities underflow. Part of
:mod:`intrinsym.clustering.spectral`'s algorithm (see its docstring for the sources).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg
from numba import njit
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigsh

from ._checks import _TILE, _as_float, _as_square, _check_square

logger = logging.getLogger("intrinsym")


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


@njit(cache=True)
def _row_counts_above(a, drop):
    n = a.shape[0]
    counts = np.zeros(n, np.int64)
    for i in range(n):
        c = 0
        for j in range(a.shape[1]):
            if a[i, j] > drop:
                c += 1
        counts[i] = c
    return counts


@njit(cache=True)
def _csr_fill(a, drop, indptr):
    indices = np.empty(indptr[-1], np.int64)
    data = np.empty(indptr[-1])
    for i in range(a.shape[0]):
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
