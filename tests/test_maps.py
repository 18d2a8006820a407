"""Self-maps of detected symmetries: maps known by construction, their scores, transfer, the result files."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from intrinsym import InputError, read_result, transfer, write_result
from intrinsym.symmetries.maps import SelfMap
from intrinsym.symmetries.maps import (consistent_involutions, grown_map, involution_error, map_distortion, spread,
                                      symmetry_maps)


def _mirror_grid(nx=12, ny=8, seed=0):
    """Points of the rectangle [-1, 1] x [0, 1], exactly symmetric under x -> -x (a column on the axis);
    the plane's straight-line distances are the rectangle's intrinsic (inner) ones. Returns the points,
    the distances, each point's mirror image, its image under y -> 1 - y and the spacing h."""
    rng = np.random.default_rng(seed)
    xs = (np.arange(nx) + 0.5) / nx
    ys = (np.arange(ny) + 0.5) / ny
    half = np.array([(x, y) for x in xs for y in ys]) + rng.uniform(-0.01, 0.01, (nx * ny, 2))
    half[:, 1] = np.clip(half[:, 1], 0.01, 0.99)
    axis = np.c_[np.zeros(ny), ys]
    P = np.r_[half, half * [-1, 1], axis]
    m = len(half)
    mirror = np.r_[np.arange(m, 2 * m), np.arange(m), 2 * m + np.arange(ny)]
    D = cdist(P, P)
    flip = cdist(np.c_[P[:, 0], 1 - P[:, 1]], P).argmin(axis=1)
    return P, D, mirror, flip, np.sqrt(2.0 / len(P))


def _pairs_of(f, idx):
    return np.unique(np.sort(np.c_[idx, f[idx]], axis=1), axis=0)


