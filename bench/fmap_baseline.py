"""Baseline: one global intrinsic reflection per mesh from functional maps (pyFM).

What a user who wants "the" symmetry self-map of a mesh would reach for instead of our detector:
the self functional map of the mesh with the orientation-*reversing* term of Ren, Poulenard, Wonka
& Ovsjanikov 2018 ("Continuous and orientation-preserving correspondences via functional maps",
SIGGRAPH Asia), refined by ZoomOut (Melzi et al. 2019), as implemented by Robin Magnet's ``pyfmaps``
(``pip install intrinsym[baseline]``, import name ``pyFM``).

Recipe (:func:`reflection_map`):

1. Laplace-Beltrami spectrum (pyFM's cotangent Laplacian, lumped mass) of the area-normalised mesh
   (:func:`spectral_mesh`).
2. WKS descriptors (Aubry et al. 2011), 100 energies, every 5th kept (20 descriptors: the
   orientation term costs one gradient operator per descriptor).
3. Self functional map ``C`` of size ``k_init`` minimising pyFM's energy (descriptor preservation,
   resolvent Laplacian commutativity, descriptor commutativity) plus ``w_orient`` times the
   orientation term with ``orient_reversing=True``. Every other term is minimised by the identity
   as much as by a reflection; only the orientation term tells them apart (it penalises ``C = I``).
4. ZoomOut from ``k_init`` to ``k_final`` on ``zoomout_samples`` vertices (Euclidean farthest-point
   sample), then one spectral nearest-neighbour pass on all vertices: a (V,) vertex map.

Defaults were chosen once, by mean feature-orbit accuracy (:mod:`bench.mapscore`) at 0.05 and 0.1
sqrt(area), on the benchmark meshes (TOSCA cat0, centaur0, david0, michael0, SCAPE mesh000, SHREC'07
1, 21, 81, 101), and are the same for every mesh. Tried: ``k_init`` 10 / 20 / 30 with ``w_orient`` 1,
``w_orient`` 0.3 / 3 with ``k_init`` 10-30, HKS instead of WKS, ZoomOut to 60 / 100 / 140. Means over
those 9 meshes at 0.05: 0.96 (k_init 10), 0.93 (20), 0.94 (30); HKS and other weights no better; 60, 100
and 140 alike. On 17 other meshes (TOSCA dog0, horse0, wolf0, gorilla1, victoria0; SHREC'07 2, 5, 41,
61, 121, 161, 181, 201, 221, 241, 281, 381), never tuned on: 0.83 (10), 0.80 (20), 0.80 (30), with
single-mesh failures of every setting (the SHREC'07 hand 181 at 0.06 for all three; teddy 161 at 0.04
with k_init 10 against 0.92 with 20; plier 201 at 0.71 with 10 against 0.29). The choice between them
rests on few meshes.

Runs single-threaded (BLAS and OpenMP, ``threadpoolctl``): the fit's and ZoomOut's matrices are
small, and with two BLAS threads ZoomOut was 3x slower on this 2-core machine; under load from
another process the 642-vertex test mesh took 4.1 s with threads against 0.3 s without, and the
final 52,565-vertex nearest-neighbour pass 16.5 s against 15.7 s.
"""

from __future__ import annotations

import numpy as np

__all__ = ["reflection_map", "DEFAULTS", "available"]

#: The options of :func:`reflection_map` (chosen once, see the module docstring).
DEFAULTS = {
    "k_init": 10,
    "k_final": 100,
    "w_orient": 1.0,
    "zoomout_samples": 3000,
}

#: WKS energies computed, and the stride kept for the fit (descriptor columns used: 100 / 5 = 20).
N_DESCR, DESCR_STEP = 100, 5
#: pyFM's energy weights for the other terms (its README's values); only their ratios matter.
W_DESCR, W_LAP, W_DCOMM = 1.0, 1e-2, 1e-1


def available() -> bool:
    """Whether ``pyfmaps`` (import name ``pyFM``) is installed."""
    try:
        import pyFM.functional  # noqa: F401
    except ImportError:
        return False
    return True


def _farthest_points(X: np.ndarray, n: int) -> np.ndarray:
    """``n`` indices of ``X`` by Euclidean farthest-point sampling from the point nearest the centroid."""
    if n >= len(X):
        return np.arange(len(X))
    out = np.empty(n, np.int64)
    out[0] = int(np.argmin(((X - X.mean(axis=0)) ** 2).sum(axis=1)))
    d = ((X - X[out[0]]) ** 2).sum(axis=1)
    for i in range(1, n):
        out[i] = int(np.argmax(d))
        np.minimum(d, ((X - X[out[i]]) ** 2).sum(axis=1), out=d)
    return out


