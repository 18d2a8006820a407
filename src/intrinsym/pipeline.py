"""The whole detector: shapes -> samples -> distances -> voting -> scales -> symmetries (Fig. 3)."""

from __future__ import annotations

import time

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from ._log import logger, progress
from ._resources import check_memory
from ._rng import as_generator
from .errors import InputError
from .parameters import AUTO, DEFAULTS, KIND_DEFAULTS, PAPER, Parameters, PerSample, resolve_parameters
from .parameters import numpydoc as _parameters_numpydoc
from .results import DetectionResult
from .scales.stage import pair_signatures, scale_clusters
from .symmetries.stage import reported_scales, scm_of_scale, symmetries_of_scale, with_maps

__all__ = ["AUTO", "DEFAULTS", "KIND_DEFAULTS", "PAPER", "Parameters", "PerSample", "detect", "resolve_parameters"]

def scales_and_symmetries(D, positions, voting, p, gen, timings, h, nbr=None):
    """Sec. 5 and 6 on arrays: profiles, SSM, scale clusters, then an SCM per scale; each symmetry's maps
    (``nbr``: :func:`~intrinsym.symmetries.maps.neighbours` of ``D`` when the caller has it)."""
    from .symmetries import set_deviations

    L = float(D.max())
    t = time.perf_counter()
    # the scale clusters of each IDP width (in 3D a second, local width: the widths
    # trade the scene's two levels against each other there, docs/decisions.md)
    per_width = []
    # (a one-number signature has no width: one clustering)
    widths_b = [p["sigma_b"]] + ([p["sigma_b_local"]] if p["sigma_b_local"] and p["profile"] == "idp" else [])
    with progress(len(widths_b), "scales (SSM)", unit="width") as bar:
        for width in widths_b:
            profiles_w = pair_signatures(D, voting, L, p, width)
            per_width.append((profiles_w, scale_clusters(profiles_w, voting.support, p, gen)))
            bar.update(1)
    profiles, scale_labels = per_width[0]  # the result's are sigma_b's
    found = [np.flatnonzero(labels == c) for _, labels in per_width for c in np.unique(labels)]
    timings["ssm"] = time.perf_counter() - t
    t = time.perf_counter()
    widths = D[voting.pairs[:, 0], voting.pairs[:, 1]]
    deviation = set_deviations(D, voting)  # the same for every scale
    n = len(D)
    threads = numba.get_num_threads()  # numba's thread count is per thread: the second one gets ours

    def scm_of(members):
        numba.set_num_threads(threads)
        return scm_of_scale(D, positions, voting, members, deviation, p, gen)

    # The next scale's SCM is built in a second thread while this one's is
    # clustered: the clustering is mostly serial (ARPACK, the rotations), the
    # SCM's kernels are numba-parallel, so together they fill the cores.
    # Without random far pairs (scm_smax_samples = 0, the default) the SCM
    # draws nothing from gen, so the clustering's draws come in the same order
    # and the result is the same bit for bit (tests/test_detect.py).
    ahead = p["scm_smax_samples"] == 0 and threads > 1 and _threadsafe_numba()
    scales = []
    with progress(len(found), "symmetries (SCM)", unit="scale") as bar:
        for members, scm in zip(found, _one_ahead(scm_of, found, ahead)):
            scales.append(symmetries_of_scale(scm, n, voting, members, widths, p, gen))
            bar.update(1)
    scales.sort(key=lambda s: -s.scale)
    timings["scm"] = time.perf_counter() - t
    if p["self_maps"]:
        t = time.perf_counter()
        from .symmetries.maps import neighbours

        known = []  # maps extended beyond their domains so far: an isometry found again is extended once
        nbr = (neighbours(D) if nbr is None else nbr) if p["map_reach"] == "shape" else None
        scales = [with_maps(D, sc, p, L, h, known, nbr) for sc in scales]
        timings["maps"] = time.perf_counter() - t
    return profiles, scale_labels, tuple(scales)


def _threadsafe_numba() -> bool:
    """Whether numba's parallel kernels may run from two threads at once (not its workqueue layer)."""
    try:
        return numba.threading_layer() != "workqueue"
    except ValueError:  # no parallel kernel has run yet: no layer chosen
        return False


