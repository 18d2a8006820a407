"""EMD-hat between 1D histograms (Pele & Werman 2009), checked against pyemd 1.1.0 and an LP."""

from __future__ import annotations

import numpy as np
import pytest

from hypothesis import given, settings
from hypothesis import strategies as st

from intrinsym.errors import InputError
from intrinsym.scales.emd import emd_hat_1d, emd_hat_matrix, emd_hat_nearest, ground_distance_matrix


def random_profile(rng, n=10):
    """Unnormalised histograms of the kinds the SSM meets (IDP magnitudes 0-300)."""
    kind = rng.integers(7)
    if kind == 0:
        return rng.uniform(0, 300, n)
    if kind == 1:  # many empty bins
        return rng.uniform(0, 300, n) * (rng.random(n) < 0.35)
    if kind == 2:  # single-bin mass
        x = np.zeros(n)
        x[rng.integers(n)] = rng.uniform(0, 300)
        return x
    if kind == 3:  # IDP-like: mass in the first bins, decaying
        return rng.uniform(0, 300) * np.exp(-np.arange(n) / rng.uniform(0.3, 3)) * (rng.random(n) < 0.8)
    if kind == 4:  # small integers: ties and equal sums
        return rng.integers(0, 4, n).astype(float)
    if kind == 5:  # tiny mass
        return rng.uniform(0, 1e-3, n)
    return np.zeros(n)  # all empty


def random_pairs(seed, count, n=10):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        p = random_profile(rng, n)
        r = k % 5
        if r == 0:
            q = rng.permutation(p)  # equal sums
        elif r == 1:
            q = p * rng.uniform(0.01, 100)  # very different sums
        else:
            q = random_profile(rng, n)
        out.append((p, q))
    return out


def lp_emd_hat(p, q, G, alpha):
    """EMD-hat by a generic LP (scipy HiGHS): independent of pyemd."""
    from scipy.optimize import linprog

    n = len(p)
    c = G.ravel()
    A_ub = np.zeros((2 * n, n * n))
    for i in range(n):
        A_ub[i, i * n : (i + 1) * n] = 1  # sum_j F_ij <= p_i
        A_ub[n + i, i::n] = 1  # sum_i F_ij <= q_j
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.r_[p, q],
        A_eq=np.ones((1, n * n)),
        b_eq=[min(p.sum(), q.sum())],
        bounds=(0, None),
        method="highs",
    )
    assert res.status == 0
    return res.fun + alpha * abs(p.sum() - q.sum())


def test_agrees_with_pyemd():
    pyemd = pytest.importorskip("pyemd")
    G = ground_distance_matrix(10)
    pairs = random_pairs(0, 3500)
    ours = np.array([emd_hat_1d(p, q) for p, q in pairs])
    ref = np.array([pyemd.emd(p, q, G) for p, q in pairs])
    # measured: max |difference| 1.1e-11 at values up to ~2.7e4 (relative ~1e-15)
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-9)
    # the same through the matrix kernel
    H = np.array([p for p, _ in pairs[:300]] + [q for _, q in pairs[:300]])
    S = emd_hat_matrix(H)
    idx = np.arange(300)
    np.testing.assert_allclose(S[idx, idx + 300], ref[:300], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("bin_width, penalty", [(0.37, -1.0), (1.0, 0.0), (2.0, 3.5), (1.0, 40.0)])
def test_agrees_with_pyemd_other_parameters(bin_width, penalty):
    pyemd = pytest.importorskip("pyemd")
    G = ground_distance_matrix(10, bin_width)
    for p, q in random_pairs(1, 300):
        ours = emd_hat_1d(p, q, bin_width, extra_mass_penalty=penalty)
        ref = pyemd.emd(p, q, G, extra_mass_penalty=penalty)
        assert ours == pytest.approx(ref, rel=1e-12, abs=1e-9)


def test_pyemd_cpp_backend_within_its_rounding():
    # the C++ backend rounds P, Q to units of max(sum)/1e6 and G to units of
    # max(G)/1e6 before an integer min-cost flow (emd_hat_impl.hpp); each of the
    # 2l mass roundings moves the cost by <= max(G) per unit, the cost rounding by
    # <= max(sum) * max(G) / 2e6 in all: bound (l + 1/2) 1e-6 max(sum) max(G).
    pyemd = pytest.importorskip("pyemd")
    G = ground_distance_matrix(10)
    worst = 0.0
    for p, q in random_pairs(2, 1000):
        ms = max(p.sum(), q.sum())
        if ms == 0:
            continue
        err = abs(emd_hat_1d(p, q) - pyemd.emd(p, q, G, backend="cpp")) / (ms * G.max())
        worst = max(worst, err)
    assert worst <= 10.5e-6
    assert worst > 1e-9  # the cpp backend really rounds (not the exact value)


def test_agrees_with_lp():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 10):
        G = ground_distance_matrix(n, 0.8)
        for _ in range(40):
            p, q = random_profile(rng, n), random_profile(rng, n)
            for alpha in (-1.0, 0.0):
                ref = lp_emd_hat(p, q, G, G.max() if alpha == -1.0 else alpha)
                assert emd_hat_1d(p, q, 0.8, alpha) == pytest.approx(ref, rel=1e-7, abs=1e-7)