def spectral_mesh(mesh, k: int):
    """A processed pyFM ``TriMesh`` of ``mesh`` (area 1, centred) with ``k`` eigenpairs.

    pyFM's cotangent stiffness and lumped mass; the eigenpairs by shift-invert ARPACK as in
    ``TriMesh.process`` but from a fixed start vector (``process`` leaves it to ARPACK's own
    random one, so its eigenvectors, and then the map, could change from call to call).
    """
    from pyFM.mesh import TriMesh
    from scipy.sparse.linalg import eigsh

    tm = TriMesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64),
                 area_normalize=True, center=True)
    tm.compute_operators()
    v0 = np.random.default_rng(0).standard_normal(tm.n_vertices)
    tm.eigenvalues, tm.eigenvectors = eigsh(tm.stiffness, k=k, M=tm.mass, sigma=-0.01, v0=v0)
    return tm


def reflection_map(mesh, *, k_init: int = DEFAULTS["k_init"], k_final: int = DEFAULTS["k_final"],
                   w_orient: float = DEFAULTS["w_orient"], zoomout_samples: int = DEFAULTS["zoomout_samples"],
                   spectral=None) -> np.ndarray:
    """An orientation-reversing self-map of ``mesh`` (its global intrinsic reflection), (V,) int64.

    ``m[v]`` is the image vertex of ``v``; every vertex is mapped (no -1). Deterministic.

    Parameters
    ----------
    mesh : Mesh with ``vertices`` (V, 3) and ``faces`` (F, 3).
    k_init : size of the functional map that is optimised (eigenfunctions per side).
    k_final : size ZoomOut refines it to (steps of 2).
    w_orient : weight of the orientation-reversing term (pyFM rescales it so that 1 makes it
        comparable with the sum of the other terms at ``C = I``).
    zoomout_samples : vertices ZoomOut's intermediate nearest-neighbour passes use.
    spectral : a ``TriMesh`` from :func:`spectral_mesh` with at least ``k_final`` eigenpairs, to
        reuse (built when None).
    """
    import pyFM.functional  # noqa: F401  (loaded before the thread limit, which covers loaded libraries only)
    import pyFM.refine.zoomout  # noqa: F401
    import pyFM.spectral  # noqa: F401
    from threadpoolctl import threadpool_limits

    V = len(mesh.vertices)
    if not 2 <= k_init <= k_final:
        raise ValueError(f"need 2 <= k_init <= k_final, got k_init={k_init}, k_final={k_final}")
    if w_orient <= 0:
        raise ValueError(f"w_orient must be positive (it is what makes the map a reflection), got {w_orient}")
    k_final = min(k_final, V - 2)
    k_init = min(k_init, k_final)
    with threadpool_limits(1):
        return _reflection_map(mesh, V, k_init, k_final, w_orient, zoomout_samples, spectral)


def _reflection_map(mesh, V, k_init, k_final, w_orient, zoomout_samples, spectral):
    """:func:`reflection_map` after its checks (run inside its thread limit)."""
    from pyFM.functional import FunctionalMapping
    from pyFM.refine.zoomout import zoomout_refine
    from pyFM.spectral import FM_to_p2p

    tm = spectral if spectral is not None else spectral_mesh(mesh, k_final)
    if tm.eigenvectors is None or tm.eigenvectors.shape[1] < k_final or tm.n_vertices != V:
        raise ValueError(f"spectral must be a processed TriMesh of this mesh with >= {k_final} eigenpairs")
    evecs = tm.eigenvectors
    model = FunctionalMapping(tm, tm)
    model.compute_spectral_descriptors(n_descr=N_DESCR, descr_type="WKS", k_descr=min(100, k_final),
                                       subsample_step=DESCR_STEP)
    model.fit(K=(k_init, k_init), w_descr=W_DESCR, w_lap=W_LAP, w_dcomm=W_DCOMM, w_orient=w_orient,
              orient_reversing=True, optinit="zeros")
    C = model.FM_12
    nit = (k_final - k_init) // 2
    if nit > 0:
        sub = _farthest_points(np.asarray(tm.vertices), zoomout_samples)
        C = zoomout_refine(C, evecs[sub], evecs[sub], nit=nit, step=2)
    k = C.shape[0]
    return np.asarray(FM_to_p2p(C, evecs[:, :k], evecs[:, :k]), np.int64)


