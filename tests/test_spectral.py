"""Self-tuning spectral clustering (Zelnik-Manor & Perona 2004): the steps
against their definitions, the choice of k on clear-cut data, determinism,
and every error of the boundary."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse
from hypothesis import given, settings
from hypothesis import strategies as st

from intrinsym.clustering import (
    SpectralClustering,
    alignment_quality,
    gaussian_affinity,
    givens_rotation,
    local_scales,
    local_scaling_affinity,
    normalized_affinity,
    rotate_eigenvectors,
    rotation_cost,
    rotation_cost_gradient,
    self_tuning_spectral_clustering,
)
from intrinsym.errors import InputError

# ----------------------------------------------------------------- helpers


def canonical(labels) -> np.ndarray:
    """Relabel by first appearance, so equal partitions give equal arrays."""
    labels = np.asarray(labels)
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[inv.reshape(-1)]


def same_partition(a, b) -> bool:
    return np.array_equal(canonical(a), canonical(b))


def noisy_blocks(sizes, rng, within=(0.6, 1.0), off=0.05):
    """Symmetric affinity: U(within) inside blocks, U(0, off) between."""
    truth = np.repeat(np.arange(len(sizes)), sizes)
    n = truth.size
    a = rng.uniform(0.0, off, (n, n))
    same = truth[:, None] == truth[None, :]
    a[same] = rng.uniform(*within, same.sum())
    a = np.triu(a, 1)
    return a + a.T, truth


def blobs(centers, scales, counts, rng):
    pts = np.concatenate([np.asarray(c) + s * rng.normal(size=(m, 2)) for c, s, m in zip(centers, scales, counts)])
    return pts, np.repeat(np.arange(len(counts)), counts)


def pairwise(pts):
    return np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)


def indicator(truth):
    e = np.eye(truth.max() + 1)[truth]
    return e / np.linalg.norm(e, axis=0)


def random_rotation(k, rng):
    q, r = np.linalg.qr(rng.normal(size=(k, k)))
    return q * np.sign(np.diag(r))


# ------------------------------------------------- recovering the clusters


@pytest.mark.parametrize("k", range(2, 9))
@pytest.mark.parametrize("seed", range(3))
def test_recovers_k_and_blocks_of_noisy_block_affinity(k, seed):
    rng = np.random.default_rng(1000 * seed + k)
    a, truth = noisy_blocks(rng.integers(20, 81, size=k), rng)
    res = self_tuning_spectral_clustering(a, rng=seed)
    assert res.k == k
    assert same_partition(res.labels, truth)
    assert res.labels.dtype == np.int64 and res.labels.shape == truth.shape
    assert set(res.qualities) == set(range(2, 11))


@pytest.mark.parametrize("seed", range(3))
def test_cpqr_starts_in_a_second_thread_change_nothing(seed):
    # the CPQR-started descents run beside the incremental chain when numba has
    # two threads; with one they run in order: the results must be the same bit
    # for bit, and a k where the CPQR start wins must feed the chain's next k
    import numba

    rng = np.random.default_rng(seed)
    a, _ = noisy_blocks(rng.integers(20, 81, size=6), rng, off=0.5)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = self_tuning_spectral_clustering(a, rng=seed)
        numba.set_num_threads(2)
        threaded = self_tuning_spectral_clustering(a, rng=seed)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(threaded.labels, serial.labels)
    np.testing.assert_array_equal(threaded.rotated, serial.rotated)
    assert dict(threaded.qualities) == dict(serial.qualities)
    assert dict(threaded.iterations) == dict(serial.iterations)
    # ... and both are cluster_rotate.m's chain where each k starts from the
    # better of k - 1's two descents (written out here one after the other)
    from intrinsym.clustering.rotation import DEFAULT_MAX_ITER, DEFAULT_STEP, DEFAULT_STOP_TOL, _cpqr_rotation, _rotate

    v = np.asarray(serial.eigenvectors)
    prev = None
    for kk in range(2, 11):
        x = v[:, :kk] if prev is None else np.column_stack([prev, v[:, kk - 1]])
        res = _rotate(np.ascontiguousarray(x), DEFAULT_MAX_ITER, DEFAULT_STEP, DEFAULT_STOP_TOL, True)
        res2 = _rotate(np.ascontiguousarray(v[:, :kk] @ _cpqr_rotation(v[:, :kk])), DEFAULT_MAX_ITER, DEFAULT_STEP,
                       DEFAULT_STOP_TOL, True)
        best = res2 if res2.quality > res.quality else res
        assert serial.qualities[kk] == best.quality
        prev = best.rotated
    # the case exercises the CPQR starts: without them some k ends elsewhere
    assert dict(self_tuning_spectral_clustering(a, rng=seed, cpqr_start=False).qualities) != dict(serial.qualities)


BLOBS3 = ([(0, 0), (10, 0), (5, 8)], [0.3, 1.2, 0.6], [60, 150, 40])
BLOBS5 = ([(0, 0), (12, 0), (0, 12), (12, 12), (6, 6)], [0.2, 1.0, 0.5, 1.2, 0.4], [30, 100, 60, 140, 40])


@pytest.mark.parametrize("config", [BLOBS3, BLOBS5], ids=["3 blobs", "5 blobs"])
@pytest.mark.parametrize("seed", range(3))
def test_gaussian_blobs_of_different_scales_with_local_scaling(config, seed):
    # ZP's motivating example: one global sigma cannot fit all the blobs
    pts, truth = blobs(*config, np.random.default_rng(seed))
    res = self_tuning_spectral_clustering(local_scaling_affinity(pairwise(pts), K=7), rng=seed)
    assert res.k == len(config[2])
    assert same_partition(res.labels, truth)


def test_fixed_k_skips_the_search():
    rng = np.random.default_rng(3)
    a, truth = noisy_blocks([30, 50, 40], rng)
    res = self_tuning_spectral_clustering(a, k=3, rng=0)
    assert list(res.qualities) == [3] and res.k == 3 and same_partition(res.labels, truth)
    assert res.eigenvalues.shape == (3,)
    one = self_tuning_spectral_clustering(a, k=1)
    assert one.k == 1 and np.all(one.labels == 0) and one.qualities[1] == 1.0


def test_original_settings_still_solve_an_easy_case():
    # adaptive_step=False, cpqr_start=False is evrot.cpp / cluster_rotate.m
    rng = np.random.default_rng(5)
    a, truth = noisy_blocks([40, 60, 30], rng)
    res = self_tuning_spectral_clustering(a, adaptive_step=False, cpqr_start=False, rng=0)
    assert res.k == 3 and same_partition(res.labels, truth)
    assert all(1 <= it <= 200 for it in res.iterations.values())


def test_exactly_disconnected_blocks_through_arpack():
    # 4 components of more than dense_limit points: eigenvalue 1 four times
    rng = np.random.default_rng(11)
    a, truth = noisy_blocks([120, 80, 100, 100], rng, off=0.0)
    res = self_tuning_spectral_clustering(a, rng=1, dense_limit=50)
    assert res.n_components == 4
    np.testing.assert_allclose(res.eigenvalues[:4], 1.0, atol=1e-10)
    assert res.k == 4 and same_partition(res.labels, truth)
    assert "arpack" in res.eigen_solver


def test_blocks_linked_only_by_underflowed_affinities():
    # A > 0 is connected, yet eigenvalue 1 is triple to machine precision;
    # a single Lanczos run misses copies of it about half of the time
    rng = np.random.default_rng(12)
    a, truth = noisy_blocks([150, 130, 120], rng, off=0.0)
    a[a == 0] = 1e-300
    np.fill_diagonal(a, 0)
    for seed in range(3):
        res = self_tuning_spectral_clustering(a, rng=seed, k_max=6)
        np.testing.assert_allclose(res.eigenvalues[:3], 1.0, atol=1e-10)
        assert res.k == 3 and same_partition(res.labels, truth)


def test_isolated_points_get_their_own_clusters_without_nan():
    rng = np.random.default_rng(4)
    a, truth = noisy_blocks([30, 40], rng)
    a[5, :] = a[:, 5] = 0.0
    a[50, :] = a[:, 50] = 0.0
    res = self_tuning_spectral_clustering(a, rng=0)
    assert np.all(np.isfinite(res.eigenvectors)) and np.all(np.isfinite(list(res.qualities.values())))
    assert list(res.isolated) == [5, 50]
    assert res.k == 4 and res.k_rotation == 2
    for i in (5, 50):
        assert np.sum(res.labels == res.labels[i]) == 1
    rest = np.setdiff1d(np.arange(truth.size), [5, 50])
    assert same_partition(res.labels[rest], truth[rest])
    none = self_tuning_spectral_clustering(np.zeros((4, 4)))
    assert none.k == 4 and list(none.labels) == [0, 1, 2, 3]


def test_labels_numbered_by_first_appearance():
    rng = np.random.default_rng(8)
    a, truth = noisy_blocks([25, 35, 30], rng)
    perm = rng.permutation(truth.size)
    res = self_tuning_spectral_clustering(a[np.ix_(perm, perm)], rng=0)
    assert res.labels[0] == 0
    assert np.array_equal(res.labels, canonical(res.labels))


# ---------------------------------------------- the steps, by definition


def test_normalized_affinity_spectrum():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1, (60, 60))
    a = a + a.T
    np.fill_diagonal(a, 5.0)  # the diagonal is ignored
    lap = normalized_affinity(a)
    np.testing.assert_allclose(lap, lap.T)
    assert np.all(np.diag(lap) == 0)
    w, v = np.linalg.eigh(lap)
    assert w.min() >= -1 - 1e-12 and w.max() <= 1 + 1e-12
    assert w[-1] == pytest.approx(1.0, abs=1e-12)
    np.fill_diagonal(a, 0.0)
    d = np.sqrt(a.sum(1))  # the top eigenvector is D^1/2 1
    np.testing.assert_allclose(np.abs(v[:, -1]), d / np.linalg.norm(d), atol=1e-10)
    res = self_tuning_spectral_clustering(a, k=2)
    assert res.eigenvalues[0] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(res.eigenvalues) <= 1e-12)


def test_normalized_affinity_zero_row_stays_zero():
    a = np.ones((4, 4))
    a[2, :] = a[:, 2] = 0
    lap = normalized_affinity(a)
    assert np.all(np.isfinite(lap)) and np.all(lap[2] == 0)


def test_cost_and_quality_at_the_optimum_and_at_the_worst():
    truth = np.repeat(np.arange(4), [5, 9, 3, 7])
    x = indicator(truth)
    n, k = x.shape
    assert rotation_cost(x) == pytest.approx(n)
    assert alignment_quality(x) == pytest.approx(1.0)
    flat = np.ones((n, k))  # every row spread evenly: J = n k, Q = 1/k
    assert rotation_cost(flat) == pytest.approx(n * k)
    assert alignment_quality(flat) == pytest.approx(1.0 / k)
    # sign flips and column permutations do not change J
    assert rotation_cost(-x[:, ::-1]) == pytest.approx(n)
    # an all-zero row counts as aligned (no NaN)
    assert rotation_cost(np.vstack([x, np.zeros(k)])) == pytest.approx(n + 1)


def test_rotation_recovers_an_indicator_basis():
    rng = np.random.default_rng(2)
    truth = np.repeat(np.arange(5), [20, 30, 40, 50, 60])
    x = indicator(truth) @ random_rotation(5, rng)
    assert alignment_quality(x) < 0.9
    z, r, q, sweeps = rotate_eigenvectors(x)
    np.testing.assert_allclose(r.T @ r, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(z, x @ r, atol=1e-12)
    assert q == pytest.approx(alignment_quality(z))
    assert q > 1 - 1e-3  # evrot.cpp's stopping rule: < 1e-3 gained over two sweeps
    assert same_partition(np.argmax(z**2, axis=1), truth)
    z, r, q, sweeps = rotate_eigenvectors(x, stop_tol=1e-12, max_iter=500)
    assert q > 1 - 1e-8
    np.testing.assert_allclose(np.sort(np.abs(z).max(axis=1) ** 2), np.sort(1 / np.bincount(truth)[truth]), rtol=1e-6)


@pytest.mark.parametrize("k", [2, 3, 5])
def test_analytic_gradient_matches_central_differences(k):
    rng = np.random.default_rng(k)
    x = rng.normal(size=(40, k))
    theta = rng.uniform(-np.pi, np.pi, k * (k - 1) // 2)
    grad = rotation_cost_gradient(x, theta)
    h = 1e-6
    fd = np.empty_like(grad)
    for t in range(theta.size):
        e = np.zeros_like(theta)
        e[t] = h
        up = rotation_cost(x @ givens_rotation(theta + e, k))
        down = rotation_cost(x @ givens_rotation(theta - e, k))
        fd[t] = (up - down) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_givens_rotation_is_orthogonal_with_det_one():
    rng = np.random.default_rng(1)
    r = givens_rotation(rng.normal(size=6), 4)
    np.testing.assert_allclose(r.T @ r, np.eye(4), atol=1e-13)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # one angle on columns (0, 1): the evrot.cpp convention
    c, s = np.cos(0.3), np.sin(0.3)
    np.testing.assert_allclose(givens_rotation([0.3], 2), [[c, s], [-s, c]])


def test_result_rotation_is_orthogonal_and_reproduces_rotated_vectors():
    rng = np.random.default_rng(6)
    a, truth = noisy_blocks([30, 50, 40, 60], rng)
    res = self_tuning_spectral_clustering(a, rng=0)
    kr = res.k_rotation
    r = res.rotation
    assert r.shape == (kr, kr)
    np.testing.assert_allclose(r.T @ r, np.eye(kr), atol=1e-10)
    np.testing.assert_allclose(res.eigenvectors[:, :kr] @ r, res.rotated, atol=1e-10)
    np.testing.assert_array_equal(res.labels, canonical(np.argmax(res.rotated**2, axis=1)))
    n = truth.size
    assert res.costs[kr] == pytest.approx(n * (1 - (res.qualities[kr] - 1) * kr))


def test_tie_rule_prefers_the_largest_k():
    # 4 disconnected blocks: Q_2 = Q_3 = Q_4 = 1 (rows outside the chosen
    # components are zero), Q_5 < 1 -> the largest k within 1e-3 wins: 4
    rng = np.random.default_rng(9)
    a, truth = noisy_blocks([20, 30, 25, 35], rng, off=0.0)
    res = self_tuning_spectral_clustering(a, k_max=7)
    for k in (2, 3, 4):
        assert res.qualities[k] == pytest.approx(1.0, abs=1e-9)
    assert res.qualities[5] < 1 - 1e-3
    assert res.k == 4 and same_partition(res.labels, truth)
    # everything is a tie with a tolerance of 1: the largest k tried
    assert self_tuning_spectral_clustering(a, k_max=7, tie_tolerance=1.0).k_rotation == 7
    # k_min = 1: Q_1 = 1 by definition, and the largest tie still wins
    res1 = self_tuning_spectral_clustering(a, k_max=7, k_min=1)
    assert res1.qualities[1] == 1.0 and res1.k == 4


def test_local_scales_on_a_hand_example():
    x = np.array([0.0, 1.0, 3.0, 6.0, 10.0])
    d = np.abs(x[:, None] - x[None, :])
    np.testing.assert_allclose(local_scales(d, K=1), [1, 1, 2, 3, 4])
    np.testing.assert_allclose(local_scales(d, K=2), [3, 2, 3, 4, 7])
    np.testing.assert_allclose(local_scales(d, K=99), [10, 9, 7, 6, 10])  # clamped to n-1
    a = local_scaling_affinity(d, K=2)
    sigma = np.array([3, 2, 3, 4, 7.0])
    expected = np.exp(-(d**2) / np.outer(sigma, sigma))
    np.fill_diagonal(expected, 0)
    np.testing.assert_allclose(a, expected)


def test_local_scaling_handles_coincident_points_and_asymmetry():
    d = np.array([[0, 0, 0, 5.0], [0, 0, 0, 5], [0, 0, 0, 5], [5, 5, 5, 0]])
    a = local_scaling_affinity(d, K=2)  # sigma 0 for the three copies
    assert np.all(np.isfinite(a)) and np.allclose(a, a.T)
    assert a[0, 1] == 1.0
    da = np.array([[0, 1.0, 2], [1.2, 0, 1], [2, 1, 0]])  # e.g. fast marching
    np.testing.assert_allclose(local_scaling_affinity(da, K=1), local_scaling_affinity((da + da.T) / 2, K=1))


def test_gaussian_affinity_formula():
    d = np.array([[0, 1.0, 2.0], [1.0, 0, 3.0], [2.0, 3.0, 0]])
    a = gaussian_affinity(d, 2.0)
    expected = np.exp(-(d**2) / 4.0)
    np.fill_diagonal(expected, 0)
    np.testing.assert_allclose(a, expected)


def test_input_is_not_modified():
    rng = np.random.default_rng(0)
    a, _ = noisy_blocks([10, 12], rng)
    np.fill_diagonal(a, 3.0)
    before = a.copy()
    self_tuning_spectral_clustering(a)
    normalized_affinity(a)
    local_scaling_affinity(a)
    np.testing.assert_array_equal(a, before)


def test_result_is_frozen_and_read_only():
    rng = np.random.default_rng(0)
    a, _ = noisy_blocks([10, 12], rng)
    res = self_tuning_spectral_clustering(a)
    assert isinstance(res, SpectralClustering)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.k = 3
    with pytest.raises(ValueError):
        res.labels[0] = 7
    with pytest.raises(TypeError):
        res.qualities[2] = 0.0


# --------------------------------------------------------------- determinism


def test_same_input_and_rng_give_identical_results():
    rng = np.random.default_rng(21)
    a, _ = noisy_blocks([90, 120, 70], rng)  # 280 points: ARPACK path
    r1 = self_tuning_spectral_clustering(a, rng=7)
    r2 = self_tuning_spectral_clustering(a, rng=np.random.default_rng(7))
    assert "arpack" in r1.eigen_solver
    np.testing.assert_array_equal(r1.labels, r2.labels)
    np.testing.assert_array_equal(r1.eigenvectors, r2.eigenvectors)
    assert dict(r1.qualities) == dict(r2.qualities)


def test_different_rng_same_labels_on_a_clear_cut_problem():
    rng = np.random.default_rng(22)
    a, truth = noisy_blocks([90, 120, 70, 60], rng)
    labels = [self_tuning_spectral_clustering(a, rng=s).labels for s in range(4)]
    for lab in labels:
        np.testing.assert_array_equal(lab, labels[0])
    assert same_partition(labels[0], truth)


@settings(max_examples=25, deadline=None)
@given(
    sizes=st.lists(st.integers(4, 15), min_size=2, max_size=5),
    seed=st.integers(0, 2**32 - 1),
)
def test_permuting_the_affinity_permutes_the_labels(sizes, seed):
    rng = np.random.default_rng(seed)
    a, truth = noisy_blocks(sizes, rng, off=0.02)
    perm = rng.permutation(truth.size)
    base = self_tuning_spectral_clustering(a, k_max=min(8, truth.size), rng=0)
    moved = self_tuning_spectral_clustering(a[np.ix_(perm, perm)], k_max=min(8, truth.size), rng=0)
    assert moved.k == base.k
    assert same_partition(moved.labels, base.labels[perm])


# ---------------------------------------------------------------- errors

GOOD = np.array([[0, 1.0, 0.5], [1.0, 0, 0.2], [0.5, 0.2, 0]])


@pytest.mark.parametrize(
    "affinity, match",
    [
        (np.ones((3, 4)), "square"),
        (np.ones(5), "square"),
        (np.ones((2, 2, 2)), "square"),
        (np.zeros((1, 1)), "at least 2"),
        (np.array([[0, 1.0], [0.5, 0]]), "symmetric"),
        (np.array([[0, -1.0], [-1.0, 0]]), "non-negative"),
        (np.array([[0, np.nan], [np.nan, 0]]), "finite"),
        (np.array([[0, np.inf], [np.inf, 0]]), "finite"),
        (np.array([["a", "b"], ["c", "d"]]), "numeric"),
        (np.ones((3, 3), bool), "numeric"),
        (scipy.sparse.csr_matrix(GOOD), "dense"),
    ],
)
def test_bad_affinity(affinity, match):
    with pytest.raises(InputError, match=match):
        self_tuning_spectral_clustering(affinity)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(k_max=1), "k_max"),
        (dict(k_max=4), "k_max"),
        (dict(k_max=2.0), "k_max"),
        (dict(k_max=3, k_min=0), "k_min"),
        (dict(k_max=2, k_min=3), "k_min"),
        (dict(k=0), "k must"),
        (dict(k=4), "k must"),
        (dict(k=True), "k must"),
        (dict(tie_tolerance=-1e-3), "tie_tolerance"),
        (dict(tie_tolerance=float("nan")), "tie_tolerance"),
        (dict(symmetry_tol=-1), "symmetry_tol"),
        (dict(max_iter=-1), "max_iter"),
        (dict(step=0), "step"),
        (dict(stop_tol=-1), "stop_tol"),
        (dict(dense_limit=0), "dense_limit"),
        (dict(split_tol=-1), "split_tol"),
        (dict(eigen_tol=-1), "eigen_tol"),
        (dict(rng="seed"), "rng"),
        (dict(rng=-3), "seed"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(InputError, match=match):
        self_tuning_spectral_clustering(GOOD, **kwargs)


def test_symmetry_tolerance_is_relative():
    a = GOOD * 1e6
    a[0, 1] += 1e-4  # 1e-10 relative: accepted and symmetrised
    res = self_tuning_spectral_clustering(a, k=2)
    assert res.k == 2
    with pytest.raises(InputError, match="symmetric"):
        self_tuning_spectral_clustering(a, k=2, symmetry_tol=1e-12)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: local_scaling_affinity(-GOOD), "non-negative"),
        (lambda: local_scaling_affinity(np.full((3, 3), np.nan)), "finite"),
        (lambda: local_scaling_affinity(np.ones((2, 3))), "square"),
        (lambda: local_scaling_affinity(GOOD, K=0), "K must"),
        (lambda: local_scales(GOOD, K=1.5), "K must"),
        (lambda: gaussian_affinity(GOOD, 0.0), "sigma"),
        (lambda: gaussian_affinity(GOOD, float("inf")), "sigma"),
        (lambda: gaussian_affinity(np.ones(3), 1.0), "square"),
        (lambda: normalized_affinity(-GOOD), "non-negative"),
        (lambda: rotation_cost(np.ones(3)), r"\(n, k\)"),
        (lambda: alignment_quality(np.full((3, 2), np.nan)), "finite"),
        (lambda: rotate_eigenvectors(np.ones((3, 2)), step=-1), "step"),
        (lambda: rotation_cost_gradient(np.ones((3, 3)), [0.0]), "angles"),
        (lambda: givens_rotation([0.0, 1.0], 2), "angles"),
        (lambda: givens_rotation([], 0), "k must"),
    ],
)
def test_bad_helper_inputs(call, match):
    with pytest.raises(InputError, match=match):
        call()


def test_error_messages_are_one_line():
    for bad in (np.ones((3, 4)), np.array([[0, 1.0], [0.5, 0]]), np.array([[0, -1.0], [-1.0, 0]])):
        with pytest.raises(InputError) as info:
            self_tuning_spectral_clustering(bad)
        assert "\n" not in str(info.value)


def test_underflowing_eigenvector_rows_do_not_divide_by_zero():
    # a point tied to the rest by weights near the underflow limit gets
    # eigenvector entries whose squares are subnormal; the rotation must treat
    # its row as empty instead of dividing by zero (seen on SCM affinities)
    rng = np.random.default_rng(0)
    n = 40
    A = np.zeros((n + 1, n + 1))
    A[:20, :20] = rng.uniform(0.6, 1.0, (20, 20))
    A[20:n, 20:n] = rng.uniform(0.6, 1.0, (20, 20))
    A[0, 20] = 1e-3
    A[n, 0] = 1e-300
    A = (A + A.T) / 2
    np.fill_diagonal(A, 0)
    res = self_tuning_spectral_clustering(A, k_max=6, rng=0)
    assert len(set(res.labels[:20].tolist())) == 1 and len(set(res.labels[20:n].tolist())) == 1
    assert res.labels[0] != res.labels[20]


def test_local_scales_counted_outside_the_own_group():
    # two tight groups of identical points: plain local scaling gives them a zero
    # scale (floored to the smallest positive one); with groups, the K-th
    # neighbour is taken in the other group
    x = np.array([0.0, 0.0, 0.0, 5.0, 5.0, 5.0, 7.0])
    d = np.abs(x[:, None] - x[None, :])
    groups = np.array([0, 0, 0, 1, 1, 1, 2])
    a = local_scaling_affinity(d, K=1, groups=groups)
    sigma = np.array([5, 5, 5, 2, 2, 2, 2.0])
    expected = np.exp(-(d**2) / np.outer(sigma, sigma))
    np.fill_diagonal(expected, 0)
    np.testing.assert_allclose(a, expected)
    # K larger than the points of other groups: the plain scale is kept
    plain = local_scaling_affinity(d, K=4)
    np.testing.assert_allclose(local_scaling_affinity(d, K=4, groups=np.zeros(7, int)), plain)


def test_overwrite_affinity_gives_the_same_clustering():
    rng = np.random.default_rng(5)
    pts = np.r_[rng.normal(0, 0.3, (40, 2)), rng.normal(3, 0.3, (40, 2)), rng.normal((0, 3), 0.3, (40, 2))]
    a = local_scaling_affinity(np.linalg.norm(pts[:, None] - pts[None], axis=2), K=7)
    ref = self_tuning_spectral_clustering(a.copy(), rng=0)
    got = self_tuning_spectral_clustering(a, rng=0, overwrite_affinity=True)
    np.testing.assert_array_equal(got.labels, ref.labels)
    assert got.k == ref.k == 3


def test_unchecked_affinity_gives_the_same_clustering_and_checked_one_still_refuses():
    rng = np.random.default_rng(7)
    pts = np.r_[rng.normal(0, 0.3, (40, 2)), rng.normal(3, 0.3, (40, 2))]
    a = local_scaling_affinity(np.linalg.norm(pts[:, None] - pts[None], axis=2), K=7)
    ref = self_tuning_spectral_clustering(a, rng=0)
    got = self_tuning_spectral_clustering(a, rng=0, check_affinity=False)
    np.testing.assert_array_equal(got.labels, ref.labels)
    assert got.qualities == ref.qualities
    bad = a.copy()
    bad[0, 1] = -1.0
    with pytest.raises(InputError, match="non-negative"):
        self_tuning_spectral_clustering(bad, rng=0)


def test_sparse_products_match_dense_eigenvectors():
    # far-apart blobs: most locally scaled affinities underflow, the CSR path is taken
    from intrinsym.clustering.eigen import _sparse_if_worth_it

    rng = np.random.default_rng(6)
    pts = np.r_[[rng.normal(c, 0.2, (60, 2)) for c in ((0, 0), (5, 0), (0, 5), (5, 5))]].reshape(-1, 2)
    lap = normalized_affinity(local_scaling_affinity(np.linalg.norm(pts[:, None] - pts[None], axis=2), K=7))
    sp = _sparse_if_worth_it(lap)
    assert not isinstance(sp, np.ndarray)
    x = rng.normal(size=len(lap))
    np.testing.assert_allclose(sp @ x, lap @ x, atol=1e-10)
    assert isinstance(_sparse_if_worth_it(np.ones((5, 5))), np.ndarray)  # dense stays dense


def test_tiled_symmetry_check_and_symmetrisation_match_the_plain_loops():
    from intrinsym.clustering._checks import _scan_square
    from intrinsym.clustering.eigen import _symmetrize_inplace

    rng = np.random.default_rng(0)
    n = 150  # more than two tiles of 64
    a = rng.random((n, n))
    a = a + a.T
    assert _scan_square(a, 1e-9)[2] == -1
    b = a.copy()
    b[3, 140] += 1.0  # far from the diagonal, in another tile
    b[100, 120] += 1.0
    assert _scan_square(b, 1e-9)[2] == 3 * n + 140  # the first in row order
    c = rng.random((n, n))
    want = (c + c.T) / 2
    _symmetrize_inplace(c)
    np.testing.assert_array_equal(c, want)


def test_local_scaling_affinity_in_the_distances_own_memory():
    rng = np.random.default_rng(1)
    P = rng.normal(size=(40, 2))
    d = np.linalg.norm(P[:, None] - P[None], axis=2)
    groups = np.repeat(np.arange(8), 5)
    want = local_scaling_affinity(d, K=5, groups=groups)
    mine = d.copy()
    got = local_scaling_affinity(mine, K=5, groups=groups, overwrite_dist=True)
    assert np.shares_memory(got, mine)
    np.testing.assert_array_equal(got, want)
    assert not np.shares_memory(want, d)