def _one_ahead(fn, items, ahead: bool):
    """``fn(item)`` for each item in order; with ``ahead``, the next one computed in a thread meanwhile.

    One ahead only: an SCM holds two m x m matrices (144 MB at m = 3,000),
    so at most two are alive at once.
    """
    if not ahead or len(items) < 2:
        yield from map(fn, items)
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        nxt = pool.submit(fn, items[0])
        for k in range(len(items)):
            cur = nxt.result()
            nxt = pool.submit(fn, items[k + 1]) if k + 1 < len(items) else None
            yield cur


def detect(shape, *, n_samples: int | None = None, rng=None, distance_method: str | None = None,
           workers: int | None = None, cache: bool = True, prepare: dict | None = None,
           **parameters) -> DetectionResult:
    """Multi-scale partial intrinsic symmetries of ``shape`` (Xu et al. 2012, Fig. 3).

    Defaults that differ from the paper, each measured (docs/decisions.md, "The defaults and
    their measurements"; BENCHMARKS.md): ``tol``
    0.5 h (paper 0); ``p_e``/``p_t`` ``"auto"``: pairs per sample (0.025 n per set;
    4 n in 2D, 3 n in 3D) instead of fractions of N; ``min_width`` 3 h (no
    guard in the paper); alpha drawn by distance signature or width in 2D,
    by a farthest-point sweep of each point's distance-histogram twins in 3D
    (paper: uniform), near beta, among unexplained pairs; voted sets reduced
    to their consistent one-to-one core; ``sigma_b`` 0.5 (0.2), in 3D with a
    second width 0.2 whose scales are returned too; local scaling outside
    each pair's own set; in 3D the SSM of at most 2,000 pairs, the rest by
    nearest profile, and scale clusters under 5% of the pairs set aside and
    the rest clustered again; ``scm_sigma`` 0.1 (0.01); ``scm_coverage`` 0.3
    (0.9); one symmetry per scale unless a split reaches rotation quality
    0.99 (ZP: always k >= 2), and each symmetry split again on its own, up
    to 3 levels (ZP: one). :func:`resolve_parameters` gives the values a
    shape gets.

    Parameters
    ----------
    shape : a Mesh or Region2D.
    n_samples : samples (default 500 in 2D, 3000 in 3D, as in Sec. 7).
    rng : Generator, seed or None; the only source of randomness.
    distance_method : 3D geodesic method (default ``fmm``).
    workers : processes for the distances (default: the machine's cores).
    cache : keep and reuse distance matrices on disk (keyed by the shape, the samples and the method).
    prepare : meshes: pre-processing options (repair, fuse, voxelize, ...;
        :data:`~intrinsym.shapes.prepare.PREPARE_DEFAULTS`), checked before sampling.
    parameters : any of :data:`DEFAULTS`, each listed under "Other Parameters" below
        (the table :data:`intrinsym.parameters.PARAMETERS`).
        ``detect(shape, **PAPER)`` is the paper's literal reading.

    Returns
    -------
    DetectionResult
        The compact scales (``scales``), the raw ones (``raw_scales``), the samples, the voting,
        the timings and the parameters used.
    """
    from .distances import intrinsic_distances, prepared
    from .sampling import sample_shape

    n = n_samples if n_samples is not None else shape.default_samples
    p = resolve_parameters(shape.kind, n_samples=n, **parameters)
    gen = as_generator(rng)
    check_memory(n, 3, "detection")
    timings = {}
    t0 = time.perf_counter()
    prepare = prepared(shape, prepare)  # a mesh the pre-processing cannot use is refused before sampling
    samples = sample_shape(shape, n, rng=gen)
    dist = intrinsic_distances(shape, samples, method=distance_method, workers=workers, cache=cache,
                               prepare=prepare)
    timings["distances"] = time.perf_counter() - t0
    # One BLAS thread from here on: the stages' own loops are numba's, on every
    # core, and their BLAS calls are small (ARPACK's, the rotations'), where
    # OpenBLAS's waiting threads only took cores from them (TOSCA centaur0,
    # 3,000 samples: SCM stage 10.4 -> 8.6 s, the same result bit for bit)
    with threadpool_limits(limits=1, user_api="blas"):
        return _detect_on_distances(shape, n, samples, dist, p, gen, timings, t0)