# -- measurement: ``python -m bench.fmap_baseline [--data DIR]`` ----------------------------------

#: the meshes the defaults were chosen on and that are reported: (name, mesh, feature points, orbits)
FEATURE_MESHES = [
    *[(f"tosca/{n}", f"3d/tosca/{n}.off", f"groundtruth/tosca/{n[:-1]}.pid", f"groundtruth/tosca/{n[:-1]}.sym.info")
      for n in ("cat0", "centaur0", "david0", "michael0")],
    ("scape/mesh000", "3d/scape/mesh000.off", "groundtruth/scape/scape.pid", "groundtruth/scape/scape.sym.info"),
    ("psb/1", "3d/psb_shrec07/1.off", "groundtruth/shrec07_sym/1.vts", "groundtruth/shrec07_sym/class01_human.sym.info"),
    ("psb/21", "3d/psb_shrec07/21.off", "groundtruth/shrec07_sym/21.vts", "groundtruth/shrec07_sym/class02_cup.sym.info"),
    ("psb/81", "3d/psb_shrec07/81.off", "groundtruth/shrec07_sym/81.vts", "groundtruth/shrec07_sym/class05_ant.sym.info"),
    ("psb/101", "3d/psb_shrec07/101.off", "groundtruth/shrec07_sym/101.vts",
     "groundtruth/shrec07_sym/class06_chair.sym.info"),
]
KIDS_MESHES = ["3d/kids/0001.null.0.off", "3d/kids/0001.isometry.1.off", "3d/kids/0002.null.0.off"]
KIDS_TRUTH = "groundtruth/kids/kids_sym_0based.txt"


def measure(data, thresholds=(0.05, 0.1), log=print) -> dict:
    """Feature-orbit accuracy on :data:`FEATURE_MESHES` and dense error on the KIDS meshes, with times."""
    import time
    from pathlib import Path

    from intrinsym import load_shape

    from .features import feature_vertices, orbits
    from .mapscore import MeshGeodesics, dense_map_error, feature_orbit_accuracy

    data = Path(data)
    rows, kids = [], []
    for name, rel, pid, sym in FEATURE_MESHES:
        if not all((data / p).exists() for p in (rel, pid, sym)):
            log(f"{name}: missing, skipped")
            continue
        mesh = load_shape(data / rel)
        t0 = time.perf_counter()
        m = reflection_map(mesh)
        t1 = time.perf_counter()
        r = feature_orbit_accuracy(mesh, [m], feature_vertices(data / pid), orbits(data / sym), thresholds)
        t2 = time.perf_counter()
        row = {"mesh": name, "vertices": len(mesh.vertices), "points": r["n_scored"],
               "unscored": r["n_unscored"], "map_s": t1 - t0, "score_s": t2 - t1,
               **{f"acc@{t}": r["thresholds"][t]["per_map"][0] for t in thresholds},
               **{f"identity@{t}": r["thresholds"][t]["identity"] for t in thresholds}}
        rows.append(row)
        log(row)
    if (data / KIDS_TRUTH).exists():
        truth = np.loadtxt(data / KIDS_TRUTH, dtype=np.int64)
        for rel in KIDS_MESHES:
            if not (data / rel).exists():
                continue
            mesh = load_shape(data / rel)
            t0 = time.perf_counter()
            m = reflection_map(mesh)
            t1 = time.perf_counter()
            geo = MeshGeodesics(mesh)
            L = geo.diameter()
            r = dense_map_error(mesh, m, truth, diameter=L, geodesics=geo)
            t2 = time.perf_counter()
            ident = dense_map_error(mesh, np.arange(len(truth)), truth, diameter=L, geodesics=geo)
            row = {"mesh": rel, "vertices": len(mesh.vertices), "map_s": t1 - t0, "score_s": t2 - t1,
                   "diameter": L, **{k: r[k] for k in ("mean", "median", "p90", "unmapped_share")},
                   "identity_mean": ident["mean"]}
            kids.append(row)
            log(row)
    return {"features": rows, "kids": kids}


if __name__ == "__main__":
    import argparse

    from ._common import DEFAULT_DATA

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(DEFAULT_DATA))
    measure(ap.parse_args().data)
