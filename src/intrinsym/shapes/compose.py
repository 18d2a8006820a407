"""Composite shapes: copies of one shape attached to a common base at the same local point.

In the spirit of the paper's Ballet, Family and Birds (Sec. 7): the copies
are (near-)isometric by construction, so each is a partial symmetry of the
whole, all of them together another, at a larger scale. Each builder also
returns which copy every part of the result came from (0 = base or
connector), the ground truth for region metrics.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .generate import _box
from .mesh import Mesh
from .region2d import Region2D

__all__ = ["region_copies_on_base", "mesh_copies_on_base"]


def region_copies_on_base(mask, n_copies: int = 3, *, height: int = 120, gap: int = 12, stem: tuple = (8, 6),
                          base_depth: int = 10, source: str | None = None):
    """``n_copies`` copies of a silhouette side by side, each on a stem from its lowest point to a bar.

    Parameters
    ----------
    mask : (rows, cols) bool image; its largest 8-connected blob is the silhouette.
    n_copies : copies (>= 1).
    height : the silhouette is scaled (nearest neighbour) to this many rows.
    gap : columns between neighbouring copies' bounding boxes.
    stem : (length, width) in pixels of the connector under each copy's lowest point.
    base_depth : rows of the bar under the stems.

    Returns
    -------
    (Region2D, label image) : the image has the composite's shape; 1..n_copies
        on each copy's pixels, 0 on the stems and the bar, -1 outside.
    """
    from skimage.measure import label as cc_label
    from skimage.transform import resize

    m = np.asarray(mask, bool)
    if m.ndim != 2 or not m.any():
        raise InputError(f"mask must be a 2D boolean image with some foreground, got shape {m.shape}")
    if int(n_copies) < 1:
        raise InputError(f"n_copies must be >= 1, got {n_copies!r}")
    lab = cc_label(m, connectivity=2)
    m = lab == (np.bincount(lab.ravel())[1:].argmax() + 1)
    r, c = np.nonzero(m)
    m = m[r.min():r.max() + 1, c.min():c.max() + 1]
    width = max(1, round(m.shape[1] * height / m.shape[0]))
    m = resize(m.astype(float), (height, width), order=0, anti_aliasing=False) > 0.5
    bottom = np.flatnonzero(m[-1])
    foot = int(bottom[len(bottom) // 2])  # the middle of the lowest row
    length, sw = stem
    pad = 4
    rows = pad + height + length + base_depth + pad
    cols = pad + n_copies * width + (n_copies - 1) * gap + pad
    out = np.full((rows, cols), -1, np.int64)
    for k in range(n_copies):
        c0 = pad + k * (width + gap)
        block = out[pad:pad + height, c0:c0 + width]
        block[m] = k + 1
        s0 = c0 + foot - sw // 2
        out[pad + height:pad + height + length, s0:s0 + sw] = 0
    out[pad + height + length:pad + height + length + base_depth, pad:cols - pad] = 0
    region = Region2D.from_mask(out >= 0, source=source)
    return region, out


def _link(faces: np.ndarray, v: int) -> np.ndarray:
    """The cyclically ordered one-ring of vertex ``v`` (its faces' opposite edges chained)."""
    ring = faces[(faces == v).any(axis=1)]
    nxt = {}
    for f in ring:
        k = int(np.flatnonzero(f == v)[0])
        a, b = int(f[(k + 1) % 3]), int(f[(k + 2) % 3])
        if a in nxt:
            raise InputError(f"vertex {v} is not an interior manifold vertex (its faces do not form one fan)")
        nxt[a] = b
    if any(b not in nxt for b in nxt.values()):
        raise InputError(f"vertex {v} lies on the mesh boundary; attach at an interior vertex")
    start = next(iter(nxt))
    loop = [start]
    while nxt[loop[-1]] != start and len(loop) <= len(nxt):
        loop.append(nxt[loop[-1]])
    if len(loop) != len(nxt):
        raise InputError(f"vertex {v} is not an interior manifold vertex (its faces do not form one fan)")
    return np.array(loop, np.int64)


def _zip(a: np.ndarray, b: np.ndarray, pa: np.ndarray, pb: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Triangles of a band joining two loops, advancing by the angle about the vertical through ``centre``."""
    def angles(p):
        return np.arctan2(p[:, 1] - centre[1], p[:, 0] - centre[0])

    def ordered(loop, p):
        ang = angles(p)
        if np.sum(np.sin(np.roll(ang, -1) - ang)) < 0:  # clockwise: turn it around
            loop, ang = loop[::-1], ang[::-1]
        k = int(np.argmin(ang))
        loop, ang = np.roll(loop, -k), np.roll(ang, -k)
        return loop, np.unwrap(ang)

    a, ta = ordered(a, pa)
    b, tb = ordered(b, pb)
    ta = np.r_[ta, ta[0] + 2 * np.pi]
    tb = np.r_[tb, tb[0] + 2 * np.pi]
    tris, i, j = [], 0, 0
    while i < len(a) or j < len(b):
        if j == len(b) or (i < len(a) and ta[i + 1] <= tb[j + 1]):
            tris.append((a[i % len(a)], a[(i + 1) % len(a)], b[j % len(b)]))
            i += 1
        else:
            tris.append((a[i % len(a)], b[(j + 1) % len(b)], b[j % len(b)]))
            j += 1
    return np.array(tris, np.int64)


def _standing(vertices: np.ndarray, normal: np.ndarray, tangents) -> np.ndarray:
    """The rotation taking ``normal`` to -z and the first of ``tangents`` not along it (made orthogonal) to +x."""
    z = -normal / np.linalg.norm(normal)
    for t in tangents:
        x = t - z * (t @ z)
        if np.linalg.norm(x) > 1e-6 * np.linalg.norm(t):
            break
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return vertices @ np.stack([x, y, z], axis=1)


def mesh_copies_on_base(meshes, vertex: int, *, gap: float | None = None, spacing: float | None = None,
                        bar_width: float = 0.03, source: str | None = None):
    """Meshes (poses of one shape sharing vertex numbering) standing on a common bar at the same vertex.

    Each copy is turned so that its outward normal at ``vertex`` points down
    and its centroid lies along +x from the vertex (rigid motions only), lifted
    ``gap`` above the bar and joined to it by a short tube: the faces around
    ``vertex`` and around the bar's vertex below it are removed and the two
    holes' rims are zipped together. The bar is a rounded box extracted by
    marching cubes at the copies' mean edge length.

    ``bar_width`` is the bar's width and depth as a share of ``spacing`` (the
    distance between copies; at least 3 voxels of the bar's grid). The base
    should be small beside the copies: with a bar 0.12 x 0.05 of the spacing
    across, it held 44% of 3,000 samples on three TOSCA cats and 72% of the
    voted pairs were its own symmetries (about 550 samples per cat).

    Returns
    -------
    (Mesh, face labels) : labels 1..len(meshes) on each copy's faces, 0 on the
        bar and the tubes.
    """
    import trimesh
    from skimage.measure import marching_cubes

    meshes = list(meshes)
    if not meshes:
        raise InputError("meshes must hold at least one mesh")
    v = int(vertex)
    for m in meshes:
        if not 0 <= v < len(m.vertices):
            raise InputError(f"vertex must be a vertex index below {len(m.vertices)} (every copy's), got {vertex!r}")
    rings = [_link(np.asarray(m.faces), v) for m in meshes]
    edge = float(np.mean([m.mean_edge_length for m in meshes]))
    gap = 1.5 * edge if gap is None else float(gap)
    placed = []
    for m, ring in zip(meshes, rings):
        tm = trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.faces), process=False)
        # turned about the normal so that the copy's centroid lies along +x from the
        # vertex (or, where the centroid is straight above it, the first neighbour)
        P = _standing(np.asarray(m.vertices) - m.vertices[v], tm.vertex_normals[v],
                      [m.vertices.mean(axis=0) - m.vertices[v], m.vertices[ring[0]] - m.vertices[v]])
        placed.append(P)
    if spacing is None:
        spacing = 1.15 * max(max(np.ptp(P[:, 0]), np.ptp(P[:, 1])) for P in placed)
    spacing = float(spacing)
    # the bar: a rounded box under the attachment points, its top at z = -gap
    n = len(meshes)
    vox = 2.0 * edge  # the bar is smooth: coarser than the copies
    # thin against the copies, but some voxels across
    half_y = max(0.5 * bar_width * spacing, 1.5 * vox)
    depth = max(bar_width * spacing, 3 * vox)
    lo = np.array([-0.5 * spacing, -half_y, -gap - depth])
    hi = np.array([(n - 0.5) * spacing, half_y, -gap])
    rad = 0.45 * depth
    axes = [np.arange(lo[d] - 2 * vox, hi[d] + 2 * vox, vox) for d in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    sdf = _box(G, lo + rad, hi - rad) - rad  # a box with edges rounded by rad
    # level a hair off 0: grid points exactly on the surface give zero-area triangles
    bv, bf, _, _ = marching_cubes(sdf, level=1e-3 * vox, spacing=(vox, vox, vox))
    bv += np.array([a[0] for a in axes])
    bar = trimesh.Trimesh(bv, bf[:, ::-1], process=True)
    trimesh.repair.fix_normals(bar)
    V = [np.asarray(bar.vertices)]
    F = []
    labels = []
    offset = len(bar.vertices)
    bar_faces = np.asarray(bar.faces)
    keep_bar = np.ones(len(bar_faces), bool)
    bridges = []
    top = np.flatnonzero(np.abs(bar.vertices[:, 2] - bar.vertices[:, 2].max()) < 0.5 * vox)
    for k, (P, m, ring) in enumerate(zip(placed, meshes, rings)):
        keep_copy = ~(np.asarray(m.faces) == v).any(axis=1)
        shift = np.array([k * spacing, 0.0, 0.0])
        V.append(P + shift)
        F.append(np.asarray(m.faces)[keep_copy] + offset)
        labels.append(np.full(int(keep_copy.sum()), k + 1))
        w = int(top[np.argmin(np.linalg.norm(bar.vertices[top, :2] - shift[:2], axis=1))])
        keep_bar &= ~(bar_faces == w).any(axis=1)
        b_ring = _link(bar_faces, w)
        centre = shift[:2]
        bridges.append(_zip(ring + offset, b_ring, P[ring] + shift, bar.vertices[b_ring], centre))
        offset += len(P)
    faces = np.concatenate([bar_faces[keep_bar]] + F + bridges)
    lab = np.concatenate([np.zeros(int(keep_bar.sum()), np.int64)] + labels +
                         [np.zeros(len(b), np.int64) for b in bridges])
    verts = np.concatenate(V)
    whole = trimesh.Trimesh(verts, faces, process=False)
    trimesh.repair.fix_winding(whole)
    used = np.unique(faces)
    remap = np.full(len(verts), -1, np.int64)
    remap[used] = np.arange(len(used))
    mesh = Mesh.from_arrays(verts[used], remap[np.asarray(whole.faces)], source=source)
    return mesh, lab
