"""Intrinsic distance profiles (Xu et al. 2012, Sec. 5) and the scalar alternatives."""

from __future__ import annotations

import numpy as np
import pytest

from intrinsym.errors import InputError
from intrinsym.scales.idp import (
    intrinsic_distance_profiles,
    mean_width_signature,
    width_signature,
)

# six samples on a line; L_X = 6, bins of width 0.6 (no pair distance on a bin edge)
X = np.array([0.0, 0.7, 1.9, 3.2, 4.1, 6.0])
D_LINE = np.abs(X[:, None] - X[None, :])
SET = np.array([[1, 4], [0, 5], [2, 3]])


def line_profile(**kw):
    return intrinsic_distance_profiles(D_LINE, [[1, 4]], [0], [0, 3], SET, **kw)


def random_problem(seed, n=30, n_sets=5, m=40):
    rng = np.random.default_rng(seed)
    P = rng.uniform(0, 1, (n, 2))
    D = np.sqrt(((P[:, None] - P[None]) ** 2).sum(-1))
    sizes = rng.integers(1, 15, n_sets)
    ptr = np.r_[0, np.cumsum(sizes)]
    set_pairs = np.stack([rng.integers(0, n, ptr[-1]), rng.integers(0, n, ptr[-1])], 1)
    support = rng.integers(0, n_sets, m)
    pairs = np.stack([rng.integers(0, n, m), rng.integers(0, n, m)], 1)
    return D, pairs, support, ptr, set_pairs


def test_hand_computed_line():
    # pair {1,4} (width 3.4) with its set {1,4}, {0,5}, {2,3}:
    #   {1,4}: pair distance 0                                -> bin 0, w = 1,  width 3.4
    #   {2,3}: min((1.2 + 0.9)/2, (2.5 + 2.2)/2) = 1.05       -> bin 1 (1.05/0.6 = 1.75), width 1.3
    #   {0,5}: min((0.7 + 1.9)/2, (5.3 + 4.1)/2) = 1.3        -> bin 2 (1.3/0.6 = 2.17), width 6.0
    # w = exp(-(d / (0.2 * 6))^2)
    w23 = np.exp(-((1.05 / 1.2) ** 2))
    w05 = np.exp(-((1.3 / 1.2) ** 2))
    den = 1.0 + w23 + w05
    expected = np.zeros(10)
    expected[0] = 3.4 / den
    expected[1] = 1.3 * w23 / den
    expected[2] = 6.0 * w05 / den
    mu = line_profile()
    assert mu.shape == (1, 10)
    np.testing.assert_allclose(mu[0], expected, rtol=1e-13, atol=1e-15)
    # explicit L equal to the default gives the same
    np.testing.assert_array_equal(line_profile(L=6.0), mu)


def test_hand_computed_square_last_bin():
    # unit square corners 0..3 with Euclidean distances; L = sqrt(2), 4 bins.
    s2 = np.sqrt(2.0)
    D = np.array([[0, 1, s2, 1], [1, 0, 1, s2], [s2, 1, 0, 1], [1, s2, 1, 0]], float)
    # pair {0,1} (bottom edge), set: itself, top edge {3,2}, diagonal {0,2}
    #   {3,2}: min((1 + 1)/2, (s2 + s2)/2) = 1   -> bin floor(1/s2*4) = 2,  width 1
    #   {0,2}: min((0 + 1)/2, (s2 + 1)/2) = 0.5  -> bin floor(0.5/s2*4) = 1, width s2
    mu = intrinsic_distance_profiles(D, [[0, 1]], [0], [0, 3], [[0, 1], [3, 2], [0, 2]], n_bins=4, sigma_b=0.5)
    h = 0.5 * s2
    w32, w02 = np.exp(-((1 / h) ** 2)), np.exp(-((0.5 / h) ** 2))
    den = 1 + w32 + w02
    np.testing.assert_allclose(mu[0], [1 / den, s2 * w02 / den, w32 / den, 0.0], rtol=1e-13)
    # pair distance equal to L goes to the last bin: pair {0,2} vs its set {0,2},{1,3}
    # ({1,3}: min((1 + 1)/2, (s2 + s2)/2) = 1 < L, so take L = 1 to hit the edge)
    mu = intrinsic_distance_profiles(D, [[0, 2]], [0], [0, 2], [[0, 2], [1, 3]], L=1.0, n_bins=4)
    assert mu[0, 3] > 0 and mu[0, 1] == mu[0, 2] == 0


