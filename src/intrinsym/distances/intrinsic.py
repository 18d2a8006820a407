"""Intrinsic Delaunay triangulation by edge flips (array core, numba).

Inserting samples into faces leaves slivers (a sample near an edge makes a
triangle with an angle near 180 degrees); fast marching loses accuracy on
them (BENCHMARKS.md). Flipping every non-Delaunay edge *intrinsically* --
the new edge is the straight segment across the two triangles unfolded into
the plane, its length from the law of cosines -- gives well-shaped triangles
of the very same surface metric (Bobenko & Springborn 2007; Fisher et al.
2006; Sharp, Soliman & Crane 2019). The result is a list of triangles with
their own edge lengths, which is all :mod:`.fmm` reads.

Angle sums at vertices and boundary edges are unchanged by flips.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def halfedge_twins(faces: np.ndarray) -> np.ndarray:
    """(F, 3) int64: the half-edge across the edge opposite each corner, or -1.

    Half-edge ``3 f + k`` is the edge of face f opposite corner k. Edges used by
    one face (boundary) or more than two (non-manifold) get -1: never flipped.
    """
    F = np.asarray(faces, np.int64)
    a = np.roll(F, -1, axis=1).ravel()  # F[f, k+1]
    b = np.roll(F, -2, axis=1).ravel()  # F[f, k+2]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((hi, lo))
    lo_s, hi_s = lo[order], hi[order]
    same_next = (lo_s[:-1] == lo_s[1:]) & (hi_s[:-1] == hi_s[1:])
    count = np.ones(len(order), np.int64)
    # runs of equal keys: only runs of exactly two are manifold interior edges
    starts = np.flatnonzero(np.r_[True, ~same_next])
    lengths = np.diff(np.r_[starts, len(order)])
    count[starts] = lengths
    twin = np.full(len(order), -1, np.int64)
    pair_starts = starts[lengths == 2]
    h1, h2 = order[pair_starts], order[pair_starts + 1]
    # a consistent orientation pairs (a, b) with (b, a)
    ok = a[h1] == b[h2]
    twin[h1[ok]] = h2[ok]
    twin[h2[ok]] = h1[ok]
    return twin.reshape(-1, 3)


@njit(cache=True, inline="always")
def _angle(opposite, s1, s2):
    """Interior angle opposite the side ``opposite`` in a triangle with sides s1, s2."""
    c = (s1 * s1 + s2 * s2 - opposite * opposite) / (2.0 * s1 * s2)
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    return np.arccos(c)


@njit(cache=True)
def _flip_to_delaunay(F, L, twin, max_flips):
    m = F.shape[0]
    stack = np.empty(3 * m + 16, np.int64)
    in_stack = np.zeros(3 * m, np.bool_)
    top = 0
    for h in range(3 * m):
        if twin[h // 3, h % 3] >= 0:
            stack[top] = h
            top += 1
            in_stack[h] = True
    flips = 0
    while top > 0 and flips < max_flips:
        top -= 1
        h = stack[top]
        in_stack[h] = False
        f, k = h // 3, h % 3
        t = twin[f, k]
        if t < 0:
            continue
        g, j = t // 3, t % 3
        # face f = (c, a, b) read from corner k; face g = (d, b, a) read from corner j
        c = F[f, k]
        a = F[f, (k + 1) % 3]
        b = F[f, (k + 2) % 3]
        d = F[g, j]
        if c == d:
            continue
        ab = L[f, k]
        bc = L[f, (k + 1) % 3]   # opposite a
        ca = L[f, (k + 2) % 3]   # opposite b
        ad = L[g, (j + 1) % 3]   # opposite b in g
        db = L[g, (j + 2) % 3]   # opposite a in g
        if _angle(ab, bc, ca) + _angle(ab, ad, db) <= np.pi + 1e-12:
            continue
        # unfold: a = (0, 0), b = (ab, 0), c above the axis, d below
        cx = (ca * ca - bc * bc + ab * ab) / (2.0 * ab)
        cy = np.sqrt(max(ca * ca - cx * cx, 0.0))
        dx = (ad * ad - db * db + ab * ab) / (2.0 * ab)
        dy = -np.sqrt(max(ad * ad - dx * dx, 0.0))
        cd = np.sqrt((cx - dx) ** 2 + (cy - dy) ** 2)
        # outer half-edges before the flip (their twins keep pointing at them)
        t_bc = twin[f, (k + 1) % 3]
        t_ca = twin[f, (k + 2) % 3]
        t_ad = twin[g, (j + 1) % 3]
        t_db = twin[g, (j + 2) % 3]
        # new faces: f = (c, a, d), g = (d, b, c); corner 0 first
        F[f, 0], F[f, 1], F[f, 2] = c, a, d
        L[f, 0], L[f, 1], L[f, 2] = ad, cd, ca
        F[g, 0], F[g, 1], F[g, 2] = d, b, c
        L[g, 0], L[g, 1], L[g, 2] = bc, cd, db
        # opposite-corner half-edges: f0 = (a,d), f1 = (d,c), f2 = (c,a); g0 = (b,c), g1 = (c,d), g2 = (d,b)
        twin[f, 0] = t_ad
        twin[f, 1] = 3 * g + 1
        twin[f, 2] = t_ca
        twin[g, 0] = t_bc
        twin[g, 1] = 3 * f + 1
        twin[g, 2] = t_db
        if t_ad >= 0:
            twin[t_ad // 3, t_ad % 3] = 3 * f + 0
        if t_ca >= 0:
            twin[t_ca // 3, t_ca % 3] = 3 * f + 2
        if t_bc >= 0:
            twin[t_bc // 3, t_bc % 3] = 3 * g + 0
        if t_db >= 0:
            twin[t_db // 3, t_db % 3] = 3 * g + 2
        flips += 1
        for hh in (3 * f + 0, 3 * f + 2, 3 * g + 0, 3 * g + 2):
            if not in_stack[hh] and twin[hh // 3, hh % 3] >= 0:
                stack[top] = hh
                top += 1
                in_stack[hh] = True
    return flips


def intrinsic_delaunay(faces: np.ndarray, lengths: np.ndarray, max_flips: int | None = None):
    """Flip edges until every interior edge is intrinsically Delaunay.

    Parameters
    ----------
    faces : (F, 3) int64 triangles (consistently oriented).
    lengths : (F, 3) float64, length of the edge opposite each corner.
    max_flips : safety bound (default 100 * F); Delaunay flipping terminates
        on its own (Indermitte et al. 2001), the bound only guards against
        floating-point cycling.

    Returns
    -------
    faces, lengths : new arrays (inputs are not modified).
    n_flips : number of flips done.
    """
    F = np.array(faces, dtype=np.int64, copy=True)
    L = np.array(lengths, dtype=np.float64, copy=True)
    twin = halfedge_twins(F)
    flips = _flip_to_delaunay(F, L, twin, int(max_flips if max_flips is not None else 100 * len(F)))
    return F, L, int(flips)
