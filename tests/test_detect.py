"""The detection pipeline end to end: mechanics, determinism, parameters, outputs."""

import functools
import json

import numpy as np
import pytest

from intrinsym import InputError, PerSample
from intrinsym.cli import main
from intrinsym.outputs import FORMAT
from intrinsym.pipeline import detect, resolve_parameters
from intrinsym.shapes.generate import figure_index, figures_on_base, figures_on_base_mesh


@pytest.fixture(scope="module")
def scene():
    return figures_on_base(3)


def _json_without_timings(folder):
    d = json.loads((folder / "result.json").read_text())
    d.pop("timings_s")
    return d


def test_result_structure(scene):
    res = detect(scene, n_samples=300, rng=0, cache=False)
    n = len(res.samples)
    assert res.raw_scales and all(a.scale >= b.scale for a, b in zip(res.raw_scales, res.raw_scales[1:]))
    for sc in res.raw_scales:
        # a raw scale's symmetries partition its points, which are the ends of its pairs
        pts = np.sort(np.concatenate([s.samples for s in sc.symmetries]))
        np.testing.assert_array_equal(pts, np.unique(sc.pairs))
        assert ((sc.pairs >= 0) & (sc.pairs < n)).all()
        for s in sc.symmetries:
            assert s.void == (s.coverage < 0.1 * len(sc.points))
    assert set(res.timings) >= {"distances", "voting", "ssm", "scm", "maps", "compact", "refine", "total"}
    # the compaction's promises hold of the maps as found, the parts' own maps included (on by default in
    # 2D, after the refinement: tests/test_own.py); the refinement (on by default) moves images: the same
    # scales, domains and sources, each image within two radii of the found one; a map of the whole shape
    # may also grow (symmetries/refine.py, REGROW): every found row kept, within four radii (refined twice),
    # and the grown map still a near-isometry
    _check_compact(detect(scene, n_samples=300, rng=0, cache=False, map_refine_radius=0.0))
    res = detect(scene, n_samples=300, rng=0, cache=False, own_map_margin=0)
    found = detect(scene, n_samples=300, rng=0, cache=False, map_refine_radius=0.0, own_map_margin=0)
    _check_compact(found)
    from intrinsym.symmetries.compact import consistent
    from intrinsym.symmetries.refine import REGROW

    D = np.linalg.norm(res.samples.positions[:, None] - res.samples.positions[None], axis=2)  # <= geodesic
    radius = res.parameters["map_refine_radius"] * res.samples.spacing
    assert len(res.scales) == len(found.scales)
    moved = 0
    for a, b in zip(res.scales, found.scales):
        assert len(a.symmetries) == len(b.symmetries)
        for s, t in zip(a.symmetries, b.symmetries):
            np.testing.assert_array_equal(s.samples, t.samples)
            for f, g in zip(s.maps, t.maps, strict=True):
                assert (np.diff(g.source) > 0).all()  # sorted sources: the searchsorted below relies on it
                common = np.isin(f.source, g.source)
                assert common.sum() == len(g.source)
                grew = len(f.source) > len(g.source)
                if grew:
                    assert min(len(s.samples), len(g.source)) >= REGROW * n
                    assert consistent(f, res.parameters["map_max_distortion"], res.parameters["map_max_involution"])
                at = np.searchsorted(g.source, f.source[common])
                # two rounds, each within the radius (twice that when grown: refined again)
                assert (D[f.target[common], g.target[at]] <= (4 if grew else 2) * radius + 1e-9).all()
                moved += int((f.target[common] != g.target[at]).sum())
    assert moved > 0


