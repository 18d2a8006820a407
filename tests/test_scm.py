"""The translation upper bound and the SCM (paper, Sec. 6)."""

import numpy as np
import pytest

from intrinsym.symmetries import translation_bounds


def test_translation_of_a_grid_is_an_isometry():
    # on a flat grid a translation by a grid step maps the grid onto itself:
    # the mutually closest points are the translated ones and D_t = 0
    xs = np.arange(12.0)
    X = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)
    D = np.linalg.norm(X[:, None] - X[None], axis=2)
    nbr, bound = translation_bounds(D, X, knn=4)
    interior = ((X > 0.5) & (X < 10.5)).all(axis=1)
    steps = np.abs(X[nbr] - X[:, None]).sum(axis=2)  # 1 for an axis step
    sel = interior[:, None] & (steps == 1)
    assert sel.sum() == 4 * interior.sum()
    np.testing.assert_allclose(bound[sel], 0, atol=1e-12)


def test_translation_bound_grows_when_the_map_is_not_an_isometry():
    # a bent strip: translating along the bend is not intrinsic, D_t > 0
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 10, (200, 2))
    D = np.linalg.norm(X[:, None] - X[None], axis=2) * (1 + 0.3 * (X[:, None, 0] + X[None, :, 0]) / 20)
    _, bound = translation_bounds(D, X, knn=6)
    assert np.isfinite(bound).mean() > 0.9
    assert np.nanmedian(np.where(np.isfinite(bound), bound, np.nan)) > 0.01


def test_far_translation_bound_of_a_grid_is_zero():
    # any grid translation maps the overlap of the grid with its copy onto itself
    from intrinsym.symmetries.scm import far_translation_bounds

    xs = np.arange(10.0)
    X = np.stack(np.meshgrid(xs, xs), -1).reshape(-1, 2)
    D = np.linalg.norm(X[:, None] - X[None], axis=2)
    pairs = np.array([[0, 55], [3, 99], [12, 47]])
    np.testing.assert_allclose(far_translation_bounds(D, X, pairs), 0, atol=1e-12)


def test_strided_translation_bound_stays_close_to_the_full_one():
    # the RMS of eq. (2) over every k-th correspondence estimates the full one
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 20, (700, 2))
    D = np.linalg.norm(X[:, None] - X[None], axis=2) * (1 + 0.2 * (X[:, None, 1] + X[None, :, 1]) / 40)
    _, full = translation_bounds(D, X, knn=6, max_points=10_000)
    _, strided = translation_bounds(D, X, knn=6, max_points=100)  # every 7th point
    ok = np.isfinite(full) & np.isfinite(strided)
    assert ok.mean() > 0.9
    rel = np.abs(strided[ok] - full[ok]) / np.maximum(full[ok], 1e-12)
    assert np.median(rel) < 0.1 and not np.allclose(strided[ok], full[ok])


def _bounds_by_definition(D, X, nbr, stride):
    # eq. (2)'s RMS over mutually closest points of X and X + t, t = x_b - x_a, straight from the definition
    m, k = nbr.shape
    out = np.full((m, k), np.inf)

    def nearest(p, t):
        cands = [p] + list(nbr[p])
        d = [float(np.sum(((X[q] - X[p]) - t) ** 2)) for q in cands]
        c = int(np.argmin(d))
        return cands[c], d[c]

    for a in range(m):
        for kk, b in enumerate(nbr[a]):
            t = X[b] - X[a]
            devs = []
            for p in range(0, m, stride):
                best, _ = nearest(p, t)
                back, bd = nearest(best, -t)
                if back == p and bd <= 0.25 * float(t @ t):
                    devs.append(D[a, p] - D[b, best])
            if devs:
                out[a, kk] = np.sqrt(np.mean(np.square(devs)))
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_translation_bounds_follow_their_definition(dim):
    rng = np.random.default_rng(dim)
    X = rng.uniform(0, 6, (90, dim))
    D = np.linalg.norm(X[:, None] - X[None], axis=2) * (1 + 0.1 * X[:, None, 0] * X[None, :, 0] / 36)
    for max_points in (1000, 30):
        nbr, bound = translation_bounds(D, X, knn=5, max_points=max_points)
        np.testing.assert_allclose(bound, _bounds_by_definition(D, X, nbr, -(-90 // max_points)), rtol=1e-12,
                                   atol=1e-12)


def _mirror_voting():
    # a 2D grid, mirrored about x = 5.5: one exact voted set, and one set of the same pairs shifted by one column
    from intrinsym.voting.vote import _assemble

    xs = np.arange(12.0)
    X = np.stack(np.meshgrid(xs, np.arange(4.0)), -1).reshape(-1, 2)
    D = np.linalg.norm(X[:, None] - X[None], axis=2)
    index = {tuple(p): k for k, p in enumerate(X)}
    mirror = np.array(sorted({tuple(sorted((k, index[(11.0 - x, y)]))) for k, (x, y) in enumerate(X) if x != 11.0 - x}))
    off = np.array(sorted({tuple(sorted((k, index[(min(12.0 - x, 11.0), y)]))) for k, (x, y) in enumerate(X)
                           if x != min(12.0 - x, 11.0)}))
    n = len(X)
    codes = np.union1d(mirror[:, 0] * n + mirror[:, 1], off[:, 0] * n + off[:, 1])
    voting = _assemble([mirror, off], [(tuple(mirror[0]), tuple(mirror[5])), (tuple(off[0]), tuple(off[5]))],
                       codes, n, 2, {})
    return D, X, voting, mirror, off


def test_set_deviations_are_eq2_rms_and_zero_for_an_isometry():
    from intrinsym.symmetries import set_deviations
    from intrinsym.voting import criterion_deviation

    D, X, voting, mirror, off = _mirror_voting()
    got = set_deviations(D, voting)
    assert got[0] == pytest.approx(0.0, abs=1e-12)
    a, b = tuple(off[0]), tuple(off[5])
    want = np.sqrt(np.mean(np.maximum(criterion_deviation(D, a, off), criterion_deviation(D, b, off)) ** 2))
    assert got[1] == pytest.approx(want, rel=1e-12) and want > 0.1


def test_scm_with_precomputed_set_deviations_is_the_same():
    from intrinsym.symmetries import set_deviations, symmetry_correspondence

    D, X, voting, mirror, _ = _mirror_voting()
    members = np.arange(len(voting.pairs))
    plain = symmetry_correspondence(D, X, voting, members, sigma=0.1, coverage=0.3)
    given_dev = symmetry_correspondence(D, X, voting, members, sigma=0.1, coverage=0.3,
                                        set_deviation=set_deviations(D, voting))
    np.testing.assert_array_equal(plain.affinity, given_dev.affinity)
    np.testing.assert_array_equal(plain.dissimilarity, given_dev.dissimilarity)
    # the exact mirror's pairs are the most similar entries: C = 1
    local = {p: k for k, p in enumerate(plain.points)}
    assert all(plain.affinity[local[i], local[j]] == 1.0 for i, j in mirror)
