"""Criterion (1) and two-pair voting (paper, Sec. 3-4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intrinsym import InputError
from intrinsym.voting import criterion_deviation, pairs_satisfying, vote
from intrinsym.voting.criterion import as_partial_map, consistent_core


def _brute(D, x, xp, eps, tol=0.0, min_width=0.0):
    n = len(D)
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            if D[i, j] < min_width:
                continue
            a1, b1, a2, b2 = D[x, i], D[xp, j], D[x, j], D[i, xp]
            if abs(a1 - b1) < eps * max(a1, b1) + tol and abs(a2 - b2) < eps * max(a2, b2) + tol:
                out.append((i, j))
    return np.array(out, np.int64).reshape(-1, 2)


def _random_D(n, seed, dim=2):
    P = np.random.default_rng(seed).normal(size=(n, dim))
    return np.linalg.norm(P[:, None] - P[None], axis=2)


@pytest.mark.parametrize("eps, tol, mw", [(0.03, 0.0, 0.0), (0.1, 0.05, 0.3), (0.2, 0.0, 1.0)])
def test_criterion_matches_brute_force(eps, tol, mw):
    D = _random_D(60, 0)
    for x, xp in [(0, 1), (5, 17), (40, 3)]:
        got = pairs_satisfying(D, (x, xp), eps_d=eps, tol=tol, min_width=mw)
        np.testing.assert_array_equal(got, _brute(D, x, xp, eps, tol, mw))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.001, 1.5), st.floats(0.0, 0.3), st.floats(0.0, 1.0),
       st.booleans())
def test_criterion_windows_miss_no_pair(seed, eps, tol, mw, rough):
    # pairs_satisfying tests only the j whose d(x', j) lies in a window around
    # d(x, i); on ties (values on a coarse grid), infinities and any eps it
    # must still find exactly the brute-force set
    rng = np.random.default_rng(seed)
    D = _random_D(40, seed)
    if rough:
        D = np.round(D * 4) / 4
        far = rng.choice(40, 3, replace=False)
        D[far, :] = np.inf
        D[:, far] = np.inf
        D[far, far] = 0.0
    x, xp = rng.choice(40, 2, replace=False)
    got = pairs_satisfying(D, (x, xp), eps_d=eps, tol=tol, min_width=mw)
    with np.errstate(invalid="ignore"):  # inf - inf in the brute force: no pair, as in the kernel
        want = _brute(D, x, xp, eps, tol, mw)
    np.testing.assert_array_equal(got, want)


def test_criterion_is_label_free():
    D = _random_D(50, 1)
    a = pairs_satisfying(D, (3, 9), eps_d=0.1)
    b = pairs_satisfying(D, (9, 3), eps_d=0.1)
    np.testing.assert_array_equal(a, b)
    pi = np.array([[1, 2], [4, 7], [10, 30]])
    np.testing.assert_allclose(criterion_deviation(D, (3, 9), pi), criterion_deviation(D, (9, 3), pi[:, ::-1]))


def test_mirror_pairs_agree_with_each_other():
    # points of a mirror-symmetric set: every mirror pair satisfies (1) with
    # every other (Lemma 1 with f the reflection), exactly
    rng = np.random.default_rng(2)
    half = rng.uniform(0.2, 1.0, (30, 2))
    P = np.r_[half, half * [-1, 1]]
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    mirror = {(i, i + 30) for i in range(30)}
    got = {tuple(p) for p in pairs_satisfying(D, (0, 30), eps_d=1e-9)}
    assert mirror - {(0, 30)} <= got
    assert np.allclose(criterion_deviation(D, (0, 30), np.array(sorted(mirror))), 0, atol=1e-12)


def test_voting_finds_the_mirror_symmetry():
    rng = np.random.default_rng(3)
    half = rng.uniform(0.2, 1.0, (40, 2))
    P = np.r_[half, half * [-1, 1]]
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    v = vote(D, eps_d=0.01, p_e=0.005, p_t=0.012, min_width=0.2, rng=0)
    mirror = {(i, i + 40) for i in range(40)}
    found = {tuple(p) for p in v.pairs}
    assert len(mirror & found) >= 20
    # every set contains its representatives, supports are the largest sets
    for s in range(v.n_sets):
        members = {tuple(p) for p in v.set_pairs(s)}
        alpha, beta = map(tuple, v.representatives[s])
        assert alpha in members and beta in members
    sizes = v.set_sizes
    for k in range(len(v.pairs)):
        holders = [s for s in range(v.n_sets) if k in set(v.set_members[v.set_ptr[s]:v.set_ptr[s + 1]])]
        assert sizes[v.support[k]] == max(sizes[holders])


def test_guard_and_reproducibility():
    D = _random_D(80, 4)
    a = vote(D, eps_d=0.05, p_t=0.02, min_width=0.5, rng=7)
    b = vote(D, eps_d=0.05, p_t=0.02, min_width=0.5, rng=7)
    np.testing.assert_array_equal(a.pairs, b.pairs)
    np.testing.assert_array_equal(a.representatives, b.representatives)
    assert (D[a.pairs[:, 0], a.pairs[:, 1]] >= 0.5).all()


def test_one_pair_scheme_and_errors():
    D = _random_D(40, 5)
    v = vote(D, eps_d=0.05, p_t=0.02, scheme="one-pair", rng=0)
    assert (v.representatives[:, 0] == v.representatives[:, 1]).all()
    with pytest.raises(InputError, match="scheme"):
        vote(D, scheme="three-pair")


def _mirror_plus_junk(seed, n_half=30, n_junk=60):
    # a mirror-symmetric point set, then the voted set: its mirror pairs plus
    # random pairs (a degenerate set's unrelated pairs)
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.2, 1.0, (n_half, 2))
    P = np.r_[half, half * [-1, 1], rng.uniform(-1, 1, (40, 2))]
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    mirror = np.array([(i, i + n_half) for i in range(n_half)])
    junk = rng.integers(len(P), size=(n_junk, 2))
    junk = np.sort(junk[junk[:, 0] != junk[:, 1]], axis=1)
    junk = junk[junk[:, 1] != junk[:, 0] + n_half]  # a random pair can be a mirror pair
    return D, mirror, junk


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_consistent_core_keeps_the_isometry_and_drops_the_rest(seed):
    D, mirror, junk = _mirror_plus_junk(seed)
    sigma = np.r_[junk[: len(junk) // 2], mirror, junk[len(junk) // 2:]]
    is_mirror = np.r_[np.zeros(len(junk) // 2, bool), np.ones(len(mirror), bool),
                      np.zeros(len(junk) - len(junk) // 2, bool)]
    core = consistent_core(D, sigma, eps_d=0.01, min_agreement=0.9)
    # every mirror pair agrees with every other (Lemma 1); random pairs with few
    np.testing.assert_array_equal(core, is_mirror)
    # max_pairs bounds the matrix: only the first pairs of the order enter
    order = np.r_[np.flatnonzero(is_mirror), np.flatnonzero(~is_mirror)]
    part = consistent_core(D, sigma, eps_d=0.01, first=order, max_pairs=10)
    assert part.sum() == 10 and part[order[:10]].all()


def test_as_partial_map_is_one_to_one_and_keeps_the_best_pairs():
    D, mirror, junk = _mirror_plus_junk(4)
    # a second, slightly worse partner for point 0: the map keeps one image per point
    rival = np.array([[0, 31]])
    sigma = np.unique(np.r_[mirror, junk, rival], axis=0)
    got = as_partial_map(D, sigma, tuple(mirror[0]), tuple(mirror[1]), eps_d=0.01, tol=0.0, min_agreement=0.9)
    assert len(np.unique(got)) == 2 * len(got)
    assert {tuple(p) for p in got} == {tuple(p) for p in mirror}


def test_signature_partners_match_brute_force():
    from intrinsym.voting.vote import _closest_rows

    rng = np.random.default_rng(7)
    D = _random_D(80, 3)
    C = np.cumsum(rng.random((80, 12)), axis=1)
    partners, ok = _closest_rows(C, D, 0.5, 5)
    L1 = np.abs(C[:, None] - C[None]).sum(axis=2)
    L1[D < 0.5] = np.inf
    for i in range(80):
        want = np.argsort(L1[i], kind="mergesort")[:5]
        np.testing.assert_array_equal(partners[i], want)
        np.testing.assert_array_equal(ok[i], np.isfinite(L1[i, want]))


@pytest.mark.parametrize("min_width, k", [(0.5, 5), (3.0, 9), (0.0, 12)])
def test_signature_partners_keep_a_stable_sort_order_with_ties_and_few_candidates(min_width, k):
    from intrinsym.voting.vote import _closest_rows

    rng = np.random.default_rng(8)
    D = _random_D(40, 3)
    # integer cumulative histograms: many equal L1 distances; a large min_width leaves rows few candidates
    C = np.cumsum(rng.integers(0, 2, (40, 4)), axis=1).astype(float)
    partners, ok = _closest_rows(C, D, min_width, k)
    L1 = np.abs(C[:, None] - C[None]).sum(axis=2)
    L1[D < min_width] = np.inf
    assert (~ok).any() or min_width < 3.0
    for i in range(40):
        want = np.argsort(L1[i], kind="mergesort")[:k]
        np.testing.assert_array_equal(partners[i], want)
        np.testing.assert_array_equal(ok[i], np.isfinite(L1[i, want]))


def test_width_stratified_bins_hold_their_widths():
    from intrinsym.voting.vote import _WidthStratified

    D = _random_D(60, 4)
    w = _WidthStratified(D, 0.2, bins=8)
    iu = np.triu_indices(60, 1)
    widths = D[iu][D[iu] >= 0.2]
    lo, hi = widths.min(), widths.max()
    edges = np.linspace(lo, hi, 9)
    assert w.ends[-1] == len(widths)  # every pair above the guard, once
    for b in range(8):
        got = D[w.i[w.starts[b]:w.ends[b]], w.j[w.starts[b]:w.ends[b]]]
        assert ((got >= edges[b] - 1e-12) & (got <= edges[b + 1] + 1e-12)).all()
    gen = np.random.default_rng(0)
    assert all(D[p] >= 0.2 for p in (w(gen) for _ in range(50)))
    # within a bin, pairs in row order: the stable sort by bin of the upper triangle
    i, j = iu[0][D[iu] >= 0.2], iu[1][D[iu] >= 0.2]
    b = np.minimum(((widths - lo) * (8 / (hi - lo))).astype(np.int64), 7)
    order = np.argsort(b, kind="stable")
    np.testing.assert_array_equal(w.i, i[order])
    np.testing.assert_array_equal(w.j, j[order])
    # no pair above the guard: nothing to draw
    assert _WidthStratified(D, 1e9)(gen) is None


def test_row_histograms_against_numpy():
    from intrinsym.voting.vote import _row_histograms

    D = _random_D(40, 5)
    L = D.max()
    for rho in (L, 0.4 * L):
        got = _row_histograms(D, rho, 8)
        for i in range(40):
            row = D[i][D[i] <= rho] if rho < L else D[i]
            h, _ = np.histogram(np.minimum(row, np.nextafter(rho, 0)), bins=8, range=(0, rho))
            np.testing.assert_allclose(got[i], np.cumsum(h) / 40, atol=1e-12)


def test_sweep_visits_in_farthest_point_order_and_skips_known_images():
    from intrinsym.voting.vote import _Sweep

    D = _random_D(50, 6)
    images = {}
    sw = _Sweep(D, 0.1, np.random.default_rng(0), images, spread=0.3, per_point=3, random_share=0.0)
    order = sw.order
    assert sorted(order) == list(range(50))
    for k in range(2, 50):  # each next point is the farthest from those before
        d = D[np.ix_(order[:k], range(50))].min(axis=0)
        assert d[order[k]] == pytest.approx(d.max())
    x = order[0]
    twins = sw.twins_of(x)
    assert twins and len(twins) <= 3
    assert all(D[a, b] >= 0.3 for a in twins for b in twins if a != b)  # distinct twins
    images[x] = {twins[0]}  # a kept set now maps x to its first twin
    assert all(D[y, twins[0]] >= 0.3 for y in sw.twins_of(x))
    gen = np.random.default_rng(1)
    first = sw(gen)
    assert x in first  # the sweep starts at the first point of the order
    everything = {i: set(range(50)) for i in range(50)}  # every twin explained: width-stratified draws
    sw2 = _Sweep(D, 0.1, np.random.default_rng(0), everything, spread=10.0, random_share=0.0)
    assert D[sw2(gen)] >= 0.1


@given(st.lists(st.integers(0, 60), max_size=30), st.lists(st.integers(0, 60), min_size=1, max_size=3),
       st.booleans())
@settings(max_examples=80, deadline=None)
def test_adding_codes_is_np_unique(codes, extra, presorted):
    from intrinsym.voting.vote import _with_codes

    arr = np.unique(codes) if presorted else np.array(codes, np.int64)
    np.testing.assert_array_equal(_with_codes(arr.astype(np.int64), extra), np.unique(np.r_[codes, extra]))


def _peel_by_definition(A, rho):
    # remove the lowest-index pair of smallest degree among those left until each agrees with rho of the rest
    alive = np.ones(len(A), bool)
    while alive.sum() > 1:
        idx = np.flatnonzero(alive)
        deg = A[np.ix_(idx, idx)].sum(axis=1)
        k = int(np.argmin(deg))
        if deg[k] >= rho * (len(idx) - 1):
            break
        alive[idx[k]] = False
    return alive


@given(st.integers(0, 2**31 - 1), st.integers(0, 60), st.floats(0.05, 1.0), st.sampled_from([0.5, 0.9, 1.0]))
@settings(max_examples=60, deadline=None)
def test_peel_follows_its_definition(seed, m, density, rho):
    from intrinsym.voting.criterion import _peel

    rng = np.random.default_rng(seed)
    A = np.triu(rng.random((m, m)) < density, 1)
    A = A | A.T
    np.testing.assert_array_equal(_peel(A, rho), _peel_by_definition(A, rho))


@given(st.integers(0, 2**31 - 1), st.integers(1, 50), st.floats(0.01, 0.3), st.floats(0.0, 0.2))
@settings(max_examples=40, deadline=None)
def test_consistency_matrix_is_criterion_1_between_the_pairs(seed, m, eps, tol):
    from intrinsym.voting.criterion import _consistency

    rng = np.random.default_rng(seed)
    D = np.round(_random_D(30, seed % 1000) * 8) / 8  # ties on the tolerance's edges
    pairs = rng.choice(30, (m, 2))
    A, degree = _consistency(D, np.ascontiguousarray(pairs, np.int64), eps, tol)
    want = np.array([[a != b and _pair_passes(D, pairs[a], pairs[b], eps, tol) for b in range(m)]
                     for a in range(m)])
    np.testing.assert_array_equal(A, want)
    np.testing.assert_array_equal(degree, A.sum(axis=1))


def _pair_passes(D, p, q, eps, tol):
    (x, xp), (y, yp) = p, q
    a1, b1, a2, b2 = D[x, y], D[xp, yp], D[x, yp], D[y, xp]
    return abs(a1 - b1) < eps * max(a1, b1) + tol and abs(a2 - b2) < eps * max(a2, b2) + tol
