"""Stage 1 of the pipeline: shapes.

A shape is what the detector runs on: a planar :class:`Region2D` (Sec. 3,
"2D shape": a region enclosed by closed contours) or a triangle
:class:`Mesh` ("3D shape": a 2-manifold surface, possibly with boundary).
Every kind offers the same small interface the later stages rely on:

- ``kind`` (``"region2d"`` or ``"mesh"``: its name in result.json), ``dim`` (2 or 3), ``source``;
- ``area`` (total area), ``uniform_points(m, rng)`` (m points uniformly
  distributed over the area, with per-kind extras), ``sample_points(m, rng)``
  (the same as ``(points, face, barycentric)``, None where a kind has no
  faces), ``sample_capacity()``, ``sample_unit`` (what bounds it: one sample
  per vertex, per foreground pixel), ``default_samples`` (Sec. 7's 3,000 and 500);
- ``content_hash()`` (a hex digest of the geometry, for the distance cache);
- ``describe()`` (a JSON-ready dict for outputs).

What a stage does differently per kind (a distance solver, labels on the
whole shape, pictures) it dispatches on the shape's class
(``functools.singledispatch``), so a point cloud will be a third class with
the same interface and its own registrations; an unregistered kind gets a
one-line error from the stage.
"""

from __future__ import annotations

from .io import load_shape
from .mesh import Mesh, MeshTopology
from .mesh_io import load_mesh
from .region2d import Region2D
from .region_io import load_region2d

__all__ = ["Mesh", "MeshTopology", "Region2D", "load_mesh", "load_region2d", "load_shape"]