def test_a_mirror_is_recovered_from_a_third_of_its_pairs_and_extended_to_the_rest():
    P, D, mirror, _, h = _mirror_grid()
    rng = np.random.default_rng(1)
    half = np.flatnonzero(P[:, 0] > 0)
    pairs = _pairs_of(mirror, rng.choice(half, len(half) // 3, replace=False))
    # distractors: pairs of no isometry (random, wide)
    junk = rng.integers(0, len(P), (25, 2))
    junk = junk[D[junk[:, 0], junk[:, 1]] > 0.3]
    maps = symmetry_maps(D, np.r_[pairs, np.sort(junk, axis=1)], np.arange(len(P)), np.arange(len(P)),
                         eps_d=0.03, tol=0.5 * h, h=h)
    f = maps[0]
    assert f.coverage >= 0.95
    # the image of every mapped point is its mirror image (axis points: themselves)
    assert np.mean(f.target == mirror[f.source]) >= 0.97
    assert set(np.flatnonzero(f.voted)) <= set(np.flatnonzero(f.target == mirror[f.source]))
    assert f.distortion_mean < 0.005 and f.involution_error < 0.005
    assert f.voted.sum() == 2 * len(pairs)  # both directions of each voted pair
    assert ((f.confidence >= 0.5) & (f.confidence <= 1)).all()


def test_two_distinct_involutions_become_two_maps():
    P, D, mirror, flip, h = _mirror_grid(12, 12)
    rng = np.random.default_rng(2)
    a = _pairs_of(mirror, rng.choice(np.flatnonzero(P[:, 0] > 0), 40, replace=False))
    top = np.flatnonzero((P[:, 1] > 0.5) & (flip != np.arange(len(P))))
    b = _pairs_of(flip, rng.choice(top, 40, replace=False))
    maps = symmetry_maps(D, np.r_[a, b], np.arange(len(P)), np.arange(len(P)), eps_d=0.03, tol=0.5 * h, h=h)
    assert len(maps) == 2
    kinds = sorted((np.mean(f.target == mirror[f.source]) > 0.9, np.mean(f.target == flip[f.source]) > 0.9)
                   for f in maps)
    assert kinds == [(False, True), (True, False)]  # one is the mirror, the other the flip
    assert all(f.coverage > 0.9 for f in maps)


def test_a_map_of_one_part_of_three_copies_does_not_reach_the_third():
    # three copies of a blob on a line; pairs of the transposition copy 1 <-> copy 3 (the mirror of the row)
    rng = np.random.default_rng(3)
    blob = rng.uniform(-0.4, 0.4, (30, 2))
    blob = np.r_[blob, blob * [-1, 1]]  # each blob mirror-symmetric, so the row's mirror maps copies onto copies
    P = np.r_[blob + [-2, 0], blob, blob + [2, 0]]
    D = cdist(P, P)
    m = len(blob)
    row_mirror = cdist(P * [-1, 1], P).argmin(axis=1)
    pairs = _pairs_of(row_mirror, np.arange(0, m, 2))  # copy 1's points with their images in copy 3
    h = np.sqrt(3 * 0.64 / len(P))
    domain = np.r_[np.arange(m), np.arange(2 * m, 3 * m)]
    f = symmetry_maps(D, pairs, domain, np.arange(len(P)), eps_d=0.03, tol=0.5 * h, h=h, reach="domain")[0]
    assert np.mean(f.target == row_mirror[f.source]) >= 0.95 and f.coverage >= 0.95
    assert not np.isin(f.source, np.arange(m, 2 * m)).any()  # the middle copy is not in the domain


def test_a_map_grows_beyond_its_domain_as_far_as_the_isometry_goes():
    P, D, mirror, _, h = _mirror_grid(14, 10)
    low = np.flatnonzero(P[:, 1] < 0.4)  # the symmetry was found on the lower part only
    rng = np.random.default_rng(4)
    pairs = _pairs_of(mirror, rng.choice(low[P[low, 0] > 0], 20, replace=False))
    kw = dict(eps_d=0.03, tol=0.5 * h, h=h)
    inside = symmetry_maps(D, pairs, low, low, reach="domain", **kw)[0]
    whole = symmetry_maps(D, pairs, low, low, reach="shape", **kw)[0]
    assert np.isin(inside.source, low).all() and inside.reach < 0.45
    assert whole.reach >= 0.95 and np.mean(whole.target == mirror[whole.source]) >= 0.97
    assert whole.coverage == pytest.approx(inside.coverage, abs=0.05)
    # a second rectangle beside it, whose mirror image is not a mirror of the first: no growth into it
    Q = np.r_[P, P * [0.5, 1] + [3.0, 0]]
    DQ = cdist(Q, Q)
    DQ[:len(P), len(P):] = DQ[len(P):, :len(P)] = 50.0  # far apart, joined far away
    f = symmetry_maps(DQ, pairs, low, low, reach="shape", **kw)[0]
    assert f.reach <= 0.5 + 0.01 and np.isin(f.source, np.arange(len(P))).all()


def test_a_map_found_on_spread_samples_is_grown_to_all_of_them():
    # the mirror as a detection on a fifth of the samples would find it (every sample's image is its
    # mirror's nearest spread sample, off by up to a spread spacing), grown over all: each sample's own
    # mirror, the spread samples' images chosen again as precisely; over the lower part only, nothing
    # above it
    P, D, mirror, _, h = _mirror_grid(14, 10)
    S = np.sort(spread(D, np.arange(len(P)), len(P) // 5))
    near = S[np.argmin(D[np.ix_(mirror[S], S)], axis=1)]
    L = D.max()
    found = SelfMap(source=S, target=near, confidence=np.ones(len(S)), voted=np.ones(len(S), bool),
                    distortion_mean=0.0, distortion_p90=0.0, involution_error=0.0, coverage=1.0)
    kw = dict(eps_d=0.03, tol=0.5 * h * np.sqrt(5))  # the tolerance of the spread samples' spacing
    f = grown_map(D, found, np.arange(len(P)), **kw)
    assert f.coverage >= 0.95 and f.reach >= 0.95
    assert np.mean(found.target == mirror[S]) < 0.6  # (the spread images: many off by a spread spacing)
    assert np.mean(f.target == mirror[f.source]) >= 0.9 and D[f.target, mirror[f.source]].max() <= 1.5 * h
    assert np.isin(S, f.source).all() and not f.voted.any()  # every image is the extension's
    before = map_distortion(D, S, near, L)[1]
    assert f.distortion_p90 < 0.5 * before and f.distortion_p90 < 0.015 and f.involution_error < 0.005
    low = np.flatnonzero(P[:, 1] < 0.4)
    part = grown_map(D, found, low, **kw)
    assert np.isin(part.source[~np.isin(part.source, S)], low).all() and part.coverage >= 0.95


def test_distortion_and_involution_error_by_hand():
    P, D, mirror, _, _ = _mirror_grid(6, 4)
    src = np.arange(len(P))
    assert map_distortion(D, src, mirror, 1.0) == (0.0, 0.0)
    assert involution_error(D, src, mirror, 1.0) == 0.0
    # a constant map: every distance is lost, d(x, y) / L on average
    const = np.zeros(len(P), np.int64)
    mean, _ = map_distortion(D, src, const, 2.0, max_points=len(P))
    iu = np.triu_indices(len(P), 1)
    assert mean == pytest.approx(D[iu].mean() / 2.0)
    assert involution_error(D, src, const, 1.0) == pytest.approx(D[0].mean())


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n_true=st.integers(8, 30), n_junk=st.integers(0, 30))
def test_cores_are_one_to_one_disjoint_and_find_a_planted_mirror(seed, n_true, n_junk):
    P, D, mirror, _, h = _mirror_grid(10, 6, seed=seed % 7)
    rng = np.random.default_rng(seed)
    planted = _pairs_of(mirror, rng.choice(np.flatnonzero(P[:, 0] > 0), n_true, replace=False))
    junk = rng.integers(0, len(P), (n_junk, 2))
    junk = np.sort(junk[D[junk[:, 0], junk[:, 1]] > 0.3], axis=1)
    pairs = np.unique(np.r_[planted, junk], axis=0)
    cores = consistent_involutions(D, pairs, eps_d=0.03, tol=0.5 * h, agreement=0.9)
    seen = np.concatenate(cores) if cores else np.zeros(0, int)
    assert len(np.unique(seen)) == len(seen)  # no pair in two cores
    for core in cores:
        ends = pairs[core].ravel()
        assert len(np.unique(ends)) == len(ends)  # one image per point
    is_true = (mirror[pairs[:, 0]] == pairs[:, 1])
    first = cores[0]
    assert is_true[first].mean() >= 0.9 and is_true[first].sum() >= 0.8 * n_true


# --- on a detection -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def figure():
    from intrinsym.pipeline import detect
    from intrinsym.shapes.generate import figures_on_base

    shape = figures_on_base(1)  # one mirror-symmetric figure on a base: the mirror is x -> 24 - x
    return shape, detect(shape, n_samples=300, rng=0, cache=False)


def _mirror_share(res, f):
    X = np.asarray(res.samples.positions)
    err = np.linalg.norm(np.c_[24.0 - X[f.source, 0], X[f.source, 1]] - X[f.target], axis=1)
    return float(np.mean(err < 1.5 * res.samples.spacing))


def _best(res):
    """(share of its rows that are the mirror, share of all samples it maps, scale, symmetry) of the best map."""
    n = len(res.samples)
    return max((_mirror_share(res, f) * len(f.source) / n, k, j) for k, sc in enumerate(res.scales)
               for j, s in enumerate(sc.symmetries) for f in s.maps[:1])


def test_the_figure_mirror_is_one_symmetry_best_map(figure):
    _, res = figure
    share, k, j = _best(res)
    f = res.scales[k].symmetries[j].map
    assert _mirror_share(res, f) >= 0.95 and share >= 0.6
    assert f.distortion_p90 < 0.03 and f.involution_error < 0.01
    for sc in res.raw_scales:  # the maps as built, on the domains the clustering gave
        for s in sc.symmetries:
            assert (not s.maps) if s.void else True
            for g in s.maps:
                # the domain's share of the rows, and rows beyond it only where the map reaches further
                assert g.coverage == pytest.approx(np.isin(g.source, s.samples).sum() / len(s.samples))
                assert g.reach == pytest.approx(len(g.source) / len(res.samples)) and g.reach >= 0
                assert len(np.unique(g.source)) == len(g.source)


def test_transfer_moves_values_along_the_mirror(figure):
    shape, res = figure
    _, k, j = _best(res)
    X = np.asarray(res.samples.positions)
    moved = transfer(res, X[:, 0], (k, j))
    ok = ~np.isnan(moved)
    assert ok.mean() >= 0.6
    assert np.mean(np.abs(moved[ok] - (24.0 - X[ok, 0])) < 1.5 * res.samples.spacing) >= 0.95
    # on the whole shape: a pixel's x goes to its mirror pixel
    from intrinsym.outputs import shape_labels

    lab = shape_labels(shape, res)
    rows, cols = lab.grid_shape
    px = lab.grid_origin[0] + lab.grid_step * (np.arange(rows * cols) % cols)
    on_pixels = transfer(res, px, (k, j), shape=shape)
    ok = ~np.isnan(on_pixels)
    assert ok.sum() > 0.4 * (lab.nearest_sample >= 0).sum()
    assert np.median(np.abs(on_pixels[ok] - (24.0 - px[ok]))) < 1.5 * res.samples.spacing


@pytest.mark.parametrize("values, symmetry, kw, pattern", [
    ("wrong length", (0, 0), {}, "expected one per sample"),
    ("nan", (0, 0), {}, "must be finite"),
    ("ok", (99, 0), {}, "no scale 99"),
    ("ok", (0, 99), {}, "no symmetry 99 in scale 0"),
    ("ok", "first", {}, "symmetry must be (scale index, symmetry index)"),
    ("ok", (0, 0), {"map_index": 7}, "map(s), got map 7"),
    ("scalar", (0, 0), {}, "got a scalar"),
    ("ok", "void", {}, "has no map (it is void)"),
], ids=["values of the wrong length", "NaN values", "unknown scale", "unknown symmetry", "symmetry not a pair",
        "unknown map", "scalar values", "void symmetry"])
def test_bad_transfer(figure, values, symmetry, kw, pattern):
    _, res = figure
    n = len(res.samples)
    _, k, j = _best(res)
    vals = {"wrong length": np.zeros(n + 1), "nan": np.r_[np.nan, np.zeros(n - 1)], "ok": np.zeros(n),
            "scalar": 1.0}[values]
    if symmetry == "void":
        from dataclasses import replace

        res = replace(res, scales=res.raw_scales)  # a compact result has no void symmetry: the raw scales'
        symmetry = next(((a, b) for a, sc in enumerate(res.scales) for b, s in enumerate(sc.symmetries) if s.void),
                        None)
        if symmetry is None:
            pytest.skip("this detection has no void symmetry")
    elif symmetry == (0, 0):
        symmetry = (k, j)
    with pytest.raises(InputError) as e:
        transfer(res, vals, symmetry, **kw)
    assert pattern in str(e.value) and "\n" not in str(e.value)


def test_maps_survive_the_result_files(figure, tmp_path):
    from intrinsym.outputs import shape_labels
    from intrinsym.outputs.transfer import filled_image

    shape, res = figure
    write_result(res, tmp_path / "r", shape=shape)
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    back = read_result(tmp_path / "r")
    z = np.load(tmp_path / "r" / "result.npz")
    keys = [tuple(k) for k in z["dense_map_keys"]]
    frame = shape_labels(shape, res).frame
    for k, (sc, sc2) in enumerate(zip(res.scales, back.scales)):
        for j, (s, s2) in enumerate(zip(sc.symmetries, sc2.symmetries)):
            js = doc["scales"][k]["symmetries"][j]
            assert len(js["map"]) == len(js["map_confidence"]) == len(js["map_index"]) == sum(
                len(f.source) for f in s.maps)
            assert len(s2.maps) == len(s.maps) == len(js["map_distortion"])
            for m, (f, g) in enumerate(zip(s.maps, s2.maps)):
                for a in ("source", "target", "confidence", "voted"):
                    np.testing.assert_array_equal(getattr(f, a), getattr(g, a))
                assert f.quality() == pytest.approx(g.quality(), nan_ok=True)
                dense = z["dense_maps"][keys.index((k, j, m))]
                near = z["pixel_nearest_sample"]
                img = f.image(len(res.samples))
                filled = filled_image(img, frame)
                assert np.all(filled[img >= 0] == img[img >= 0])
                # a pixel goes where its nearest sample goes, and where that one lies in a pocket of the map
                hit = (near >= 0) & (filled[np.maximum(near, 0)] >= 0)
                assert ((dense >= 0) == hit).all()
                assert np.all(dense[(near >= 0) & (img[np.maximum(near, 0)] >= 0)] >= 0)
    assert len(keys) == sum(len(s.maps) for sc in res.scales for s in sc.symmetries)
    # the compact result's hierarchy and the raw scales come back too
    assert [(s.raw, s.parent) for sc in back.scales for s in sc.symmetries] == \
        [(s.raw, s.parent) for sc in res.scales for s in sc.symmetries]
    assert len(back.raw_scales) == len(res.raw_scales) > 0
    for sc, sc2 in zip(res.raw_scales, back.raw_scales):
        np.testing.assert_array_equal(sc.labels, sc2.labels)
        assert [s.samples.tolist() for s in sc.symmetries] == [s.samples.tolist() for s in sc2.symmetries]


def test_two_copies_of_one_mesh_map_onto_each_other_by_their_vertex_correspondence():
    # the generated scene's two figures are one voxel surface translated by 24: copy 1's vertex at p is
    # copy 2's at p + (24, 0, 0); the scene's mirror sends p to (48 - x, y, z)
    from intrinsym.pipeline import detect
    from intrinsym.outputs import dense_map, shape_labels
    from intrinsym.shapes.generate import figure_index, figures_on_base_mesh

    mesh = figures_on_base_mesh(2, voxel=1.0)
    res = detect(mesh, n_samples=400, rng=0, cache=False)
    X, h = np.asarray(res.samples.positions), res.samples.spacing
    fig = figure_index(X, 2, voxel=1.0)
    best = {"translation": 0.0, "mirror": 0.0}
    labels = shape_labels(mesh, res)
    V = np.asarray(mesh.vertices)
    vfig = figure_index(V, 2, voxel=1.0)
    for sc in res.scales:
        for s in sc.symmetries:
            for f in s.maps:
                cross = (fig[f.source] > 0) & (fig[f.target] > 0) & (fig[f.source] != fig[f.target])
                if cross.sum() < 0.5 * np.sum(fig > 0):
                    continue
                a, b = X[f.source[cross]], X[f.target[cross]]
                shift = np.where(fig[f.source[cross]] == 1, 24.0, -24.0)
                trans = np.mean(np.linalg.norm(b - a - np.c_[shift, 0 * a[:, 1:]], axis=1) < 1.5 * h)
                mirror = np.mean(np.linalg.norm(b - np.c_[48.0 - a[:, 0], a[:, 1:]], axis=1) < 1.5 * h)
                if trans > best["translation"]:
                    # on the vertices too: a vertex of copy 1 goes to its translate in copy 2
                    img = dense_map(res, labels, f)
                    on = (vfig == 1) & (img >= 0) & (vfig[np.maximum(img, 0)] == 2)
                    err = np.linalg.norm(V[img[on]] - V[on] - [24.0, 0, 0], axis=1)
                    best["vertices"] = (on.sum() / np.sum(vfig == 1), float(np.median(err) / h))
                best["translation"] = max(best["translation"], trans)
                best["mirror"] = max(best["mirror"], mirror)
    assert best["translation"] >= 0.95 and best["mirror"] >= 0.9, best
    share, median_err = best["vertices"]
    assert share >= 0.8 and median_err < 1.0, best


def test_an_anchor_and_its_image_cost_nothing_with_the_papers_zero_tolerance():
    from intrinsym.symmetries.maps import _shell_best

    # samples on a line, mirrored about 4.5: x = 2 is itself an anchor (a -> b = 2 -> 7), so d(x, a) and
    # d(y, b) are both 0 for the right image y = 7; with tol = 0 (PAPER) that term was 0 / 0
    X = np.arange(10, dtype=np.float64)
    D = np.abs(X[:, None] - X[None, :])
    A, B = np.array([2, 0], np.int64), np.array([7, 9], np.int64)
    x, s, fs = 2, 1, 8  # x's mapped neighbour s = 1 goes to 8
    ys = np.array([8, 7, 9, 6], np.int64)
    y, agree = _shell_best(D, fs, D[x, s], D[x][A], D[x][B], ys, A, B, 0.03, 0.0)
    assert y == 7 and agree >= 1  # the mirror image, found (it raised ZeroDivisionError)


def _spread_reference(D, points, k):
    """Farthest-point order by numpy, the first of equals as np.argmax (the kernel's reference)."""
    points = np.asarray(points, np.int64)
    if len(points) <= k:
        return points
    chosen = [0]
    near = D[points[0], points].copy()
    for _ in range(k - 1):
        nxt = int(np.argmax(near))
        chosen.append(nxt)
        np.minimum(near, D[points[nxt], points], out=near)
    return points[np.array(chosen)]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 60), st.integers(1, 30), st.booleans())
def test_spread_is_the_farthest_point_order(seed, m, k, ties):
    from intrinsym.symmetries.maps import spread

    rng = np.random.default_rng(seed)
    X = rng.integers(0, 4, (80, 2)).astype(float) if ties else rng.random((80, 2))  # a grid: many equal distances
    D = cdist(X, X)
    points = rng.permutation(80)[:m]
    got = spread(D, points, k)
    np.testing.assert_array_equal(got, _spread_reference(D, points, k))
    if m <= k:  # no choice to make: the points as given
        np.testing.assert_array_equal(got, points)
        return
    # distinct while any point is left at a positive distance (coincident grid points can repeat)
    assert len(got) == k and got[0] == points[0] and (ties or len(set(got.tolist())) == k)
    # each chosen point is a farthest one from those chosen before it
    for i in range(1, len(got)):
        d_prev = D[np.ix_(points, got[:i])].min(axis=1)
        assert D[got[i], got[:i]].min() == d_prev.max()


def _grid_with_mirrored_samples(seed=0, step=0.025, coarse=6):
    """Elements on an 81 x 41 grid of [-1, 1] x [0, 1] (8-connected), symmetric under x -> -x, and samples
    on a jittered coarse grid of the right half, their mirrors and the axis: the samples' map is exactly
    the mirror, so is every element's (each element's mirror is an element). Euclidean = intrinsic here."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    nx, ny = 40, 40
    C, R = np.meshgrid(np.arange(-nx, nx + 1), np.arange(ny + 1))
    X = np.c_[C.ravel(), R.ravel()] * step

    def idx(c, r):
        return r * (2 * nx + 1) + (c + nx)

    a, b = [], []
    for dc, dr in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ok = (C + dc <= nx) & (R + dr >= 0) & (R + dr <= ny)
        a.append(idx(C[ok], R[ok]))
        b.append(idx(C[ok] + dc, R[ok] + dr))
    a, b = np.concatenate(a), np.concatenate(b)
    A = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(len(X), len(X))).tocsr()
    right = [(c + rng.integers(-2, 3), r + rng.integers(-2, 3)) for c in range(coarse // 2 + 1, nx - 1, coarse)
             for r in range(2, ny - 1, coarse)]
    axis = [r + rng.integers(-2, 3) for r in range(2, ny - 1, coarse)]
    S = np.array([idx(c, r) for c, r in right] + [idx(-c, r) for c, r in right] + [idx(0, r) for r in axis])
    m = len(right)
    mirror = np.r_[np.arange(m, 2 * m), np.arange(m), 2 * m + np.arange(len(axis))]
    near = cKDTree(X[S]).query(X)[1]
    return X, A, S, near, mirror, idx(-C.ravel(), R.ravel()), step


def _dense_on_grid(X, A, S, near, target, pocket=None, **kw):
    from types import SimpleNamespace

    from intrinsym.outputs import dense_map
    from intrinsym.outputs.labels import ShapeLabels
    from intrinsym.outputs.transfer import POCKET, dense_frame

    src = np.flatnonzero(target >= 0)
    f = SelfMap(src, target[src], np.ones(len(src)), np.ones(len(src), bool), 0.0, 0.0, 0.0, 1.0)
    frame = dense_frame(X, near, X[S], A, np.arange(len(X)), len(X), start=S)
    labels = ShapeLabels("vertex", near, np.zeros((0, len(X)), np.int32), frame=frame)
    res = SimpleNamespace(samples=SimpleNamespace(positions=X[S], vertex=S))
    pocket = POCKET if pocket is None else pocket
    return dense_map(res, labels, f, pocket=pocket, **kw), dense_map(res, labels, f, precise=False, pocket=pocket)


def test_a_dense_map_follows_the_exact_mirror_between_the_samples():
    X, A, S, near, mirror, truth, step = _grid_with_mirrored_samples()
    precise, cells = _dense_on_grid(X, A, S, near, mirror)
    err = np.linalg.norm(X[precise] - X[truth], axis=1) / step
    err_cells = np.linalg.norm(X[cells] - X[truth], axis=1) / step
    # the cells' map is quantised to the samples (about half the 6-step spacing off); the ring's fitted
    # isometry is the mirror itself, and every element goes to its mirror
    assert np.median(err_cells) >= 2.0
    assert np.all(err == 0.0), (np.mean(err == 0), err.max())


def test_a_fitted_dense_map_reaches_what_the_cells_reach_and_keeps_out_a_seam():
    X, A, S, near, mirror, truth, step = _grid_with_mirrored_samples(seed=1)
    target = mirror.copy()
    target[::7] = -1  # samples the map does not reach: their elements stay unmapped (pockets not filled)
    bad = np.flatnonzero(target >= 0)[::11]
    target[bad] = target[bad[::-1]]  # a few images thrown far away (a seam of the map)
    precise, cells = _dense_on_grid(X, A, S, near, target, pocket=0.0)
    assert np.all(precise[np.isin(near, np.flatnonzero(target < 0))] == -1)
    np.testing.assert_array_equal(precise >= 0, cells >= 0)
    # an element of a thrown sample's cell stays near its own (wrong) image: the far images of its ring
    # are left out, the rest of the ring pulls it no farther than within the image's cells
    thrown = np.isin(near, bad)
    assert np.all(np.linalg.norm(X[precise[thrown]] - X[cells[thrown]], axis=1) <= 6 * step)
    # elsewhere the mirror, where the whole ring is mapped right
    ok = (precise >= 0) & ~thrown
    err = np.linalg.norm(X[precise[ok]] - X[truth[ok]], axis=1) / step
    assert np.mean(err <= 1.0) >= 0.9 and np.median(err) == 0.0


def test_a_dense_map_fills_a_pocket_of_unmapped_samples_by_the_mirror_and_leaves_a_larger_part_out():
    X, A, S, near, mirror, truth, step = _grid_with_mirrored_samples(seed=3)
    P = X[S]
    target = mirror.copy()
    # a pocket: the 4 samples nearest to a point inside the right half; a larger part: the top band
    pocket = np.argsort(np.linalg.norm(P - [0.5, 0.45], axis=1))[:4]
    band = np.flatnonzero(P[:, 1] > 0.8)
    assert len(band) > 10
    target[pocket] = -1
    target[band] = -1
    in_pocket, in_band = np.isin(near, pocket), np.isin(near, band)
    unfilled, _ = _dense_on_grid(X, A, S, near, target, pocket=0.0)
    assert np.all(unfilled[in_pocket | in_band] == -1)
    # pockets of up to 10% of the samples: the 4 are one, the band is not
    filled, cells = _dense_on_grid(X, A, S, near, target, pocket=0.1)
    assert 4 < 0.1 * len(S) < len(band)
    np.testing.assert_array_equal(filled >= 0, cells >= 0)
    assert np.all(filled[in_band] == -1) and np.all(filled[in_pocket] >= 0)
    # the pocket's elements go by the mirror fitted around it: exactly, on this exact mirror
    err = np.linalg.norm(X[filled[in_pocket]] - X[truth[in_pocket]], axis=1) / step
    assert np.median(err) == 0.0 and err.max() <= 1.5, err.max()
    # and the rest as before
    np.testing.assert_array_equal(filled[~in_pocket], unfilled[~in_pocket])


def test_a_dense_map_is_the_same_on_one_thread_and_on_two():
    from intrinsym._threads import using_threads

    X, A, S, near, mirror, truth, step = _grid_with_mirrored_samples(seed=2)
    noisy = mirror.copy()
    noisy[::5] = noisy[::-5]  # a rough map: descents end in different places
    with using_threads(1):
        one, _ = _dense_on_grid(X, A, S, near, noisy)
    with using_threads(2):
        two, _ = _dense_on_grid(X, A, S, near, noisy)
    np.testing.assert_array_equal(one, two)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 3), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_the_orthogonal_fit_is_the_polar_factor_of_numpys_svd(d, seed, flat):
    from intrinsym.outputs.transfer import _orthogonal_fit

    rng = np.random.default_rng(seed)
    C = rng.normal(size=(d, d))
    if flat and d == 3:  # a surface patch: points in a plane, rank 2
        C[:, 2] = 0.0
        C = C @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    Q = np.empty((d, d))
    ok = _orthogonal_fit(C, Q, np.empty((d, d)), np.empty((d, d)), np.empty((d, d)))
    assert ok
    np.testing.assert_allclose(Q @ Q.T, np.eye(d), atol=1e-9)
    u, s, vt = np.linalg.svd(C)
    if flat and d == 3:  # the normal's image is free: the plane's must agree
        plane = vt[:2].T
        np.testing.assert_allclose(Q @ plane, (u @ vt) @ plane, atol=1e-8)
    else:
        np.testing.assert_allclose(Q, u @ vt, atol=1e-8)


def test_the_orthogonal_fit_gives_up_on_collinear_points():
    from intrinsym.outputs.transfer import _orthogonal_fit

    for d in (2, 3):
        C = np.outer(np.arange(1.0, d + 1), np.linspace(1.0, 2.0, d))  # rank 1
        assert not _orthogonal_fit(C, np.empty((d, d)), np.empty((d, d)), np.empty((d, d)), np.empty((d, d)))
