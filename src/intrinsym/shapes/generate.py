"""Shapes the package builds itself, with symmetries known by construction.

They serve the demo and the tests (no data files needed). In the spirit of
the paper's Family and Ballet scenes (Fig. 1, 9): identical figures, each
mirror-symmetric, standing on a common base by one stem each, so every
figure is connected to the base the same way (no topological discrepancy,
Sec. 7 "Limitation").
"""

from __future__ import annotations

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import Point

from .region2d import Region2D


def _arch_depth(x, width, thin, thick):
    """Depth of the bases' arched underside: ``thin`` at both ends, ``thick`` in the middle."""
    return thin + (thick - thin) * (1.0 - ((x - width / 2) / (width / 2)) ** 2)


def _round_cone(P, a, b, ra, rb):
    """Approximate signed distance to a tapered capsule (radius ra at a, rb at b)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    t = np.clip(((P - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(P - (a + t[..., None] * ab), axis=-1) - (ra + t * (rb - ra))


def _box(P, lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    q = np.abs(P - c) - h
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


#: The generators whose ``source`` strings ``intrinsym render`` may call to rebuild a shape.
GENERATORS = ("figures_on_base", "figures_on_base_mesh")


def figures_on_base_mesh(n_figures: int = 3, spacing: float = 24.0, voxel: float = 0.6, *,
                         section: float = 1.6, base: str = "bar"):
    """A 3D version of :func:`figures_on_base`: figures of tapered, flattened tubes on a bar.

    The surface is the zero level set of a signed distance (union of an
    arched slab and, per figure, tapered capsules for the leg, torso and two
    bent arms and a sphere for the head), extracted by marching cubes at
    ``voxel`` resolution. Figures are
    placed at whole-voxel offsets, so the copies are identical meshes up to
    translation, and each figure is mirror-symmetric about its own plane
    x = x0. Returns a :class:`~intrinsym.shapes.Mesh` (closed, genus 0).

    The figures are flattened front to back by ``section`` (1.6), so that no
    part is a surface of revolution: a round tube has a partial isometry for
    every rotation about its axis. They stand on a bar of arched thickness
    (0.5-0.8 radius) and flattened section; the earlier base, a slab
    (``base="slab"``), has flat faces with a partial isometry for every
    translation of a patch. Both are genuine partial symmetries that the
    ground truth (the figures) does not count; with ``section=1.0,
    base="slab"`` (the scene up to 2026-12-13) they took 44-55% of the
    voted pairs (docs/decisions.md).
    """
    if base not in ("slab", "bar"):
        raise ValueError(f"base must be 'slab' or 'bar', got {base!r}")
    if not section >= 1.0:
        raise ValueError(f"section must be >= 1, got {section!r}")
    from skimage.measure import marching_cubes

    from .mesh import Mesh

    if n_figures < 1:
        raise ValueError(f"need at least one figure, got {n_figures}")
    step = round(spacing / voxel) * voxel
    width = n_figures * step
    pad = 2 * voxel
    # the grid is symmetric about every figure's plane: figure axes fall on grid nodes
    xs = np.arange(-pad, width + pad + voxel / 2, voxel)
    ys = np.arange(-5.0 - pad, 5.0 + pad + voxel / 2, voxel)
    zs = np.arange(-pad, 24.0 + pad, voxel)
    P = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1)
    # the slab: flat top at z = 3, 3.6 wide, arched underside 1-2 deep (no
    # translational self-isometries, as the 2D base); about a third of the
    # area, as the 2D base. (A 5 x 1.5-3 slab held 55% of the area, its flat
    # top's partial isometries filled two thirds of Phi, and the figures
    # together were found at IoU 0.27-0.44 against 0.51-0.55 with this one.)
    if base == "slab":
        depth = _arch_depth(P[..., 0], width, 1.0, 2.0)
        sdf = np.maximum(_box(P, (0.0, -1.8, -3.0), (width, 1.8, 3.0)), (3.0 - depth) - P[..., 2])
    else:
        r = _arch_depth(P[..., 0], width, 1.0, 1.6) / 2
        along = np.maximum(-P[..., 0], P[..., 0] - width)
        sdf = np.maximum(np.hypot(section * P[..., 1], P[..., 2] - (3.0 - r)) - r, along)
    P = P * np.array([1.0, section, 1.0])  # the figures' distances, flattened front to back
    for f in range(n_figures):
        x0 = xs[np.argmin(np.abs(xs - (f + 0.5) * step))]
        # tapered parts, no two alike: a tube of one radius is isometric to
        # itself along its axis and to every other tube of that radius
        parts = [
            _round_cone(P, (x0, 0, 2.0), (x0, 0, 9.0), 1.5, 1.0),        # leg (stem)
            _round_cone(P, (x0, 0, 9.0), (x0, 0, 16.0), 2.0, 2.6),       # torso
            np.linalg.norm(P - np.array([x0, 0, 19.5]), axis=-1) - 2.4,  # head
        ]
        for side in (-1.0, 1.0):
            parts += [_round_cone(P, (x0 + side * 1.5, 0, 15.0), (x0 + side * 6.0, 0, 14.0), 1.1, 0.8),
                      _round_cone(P, (x0 + side * 6.0, 0, 14.0), (x0 + side * 8.0, 0, 19.0), 0.8, 0.5)]
        sdf = np.minimum(sdf, np.minimum.reduce(parts))
    # a level just off zero: the distance is exactly 0 at some grid nodes, where
    # marching cubes would emit zero-area triangles
    verts, faces, _, _ = marching_cubes(sdf, level=1e-3 * voxel, spacing=(voxel, voxel, voxel))
    verts = verts + np.array([xs[0], ys[0], zs[0]])
    # the call that rebuilds this mesh (intrinsym render reads it back): every argument not at its default
    given = dict(spacing=(spacing, 24.0), voxel=(voxel, 0.6), section=(section, 1.6), base=(base, "bar"))
    options = "".join(f", {k}={v!r}" for k, (v, default) in given.items() if v != default)
    return Mesh.from_arrays(verts, faces.astype(np.int64),
                            source=f"figures_on_base_mesh(n_figures={n_figures}{options})")


def _limb(p, q, rp, rq):
    """A tapered limb: the convex hull of two discs (radius rp at p, rq at q)."""
    return shapely.convex_hull(shapely.union(Point(p).buffer(rp, quad_segs=8), Point(q).buffer(rq, quad_segs=8)))


def _figure(x0: float, base_top: float):
    """One mirror-symmetric figure (axis x = x0): leg, torso, two bent arms, head.

    Every limb tapers and no two parts share a width profile, so the figure's
    only partial isometries are its mirror symmetry and the ones it shares
    with its copies. (Strips of one constant width are intrinsically
    isometric to each other: an earlier figure built from 2-wide boxes gave
    voting thousands of genuine arm-to-leg and arm-to-arm correspondences.)
    """
    y = base_top
    parts = [
        _limb((x0, y - 0.5), (x0, y + 6.5), 1.5, 1.0),                     # leg (stem)
        shapely.affinity.scale(Point(x0, y + 10.5).buffer(1.0, quad_segs=16), 3.0, 4.5),  # torso
        Point(x0, y + 17.0).buffer(2.4, quad_segs=16),                        # head
    ]
    for side in (-1.0, 1.0):
        shoulder, elbow, hand = (x0 + side * 2.0, y + 12.5), (x0 + side * 7.0, y + 11.0), (x0 + side * 9.0, y + 16.0)
        parts += [_limb(shoulder, elbow, 1.2, 0.9), _limb(elbow, hand, 0.9, 0.6)]
    return shapely.union_all(parts)


def _base(width: float, top: float, thin: float, thick: float):
    """The common base: a flat top (all figures stand on it the same way), an
    arched underside, thickest in the middle, so that the base has only its
    mirror symmetry and no translational partial isometries of its own (a
    rectangle has a continuum of them)."""
    x = np.linspace(0.0, width, 97)
    depth = _arch_depth(x, width, thin, thick)
    return shapely.Polygon(np.concatenate([np.stack([x, top - depth], 1), [[width, top], [0.0, top]]]))


def figures_on_base(n_figures: int = 3, spacing: float = 24.0, base_depth: tuple = (0.4, 0.8)) -> Region2D:
    """A base with ``n_figures`` identical figures standing on it.

    Returns a :class:`Region2D` in arbitrary units (the base is
    ``n_figures * spacing`` long, its top at y = 4, ``base_depth`` deep at
    its ends and in its middle; each figure is about 21 tall). The region
    has a mirror symmetry about the middle of the base, each figure has its
    own, and all figures are copies of one another (translations along the
    flat top).

    The base is thin, a fifth of the leg's width: a base about as deep as
    the leg is wide (1-2.5) makes the foot of every leg a junction of three
    like strips, whose genuine partial isometries fold the leg onto the
    base on either side; with the base's own mirror pairs around each stem,
    they join neighbouring figures. Measured (500 samples, seeds 0-6, two
    and three figures): each figure found at a smaller scale in 8 of 14 runs
    on a 1-2.5 base, 14 of 14 on this one (docs/decisions.md).
    """
    if n_figures < 1:
        raise ValueError(f"need at least one figure, got {n_figures}")
    width = n_figures * spacing
    xs = spacing * (np.arange(n_figures) + 0.5)
    thin, thick = base_depth
    region = shapely.union_all([_base(width, 4.0, thin, thick)] + [_figure(float(x), 4.0) for x in xs])
    region = shapely.simplify(region, 1e-9)
    outer = np.asarray(region.exterior.coords)[:-1]
    holes = [np.asarray(r.coords)[:-1] for r in region.interiors]
    options = "" if spacing == 24.0 else f", spacing={spacing!r}"
    return Region2D.from_polygon(outer, holes, source=f"figures_on_base(n_figures={n_figures}{options}, "
                                                      f"base_depth=({thin}, {thick}))")


def figure_index(points: np.ndarray, n_figures: int = 3, spacing: float = 24.0, voxel: float | None = None) -> np.ndarray:
    """Ground truth of the generated scenes: 0 on the base, k on figure k (1-based).

    2D (:func:`figures_on_base`): the base is y < 4. 3D
    (:func:`figures_on_base_mesh`, give its ``voxel``): the base is z < 3.
    A figure owns the points above the base within its horizontal span.
    """
    P = np.asarray(points, float)
    if voxel is None:
        height, step = P[:, 1], spacing
        top = 4.0
    else:
        # the extracted surface lies a hair off the slab's top face: a voxel of margin
        height, step = P[:, 2], round(spacing / voxel) * voxel
        top = 3.0 + voxel
    k = np.clip(np.floor(P[:, 0] / step).astype(int), 0, n_figures - 1) + 1
    return np.where(height > top + 1e-9, k, 0)