def test_hand_examples():
    e = np.eye(10)
    # mass 1 moved by 3 bins
    assert emd_hat_1d(e[2], e[5]) == 3.0
    assert emd_hat_1d(e[2], e[5], bin_width=0.25) == 0.75
    # extra mass only: penalty max(G) = 9 bin widths per unit
    assert emd_hat_1d(e[4], 3 * e[4]) == 18.0
    assert emd_hat_1d(e[4], 3 * e[4], bin_width=2.0) == 36.0
    assert emd_hat_1d(e[4], 3 * e[4], extra_mass_penalty=0.5) == 1.0
    # split mass: 2 units in the middle to 1 unit on each side
    assert emd_hat_1d([0, 2, 0], [1, 0, 1]) == 2.0
    # partial matching picks the nearer source: match bin 3 -> 2 (cost 1), leave bin 0
    assert emd_hat_1d([1, 0, 0, 1], [0, 0, 1, 0]) == 1.0 + 3.0
    # 3 units vs 1 unit one bin away: cost 1 plus excess 2 * max(G) = 6
    assert emd_hat_1d([3, 0, 0, 0], [0, 1, 0, 0]) == 7.0
    # empty vs anything: penalty only
    assert emd_hat_1d(np.zeros(10), e[7] * 2.5) == 2.5 * 9
    assert emd_hat_1d(np.zeros(4), np.zeros(4)) == 0.0
    # one bin: no ground distance at all
    assert emd_hat_1d([3.0], [1.0]) == 0.0


def test_metric_properties_equal_mass():
    rng = np.random.default_rng(4)
    H = rng.uniform(0, 300, (60, 10)) * (rng.random((60, 10)) < 0.6)
    H[:, 0] += 1.0
    H *= (1000.0 / H.sum(1))[:, None]  # equal mass
    S = emd_hat_matrix(H)
    assert np.all(np.diag(S) == 0.0)
    np.testing.assert_array_equal(S, S.T)
    off = ~np.eye(len(H), dtype=bool)
    assert np.all(S[off] > 0)
    # triangle inequality on all triples
    viol = S[:, None, :] - (S[:, :, None] + S[None, :, :])
    assert viol.max() <= 1e-9 * S.max()
    # equal mass, 1D: EMD = sum of |cumulative differences| (closed form)
    ref = np.abs(np.cumsum(H[:, None, :] - H[None, :, :], axis=-1)[..., :-1]).sum(-1)
    np.testing.assert_allclose(S, ref, rtol=1e-12, atol=1e-9)


def test_metric_unequal_mass():
    # with alpha = max(G) >= max(G)/2, EMD-hat is a metric (Pele & Werman 2009)
    rng = np.random.default_rng(5)
    H = np.array([random_profile(rng) for _ in range(50)])
    S = emd_hat_matrix(H)
    np.testing.assert_array_equal(S, S.T)
    viol = S[:, None, :] - (S[:, :, None] + S[None, :, :])
    assert viol.max() <= 1e-9 * max(S.max(), 1.0)


def test_matrix_rows_and_scaling():
    rng = np.random.default_rng(6)
    H = np.array([random_profile(rng) for _ in range(41)])
    S = emd_hat_matrix(H)
    for i in (0, 7, 40):
        for j in (0, 3, 40):
            assert S[i, j] == emd_hat_1d(H[i], H[j])
    rows = np.array([40, 3, 3, 0])
    np.testing.assert_array_equal(emd_hat_matrix(H, rows=rows), S[rows])
    assert emd_hat_matrix(H, rows=np.zeros(0, int)).shape == (0, 41)
    # the ground distance scale only rescales the matrix
    np.testing.assert_allclose(emd_hat_matrix(H, bin_width=0.3), 0.3 * S, rtol=1e-13, atol=0)
    assert emd_hat_matrix(np.zeros((0, 10))).shape == (0, 0)
    assert emd_hat_matrix(H[:1]).shape == (1, 1)