def _check_compact(res):
    """The compact result's promises (symmetries/compact.py), on any detection."""
    from intrinsym.symmetries.compact import consistent, extent

    assert res.scales and len(res.scales) <= len(res.raw_scales)
    # a raw symmetry stands behind several compact ones only as their common source: the parts of one
    # map of several copies, or one carried to other copies; then at one scale, on domains apart
    behind = {}
    for k, sc in enumerate(res.scales):
        for s in sc.symmetries:
            for r in s.raw:
                behind.setdefault(r, []).append((k, s.samples))
    for r, used in behind.items():
        assert len({k for k, _ in used}) == 1, r
        for i, (_, a) in enumerate(used):
            for _, b in used[i + 1:]:
                assert len(np.intersect1d(a, b)) < 0.5 * len(np.union1d(a, b)), r
    sizes = {}
    for k, sc in enumerate(res.scales):
        assert np.array_equal(sc.points, np.unique(np.concatenate([s.samples for s in sc.symmetries])))
        for j, s in enumerate(sc.symmetries):
            assert not s.void and s.maps and s.raw
            assert all(consistent(m, 0.03, 0.03) for m in s.maps)
            # the domain is where the maps hold
            assert np.isin(s.samples, np.concatenate([extent(m) for m in s.maps])).all()
            for a, b in s.raw:
                assert not res.raw_scales[a].symmetries[b].void
            sizes[(k, j)] = s.samples
    for k, sc in enumerate(res.scales):
        for s in sc.symmetries:
            if s.parent is not None:
                dom = sizes[s.parent]
                assert len(dom) > len(s.samples) and np.isin(s.samples, dom).mean() >= 0.8


def test_same_seed_same_result_json(scene, tmp_path, capsys):
    for name in ("a", "b"):
        assert main(["demo", "--out", str(tmp_path / name), "-n", "250", "--seed", "3", "-q"]) == 0
    a, b = _json_without_timings(tmp_path / "a"), _json_without_timings(tmp_path / "b")
    assert a == b and a["format"] == FORMAT
    assert main(["demo", "--out", str(tmp_path / "c"), "-n", "250", "--seed", "4", "-q"]) == 0
    assert _json_without_timings(tmp_path / "c")["samples"] != a["samples"]


def test_detect_cli_writes_both_files_and_a_summary(tmp_path, capsys):
    src = tmp_path / "poly.json"
    r = figures_on_base(2)
    src.write_text(json.dumps({"outer": r.outer.tolist()}))
    out = tmp_path / "res"
    assert main(["detect", str(src), "--out", str(out), "-n", "200", "--p-t", "0.01"]) == 0
    text = capsys.readouterr().out
    assert "scales" in text and "result.json" in text
    d = json.loads((out / "result.json").read_text())
    assert d["parameters"]["p_t"] == 0.01 and len(d["samples"]["positions"]) == 200
    z = np.load(out / "result.npz")
    assert z["pairs"].shape[1] == 2 and len(z["scale_values"]) == len(d["scales"])
    assert not list(tmp_path.glob(".res.*"))  # no temporary folder left


@pytest.mark.parametrize("argv, pattern", [
    (["--eps-d", "0"], "eps_d must be a positive"),
    (["--eps-d", "-0.1"], "eps_d must be a positive"),
    (["--p-e", "0"], "p_e must be a fraction"),
    (["--p-t", "1.5"], "p_t must be a fraction"),
    (["--sigma-b", "0"], "sigma_b must be a positive"),
    (["--tol", "-1"], "tol must be 0 or a positive number"),
    (["-n", "1"], "at least 2"),
    (["--snap-reach", "-2"], "snap_reach must be a positive number"),
], ids=["eps_d zero", "eps_d negative", "p_e zero", "p_t above 1", "sigma_b zero", "tol negative", "one sample",
        "snap_reach negative"])
