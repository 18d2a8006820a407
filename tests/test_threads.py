"""The blocks on threads that stand for numba's prange (issue 19): every iteration once, the same
results whatever the threads, errors raised to the caller."""

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intrinsym._threads import default_threads, in_blocks, using_threads


@given(count=st.integers(0, 200), threads=st.integers(1, 6))
@settings(max_examples=60, deadline=None)
def test_the_blocks_cover_the_range_once_in_order(count, threads):
    seen, lock = [], threading.Lock()

    def kernel(out, lo, hi):
        with lock:
            seen.append((lo, hi))
        out[lo:hi] += 1

    out = np.zeros(count, np.int64)
    in_blocks(kernel, count, out, threads=threads)
    assert (out == 1).all()
    blocks = sorted(seen)
    assert len(blocks) == max(1, min(threads, count))
    assert blocks[0][0] == 0 and blocks[-1][1] == count
    assert all(a[1] == b[0] for a, b in zip(blocks, blocks[1:]))
    sizes = [hi - lo for lo, hi in blocks]
    assert max(sizes) - min(sizes) <= 1  # numba's static schedule: equal blocks


def test_an_error_in_any_block_reaches_the_caller():
    def kernel(lo, hi):
        if lo > 0:
            raise ValueError(f"block {lo}")

    with pytest.raises(ValueError, match="block"):
        in_blocks(kernel, 10, threads=3)


def test_numba_num_threads_sets_the_default_and_using_threads_overrides_it(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "3")
    assert default_threads() == 3
    with using_threads(1):
        assert default_threads() == 1
        with using_threads(2):
            assert default_threads() == 2
        assert default_threads() == 1
    assert default_threads() == 3
    monkeypatch.delenv("NUMBA_NUM_THREADS")
    assert default_threads() >= 1


@pytest.mark.parametrize("threads", [2, 3])  # against one thread
def test_the_kernels_give_the_same_bits_on_any_number_of_threads(threads):
    from intrinsym.distances.fmm import corner_incidence, fmm_distance_rows, free_vertices
    from intrinsym.scales.emd import emd_hat_matrix
    from intrinsym.shapes.generate import figures_on_base_mesh
    from intrinsym.voting.criterion import _consistency, pairs_satisfying

    gen = np.random.default_rng(3)
    half = gen.random((30, 2))
    X = np.vstack([half, half * [-1, 1]])  # mirror-symmetric: sample i and i + 30 are a symmetric pair
    D = np.sqrt(((X[:, None] - X[None]) ** 2).sum(-1))
    H = gen.random((40, 16))
    mesh = figures_on_base_mesh()
    V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    L2 = ((V[F[:, [1, 2, 0]]] - V[F[:, [2, 0, 1]]]) ** 2).sum(-1)
    inc = corner_incidence(F, L2, len(V))
    free = free_vertices(V, F)
    src, tgt = np.arange(0, len(V), 97, dtype=np.int64), np.arange(0, len(V), 13, dtype=np.int64)

    def run():
        pairs = pairs_satisfying(D, (3, 33), eps_d=0.05)
        return (pairs, *_consistency(D, pairs, 0.05, 0.0), emd_hat_matrix(H),
                fmm_distance_rows(*inc, free, 1.0, src, tgt, threads=threads))

    # (not through NUMBA_NUM_THREADS: numba rereads it when it compiles and refuses a change once its
    # own threads run)
    with using_threads(1):
        serial = run()
    with using_threads(threads):
        again = run()
    for a, b in zip(serial, again):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert len(serial[0]) >= 30 and serial[2].sum() > 0  # pairs found, pairs agreeing: not a vacuous match