@pytest.mark.parametrize(
    "p, q, kw, match",
    [
        ([1.0, -1.0], [1.0, 1.0], {}, "non-negative"),
        ([1.0, np.nan], [1.0, 1.0], {}, "finite"),
        ([1.0, 1.0], [1.0, np.inf], {}, "finite"),
        ([1.0, 1.0], [1.0, 1.0, 1.0], {}, "same length"),
        ([[1.0, 1.0]], [1.0, 1.0], {}, "shape"),
        ([], [], {}, "at least one bin"),
        (["a", "b"], [1.0, 1.0], {}, "real"),
        ([1.0, 1.0], [1.0, 1.0], {"bin_width": 0.0}, "bin_width"),
        ([1.0, 1.0], [1.0, 1.0], {"bin_width": np.nan}, "bin_width"),
        ([1.0, 1.0], [1.0, 1.0], {"extra_mass_penalty": -2.0}, "extra_mass_penalty"),
    ],
)
def test_errors_1d(p, q, kw, match):
    with pytest.raises(InputError, match=match) as info:
        emd_hat_1d(p, q, **kw)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "H, kw, match",
    [
        (np.ones(10), {}, "shape"),
        (-np.ones((3, 10)), {}, "non-negative"),
        (np.full((3, 10), np.nan), {}, "finite"),
        (np.ones((3, 10)), {"rows": [3]}, r"rows must lie in \[0, 3\)"),
        (np.ones((3, 10)), {"rows": [-1]}, "rows must lie"),
        (np.ones((3, 10)), {"rows": [[0]]}, "1D"),
        (np.ones((3, 10)), {"rows": [0.5]}, "integers"),
        (np.ones((3, 10)), {"bin_width": -1.0}, "bin_width"),
    ],
)
def test_errors_matrix(H, kw, match):
    with pytest.raises(InputError, match=match):
        emd_hat_matrix(H, **kw)


@pytest.mark.parametrize("penalty", [-1.0, 0.0, 2.5])
def test_nearest_is_the_argmin_of_the_matrix(penalty):
    rng = np.random.default_rng(11)
    R = np.array([random_profile(rng) for _ in range(300)])
    # duplicates and a query equal to one of them: ties go to the lowest index, as argmin's
    R[250] = R[17]
    R[251] = R[17]
    Q = np.vstack([np.array([random_profile(rng) for _ in range(200)]), R[17], R[5] * 1.5, np.zeros((1, 10))])
    S = emd_hat_matrix(np.vstack([R, Q]), rows=np.arange(len(R), len(R) + len(Q)),
                       extra_mass_penalty=penalty)[:, :len(R)]
    idx, val = emd_hat_nearest(Q, R, extra_mass_penalty=penalty)
    np.testing.assert_array_equal(idx, np.argmin(S, axis=1))
    np.testing.assert_array_equal(val, S[np.arange(len(Q)), idx])
    if penalty != 0.0:  # without a penalty a lighter profile is free to match inside a heavier one
        assert idx[200] == 17 and val[200] == 0.0


@given(st.integers(0, 2**31 - 1), st.integers(1, 40), st.integers(1, 40), st.floats(0.1, 5.0))
@settings(max_examples=40, deadline=None)
def test_nearest_property(seed, n_ref, n_q, bin_width):
    rng = np.random.default_rng(seed)
    # few distinct masses: many equal bounds and exact ties
    R = rng.integers(0, 3, size=(n_ref, 10)).astype(float)
    Q = rng.integers(0, 3, size=(n_q, 10)).astype(float)
    S = emd_hat_matrix(np.vstack([R, Q]), bin_width, rows=np.arange(n_ref, n_ref + n_q))[:, :n_ref]
    idx, _ = emd_hat_nearest(Q, R, bin_width)
    np.testing.assert_array_equal(idx, np.argmin(S, axis=1))


@pytest.mark.parametrize(
    "Q, R, match",
    [
        (np.ones((2, 10)), np.ones((0, 10)), "at least one profile"),
        (np.ones((2, 10)), np.ones((3, 9)), "same number of bins"),
        (np.ones(10), np.ones((3, 10)), "queries must have shape"),
        (np.ones((2, 10)), -np.ones((3, 10)), "reference must be non-negative"),
    ],
)
def test_errors_nearest(Q, R, match):
    with pytest.raises(InputError, match=match) as info:
        emd_hat_nearest(Q, R)
    assert "\n" not in str(info.value)
