"""Triangle meshes: the 3D shape kind.

A :class:`Mesh` is an indexed triangle mesh, held exactly as the input gave it (its topology,
areas and sampling here, its topology in :mod:`.topology`; the file readers, :func:`~intrinsym.shapes.mesh_io.load_mesh`, in
:mod:`intrinsym.shapes.mesh_io`, which says what they keep and merge).

Every problem with the input raises :class:`~intrinsym.errors.InputError` with
a one-line message naming what was wrong.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from ..constants import ZERO_LENGTH_RTOL
from ..errors import InputError
from .topology import MeshTopology, _compute_topology, _TopologyData

__all__ = ["Mesh", "MeshTopology"]

logger = logging.getLogger("intrinsym")

#: Smallest barycentric coordinate of a point drawn by :meth:`Mesh.uniform_points`.
BARYCENTRIC_MIN = 1e-6


# ----------------------------------------------------------------------------
# the mesh
# ----------------------------------------------------------------------------


def _face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p0 = vertices[faces[:, 0]]
    cross = np.cross(vertices[faces[:, 1]] - p0, vertices[faces[:, 2]] - p0)
    return 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross))


def _unique_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) int64: the distinct face sides as sorted vertex pairs (row order)."""
    sides = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(sides, axis=0)


def _mean_edge_length(vertices: np.ndarray, edges: np.ndarray) -> float:
    """Mean length of ``edges`` ((E, 2) vertex pairs)."""
    return float(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1).mean())


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Mesh:
    """An indexed triangle mesh (the paper's "3D shape").

    Build one with :meth:`from_arrays` (which validates) or :func:`load_mesh`.
    The arrays are read-only; derived quantities (areas, topology) are
    computed once and cached on the instance.

    Attributes
    ----------
    vertices : (V, 3) float64, read-only.
    faces : (F, 3) int64 vertex indices, read-only.
    source : where the mesh came from (a path), or None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    source: str | None = None

    kind: ClassVar[str] = "mesh"
    dim: ClassVar[int] = 3
    #: samples when none are asked for (Sec. 7: 3,000 for 3D)
    default_samples: ClassVar[int] = 3000
    #: what bounds the sample count (:meth:`sample_capacity`): one sample per ...
    sample_unit: ClassVar[str] = "vertex"

    def __post_init__(self) -> None:
        # O(1) structural checks only; the full validation is in from_arrays.
        v, f = self.vertices, self.faces
        ok = (
            isinstance(v, np.ndarray)
            and isinstance(f, np.ndarray)
            and v.dtype == np.float64
            and f.dtype == np.int64
            and v.ndim == 2
            and v.shape[1] == 3
            and f.ndim == 2
            and f.shape[1] == 3
            and not v.flags.writeable
            and not f.flags.writeable
        )
        if not ok:
            raise InputError(
                "Mesh(...) expects read-only (V, 3) float64 vertices and (F, 3) int64 faces; "
                "build meshes with Mesh.from_arrays(vertices, faces)"
            )

    # -- construction ---------------------------------------------------------

    @classmethod
    def from_arrays(cls, vertices: Any, faces: Any, *, source: str | None = None) -> "Mesh":
        """Validate ``vertices`` (V, 3) and triangle ``faces`` (F, 3) and build a mesh.

        The arrays are copied. Raises :class:`InputError` (one line: what was
        expected, what came) for: wrong shapes, non-numeric or non-finite
        coordinates, no faces, non-integer, negative or out-of-range vertex
        indices, and a mesh of zero total area. Faces that repeat a vertex or
        have zero area on their own are accepted and counted by
        :meth:`topology`.
        """
        if source is not None and not isinstance(source, str):
            raise InputError(f"source must be a string or None, got {type(source).__name__}")
        try:
            v = np.array(vertices, dtype=np.float64, order="C", copy=True)
        except (TypeError, ValueError) as e:
            raise InputError(
                f"vertices must be a (V, 3) array of numbers, got something not convertible to "
                f"a numeric array ({_one_line(e)})"
            ) from None
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError(f"vertices must be a (V, 3) array of coordinates, got shape {v.shape}")
        if len(v) == 0:
            raise InputError("vertices must be a (V, 3) array with V >= 1, got no vertices")
        finite = np.isfinite(v).all(axis=1)
        if not finite.all():
            i = int(np.argmin(finite))
            raise InputError(
                f"vertex {i} has a non-finite coordinate {v[i].tolist()}; expected finite numbers"
            )

        try:
            f_in = np.asarray(faces)
        except (TypeError, ValueError) as e:
            raise InputError(f"faces must be a (F, 3) array of vertex indices ({e})") from None
        if f_in.size == 0:
            raise InputError(f"mesh has no faces (faces has shape {f_in.shape}); expected at least one triangle")
        if f_in.ndim != 2 or f_in.shape[1] != 3:
            raise InputError(
                f"faces must be a (F, 3) array of triangle vertex indices, got shape {f_in.shape} "
                "(polygons with more corners are triangulated by the loaders, not here)"
            )
        if f_in.dtype.kind in "iu":
            if f_in.dtype.kind == "u" and f_in.max() > np.iinfo(np.int64).max:
                raise InputError(f"faces index vertex {int(f_in.max())} but the mesh has {len(v)} vertices")
            f = np.array(f_in, dtype=np.int64, order="C", copy=True)
        elif f_in.dtype.kind == "f":
            if not np.isfinite(f_in).all() or not (f_in == np.round(f_in)).all():
                bad = f_in[~(np.isfinite(f_in) & (f_in == np.round(f_in)))][0]
                raise InputError(f"faces must hold integer vertex indices, got {bad!r}")
            f = np.array(f_in, dtype=np.int64, order="C", copy=True)
        else:
            raise InputError(f"faces must hold integer vertex indices, got dtype {f_in.dtype}")
        fmin = int(f.min())
        if fmin < 0:
            fi = int(np.flatnonzero((f < 0).any(axis=1))[0])
            raise InputError(
                f"faces index vertex {fmin} (first in face {fi}); vertex indices must be >= 0"
            )
        fmax = int(f.max())
        if fmax >= len(v):
            raise InputError(
                f"faces index vertex {fmax} but the mesh has {len(v)} vertices "
                f"(valid indices are 0..{len(v) - 1})"
            )

        areas = _face_areas(v, f)
        referenced = np.zeros(len(v), dtype=bool)
        referenced[f.ravel()] = True
        rv = v[referenced]
        lo, hi = rv.min(axis=0), rv.max(axis=0)
        extent = float(np.linalg.norm(hi - lo))
        total = float(areas.sum())
        tol = ZERO_LENGTH_RTOL * extent**2
        if total <= tol:
            raise InputError(
                f"mesh has zero area (total {total:.3g} for a bounding-box diagonal of {extent:.3g}); "
                "expected a surface, got degenerate faces (e.g. collinear vertices)"
            )
        repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
        degenerate = repeated | (areas <= tol)
        if degenerate.all():
            raise InputError(
                f"all {len(f)} faces are degenerate (zero area or a repeated vertex); expected a surface"
            )

        mesh = cls(_readonly(v), _readonly(f), source)
        # seed the caches with what validation already computed
        d = mesh.__dict__
        d["face_areas"] = _readonly(areas)
        d["area"] = total
        d["extent"] = extent
        d["_bbox"] = (_readonly(lo), _readonly(hi))
        d["_referenced"] = _readonly(referenced)
        d["_degenerate"] = _readonly(degenerate)
        return mesh

    # -- geometry ---------------------------------------------------------------

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(F,) float64 triangle areas (read-only)."""
        return _readonly(_face_areas(self.vertices, self.faces))

    @cached_property
    def area(self) -> float:
        """Total surface area."""
        return float(self.face_areas.sum())

    @cached_property
    def _referenced(self) -> np.ndarray:
        r = np.zeros(len(self.vertices), dtype=bool)
        r[self.faces.ravel()] = True
        return _readonly(r)

    @cached_property
    def _bbox(self) -> tuple[np.ndarray, np.ndarray]:
        rv = self.vertices[self._referenced]
        return _readonly(rv.min(axis=0)), _readonly(rv.max(axis=0))

    @cached_property
    def extent(self) -> float:
        """Bounding-box diagonal of the referenced vertices (the surface's size)."""
        lo, hi = self._bbox
        return float(np.linalg.norm(hi - lo))

    @cached_property
    def _degenerate(self) -> np.ndarray:
        f = self.faces
        repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
        return _readonly(repeated | (self.face_areas <= ZERO_LENGTH_RTOL * self.extent**2))

    @cached_property
    def mean_edge_length(self) -> float:
        """Mean length of the distinct face sides (:attr:`edges`)."""
        return _mean_edge_length(self.vertices, self.edges)

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) int64: the distinct face sides as sorted vertex pairs (row order)."""
        return _readonly(_unique_edges(self.faces))

    @property
    def n_vertices(self) -> int:
        return int(len(self.vertices))

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    # -- topology ---------------------------------------------------------------

    @cached_property
    def _topology_data(self) -> _TopologyData:
        return _compute_topology(self.vertices, self.faces, self._degenerate)

    def topology(self) -> MeshTopology:
        """Counts of components, boundary, non-manifold elements (computed once)."""
        return self._topology_data.topology

    def boundary_edges(self) -> np.ndarray:
        """(B, 2) int64 vertex pairs (smaller index first) of the edges used by one face."""
        return self._topology_data.boundary_edges

    def nonmanifold_edges(self) -> np.ndarray:
        """(N, 2) int64 vertex pairs of the edges used by more than two faces."""
        return self._topology_data.nonmanifold_edges

    def nonmanifold_vertices(self) -> np.ndarray:
        """(K,) int64 indices of the vertices whose faces form more than one fan."""
        return self._topology_data.nonmanifold_vertices

    def face_components(self) -> np.ndarray:
        """(F,) int64 connected-component label of each face (0 .. n_components-1)."""
        return self._topology_data.face_component

    def largest_part(self) -> "Mesh":
        """The mesh with only the faces of its largest connected component (by area).

        Vertices are all kept (those of the other parts become unreferenced,
        never sampled), so vertex numbers still match the file's.
        """
        comp = self.face_components()
        k = int(comp.max()) + 1
        if k == 1:
            return self
        area = np.bincount(comp, weights=self.face_areas, minlength=k)
        keep = comp == int(np.argmax(area))
        logger.warning("%s: kept the largest of its %d separate parts (%.1f%% of the area)",
                       self.source or "the mesh", k, 100.0 * area.max() / area.sum())
        return Mesh.from_arrays(self.vertices, self.faces[keep], source=self.source)

    # -- sampling ---------------------------------------------------------------

    def uniform_points(
        self, m: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Draw ``m`` points i.i.d. uniformly over the surface area.

        A face is chosen with probability proportional to its area, then a
        uniform point in it via the square-root trick
        (``b = (1 - sqrt(r1), sqrt(r1) (1 - r2), sqrt(r1) r2)``). The
        barycentric coordinates are mapped affinely to ``eps + (1 - 3 eps) b``
        with ``eps = 1e-6``: still uniform (over a triangle shrunk by a
        negligible margin), every coordinate >= 1e-6, so a point never lies
        exactly on an edge or a vertex.

        Returns
        -------
        points : (m, 3) float64.
        face : (m,) int64 index of the face holding each point.
        barycentric : (m, 3) float64, rows summing to 1, weights of the face's corners.
        """
        if isinstance(m, (bool, np.bool_)) or not isinstance(m, (int, np.integer)) or m < 0:
            raise InputError(f"m must be a non-negative integer, got {m!r}")
        if not isinstance(rng, np.random.Generator):
            raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        m = int(m)
        cdf = np.cumsum(self.face_areas)
        cdf /= cdf[-1]
        u = rng.random(m)
        face = np.minimum(np.searchsorted(cdf, u, side="right"), len(cdf) - 1).astype(np.int64)
        r = rng.random((m, 2))
        s = np.sqrt(r[:, 0])
        bary = np.stack([1.0 - s, s * (1.0 - r[:, 1]), s * r[:, 1]], axis=1)
        eps = BARYCENTRIC_MIN
        bary = eps + (1.0 - 3.0 * eps) * bary
        corners = self.vertices[self.faces[face]]  # (m, 3, 3)
        points = np.einsum("mk,mkd->md", bary, corners)
        return points, face, bary

    def sample_points(self, m: int, rng: np.random.Generator):
        """:meth:`uniform_points`: points, and each one's face and barycentric coordinates."""
        return self.uniform_points(m, rng)

    def sample_capacity(self) -> int:
        """Most samples worth drawing: the number of referenced vertices.

        The mesh is piecewise flat, so its geometry (and its intrinsic
        distances, computed on the vertex graph) is known only at the
        vertices; more samples than vertices carry no extra information.
        """
        return int(self._referenced.sum())

    def nearest_vertex(self, face: Any, barycentric: Any) -> np.ndarray:
        """(m,) int64: the corner of ``face`` closest (Euclidean) to each point.

        The corner with the largest barycentric coordinate is not always the
        nearest one (in obtuse or elongated triangles), so the point is
        rebuilt and its distance to the three corners compared.
        """
        f = np.asarray(face)
        b = np.asarray(barycentric, dtype=np.float64)
        if f.ndim != 1 or f.dtype.kind not in "iu":
            raise InputError(f"face must be a 1-D integer array, got shape {f.shape} dtype {f.dtype}")
        if b.shape != (len(f), 3):
            raise InputError(f"barycentric must have shape ({len(f)}, 3), got {b.shape}")
        if len(f) and (f.min() < 0 or f.max() >= len(self.faces)):
            bad = int(f.min() if f.min() < 0 else f.max())
            raise InputError(f"face index {bad} out of range; the mesh has {len(self.faces)} faces")
        tri = self.faces[f]  # (m, 3)
        corners = self.vertices[tri]  # (m, 3, 3)
        p = np.einsum("mk,mkd->md", b, corners)
        d2 = ((corners - p[:, None, :]) ** 2).sum(axis=2)
        k = np.argmin(d2, axis=1)
        return tri[np.arange(len(f)), k].astype(np.int64)

    # -- identity and description --------------------------------------------------

    def with_noise(self, level: float, rng=None) -> "Mesh":
        """A copy with Gaussian vertex noise (the paper's Fig. 11).

        ``level`` is the mean displacement over the mean edge length; each
        vertex moves by an isotropic 3D Gaussian whose per-axis deviation is
        ``level * mean_edge / sqrt(8 / pi)`` (the mean length of such a
        vector is ``sqrt(8 / pi)`` deviations). Faces are unchanged.
        """
        from .._rng import as_generator

        if not (np.isfinite(level) and level >= 0):
            raise InputError(f"noise level must be a finite number >= 0, got {level!r}")
        sigma = level * self.mean_edge_length / np.sqrt(8.0 / np.pi)
        noisy = self.vertices + as_generator(rng).normal(0.0, sigma, self.vertices.shape)
        return Mesh.from_arrays(noisy, self.faces, source=f"{self.source} + noise {level:g}")

    def content_hash(self) -> str:
        """sha256 hex digest of the vertices (float64 bytes) then the faces (int64 bytes)."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.vertices, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(self.faces, dtype="<i8").tobytes())
        return h.hexdigest()

    def describe(self) -> dict[str, Any]:
        """A JSON-ready dict: kind, source, sizes, area, bounding box, topology."""
        lo, hi = self._bbox
        return {
            "kind": self.kind,
            "source": self.source,
            "n_vertices": self.n_vertices,
            "n_faces": self.n_faces,
            "area": float(self.area),
            "extent": float(self.extent),
            "bbox": {"min": [float(x) for x in lo], "max": [float(x) for x in hi]},
            "topology": self.topology().as_dict(),
        }

    def __repr__(self) -> str:
        src = f", source={self.source!r}" if self.source else ""
        return f"Mesh({self.n_vertices} vertices, {self.n_faces} faces{src})"


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())[:200]


def __getattr__(name):  # the readers moved to mesh_io; ``intrinsym.shapes.mesh.load_mesh`` still works
    if name == "load_mesh":
        from .mesh_io import load_mesh

        return load_mesh
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