detect.__doc__ = detect.__doc__.rstrip() + "\n\n" + "\n".join(
    ("    " + line) if line else "" for line in _parameters_numpydoc().split("\n")) + "\n"


def detect_on_distances(shape, samples, dist, *, rng=None, **parameters) -> DetectionResult:
    """:func:`detect` from distances already computed: voting, scales, symmetries, maps, the compact result.

    For distances of your own (another metric, a point cloud's graph geodesics, a cached matrix):
    ``samples`` are the shape's :class:`~intrinsym.sampling.Samples` and ``dist`` a
    :class:`~intrinsym.distances.DistanceMatrix` of them (``dist.matrix`` n x n, symmetric, zero
    diagonal). ``shape`` gives the kind (its defaults) and the result's description. Parameters as
    :func:`detect`'s.
    """
    n = len(samples.positions)
    D = np.asarray(dist.matrix)
    if D.ndim != 2 or D.shape != (n, n):
        raise InputError(f"dist.matrix must be {n} x {n} for {n} samples, got shape {D.shape}")
    if not np.all(np.isfinite(D)) or (D < 0).any():
        raise InputError("dist.matrix must hold finite non-negative distances")
    if not np.allclose(D, D.T, rtol=1e-9, atol=1e-12 * float(D.max(initial=0.0))):
        raise InputError("dist.matrix must be symmetric (d(x, y) = d(y, x))")
    p = resolve_parameters(shape.kind, n_samples=n, **parameters)
    with threadpool_limits(limits=1, user_api="blas"):
        return _detect_on_distances(shape, n, samples, dist, p, as_generator(rng), {"distances": 0.0},
                                    time.perf_counter())


def _voting(D, p, h, gen):
    """Sec. 4 with the resolved parameters ``p`` (lengths in units of ``h``)."""
    from .voting import vote

    return vote(D, eps_d=p["eps_d"], p_e=p["p_e"], p_t=p["p_t"], min_width=p["min_width"] * h,
                tol=p["tol"] * h, scheme=p["voting_scheme"], max_rounds=p["max_rounds"],
                alpha_sampling=p["alpha_sampling"],
                fresh_alpha=p["fresh_alpha"],
                beta_radius=None if p["beta_radius"] is None else (p["beta_radius"][0] * h, p["beta_radius"][1] * h),
                as_map=p["as_map"], map_agreement=p["map_agreement"],
                sweep=dict(spread=2.0 * h) if p["alpha_sampling"] == "sweep" else None, rng=gen)


def _per_sample(p, n: int, m: int):
    """``p`` for a part of ``m`` of the shape's ``n`` samples: ``p_e`` and ``p_t`` are shares of the n - 1
    partners a sample has, scaled to keep the same pairs per sample."""
    return dict(p, p_e=min(1.0, p["p_e"] * (n - 1) / (m - 1)), p_t=min(1.0, p["p_t"] * (n - 1) / (m - 1)))


def part_voter(p, n: int, seed: int):
    """Sec. 4 on a part's own distances, for the parts' own maps (``symmetries/own.py``): a callable
    ``vote(DS, hs)`` on the distances ``DS`` of some of the shape's ``n`` samples, spaced ``hs``
    (:func:`_per_sample`). Its draws come from a generator of its own, seeded with ``seed`` and 1 (step
    4b's stream, :func:`part_detector`, stays as it was)."""
    gen = np.random.default_rng([seed, 1])

    def vote(DS, hs):
        return _voting(DS, _per_sample(p, n, len(DS)), hs, gen)

    return vote