def test_bad_parameters_are_one_line_errors(argv, pattern, tmp_path, capsys):
    code = main(["demo", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and pattern in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o" / "result.json").exists()


@pytest.mark.parametrize("kw, pattern", [({"scale_min_share": 1.0}, "scale_min_share"),
                                         ({"map_agreement": 0}, "map_agreement"),
                                         ({"symmetry_split_quality": 1.5}, "symmetry_split_quality"),
                                         ({"symmetry_split_levels": 0}, "symmetry_split_levels"),
                                         ({"ssm_max_pairs": -5}, "ssm_max_pairs"),
                                         ({"sigma_b_local": -0.1}, "sigma_b_local"),
                                         ({"p_t": PerSample(-1.0)}, "p_t must be a fraction in"),
                                         ({"alpha_sampling": None}, "alpha_sampling must be .* or 'auto'"),
                                         ({"beta_radius": (6.0, 2.0)}, "beta_radius must be None"),
                                         ({"compact": "yes"}, "compact must be True or False"),
                                         ({"ssm_affinity": "cosine"}, "ssm_affinity"),
                                         ({"alpha_sampling": "greedy"}, "alpha_sampling"),
                                         ({"voting_scheme": "three-pair"}, "voting_scheme must be"),
                                         ({"profile": "hks"}, "profile must be"),
                                         ({"map_anchors": 0}, "map_anchors must be a positive integer"),
                                         ({"max_maps": 1.5}, "max_maps must be a positive integer"),
                                         ({"map_min_coverage": 1.5}, "map_min_coverage must be a fraction"),
                                         ({"map_max_distortion": 0}, "map_max_distortion must be a positive"),
                                         ({"map_max_involution": -1}, "map_max_involution must be a positive"),
                                         ({"domain_near": float("nan")}, "domain_near must be a positive"),
                                         ({"repeat_iou": 0}, "repeat_iou must be a fraction"),
                                         ({"level_ratio": 0.5}, "level_ratio must be a number >= 1"),
                                         ({"self_maps": False}, "compact=True needs self_maps=True"),
                                         ({"minima_radius": 0}, "minima_radius must be a positive number"),
                                         ({"minima_depth": -1}, "minima_depth must be a positive number"),
                                         ({"snap_reach": float("inf")}, "snap_reach must be a positive number"),
                                         ({"minima_min_area": 1.0}, "minima_min_area must be a fraction"),
                                         ({"contour_depth": 0}, "contour_depth must be a positive number"),
                                         ({"contour_min_area": -0.1}, "contour_min_area must be a fraction")],
                         ids=["scale_min_share 1", "map_agreement 0", "symmetry_split_quality 1.5",
                              "symmetry_split_levels 0", "ssm_max_pairs negative", "sigma_b_local negative",
                              "p_t per sample negative", "alpha_sampling None", "beta_radius reversed",
                              "compact not a bool", "unknown ssm_affinity", "unknown alpha_sampling",
                              "unknown voting_scheme", "unknown profile", "map_anchors 0", "max_maps 1.5",
                              "map_min_coverage 1.5", "map_max_distortion 0", "map_max_involution negative",
                              "domain_near NaN", "repeat_iou 0", "level_ratio below 1", "compact without maps",
                              "minima_radius 0", "minima_depth negative", "snap_reach infinite", "minima_min_area 1",
                              "contour_depth 0", "contour_min_area negative"])
def test_bad_api_parameters(scene, kw, pattern):
    with pytest.raises(InputError, match=pattern):
        detect(scene, n_samples=50, rng=0, cache=False, **kw)


def test_options_under_measurement_run(scene):
    # the alternatives kept as options must keep working
    for kw in ({"alpha_sampling": "sweep"}, {"scale_min_share": 0.05}, {"as_map": False},
               {"translation_bound": False}, {"scm_smax_samples": 50, "scm_sigma": 0.01}):
        res = detect(scene, n_samples=200, rng=1, cache=False, **kw)
        assert res.scales


def test_one_pair_voting_votes_for_alpha_alone(scene):
    # Fig. 6c: each kept set is everything agreeing with alpha, so its two representatives are one pair
    res = detect(scene, n_samples=200, rng=0, cache=False, voting_scheme="one-pair")
    assert res.parameters["voting_scheme"] == "one-pair" and res.scales
    reps = np.asarray(res.voting.representatives)
    assert len(reps) and (reps[:, 0] == reps[:, 1]).all()


def test_simpler_signatures_are_the_pair_widths():
    # Sec. 5's alternatives; in a convex region the inner distance is the straight one
    from intrinsym.shapes import Region2D

    square = Region2D.from_polygon([(0, 0), (40, 0), (40, 40), (0, 40)])
    res = detect(square, n_samples=150, rng=0, cache=False, profile="width")
    P = np.asarray(res.samples.positions)
    i, j = res.voting.pairs.T
    assert res.profiles.shape == (len(i), 1)
    assert np.allclose(res.profiles[:, 0], np.linalg.norm(P[i] - P[j], axis=1), rtol=1e-9, atol=1e-9)
    mean = detect(square, n_samples=150, rng=0, cache=False, profile="mean-width")
    assert mean.profiles.shape[1] == 1 and mean.scales
    assert mean.profiles.min() >= res.profiles.min() - 1e-9 and mean.profiles.max() <= res.profiles.max() + 1e-9


def test_unknown_parameter(scene):
    with pytest.raises(InputError, match="unknown parameter"):
        detect(scene, n_samples=50, rng=0, epsilon=0.1)


def test_unknown_shape_kind():
    # a kind without defaults of its own (a point cloud, before it has them) is refused, not run as a mesh
    with pytest.raises(InputError, match="unknown shape kind 'points'; expected one of 'region2d', 'mesh'"):
        resolve_parameters("points")


def test_generated_scenes_ground_truth():
    r = figures_on_base(3)
    pts = r.uniform_points(5000, np.random.default_rng(0))
    lab = figure_index(pts)
    # three figures of equal area, the base the rest
    counts = np.bincount(lab, minlength=4)
    assert abs(counts[1] - counts[2]) < 0.1 * counts[1] and abs(counts[2] - counts[3]) < 0.1 * counts[1]
    m = figures_on_base_mesh(3, section=1.0, base="slab")
    t = m.topology()
    assert t.n_components == 1 and t.is_closed and t.is_manifold
    lab3 = figure_index(m.vertices, voxel=0.6)
    c3 = np.bincount(lab3, minlength=4)
    assert c3[1] == c3[2] == c3[3]  # identical copies, placed at whole-voxel offsets
    flat = figures_on_base_mesh(3)  # section 1.6, on a bar
    t = flat.topology()
    assert t.n_components == 1 and t.is_closed and t.is_manifold
    labf = figure_index(flat.vertices, voxel=0.6)
    cf = np.bincount(labf, minlength=4)
    assert cf[1] == cf[2] == cf[3]
    # flattened front to back: a figure's depth (y) shrinks by the factor, its width (x) does not
    fig, fig_flat = m.vertices[lab3 == 2], flat.vertices[labf == 2]
    assert np.ptp(fig_flat[:, 1]) == pytest.approx(np.ptp(fig[:, 1]) / 1.6, rel=0.1)
    assert np.ptp(fig_flat[:, 0]) == pytest.approx(np.ptp(fig[:, 0]), rel=0.05)
    # away from the legs, the bar is much narrower than the slab
    def base_between_figures(mesh, lab):
        v = mesh.vertices[lab == 0]
        return v[np.abs((v[:, 0] % 24.0) - 12.0) > 4.0]
    assert np.ptp(base_between_figures(flat, labf)[:, 1]) < 0.5 * np.ptp(base_between_figures(m, lab3)[:, 1])


@pytest.mark.parametrize("kw, pattern", [({"base": "disc"}, "base must be"), ({"section": 0.5}, "section must be")])
def test_generated_mesh_options_checked(kw, pattern):
    with pytest.raises(ValueError, match=pattern):
        figures_on_base_mesh(3, **kw)


@functools.lru_cache(maxsize=None)
def _scene(n_figures, seed):
    return detect(figures_on_base(n_figures), rng=seed, cache=False)


@functools.lru_cache(maxsize=None)
def _scene_ious(n_figures, seed):
    from intrinsym.evaluation import best_match

    res = _scene(n_figures, seed)
    lab = figure_index(res.samples.positions, n_figures=n_figures)
    group = best_match(res, np.flatnonzero(lab > 0))
    below = res.scales[group[1]].scale if group[1] >= 0 else None
    copies = [best_match(res, np.flatnonzero(lab == f), max_scale=below)[0] for f in range(1, n_figures + 1)]
    return group[0], copies


_RUNS = [(k, s) for k in (2, 3) for s in (0, 1, 2)]


# The criterion, IoU >= 0.5 over samples: a symmetry covering the
# copies together at one scale, and one per copy at a smaller scale.
@pytest.mark.parametrize("n_figures, seed", _RUNS)
def test_copies_together_at_one_scale(n_figures, seed):
    group, _ = _scene_ious(n_figures, seed)
    assert group >= 0.5


@pytest.mark.parametrize("n_figures, seed", _RUNS)
def test_each_copy_at_a_smaller_scale(n_figures, seed):
    _, copies = _scene_ious(n_figures, seed)
    assert min(copies) >= 0.5, copies


@pytest.mark.parametrize("n_figures, seed", _RUNS)
def test_each_copys_own_mirror_is_a_map(n_figures, seed):
    # a symmetry is a map: for each figure, some reported map sends at least half of its samples (those
    # more than a spacing off its axis) within 2 h of their mirror images. Before the compaction counted
    # a map's still rows on its symmetry's own samples, the first figure of the three-figure scene at
    # seed 1 (and the third at seed 2) had only an arm-to-leg map: 0.03 (0.01)
    res = _scene(n_figures, seed)
    X = np.asarray(res.samples.positions)
    fig = figure_index(X, n_figures=n_figures)
    h = res.samples.spacing
    images = [f.image(len(X)) for sc in res.scales for s in sc.symmetries for f in s.maps]
    for f in range(1, n_figures + 1):
        idx = np.flatnonzero((fig == f) & (np.abs(X[:, 0] - 24.0 * (f - 0.5)) > h))  # figures 24 apart
        mirror = np.c_[2 * 24.0 * (f - 0.5) - X[idx, 0], X[idx, 1]]
        made = max(np.mean((g[idx] >= 0) & (np.linalg.norm(X[np.maximum(g[idx], 0)] - mirror, axis=1) <= 2 * h))
                   for g in images)
        assert made >= 0.5, (f, made)


def test_scale_clusters_from_a_sample_of_the_pairs_match_all_pairs():
    from intrinsym.pipeline import resolve_parameters
    from intrinsym.scales.stage import scale_clusters as _scale_clusters

    rng = np.random.default_rng(3)
    # three scales: profiles with their mass around bin 2, 5 or 8, and noise
    truth = np.repeat([0, 1, 2], 100)
    profiles = np.abs(rng.normal(0.0, 0.05, (300, 10)))
    profiles[np.arange(300), 2 + 3 * truth] += 1.0
    support = np.arange(300)
    full = _scale_clusters(profiles, support, resolve_parameters("region2d", ssm_max_pairs=0), np.random.default_rng(0))
    part = _scale_clusters(profiles, support, resolve_parameters("region2d", ssm_max_pairs=60),
                           np.random.default_rng(0))
    for labels in (full, part):  # the same three scales, whatever their numbering
        assert len(np.unique(labels)) == 3
        assert all(len(np.unique(labels[truth == t])) == 1 for t in range(3))


def test_a_second_idp_width_adds_its_own_scales(scene):
    both = detect(scene, n_samples=200, rng=0, cache=False, sigma_b_local=0.2)
    wide = detect(scene, n_samples=200, rng=0, cache=False)
    local = detect(scene, n_samples=200, rng=0, cache=False, sigma_b=0.2)

    def key(res):
        return sorted((round(s.scale, 9), len(s.pairs)) for s in res.raw_scales)
    assert key(both) == sorted(key(wide) + key(local))
    np.testing.assert_array_equal(both.scale_labels, wide.scale_labels)  # the result's labels are sigma_b's


def test_an_affinity_with_no_links_is_one_symmetry():
    from intrinsym.clustering.policy import cluster as _cluster
    from intrinsym.clustering.policy import cluster_nested as _cluster_nested

    zero = np.zeros((6, 6))
    np.testing.assert_array_equal(_cluster(zero.copy(), 10, np.random.default_rng(0), 0.99), np.zeros(6))
    np.testing.assert_array_equal(_cluster_nested(zero.copy(), 10, np.random.default_rng(0), 0.99, 3), np.zeros(6))
    # without the quality rule, ZP's own answer: every isolated point a cluster of its own
    assert len(np.unique(_cluster(zero.copy(), 10, np.random.default_rng(0)))) == 6


def test_nested_splits_part_what_one_split_joins():
    """Blocks A and B joined by a short strong chain, C apart: ZP's best split
    is C against the rest (Q = 1); only a second level parts A from B."""
    from intrinsym.clustering.policy import cluster_nested as _cluster_nested

    rng = np.random.default_rng(0)
    n, chain = 30, [0, 90, 91, 30]  # A = 0..29, B = 30..59, C = 60..89, chain points 90, 91
    A = np.zeros((92, 92))
    for b in range(3):
        A[b * n:(b + 1) * n, b * n:(b + 1) * n] = 0.9 + 0.1 * rng.random((n, n))
    for a, b in zip(chain[:-1], chain[1:]):
        A[a, b] = 0.5
    A = (A + A.T) / 2
    np.fill_diagonal(A, 0.0)
    blocks = [slice(0, 30), slice(30, 60), slice(60, 90)]
    one = _cluster_nested(A.copy(), 10, np.random.default_rng(0), 0.99, 1)
    assert one[0] == one[30] != one[60]
    nested = _cluster_nested(A.copy(), 10, np.random.default_rng(0), 0.99, 3)
    assert all(len(np.unique(nested[b])) == 1 for b in blocks)
    assert len({nested[0], nested[30], nested[60]}) == 3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_mirror_symmetric_figure(seed):
    from intrinsym.evaluation import best_match

    res = detect(figures_on_base(1), rng=seed, cache=False)
    lab = figure_index(res.samples.positions, n_figures=1)
    assert best_match(res, np.flatnonzero(lab == 1))[0] >= 0.5


@pytest.mark.parametrize("most", [None, 60], ids=["every sample", "spread 60 of 203"])
def test_a_parts_detection_finds_its_figures_mirror_on_fewer_samples(most):
    # the compaction's step 4b on the left half of two mirror-symmetric figures on a base: the figure's
    # own mirror is found, sending samples to their mirror images across its axis; on 60 spread samples
    # of the half's 203 too, its domain and map then carried to the rest
    from intrinsym import intrinsic_distances, sample_shape
    from intrinsym.pipeline import part_detector

    shape = figures_on_base(2)
    samples = sample_shape(shape, 400, rng=np.random.default_rng(0))
    D = np.asarray(intrinsic_distances(shape, samples, cache=False).matrix)
    X, h = np.asarray(samples.positions), samples.spacing
    P = np.flatnonzero(X[:, 0] < X[:, 0].mean())
    figure = np.flatnonzero(figure_index(X, 2) == 1)
    axis = X[figure, 0].mean()
    p = resolve_parameters("region2d", n_samples=400, redetect_max=most or len(P))
    found = part_detector(D, X, p, h, 5)(P)
    best = 0.0
    for domain, maps, _ in found:
        f = maps[0]
        assert np.isin(domain, P).all() and np.isin(f.source, P).all() and np.isin(f.target, P).all()
        if len(np.intersect1d(domain, figure)) >= 0.7 * len(np.union1d(domain, figure)):
            mirrored = np.c_[2 * axis - X[f.source, 0], X[f.source, 1]]
            best = max(best, np.mean(np.linalg.norm(X[f.target] - mirrored, axis=1) <= 2 * h))
    assert len(P) == 203 and best >= 0.85


def test_paper_flag_and_overrides(tmp_path, capsys):
    from intrinsym.pipeline import DEFAULTS, PAPER

    assert main(["demo", "--out", str(tmp_path / "p"), "-n", "200", "-q", "--paper", "--sigma-b", "0.3"]) == 0
    got = json.loads((tmp_path / "p" / "result.json").read_text())["parameters"]
    assert got["sigma_b"] == 0.3  # an explicit flag wins over --paper
    assert got["scm_coverage"] == PAPER["scm_coverage"] != DEFAULTS["scm_coverage"]
    assert got["ssm_affinity"] == "local" and got["translation_bound"] is True
    # every value of the paper's reading, also those without a flag
    for name in ("alpha_sampling", "fresh_alpha", "as_map", "beta_radius", "p_e", "ssm_max_pairs"):
        assert got[name] == PAPER[name], name
    assert main(["demo", "--out", str(tmp_path / "d"), "-n", "200", "-q", "--ssm-affinity", "global",
                 "--no-translation-bound", "--split-quality", "0", "--split-levels", "1",
                 "--alpha-sampling", "width-stratified", "--sigma-b-local", "0.2", "--ssm-max-pairs", "100",
                 "--scale-min-share", "0.05", "--voting-scheme", "one-pair", "--profile", "mean-width"]) == 0
    got = json.loads((tmp_path / "d" / "result.json").read_text())["parameters"]
    assert got["ssm_affinity"] == "global" and got["translation_bound"] is False
    assert got["symmetry_split_quality"] == 0 and got["scm_coverage"] == DEFAULTS["scm_coverage"]
    assert got["symmetry_split_levels"] == 1
    assert got["alpha_sampling"] == "width-stratified" and got["sigma_b_local"] == 0.2
    assert got["ssm_max_pairs"] == 100 and got["scale_min_share"] == 0.05
    assert got["voting_scheme"] == "one-pair" and got["profile"] == "mean-width"
    bad = ((["--split-quality", "2"], "symmetry_split_quality"), (["--ssm-max-pairs", "-3"], "ssm_max_pairs"),
           (["--sigma-b-local", "-1"], "sigma_b_local"), (["--scale-min-share", "1.5"], "scale_min_share"))
    for flags, name in bad:
        capsys.readouterr()
        code = main(["demo", "--out", str(tmp_path / "e"), *flags])
        err = capsys.readouterr().err
        assert code == 2 and name in err and len(err.strip().splitlines()) == 1, flags
        assert not (tmp_path / "e").exists()


def test_parameters_resolve_by_kind_of_shape():
    from intrinsym.pipeline import DEFAULTS, KIND_DEFAULTS, PAPER, resolve_parameters

    for kind in ("region2d", "mesh"):
        p = resolve_parameters(kind)
        assert all(p[name] == value for name, value in KIND_DEFAULTS[kind].items())
        assert all(p[name] == DEFAULTS[name] for name in DEFAULTS if name not in KIND_DEFAULTS[kind])
        # "auto" asks for the kind's value; an explicit value wins; the paper's reading is the same everywhere
        assert resolve_parameters(kind, alpha_sampling="auto") == p
        assert resolve_parameters(kind, sigma_b_local=0.3)["sigma_b_local"] == 0.3
        assert resolve_parameters(kind, **PAPER) == PAPER
        # None is a value of its own only for beta_radius (any beta, as the paper)
        assert resolve_parameters(kind, beta_radius=None)["beta_radius"] is None
    assert resolve_parameters("region2d")["alpha_sampling"] != resolve_parameters("mesh")["alpha_sampling"]
    with pytest.raises(InputError, match="unknown parameter"):
        resolve_parameters("mesh", sigma=0.1)


@functools.lru_cache(maxsize=None)
def _scene3d_ious(seed):
    from intrinsym.evaluation import best_match

    res = detect(figures_on_base_mesh(3), n_samples=3000, rng=seed)
    lab = figure_index(res.samples.positions, voxel=0.6)
    group = best_match(res, np.flatnonzero(lab > 0))
    copies = [best_match(res, np.flatnonzero(lab == f), max_scale=res.scales[group[1]].scale)[0] for f in (1, 2, 3)]
    return group[0], copies


def test_3d_copies_together_at_one_scale():
    assert _scene3d_ious(0)[0] >= 0.5


def test_3d_each_copy_at_a_smaller_scale():
    assert min(_scene3d_ious(0)[1]) >= 0.5


def _fingerprint(res):
    return ([s.pairs.tolist() for s in res.scales], [s.labels.tolist() for s in res.scales],
            [[t.samples.tolist() for t in s.symmetries] for s in res.scales], res.scale_labels.tolist())


def test_scm_built_ahead_in_a_thread_gives_the_same_result(scene, monkeypatch):
    import numba

    import intrinsym.pipeline as det
    from intrinsym.symmetries.stage import scm_of_scale

    if numba.get_num_threads() < 2:
        pytest.skip("one numba thread: the SCM is never built ahead")
    built = []
    orig = det._one_ahead

    def spy(fn, items, ahead):
        built.append(ahead)
        return orig(fn, items, ahead)

    monkeypatch.setattr(det, "_one_ahead", spy)
    ahead = detect(scene, n_samples=500, rng=5, cache=False)
    monkeypatch.setattr(det, "_threadsafe_numba", lambda: False)
    serial = detect(scene, n_samples=500, rng=5, cache=False)
    assert built == [True, False] and len(ahead.scales) > 1
    assert _fingerprint(ahead) == _fingerprint(serial)
    # bit for bit because the SCM draws nothing from the generator (so the
    # clustering's draws keep their order); with random far pairs it draws,
    # and the SCMs are built one after the other
    gen = np.random.default_rng(0)
    before = gen.bit_generator.state
    scm_of_scale(np.asarray(_distances(serial, scene)), serial.samples.positions, serial.voting,
                 serial.scales[0].pair_indices, None, det.resolve_parameters("region2d"), gen)
    assert gen.bit_generator.state == before
    built.clear()
    monkeypatch.setattr(det, "_threadsafe_numba", lambda: True)
    detect(scene, n_samples=300, rng=5, cache=False, scm_smax_samples=50)
    assert built == [False]


def _distances(res, shape):
    from intrinsym.distances import intrinsic_distances

    return intrinsic_distances(shape, res.samples, cache=False).matrix


def test_one_ahead_keeps_order_and_runs_at_most_one_ahead():
    import threading

    from intrinsym.pipeline import _one_ahead

    started, lock = [], threading.Lock()

    def fn(x):
        with lock:
            started.append(x)
        return x * x

    got = []
    for y in _one_ahead(fn, [1, 2, 3, 4, 5], True):
        # when item k is handed out, at most k + 1 have been started
        got.append(y)
        assert len(started) <= len(got) + 1
    assert got == [1, 4, 9, 16, 25] and sorted(started) == [1, 2, 3, 4, 5]
    assert list(_one_ahead(fn, [3], True)) == [9] and list(_one_ahead(fn, [], True)) == []

    def boom(x):
        raise ValueError(f"item {x}")

    with pytest.raises(ValueError, match="item 1"):
        list(_one_ahead(boom, [1, 2], True))


def test_detect_on_distances_is_detect_after_the_distances():
    """From the same samples and distances (and the generator where detect's sampling left it), the same result."""
    from intrinsym import detect_on_distances, intrinsic_distances, sample_shape

    shape = figures_on_base(3)
    whole = detect(shape, n_samples=300, rng=0, cache=False)
    gen = np.random.default_rng(0)
    samples = sample_shape(shape, 300, rng=gen)
    dist = intrinsic_distances(shape, samples, cache=False)
    part = detect_on_distances(shape, samples, dist, rng=gen)
    assert len(part.scales) == len(whole.scales) >= 2
    for a, b in zip(part.scales, whole.scales):
        assert a.scale == b.scale and np.array_equal(a.pairs, b.pairs)
        assert [s.samples.tolist() for s in a.symmetries] == [s.samples.tolist() for s in b.symmetries]
        assert [[f.target.tolist() for f in s.maps] for s in a.symmetries] == \
               [[f.target.tolist() for f in s.maps] for s in b.symmetries]


@pytest.mark.parametrize("change, pattern", [
    (lambda D: D[:-1, :-1], r"dist.matrix must be 300 x 300 for 300 samples, got shape \(299, 299\)"),
    (lambda D: np.where(np.eye(len(D), k=1, dtype=bool), np.nan, D), "finite non-negative"),
    (lambda D: D + np.triu(np.ones_like(D), 1), "must be symmetric"),
], ids=["wrong size", "NaN", "not symmetric"])
def test_bad_distances_to_detect_on_distances(change, pattern):
    from intrinsym import InputError, detect_on_distances, intrinsic_distances, sample_shape
    from intrinsym.distances import DistanceMatrix

    shape = figures_on_base(3)
    samples = sample_shape(shape, 300, rng=0)
    dist = intrinsic_distances(shape, samples, cache=False)
    bad = DistanceMatrix(matrix=change(np.array(dist.matrix)), method="mine", diameter=dist.diameter, seconds=0.0)
    with pytest.raises(InputError, match=pattern):
        detect_on_distances(shape, samples, bad)


def test_three_copies_one_symmetry_moves_every_copy_to_another(scene):
    # the scene's mirror swaps the outer copies and holds the middle one within itself; voting's cores
    # are mostly pieces of it, and only with its pairs dropped is the transposition of the middle copy
    # with another found (symmetries/maps.py) and kept beside it (compact.py, FURTHER): then one
    # symmetry's maps carry each copy onto another, each point near a mate there (a translate of it or
    # of its mirror, the figures being mirror symmetric). Before, no symmetry moved the middle copy.
    res = detect(scene, n_samples=300, rng=0, cache=False)
    X = res.samples.positions
    fig = figure_index(X, 3)
    h = res.samples.spacing

    def near_mate(src, tgt):
        c = 24.0 * (fig[src] - 0.5)  # each figure's axis
        mirror = np.c_[2 * c - X[src, 0], X[src, 1]]
        shift = 24.0 * (fig[tgt] - fig[src])
        offset = np.c_[shift, 0 * shift]
        err = np.minimum(np.linalg.norm(X[tgt] - (X[src] + offset), axis=1),
                         np.linalg.norm(X[tgt] - (mirror + offset), axis=1))
        return (fig[tgt] > 0) & (fig[tgt] != fig[src]) & (err <= 2 * h)

    best = 0.0
    for sc in res.scales:
        for s in sc.symmetries:
            moved = np.zeros(len(X), bool)
            for f in s.maps:
                src, tgt = f.source[f.confidence >= 0.5], f.target[f.confidence >= 0.5]
                inside = fig[src] > 0
                moved[src[inside][near_mate(src[inside], tgt[inside])]] = True
            best = max(best, min(moved[fig == c].mean() for c in (1, 2, 3)))
    assert best >= 0.8, best
