"""Randomised two-pair voting for symmetric point pairs (paper, Sec. 4).

Each round draws a pair alpha, then a pair beta among those satisfying
criterion (1) with alpha, and collects Sigma = every pair satisfying (1) with
both (alpha and beta included). Sigma is kept when ``|Sigma| > p_e * N``
(N = n(n-1)/2); Phi, the union of the kept sets, grows until
``|Phi| >= p_t * N``. Every kept Sigma is stored with its representative
<alpha, beta>; a pair's supporting set is the largest Sigma containing it.

Voting for one pair only (Fig. 6c) is available as ``scheme="one-pair"``
(Sigma = the pairs satisfying (1) with alpha), for comparison.

The near-identity guard: a pair {x, x'} with x' next to x satisfies (1) with
every other such pair (the identity is an isometry), so pairs narrower than
``min_width`` never vote nor get votes (NOTES.md, "Identity-like pairs").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .._log import logger, progress
from .._rng import as_generator
from ..errors import InputError
from ..sampling.farthest import farthest_point_order
from .criterion import as_partial_map, filter_satisfying, pairs_satisfying


@dataclass(frozen=True, eq=False)
class Voting:
    """The symmetric pairs Phi and their supporting sets.

    Attributes
    ----------
    pairs : (M, 2) int64, Phi: sample pairs (i < j), sorted.
    support : (M,) int64, index of each pair's supporting set (the largest
        kept Sigma containing it).
    set_ptr : (S + 1,) int64; set s holds ``set_members[set_ptr[s]:set_ptr[s+1]]``.
    set_members : (total,) int64, indices into ``pairs`` of each set's pairs.
    representatives : (S, 2, 2) int64, <alpha, beta> of each set.
    rounds : voting rounds run; ``kept`` of them gave a set.
    """

    pairs: np.ndarray
    support: np.ndarray
    set_ptr: np.ndarray
    set_members: np.ndarray
    representatives: np.ndarray
    rounds: int
    kept: int
    parameters: dict = field(default_factory=dict)

    @property
    def n_sets(self) -> int:
        return len(self.set_ptr) - 1

    def set_pairs(self, s: int) -> np.ndarray:
        """(k, 2) sample pairs of set s."""
        return self.pairs[self.set_members[self.set_ptr[s]:self.set_ptr[s + 1]]]

    @property
    def set_sizes(self) -> np.ndarray:
        return np.diff(self.set_ptr)


def _draw_pair(D, gen, min_width, tries=1000):
    n = len(D)
    for _ in range(tries):
        i, j = gen.integers(n, size=2)
        if i != j and D[i, j] >= min_width:
            return (min(i, j), max(i, j))
    return None


class _WidthStratified:
    """Draw pairs with a width spread evenly over [min_width, L_X].

    Uniform pair sampling follows the width distribution of all pairs, where
    long pairs vastly outnumber short ones, so a small symmetry (a limb's,
    one figure's) is almost never drawn before p_t is reached. Drawing a
    width bin first, then a pair in it, gives every scale its chance.
    """

    def __init__(self, D, min_width, bins=32):
        lo, hi, any_pair = _width_range(D, float(min_width))
        if not any_pair:
            self.i = self.j = np.zeros(0, np.int64)
            self.nonempty = np.zeros(0, np.int64)
            return
        # bins of equal width over [lo, hi]: a counting sort by bin, pairs in
        # row order within a bin (no sort by width, no triu temporaries: 4.5M pairs at n = 3,000)
        scale = bins / (hi - lo if hi > lo else 1.0)
        counts = _width_bin_counts(D, float(min_width), lo, scale, bins)
        self.ends = np.cumsum(counts)
        self.starts = self.ends - counts
        self.i, self.j = _width_bin_fill(D, float(min_width), lo, scale, bins, self.starts.copy(), int(self.ends[-1]))
        self.nonempty = np.flatnonzero(counts > 0)

    def __call__(self, gen):
        if len(self.nonempty) == 0:
            return None
        b = self.nonempty[gen.integers(len(self.nonempty))]
        k = gen.integers(self.starts[b], self.ends[b])
        return (int(self.i[k]), int(self.j[k]))


@njit(cache=True)
def _width_range(D, min_width):
    n = D.shape[0]
    lo = np.inf
    hi = -np.inf
    for i in range(n):
        for j in range(i + 1, n):
            w = D[i, j]
            if w >= min_width:
                lo = min(lo, w)
                hi = max(hi, w)
    return lo, hi, hi >= lo


@njit(cache=True, inline="always")
def _width_bin(w, lo, scale, bins):
    b = int((w - lo) * scale)
    return b if b < bins else bins - 1


@njit(cache=True)
def _width_bin_counts(D, min_width, lo, scale, bins):
    n = D.shape[0]
    counts = np.zeros(bins, np.int64)
    for i in range(n):
        for j in range(i + 1, n):
            if D[i, j] >= min_width:
                counts[_width_bin(D[i, j], lo, scale, bins)] += 1
    return counts


@njit(cache=True)
def _width_bin_fill(D, min_width, lo, scale, bins, next_slot, total):
    n = D.shape[0]
    out_i = np.empty(total, np.int64)
    out_j = np.empty(total, np.int64)
    for i in range(n):
        for j in range(i + 1, n):
            if D[i, j] >= min_width:
                b = _width_bin(D[i, j], lo, scale, bins)
                out_i[next_slot[b]] = i
                out_j[next_slot[b]] = j
                next_slot[b] += 1
    return out_i, out_j


@njit(cache=True)
def _closest_rows(C, D, min_width, k):
    """For every row of C, the k rows nearest in L1 (among j with D[i, j] >= min_width).

    L1 between cumulative histograms is the 1D earth mover's distance of the
    histograms. Row by row, so no (n, n, bins) temporary (2.3 GB at n = 3000).
    """
    n, b = C.shape
    k = min(k, n)
    partners = np.zeros((n, k), np.int64)
    ok = np.zeros((n, k), np.bool_)
    for i in range(n):
        # the k first of a stable sort by distance, kept by insertion (a full sort
        # of every row was half of the sweep's set-up at n = 3,000); entries left
        # at inf are the rows excluded by min_width, in index order as a stable sort has them
        best = np.full(k, np.inf)
        idx = np.full(k, -1, np.int64)
        for j in range(n):
            if D[i, j] < min_width:
                continue
            acc = 0.0
            for t in range(b):
                acc += abs(C[i, t] - C[j, t])
            if acc < best[k - 1]:
                pos = k - 1
                while pos > 0 and best[pos - 1] > acc:  # after equal distances: stable
                    best[pos] = best[pos - 1]
                    idx[pos] = idx[pos - 1]
                    pos -= 1
                best[pos] = acc
                idx[pos] = j
        filled = 0
        for t in range(k):
            if idx[t] >= 0:
                filled += 1
        j = 0
        for t in range(filled, k):  # excluded rows, as the tail of a stable sort would list them
            while D[i, j] >= min_width:
                j += 1
            idx[t] = j
            j += 1
        for t in range(k):
            partners[i, t] = idx[t]
            ok[i, t] = t < filled
    return partners, ok


def _row_histograms(D, rho, bins):
    """Cumulative histogram of every row of D over [0, rho], normalised by n (one pass, no row loop).

    Distances beyond rho are left out; with rho >= max(D) the largest fall in the last bin.
    """
    n = len(D)
    b = (D * (bins / rho)).astype(np.int64)
    if rho >= D.max():
        np.minimum(b, bins - 1, out=b)
    else:
        np.minimum(b, bins, out=b)  # bin "bins" collects what lies beyond rho, and is dropped
    H = np.bincount((np.arange(n)[:, None] * (bins + 1) + b).ravel(), minlength=n * (bins + 1))
    return np.cumsum(H.reshape(n, bins + 1)[:, :bins] / n, axis=1)


class _Sweep:
    """Visit the points in farthest-point order and try each one's distinct distance-histogram twins.

    An option under measurement (``alpha_sampling="sweep"``), for shapes
    where random proposals leave whole symmetries unvoted. Twins come from
    histograms over [0, rho * L_X] for each rho in ``radii``: the whole range
    finds images under the shape's global symmetries, a shorter one images
    under a part's own (an outer figure's mirror image sees its surroundings
    alike, not the far rest of the scene). A twin within ``spread`` of one
    already listed for the point, or of an image that a kept set gives it
    (``images``, filled by :func:`vote`), is skipped: the same symmetry again.
    ``random_share`` of the draws stay width-stratified.
    """

    def __init__(self, D, min_width, gen, images, radii=(1.0, 0.25), candidates=10, bins=32, spread=0.0,
                 per_point=4, random_share=0.2):
        L = D.max()
        n = len(D)
        lists = []
        for frac in radii:
            pa, ok = _closest_rows(_row_histograms(D, frac * L, bins), D, float(min_width), min(candidates, n - 1))
            lists.append(np.where(ok, pa, -1))
        # interleaved: the best twin at every radius, then the second best, ...
        self.twins = np.stack(lists, axis=2).reshape(n, -1)
        self.order = farthest_point_order(D, int(gen.integers(n))).tolist()
        self.pos, self.pending = 0, []
        self.D, self.images, self.spread = D, images, spread
        self.per_point, self.random_share = per_point, random_share
        self.fallback = _WidthStratified(D, min_width)

    def twins_of(self, x):
        """Up to ``per_point`` twins of x, none within ``spread`` of another or of a known image of x."""
        out = []
        taken = list(self.images.get(x, ()))
        for y in self.twins[x]:
            if y < 0 or y == x or any(self.D[y, z] < self.spread for z in out + taken):
                continue
            out.append(int(y))
            if len(out) == self.per_point:
                break
        return out

    def __call__(self, gen):
        if gen.random() < self.random_share:
            return self.fallback(gen)
        for _ in range(len(self.order)):
            if self.pending:
                break
            x = self.order[self.pos]
            self.pos = (self.pos + 1) % len(self.order)
            self.pending = [(x, y) for y in self.twins_of(x)]
        if not self.pending:  # every point's twins are explained
            return self.fallback(gen)
        x, y = self.pending.pop(0)
        return (min(x, y), max(x, y))


class _SignatureProposal:
    """Propose alpha = {x, x'} with x' among the points whose distance histogram is closest to x's.

    Points related by an intrinsic isometry see the rest of the shape at the
    same distances; for a partial symmetry whose region reaches the rest through
    one bottleneck (a figure on its stem) that holds for the whole row of D.
    So the histogram of D[x] is a cheap proposal for x's symmetric partners;
    criterion (1) still decides. Half of the draws stay width-stratified, so
    symmetries this proposal misses keep their chance.
    """

    def __init__(self, D, min_width, candidates=10, bins=32):
        # histogram of every row over [0, L] at once (np.histogram row by row: seconds at n = 3,000)
        k = min(candidates, len(D) - 1)
        self.partners, self.ok = _closest_rows(_row_histograms(D, D.max(), bins), D, float(min_width), k)
        self.fallback = _WidthStratified(D, min_width)

    def __call__(self, gen):
        if gen.random() < 0.5:
            return self.fallback(gen)
        x = int(gen.integers(len(self.partners)))
        choices = self.partners[x][self.ok[x]]
        if len(choices) == 0:
            return self.fallback(gen)
        y = int(choices[gen.integers(len(choices))])
        return (min(x, y), max(x, y))


def vote(D: np.ndarray, *, eps_d: float = 0.03, p_e: float = 0.00003, p_t: float = 0.001,
         min_width: float = 0.0, tol: float = 0.0, scheme: str = "two-pair", max_rounds: int = 20000,
         alpha_sampling: str = "uniform", fresh_alpha: bool = False, beta_radius=None,
         as_map: bool = False, map_agreement: float = 0.9, sweep=None, rng=None) -> Voting:
    """Symmetric point pairs of a distance matrix by randomised voting (Sec. 4).

    Every keyword defaults to the paper's literal reading (``intrinsym.parameters.PAPER``, lengths
    here in distance units): on arrays this is the paper's algorithm. :func:`intrinsym.detect` passes
    its own measured defaults (``DEFAULTS``, with ``min_width``, ``tol`` and ``beta_radius`` times h,
    ``p_e``/``p_t`` resolved per sample); tests/test_parameters.py checks the two tables agree.

    Parameters
    ----------
    D : (n, n) symmetric intrinsic distance matrix.
    eps_d : relative tolerance of criterion (1) (paper: 0.03).
    p_e : a voted set is kept when it has more than ``p_e * N`` pairs (paper: 0.003%).
    p_t : voting stops when Phi holds ``p_t * N`` pairs (paper: 0.06%-0.1%).
    min_width : near-identity guard, in distance units: narrower pairs never count.
    tol : absolute floor of the tolerance of (1), in distance units (paper: 0).
    scheme : ``"two-pair"`` (the paper's) or ``"one-pair"`` (Fig. 6c, for comparison).
    max_rounds : stop after this many rounds even if Phi is smaller than ``p_t * N``.
    alpha_sampling : ``"uniform"`` (the paper: a random pair) or
        ``"width-stratified"`` (a random width bin, then a random pair in it) or
        ``"signature"`` (see :class:`_SignatureProposal`) or ``"sweep"``
        (see :class:`_Sweep`; its keywords in ``sweep``).
    fresh_alpha : draw alpha only among pairs not yet in Phi (the paper draws any pair).
    beta_radius : (lo, hi) in distance units: draw beta among the candidates
        whose pair-to-pair distance to alpha lies in [lo, hi] (the paper: any
        candidate, None).
    as_map : reduce each voted set to a consistent partial involution
        (:func:`~.criterion.as_partial_map`) before the p_e test.
    map_agreement : with ``as_map``, the share of the set's other pairs each kept pair
        must satisfy (1) with.
    sweep : keywords of :class:`_Sweep` (``spread`` in distance units), for ``alpha_sampling="sweep"``.
    rng : Generator, seed or None.
    """
    if scheme not in ("two-pair", "one-pair"):
        raise InputError(f"scheme must be 'two-pair' or 'one-pair', got {scheme!r}")
    if alpha_sampling not in ("uniform", "width-stratified", "signature", "sweep"):
        raise InputError("alpha_sampling must be 'uniform', 'width-stratified', 'signature' or 'sweep', "
                         f"got {alpha_sampling!r}")
    D = np.ascontiguousarray(D, dtype=np.float64)
    gen = as_generator(rng)
    n = len(D)
    N = n * (n - 1) // 2
    keep_above = p_e * N
    target = max(1, int(np.ceil(p_t * N)))
    sets: list[np.ndarray] = []
    reps: list[tuple] = []
    in_phi = np.zeros(0, np.int64)
    phi_size = 0
    rounds = 0
    images: dict = {}  # sample -> its partners in the kept sets (the sweep's "known images")
    if alpha_sampling == "width-stratified":
        draw = _WidthStratified(D, min_width)
    elif alpha_sampling == "signature":
        draw = _SignatureProposal(D, min_width)
    elif alpha_sampling == "sweep":
        draw = _Sweep(D, min_width, gen, images, **(sweep or {}))
    else:
        draw = lambda g: _draw_pair(D, g, min_width)  # noqa: E731
    with progress(target, "voting", unit="pair") as bar:
        while phi_size < target and rounds < max_rounds:
            rounds += 1
            alpha = draw(gen)
            if alpha is None:
                break
            if fresh_alpha and len(in_phi):
                # alpha among pairs no kept set explains yet, so later rounds look elsewhere
                for _ in range(100):
                    code = alpha[0] * n + alpha[1]
                    k = np.searchsorted(in_phi, code)
                    if k >= len(in_phi) or in_phi[k] != code:
                        break
                    alpha = draw(gen)
            first = pairs_satisfying(D, alpha, eps_d=eps_d, tol=tol, min_width=min_width)
            if scheme == "one-pair":
                beta = alpha
                sigma = first
            else:
                # beta: any pair agreeing with alpha, alpha itself excluded
                not_alpha = ~((first[:, 0] == alpha[0]) & (first[:, 1] == alpha[1]))
                choices = first[not_alpha]
                if len(choices) == 0:
                    continue
                if beta_radius is not None:
                    # a beta near alpha (pair-to-pair distance of Sec. 5) pins down
                    # alpha's own symmetry; far candidates mostly belong to others
                    x, xp = alpha
                    i, j = choices[:, 0], choices[:, 1]
                    near = np.minimum(D[x, i] + D[xp, j], D[x, j] + D[xp, i]) / 2
                    close = (near >= beta_radius[0]) & (near <= beta_radius[1])
                    if close.any():
                        choices = choices[close]
                beta = tuple(int(v) for v in choices[gen.integers(len(choices))])
                sigma = filter_satisfying(D, first, beta, eps_d=eps_d, tol=tol)
            codes = _with_codes(sigma[:, 0] * n + sigma[:, 1], (alpha[0] * n + alpha[1], beta[0] * n + beta[1]))
            sigma = np.stack([codes // n, codes % n], axis=1)
            if as_map:
                sigma = as_partial_map(D, sigma, alpha, beta, eps_d=eps_d, tol=tol, min_agreement=map_agreement)
                if not ((sigma == alpha).all(1).any() and (sigma == beta).all(1).any()):
                    continue  # the representatives themselves did not survive: no consistent map
            if len(sigma) <= keep_above:
                continue
            sets.append(sigma)
            reps.append((alpha, beta))
            codes = sigma[:, 0] * n + sigma[:, 1]
            in_phi = np.union1d(in_phi, codes)
            if alpha_sampling == "sweep":
                for i, j in sigma.tolist():
                    images.setdefault(i, set()).add(j)
                    images.setdefault(j, set()).add(i)
            bar.update(min(len(in_phi), target) - min(phi_size, target))
            phi_size = len(in_phi)
    logger.info("voting: %d rounds, %d sets kept, |Phi| = %d (target %d)", rounds, len(sets), phi_size, target)
    return _assemble(sets, reps, in_phi, n, rounds,
                     dict(eps_d=eps_d, p_e=p_e, p_t=p_t, min_width=min_width, tol=tol, scheme=scheme,
                          max_rounds=max_rounds, alpha_sampling=alpha_sampling, fresh_alpha=fresh_alpha,
                          beta_radius=beta_radius, as_map=as_map, map_agreement=map_agreement, sweep=sweep))


def _with_codes(codes: np.ndarray, extra) -> np.ndarray:
    """``np.unique(np.r_[codes, extra])`` for a few ``extra`` codes.

    The candidates come out of :func:`pairs_satisfying` in lexicographic
    order, so their codes are already sorted and distinct: a few insertions
    instead of a sort of up to 10^5 codes in every round.
    """
    if len(codes) > 1 and not np.all(codes[1:] > codes[:-1]):
        return np.unique(np.r_[codes, list(extra)])
    for c in sorted(set(extra)):
        k = np.searchsorted(codes, c)
        if k == len(codes) or codes[k] != c:
            codes = np.insert(codes, k, c)
    return codes


def _assemble(sets, reps, codes, n, rounds, parameters) -> Voting:
    pairs = np.stack([codes // n, codes % n], axis=1).astype(np.int64) if len(codes) else np.zeros((0, 2), np.int64)
    sizes = np.array([len(s) for s in sets], np.int64)
    set_ptr = np.zeros(len(sets) + 1, np.int64)
    np.cumsum(sizes, out=set_ptr[1:])
    members = (np.concatenate([np.searchsorted(codes, s[:, 0] * n + s[:, 1]) for s in sets]).astype(np.int64)
               if sets else np.zeros(0, np.int64))
    owner = np.repeat(np.arange(len(sets)), sizes)
    # the largest set containing each pair: order members by (pair, set size) and keep the last
    support = np.full(len(pairs), -1, np.int64)
    if len(members):
        order = np.lexsort((sizes[owner], members))
        support[members[order]] = owner[order]
    reps_arr = np.array(reps, np.int64).reshape(-1, 2, 2)
    return Voting(pairs=pairs, support=support, set_ptr=set_ptr, set_members=members,
                  representatives=reps_arr, rounds=rounds, kept=len(sets), parameters=parameters)
