"""Scores of vertex-to-vertex self-maps of a mesh, however they were made.

Two scores, both measured over the mesh (geodesic distances, not straight lines):

* :func:`feature_orbit_accuracy`: ground-truth feature points with symmetry orbits (the ``.pid`` /
  ``.vts`` + ``.sym.info`` files of TOSCA, SCAPE and SHREC'07, ``../shared/README.md``). A map sends
  a feature point correctly when its image lies within ``t * sqrt(area)`` of one of the point's
  *mates* (the other members of its orbit), the usual correspondence-benchmark threshold
  (Kim, Lipman & Funkhouser 2011, "Blended intrinsic maps", report errors in units of sqrt(area)).
* :func:`dense_map_error`: a dense ground-truth self-map (KIDS): mean / median / 90th percentile of
  the geodesic distance between a map's image and the true image, in units of the geodesic diameter.

Geodesic distances come from potpourri3d's heat method (Crane, Weischedel & Wardetzky 2013; robust
intrinsic Laplacian, ``t_coef = 1``): one prefactorisation per mesh, then one solve per distinct
*target* vertex (a mate, or a true image), read at every map image that needs it. Its error on these
meshes is about 1% of the diameter, small against thresholds of 5-10% of sqrt(area). It is used
rather than the project's fast marching (``intrinsym.distances.fmm``) because one heat solve on the
59,727-vertex KIDS mesh takes ~24 ms against ~90 ms for a full march (measured on this 2-core machine).
Distances between different connected components are infinite; a vertex that no face uses is
unreachable from everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["feature_orbit_accuracy", "dense_map_error", "orbit_mates", "MeshGeodesics", "UNMAPPED_ERROR",
           "plane_mirror"]

#: The error :func:`dense_map_error` charges an unmapped vertex in ``mean_unmapped_as_half`` (in
#: units of the geodesic diameter): half the diameter, a typical error of a map that is plain wrong.
UNMAPPED_ERROR = 0.5

METHOD = "potpourri3d heat method (MeshHeatMethodDistanceSolver, t_coef=1, robust Laplacian)"


class MeshGeodesics:
    """Geodesic distances from single vertices over a mesh (heat method, potpourri3d).

    The solver is set up once (two sparse factorisations); :meth:`from_vertex` then costs two
    back-substitutions. Vertices in another connected component than the source, and vertices no
    face uses, get ``inf``.

    Parameters
    ----------
    mesh : anything with ``vertices`` (V, 3) and ``faces`` (F, 3) (an ``intrinsym`` Mesh).
    t_coef : heat-method time step, in units of the squared mean edge length.
    """

    def __init__(self, mesh, t_coef: float = 1.0):
        import potpourri3d as pp3d

        V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.n_vertices = len(V)
        used = np.zeros(len(V), bool)
        used[F.ravel()] = True
        # compact to the referenced vertices: the heat method is undefined on isolated ones
        self._new = np.full(len(V), -1, np.int64)
        self._new[used] = np.arange(int(used.sum()))
        self._old = np.flatnonzero(used)
        Fc = self._new[F]
        e = np.concatenate([Fc[:, [0, 1]], Fc[:, [1, 2]], Fc[:, [2, 0]]])
        n = len(self._old)
        adj = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        _, comp = connected_components(adj, directed=False)
        self.component = np.full(len(V), -1, np.int64)
        self.component[used] = comp
        self._solver = pp3d.MeshHeatMethodDistanceSolver(V[used], Fc, t_coef=t_coef)
        self.n_solves = 0

    def from_vertex(self, v: int) -> np.ndarray:
        """(V,) geodesic distances from vertex ``v`` (0 at ``v``; inf where unreachable)."""
        out = np.full(self.n_vertices, np.inf)
        c = self.component[v]
        if c < 0:
            return out
        d = self._solver.compute_distance(int(self._new[v]))
        self.n_solves += 1
        d = np.where(self.component[self._old] == c, d, np.inf)
        out[self._old] = d
        out[v] = 0.0
        return out

    def diameter(self, sweeps: int = 3, start: int | None = None) -> float:
        """Geodesic diameter estimated by ``sweeps`` farthest-point sweeps (a lower bound).

        Starting from ``start`` (default: the first vertex a face uses), each sweep jumps to the
        vertex farthest from the current one; the largest distance seen is returned. Two sweeps
        already find the diameter of convex-like shapes; limbs may need the third.
        """
        v = int(self._old[0]) if start is None else int(start)
        best = 0.0
        for _ in range(max(1, sweeps)):
            d = self.from_vertex(v)
            d = np.where(np.isfinite(d), d, -1.0)
            far = int(np.argmax(d))
            best = max(best, float(d[far]))
            v = far
        return best


def _check_map(m, n_vertices: int, what: str) -> np.ndarray:
    a = np.asarray(m)
    if a.shape != (n_vertices,):
        raise ValueError(f"{what} must have shape ({n_vertices},) (one image per mesh vertex), got {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{what} must hold integer vertex ids (-1 = unmapped), got dtype {a.dtype}")
    a = a.astype(np.int64)
    bad = (a < -1) | (a >= n_vertices)
    if bad.any():
        raise ValueError(f"{what} maps vertex {int(np.flatnonzero(bad)[0])} to {int(a[bad][0])}, "
                         f"but the mesh has {n_vertices} vertices (use -1 for unmapped)")
    return a


def orbit_mates(orbits: Sequence[Sequence[int]], n_points: int) -> list[set[int]]:
    """For each of ``n_points`` feature points, the set of its mates under ``orbits``.

    One orbit per line of a ``.sym.info`` file: 2 entries = a reflection pair (each is the other's
    mate), 1 entry = a point on the symmetry axis (its own mate), more than 2 = a rotational orbit
    (every *other* member is a mate; the point itself is not, since mapping it to itself is the
    identity, not the rotation). A point in several orbits gets the union; a point in none gets an
    empty set (it is not scored).
    """
    mates: list[set[int]] = [set() for _ in range(n_points)]
    for k, orbit in enumerate(orbits):
        members = list(dict.fromkeys(int(i) for i in orbit))  # ordered, without repeats
        for i in members:
            if not 0 <= i < n_points:
                raise ValueError(f"orbit {k} ({list(orbit)}) names feature point {i}, "
                                 f"but there are {n_points} feature points")
        if len(members) == 1:
            mates[members[0]].add(members[0])
        else:
            for i in members:
                mates[i].update(j for j in members if j != i)
    return mates


def feature_orbit_accuracy(mesh, vertex_maps, feature_vertices, orbits, thresholds=(0.05, 0.1), *,
                           geodesics: MeshGeodesics | None = None) -> dict:
    """Share of ground-truth feature points that each self-map sends to a mate.

    For map ``m`` and feature point ``p`` (vertex ``f_p``), the error is

    .. math::  e_m(p) = \\min_{q \\in \\mathrm{mates}(p)} d_g(m(f_p), f_q) / \\sqrt{\\mathrm{area}},

    ``d_g`` geodesic over the mesh (heat method, see the module docstring); ``e = inf`` where
    ``m(f_p) = -1`` (unmapped: always wrong). Point ``p`` is correct under threshold ``t`` when
    ``e_m(p) <= t``. Mates: :func:`orbit_mates` (a rotational orbit's point is not its own mate;
    a single-entry orbit's is). Feature points in no orbit are left out of every share.

    Parameters
    ----------
    mesh : Mesh with ``vertices``, ``faces``, ``area``.
    vertex_maps : list of (V,) int arrays, ``m[v]`` = image vertex of ``v`` or -1.
    feature_vertices : (P,) int vertex ids of the feature points.
    orbits : list of lists of feature indices (lines of a ``.sym.info`` file).
    thresholds : thresholds ``t`` in units of sqrt(area).
    geodesics : a :class:`MeshGeodesics` of ``mesh`` to reuse (built when None).

    Returns
    -------
    dict with
      ``thresholds``: {t: {"single_best": {"share", "map"}, "best_of", "per_map" (list), "identity"}},
      where ``single_best`` is the best share of one map and its index in ``vertex_maps``,
      ``best_of`` the share correct under at least one map, ``identity`` the share of the identity
      map (every point mapped to itself: the reference a map must beat);
      ``errors``: (n_maps, n_scored) array of ``e_m(p)``; ``identity_errors``: (n_scored,);
      ``scored``: the feature indices scored; ``n_scored``, ``n_unscored``, ``n_maps``;
      ``method``: the geodesic solver; ``n_solves``: geodesic solves used.
    """
    V = len(mesh.vertices)
    maps = [_check_map(m, V, f"vertex_maps[{i}]") for i, m in enumerate(vertex_maps)]
    fv = np.asarray(feature_vertices)
    if fv.ndim != 1 or not np.issubdtype(fv.dtype, np.integer):
        raise ValueError(f"feature_vertices must be a 1-D array of vertex ids, got shape {fv.shape}, dtype {fv.dtype}")
    fv = fv.astype(np.int64)
    if len(fv) and (fv.min() < 0 or fv.max() >= V):
        raise ValueError(f"feature_vertices name vertex {int(fv[(fv < 0) | (fv >= V)][0])}, "
                         f"but the mesh has {V} vertices")
    thresholds = tuple(float(t) for t in thresholds)
    mates = orbit_mates(orbits, len(fv))
    scored = np.array([p for p in range(len(fv)) if mates[p]], np.int64)
    geo = geodesics if geodesics is not None else MeshGeodesics(mesh)
    solves0 = geo.n_solves
    scale = np.sqrt(float(mesh.area))

    # images: row 0 the identity, then the maps; column j = feature point scored[j]
    src = fv[scored]
    images = np.stack([src] + [m[src] for m in maps]) if len(scored) else np.zeros((1 + len(maps), 0), np.int64)
    err = np.full(images.shape, np.inf)
    mapped = images >= 0
    # one solve per distinct mate vertex, read at every image of every point that has it as a mate
    users: dict[int, list[int]] = {}
    for j, p in enumerate(scored):
        for q in mates[p]:
            users.setdefault(int(fv[q]), []).append(j)
    for target, cols in users.items():
        d = geo.from_vertex(target)
        cols = np.asarray(cols)
        sub = images[:, cols]
        val = np.where(mapped[:, cols], d[np.where(sub >= 0, sub, 0)], np.inf)
        err[:, cols] = np.minimum(err[:, cols], val)
    err /= scale

    n = len(scored)
    out_t = {}
    for t in thresholds:
        ok = err <= t
        per_map = [float(ok[1 + i].mean()) if n else float("nan") for i in range(len(maps))]
        best = int(np.argmax(per_map)) if maps and n else -1
        out_t[t] = {
            "single_best": {"share": per_map[best] if best >= 0 else float("nan"), "map": best},
            "best_of": float(ok[1:].any(axis=0).mean()) if maps and n else float("nan"),
            "per_map": per_map,
            "identity": float(ok[0].mean()) if n else float("nan"),
        }
    return {"thresholds": out_t, "errors": err[1:], "identity_errors": err[0], "scored": scored,
            "n_scored": int(n), "n_unscored": int(len(fv) - n), "n_maps": len(maps), "method": METHOD,
            "n_solves": geo.n_solves - solves0}


def plane_mirror(mesh) -> tuple[np.ndarray, dict]:
    """A reference map, not a detector: the mesh reflected in a plane, each vertex to the vertex nearest
    its reflection.

    The plane passes through the vertices' centroid; its normal is the one among the three principal
    axes of the vertices and the three coordinate axes whose reflection lies closest to the mesh (the
    least mean distance of reflected vertices to their nearest vertex). Where that residual is about
    zero the mesh is mirror symmetric vertex for vertex (TOSCA's cat, horse and victoria are), the map
    is its exact mirror, and its score against a ground truth is the most any mirror map can reach
    there; elsewhere it is a reference of another kind (the nearest extrinsic mirror of a pose that is
    not one).

    Returns the (V,) map and ``{"normal", "residual_mean", "residual_p90"}``, the residuals in units
    of sqrt(area).
    """
    from scipy.spatial import cKDTree

    V = np.asarray(mesh.vertices, dtype=np.float64)
    c = V.mean(axis=0)
    _, _, axes = np.linalg.svd(V - c, full_matrices=False)
    tree = cKDTree(V)
    best = None
    for n in [*axes, *np.eye(3)]:
        n = n / np.linalg.norm(n)
        R = V - 2.0 * ((V - c) @ n)[:, None] * n
        d, j = tree.query(R)
        if best is None or d.mean() < best[0].mean():
            best = (d, j, n)
    d, j, n = best
    scale = np.sqrt(float(mesh.area))
    return j.astype(np.int64), {"normal": [float(x) for x in n], "residual_mean": float(d.mean() / scale),
                                "residual_p90": float(np.percentile(d, 90) / scale)}


def dense_map_error(mesh, vertex_map, truth_map, *, n_probe: int = 1000, rng=0, diameter: float | None = None,
                    geodesics: MeshGeodesics | None = None) -> dict:
    """Geodesic error of a dense self-map against a dense ground-truth map, in units of the diameter.

    Over ``n_probe`` vertices ``v`` drawn uniformly without replacement (all of them if there are
    fewer) among those where ``truth_map[v] >= 0``, the error is
    ``d_g(vertex_map[v], truth_map[v]) / L`` with ``L`` the geodesic diameter (``diameter`` when
    given, else estimated by three farthest-point sweeps, :meth:`MeshGeodesics.diameter`) and
    ``d_g`` the heat-method geodesic (module docstring; exactly 0 where the two images agree).
    One geodesic solve per distinct true image among the probes.

    Unmapped probes (``vertex_map[v] = -1``) are reported as ``unmapped_share`` and left out of
    ``mean``, ``median`` and ``p90``; ``mean_unmapped_as_half`` instead charges each of them an
    error of :data:`UNMAPPED_ERROR` = 0.5 diameters. An image in another connected component than
    the true image has error ``inf``.

    Returns
    -------
    dict with ``mean``, ``median``, ``p90`` (over mapped probes; nan if none), ``unmapped_share``,
    ``mean_unmapped_as_half``, ``diameter``, ``diameter_estimated`` (bool), ``n_probe`` (used),
    ``probes`` (vertex ids), ``errors`` (per probe, nan where unmapped), ``method``, ``n_solves``.
    """
    V = len(mesh.vertices)
    m = _check_map(vertex_map, V, "vertex_map")
    truth = _check_map(truth_map, V, "truth_map")
    if n_probe < 1:
        raise ValueError(f"n_probe must be at least 1, got {n_probe}")
    if diameter is not None and not (np.isfinite(diameter) and diameter > 0):
        raise ValueError(f"diameter must be a positive length, got {diameter}")
    gen = np.random.default_rng(rng)
    candidates = np.flatnonzero(truth >= 0)
    if len(candidates) == 0:
        raise ValueError("truth_map maps no vertex (all -1)")
    probes = np.sort(candidates if n_probe >= len(candidates)
                     else gen.choice(candidates, size=n_probe, replace=False))
    geo = geodesics if geodesics is not None else MeshGeodesics(mesh)
    solves0 = geo.n_solves
    L = float(diameter) if diameter is not None else geo.diameter()

    img, tru = m[probes], truth[probes]
    mapped = img >= 0
    err = np.full(len(probes), np.nan)
    err[mapped & (img == tru)] = 0.0
    todo = np.flatnonzero(mapped & (img != tru))
    order = todo[np.argsort(tru[todo], kind="stable")]
    targets, starts = np.unique(tru[order], return_index=True)
    bounds = np.append(starts, len(order))
    for k, t in enumerate(targets):
        rows = order[bounds[k]:bounds[k + 1]]
        err[rows] = geo.from_vertex(int(t))[img[rows]]
    err /= L

    e = err[mapped]
    with np.errstate(invalid="ignore"):
        stats = {"mean": float(np.mean(e)) if len(e) else float("nan"),
                 "median": float(np.median(e)) if len(e) else float("nan"),
                 "p90": float(np.percentile(e, 90)) if len(e) else float("nan")}
    unm = float(1.0 - mapped.mean())
    charged = np.where(mapped, err, UNMAPPED_ERROR)
    return {**stats, "unmapped_share": unm, "mean_unmapped_as_half": float(np.mean(charged)),
            "diameter": L, "diameter_estimated": diameter is None, "n_probe": int(len(probes)),
            "probes": probes, "errors": err, "method": METHOD, "n_solves": geo.n_solves - solves0}
