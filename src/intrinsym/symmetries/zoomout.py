"""A whole-shape map taken out of its local optimum by ZoomOut in the samples' own heat-kernel basis,
then refined again (beyond the paper, whose output has no maps, Sec. 8; an option under measurement,
``map_zoomout``, off by default: docs/decisions.md, "ZoomOut before the refinement").

:func:`~.refine.refine_map` moves each correspondence within a few h of its image: a map that is off
by more (a hand sent to the wrong side of the other hand, a tail shifted along itself) stays off.
ZoomOut (Melzi, Ren, Rodola, Sharma, Wonka, Ovsjanikov 2019, "ZoomOut: spectral upsampling for
efficient shape correspondence", Sec. 3-4) repairs a map globally: with a basis Phi of functions on
the samples, it fits the k x k functional map

    C_k = argmin_C || Phi_k[x] C - Phi_k[f(x)] ||^2    over the map's correspondences (x, f(x)),

sends every source x to the sample whose row of Phi_k is nearest to Phi_k[x] C_k, and repeats with k
growing from ``k0`` to ``k1``. The new map is smooth in the basis, not distance-preserving: its
distortion is higher than before (TOSCA tuning poses: 0.007-0.011 -> 0.010-0.017 L_X). So it is
refined again (:func:`~.refine.refine_map`, the same radius and anchors), after which its
distortion is back at the old map's (0.007-0.009 L_X), and it is kept only when that distortion is
at most ``SLACK`` times the old map's refined one.

The basis is the diffusion-maps basis of the distance matrix (Coifman & Lafon 2006): the kernel
W = exp(-(D / sigma)^2), sigma = ``WIDTH`` h, normalised symmetrically, its top eigenvectors divided
by the square root of the degrees (the random walk's right eigenvectors, which approach the
Laplace-Beltrami eigenfunctions as the samples grow dense). It needs D alone, so 2D regions, meshes
and point clouds share it. Only maps whose sources hold at least ``MIN_SHARE`` of the samples are
zoomed: a global basis describes a map of the whole shape, not a limb's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .maps import SelfMap

__all__ = ["heat_basis", "zoomout", "zoomed_map"]

#: ZoomOut's first and step sizes of the basis (its last is the parameter ``map_zoomout``)
K0, STEP = 20, 5
#: kernel width of the basis, in h
WIDTH = 4.0
#: maps whose sources hold at least this share of the samples are zoomed
MIN_SHARE = 0.8
#: the zoomed map is kept when its refined distortion is at most this many times the old map's refined one
SLACK = 1.05


def heat_basis(D: np.ndarray, k: int, sigma: float) -> np.ndarray:
    """(n, k) diffusion-maps basis of the samples: eigenvectors of the kernel exp(-(D/sigma)^2), largest
    eigenvalue first (the first is constant), as functions on the samples (degree-normalised)."""
    from scipy.sparse.linalg import eigsh

    n = len(D)
    k = min(int(k), n - 2)
    W = np.exp(-np.square(np.asarray(D, np.float64) / float(sigma)))
    d = W.sum(axis=1)
    s = 1.0 / np.sqrt(d)
    W *= s[:, None]
    W *= s[None, :]
    # a fixed start vector: ARPACK's own is random, and the basis (then the map) would change from run to run
    vals, vecs = eigsh(W, k=k, which="LA", v0=np.sqrt(d))
    order = np.argsort(-vals, kind="stable")
    return vecs[:, order] * s[:, None]


def zoomout(basis: np.ndarray, source: np.ndarray, target: np.ndarray, k0: int = K0, k1: int | None = None,
            step: int = STEP) -> np.ndarray:
    """The images of ``source`` after ZoomOut from the correspondences ``source -> target`` (module text).

    ``basis``: (n, >= k1) functions on the samples (:func:`heat_basis`); images are samples of it.
    """
    k1 = basis.shape[1] if k1 is None else min(int(k1), basis.shape[1])
    src = np.asarray(source, np.int64)
    x, y = src, np.asarray(target, np.int64)
    for k in list(range(min(k0, k1), k1, step)) + [k1]:
        P = np.ascontiguousarray(basis[:, :k])
        C = np.linalg.lstsq(P[x], P[y], rcond=None)[0]
        y = _nearest_rows(P, P[src] @ C)
        x = src
    return y


def _nearest_rows(P: np.ndarray, Q: np.ndarray, block: int = 1024) -> np.ndarray:
    """Index of the row of ``P`` nearest each row of ``Q`` (brute force by blocks: in 20-60 dimensions a
    k-d tree is slower than the product)."""
    sq = np.einsum("ij,ij->i", P, P)
    out = np.empty(len(Q), np.int64)
    for lo in range(0, len(Q), block):
        out[lo:lo + block] = np.argmin(sq[None, :] - 2.0 * (Q[lo:lo + block] @ P.T), axis=1)
    return out


def zoomed_map(D: np.ndarray, f: SelfMap, refined: SelfMap, basis: np.ndarray, refine, *, k1: int, L: float,
               rescore) -> SelfMap:
    """``refined`` (``f`` refined as usual), or ``f`` zoomed and refined by ``refine`` when that keeps
    distances at most ``SLACK`` times as badly (mean distortion over the same spread sources).
    ``rescore``: the map with its confidence and scores measured for its images (``refine`` keeps a
    map's scores where it moves nothing)."""
    if len(f.source) < MIN_SHARE * len(D):
        return refined
    images = zoomout(basis, f.source, f.target, k1=k1)
    # a correspondence stays voted only where ZoomOut left its voted image
    zoomed = refine(rescore(replace(f, target=images, voted=f.voted & (images == f.target))))
    return zoomed if zoomed.distortion_mean <= SLACK * refined.distortion_mean else refined