def test_rows_sum_to_weighted_mean_width():
    D, pairs, support, ptr, sp = random_problem(0)
    mu = intrinsic_distance_profiles(D, pairs, support, ptr, sp)
    L = D.max()
    for i, (p, q) in enumerate(pairs):
        st = sp[ptr[support[i]] : ptr[support[i] + 1]]
        s, t = st[:, 0], st[:, 1]
        dpair = np.minimum((D[p, s] + D[q, t]) / 2, (D[p, t] + D[q, s]) / 2)
        w = np.exp(-((dpair / (0.2 * L)) ** 2))
        assert mu[i].sum() == pytest.approx((w * D[s, t]).sum() / w.sum(), rel=1e-12)
        # and bin by bin against a direct numpy evaluation
        b = np.minimum(np.floor(dpair / L * 10).astype(int), 9)
        ref = np.bincount(b, weights=w * D[s, t], minlength=10) / w.sum()
        np.testing.assert_allclose(mu[i], ref, rtol=1e-12, atol=1e-14)


def test_scale_equivariance():
    D, pairs, support, ptr, sp = random_problem(1)
    mu = intrinsic_distance_profiles(D, pairs, support, ptr, sp)
    for c in (4.0, 3.7, 0.013):
        mu_c = intrinsic_distance_profiles(c * D, pairs, support, ptr, sp)
        np.testing.assert_allclose(mu_c, c * mu, rtol=1e-12, atol=1e-300)
        np.testing.assert_array_equal(mu_c > 0, mu > 0)  # same bins


def test_own_contribution():
    # a set holding only the pair itself: all of d(p,q) in bin 0
    mu = intrinsic_distance_profiles(D_LINE, [[1, 4]], [0], [0, 1], [[1, 4]])
    np.testing.assert_array_equal(mu[0], np.r_[D_LINE[1, 4], np.zeros(9)])
    # dropping the pair from its set removes exactly its weight-1 term from bin 0
    with_self = line_profile()[0]
    without = intrinsic_distance_profiles(D_LINE, [[1, 4]], [0], [0, 2], SET[1:])[0]
    w23 = np.exp(-((1.05 / 1.2) ** 2))
    w05 = np.exp(-((1.3 / 1.2) ** 2))
    assert without[0] == 0.0
    np.testing.assert_allclose(with_self[1:] * (1 + w23 + w05), without[1:] * (w23 + w05), rtol=1e-13)


def test_small_sigma_concentrates_in_bin_zero():
    mu = line_profile(sigma_b=1e-3)[0]
    # other pairs sit at > 1 L/6 from {1,4}: weights exp(-(1.05/0.006)^2) = 0
    np.testing.assert_array_equal(mu, np.r_[D_LINE[1, 4], np.zeros(9)])
    # without the pair itself the weights would all underflow: still a finite
    # profile, dominated by the nearest supporting pair ({2,3}, bin 1, width 1.3)
    mu = intrinsic_distance_profiles(D_LINE, [[1, 4]], [0], [0, 2], SET[1:], sigma_b=1e-3)[0]
    assert np.all(np.isfinite(mu))
    np.testing.assert_allclose(mu, np.r_[0.0, 1.3, np.zeros(8)])


def test_large_sigma_is_plain_average():
    mu = line_profile(sigma_b=1e8)[0]
    np.testing.assert_allclose(mu[:3], np.array([3.4, 1.3, 6.0]) / 3, rtol=1e-12)