def part_detector(D, positions, p, h, seed: int):
    """The compaction's detection on a part of the shape (its step 4b): a callable taking sorted sample
    indices P and returning the compact symmetries of the samples P alone, as (domain, maps, coverage)
    with indices into ``D``.

    The part's distances are the sub-matrix of ``D`` (intrinsic distances of the whole shape, which on a
    part joined to the rest by a base are its own). A part of more than ``redetect_max`` samples is
    detected on that many of them, spread by farthest point (spacing h sqrt(|P| / m)), and each symmetry
    found is carried to all of P: its domain to the samples whose nearest spread one it holds, its maps
    grown over that domain (:func:`~intrinsym.symmetries.maps.grown_map`). ``p_e`` and ``p_t`` keep their
    pairs per sample; the part is compacted without step 4b (one level of recursion) and its maps are not
    refined (the whole shape's are, later). Its random draws come from one generator seeded with
    ``seed`` (the detection draws it from its own ``rng`` and records it as ``diagnostics["part_seed"]``,
    so that the same raw scales compact again to the same result).
    """
    from dataclasses import replace

    from .symmetries.maps import fewer, grown_map, neighbours, sub_distances

    n = len(D)
    L = float(D.max())
    most = int(p["redetect_max"])
    part_gen = np.random.default_rng(seed)  # one stream for every part, in the order they are asked for

    def detect_part(P):
        P = np.asarray(P, np.int64)
        DP = sub_distances(D, P)
        S, hs = fewer(DP, most, h)
        m = len(S)
        if m < 3:
            return []
        DS = sub_distances(DP, S)
        q = _per_sample(p, n, m)
        voting = _voting(DS, q, hs, part_gen)
        if len(voting.pairs) < 3:
            return []
        _, _, raw = scales_and_symmetries(DS, positions[P[S]], voting, q, part_gen, {}, h=hs)
        found = [s for sc in reported_scales(DS, raw, dict(q, map_refine_radius=0.0), h=hs)
                 for s in sc.symmetries if s.maps]
        if m < len(P) and found:
            nearest = S[np.argmin(DP[:, S], axis=1)]  # each sample of P's nearest spread one
            nbr = neighbours(DP)
        out = []
        for s in found:
            dom, maps = S[s.samples], [replace(f, source=S[f.source], target=S[f.target]) for f in s.maps]
            if m < len(P):
                dom = np.flatnonzero(np.isin(nearest, dom))
                # (at the spread samples' tolerance: the images found there are as precise as their spacing)
                maps = [grown_map(DP, f, dom, eps_d=p["eps_d"], tol=p["tol"] * hs, n_anchors=p["map_anchors"],
                                  nbr=nbr, L=L) for f in maps]
            out.append((P[dom], [replace(f, source=P[f.source], target=P[f.target]) for f in maps], s.coverage))
        return out

    return detect_part


def _detect_on_distances(shape, n, samples, dist, p, gen, timings, t0):
    """:func:`detect` after the distances: voting, scales, symmetries."""
    D = np.asarray(dist.matrix)
    h = samples.spacing
    t = time.perf_counter()
    voting = _voting(D, p, h, gen)
    timings["voting"] = time.perf_counter() - t
    if len(voting.pairs) < 3:
        raise InputError(f"voting found {len(voting.pairs)} symmetric pairs; nothing to cluster "
                         "(the shape may have no partial symmetry at these tolerances)")
    from .symmetries.maps import neighbours

    positions = np.asarray(samples.positions)
    t = time.perf_counter()
    # one neighbour table for the maps' growth (the maps stage) and their regrowth after the refinement
    nbr = neighbours(D) if p["self_maps"] and p["map_reach"] == "shape" else None
    t = time.perf_counter() - t
    profiles, scale_labels, scales = scales_and_symmetries(D, positions, voting, p, gen, timings, h=h, nbr=nbr)
    if nbr is not None:
        timings["maps"] += t
    raw = scales
    part_seed = int(gen.integers(2 ** 63))  # the last draw: the stages before are as without step 4b
    within = part_detector(D, positions, p, h, part_seed) if p["redetect_max"] else None
    scales = reported_scales(D, raw, p, h=h, timings=timings, within=within,
                             vote=part_voter(p, n, part_seed), nbr=nbr)
    timings["total"] = time.perf_counter() - t0
    logger.info("detected %d scales", len(scales))
    return DetectionResult(shape=shape.describe(), samples=samples, diameter=float(dist.diameter),
                           voting=voting, profiles=profiles, scale_labels=scale_labels, scales=scales,
                           timings=timings, parameters={"n_samples": n, "distance_method": dist.method, **p},
                           raw_scales=raw,
                           diagnostics={"voting_rounds": voting.rounds, "sets_kept": voting.kept,
                                        "symmetric_pairs": len(voting.pairs), "part_seed": part_seed,
                                        **({"preparation": dist.preparation} if dist.preparation else {})})