def test_invariance_to_order_and_labels():
    D, pairs, support, ptr, sp = random_problem(2)
    mu = intrinsic_distance_profiles(D, pairs, support, ptr, sp)
    rng = np.random.default_rng(5)
    # permute pairs inside each set
    sp_perm = sp.copy()
    for g in range(len(ptr) - 1):
        sl = slice(ptr[g], ptr[g + 1])
        sp_perm[sl] = sp[sl][rng.permutation(ptr[g + 1] - ptr[g])]
    np.testing.assert_allclose(intrinsic_distance_profiles(D, pairs, support, ptr, sp_perm), mu, rtol=1e-12)
    # swap s,t of supporting pairs; swap p,q of the profiled pairs
    np.testing.assert_array_equal(intrinsic_distance_profiles(D, pairs, support, ptr, sp[:, ::-1]), mu)
    np.testing.assert_array_equal(intrinsic_distance_profiles(D, pairs[:, ::-1], support, ptr, sp), mu)
    # order of the profiled pairs just permutes the rows
    order = rng.permutation(len(pairs))
    np.testing.assert_array_equal(intrinsic_distance_profiles(D, pairs[order], support[order], ptr, sp), mu[order])


def test_alternatives():
    D, pairs, support, ptr, sp = random_problem(3)
    mw = mean_width_signature(D, pairs, support, ptr, sp)
    w = width_signature(D, pairs)
    assert mw.shape == w.shape == (len(pairs), 1)
    np.testing.assert_array_equal(w[:, 0], D[pairs[:, 0], pairs[:, 1]])
    for i in range(len(pairs)):
        st = sp[ptr[support[i]] : ptr[support[i] + 1]]
        assert mw[i, 0] == pytest.approx(D[st[:, 0], st[:, 1]].mean(), rel=1e-12)
    # sigma_b -> inf makes the IDP sum the unweighted mean width
    mu = intrinsic_distance_profiles(D, pairs, support, ptr, sp, sigma_b=1e9)
    np.testing.assert_allclose(mu.sum(1), mw[:, 0], rtol=1e-9)


def test_empty_pairs():
    assert intrinsic_distance_profiles(D_LINE, np.zeros((0, 2), int), np.zeros(0, int), [0, 3], SET).shape == (0, 10)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(D=np.ones((3, 4))), "square"),
        (dict(D=np.full((6, 6), np.nan)), "finite"),
        (dict(D=-D_LINE), "non-negative"),
        (dict(D=np.zeros((6, 6))), "L"),
        (dict(pairs=[[1, 4, 2]]), r"pairs must have shape"),
        (dict(pairs=[[1, 6]]), r"pairs must lie in \[0, 6\)"),
        (dict(pairs=[[1.0, 4.0]]), "integers"),
        (dict(support=[1]), r"support must lie in \[0, 1\)"),
        (dict(support=[0, 0]), "one entry per pair"),
        (dict(set_ptr=[0, 2]), "len\\(set_pairs\\)"),
        (dict(set_ptr=[0, 3, 2, 3]), "non-decreasing"),
        (dict(set_ptr=[0, 0, 3]), "empty supporting set"),
        (dict(set_pairs=[[1, 4], [0, 5], [2, -1]]), "set_pairs must lie"),
        (dict(n_bins=0), "n_bins"),
        (dict(n_bins=2.5), "n_bins"),
        (dict(sigma_b=0.0), "sigma_b"),
        (dict(sigma_b=np.nan), "sigma_b"),
        (dict(L=-1.0), "L"),
    ],
)
def test_errors(kwargs, match):
    args = dict(D=D_LINE, pairs=[[1, 4]], support=[0], set_ptr=[0, 3], set_pairs=SET)
    args.update(kwargs)
    with pytest.raises(InputError, match=match) as info:
        intrinsic_distance_profiles(**args)
    assert "\n" not in str(info.value)


def test_alternative_errors():
    with pytest.raises(InputError, match="pairs must lie"):
        width_signature(D_LINE, [[0, 9]])
    with pytest.raises(InputError, match="empty supporting set"):
        mean_width_signature(D_LINE, [[1, 4]], [1], [0, 3, 3], SET)
