"""Per-scale figures, an overview strip, symmetric pairs and profiles (as Fig. 1, 7-10 of the paper).

Each scale is drawn with every non-void symmetry in its own colour
(:mod:`intrinsym.outputs.colors`), void symmetries grey and the rest of the
shape light grey. Regions are filled rasters (matplotlib); meshes are
rendered offscreen with pyvista from three sides, lit without specular
highlights, so shading changes a colour's brightness but not its hue.
"""

from __future__ import annotations

import os
from functools import singledispatch
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..outputs.colors import PALETTE, label_colors
from ..outputs.labels import face_labels
from ..shapes import Mesh, Region2D

__all__ = ["face_labels", "render_figures", "view_directions"]



def _cannot_draw(shape) -> InputError:
    return InputError(f"no figures for shapes of kind {getattr(shape, 'kind', type(shape).__name__)!r}")


def _matplotlib():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _void(scale):
    return [sym.void for sym in scale.symmetries]


def _title(k, scale):
    sizes = [len(s.samples) for s in scale.symmetries if not s.void]
    return f"scale {k}: {scale.scale:.3g}, {len(scale.pairs)} pairs, {len(sizes)} symmetries"


def _region_image(labels, k, scale):
    img = label_colors(labels.raster(k, enhanced=True), _void(scale)).astype(np.float64) / 255.0
    alpha = (labels.raster(k) != -2).astype(np.float64)
    return np.dstack([img, alpha])


def _region_extent(labels, y_down: bool):
    """imshow's extent: pixel (r, c) is centred at origin + (c, r) * step."""
    rows, cols = labels.grid_shape
    (ox, oy), s = labels.grid_origin, labels.grid_step
    bottom, top = oy - s / 2, oy + (rows - 0.5) * s
    # regions traced from images have y = row, growing downwards; polygons have y up
    return (ox - s / 2, ox + (cols - 0.5) * s, top, bottom) if y_down else (ox - s / 2, ox + (cols - 0.5) * s,
                                                                            bottom, top)


def _region_show(ax, shape, labels, k, scale):
    y_down = shape.pixel_count is not None
    ax.imshow(_region_image(labels, k, scale), extent=_region_extent(labels, y_down), interpolation="nearest",
              origin="upper" if y_down else "lower")


def _save(fig, path: Path, plt) -> Path:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def _region_scale_figures(shape, labels, result, folder: Path) -> list[Path]:
    plt = _matplotlib()
    paths = []
    for k, scale in enumerate(result.scales):
        fig, ax = plt.subplots(figsize=(6, 6 * labels.grid_shape[0] / max(labels.grid_shape[1], 1) + 0.6))
        _region_show(ax, shape, labels, k, scale)
        ax.set_title(_title(k, scale), fontsize=9)
        ax.set_axis_off()
        paths.append(_save(fig, folder / f"scale_{k:02d}.png", plt))
    return paths


def _mesh_plotter(shape, window):
    import pyvista as pv
    from vtkmodules.vtkCommonCore import vtkLogger

    pv.OFF_SCREEN = True
    # offscreen rendering needs no X server; VTK still warns that none answers on every window
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
    faces = np.hstack([np.full((len(shape.faces), 1), 3), np.asarray(shape.faces)]).ravel()
    return pv, pv.PolyData(np.asarray(shape.vertices, np.float64), faces)


#: Unit vectors of the axis names ``up`` may take.
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def view_directions(up: str = "z") -> list[tuple[np.ndarray, np.ndarray]]:
    """Three (direction from the centre to the camera, up) pairs: oblique, front, side.

    The shapes of this field mostly stand along z (TOSCA, the Princeton
    benchmark, the generated scenes); ``up`` names another axis (``"y"`` for
    SCAPE or FAUST). Principal axes were tried first and dropped: a centaur
    with its arms spread is flattest from above, so its "broadest" view
    looked down on it.
    """
    if up.lstrip("-") not in AXES:
        raise ValueError(f"up must be one of x, y, z (or -x, -y, -z), got {up!r}")
    u = np.asarray(AXES[up.lstrip("-")]) * (-1.0 if up.startswith("-") else 1.0)
    # two horizontal axes completing a right-handed frame (front = -b, side = +a)
    a = np.roll(np.abs(u), 1)
    b = np.cross(u, a)
    views = [0.8 * a - 1.0 * b + 0.6 * u, -b + 0.15 * u, a + 0.15 * u]
    return [(v / np.linalg.norm(v), u) for v in views]


def _plotter(pv, window):
    pl = pv.Plotter(off_screen=True, window_size=window)
    pl.disable_anti_aliasing()  # no silhouette pixels blended with the background into other colours
    pl.set_background("white")
    return pl


def _shoot(pl, poly, direction, up) -> np.ndarray:
    """Look at ``poly`` from ``direction`` with ``up`` up; the picture, and the plotter closed."""
    pl.camera.focal_point = poly.center
    pl.camera.position = tuple(np.asarray(poly.center) + direction * poly.length)
    pl.camera.up = tuple(up)
    pl.reset_camera()
    img = pl.screenshot(return_img=True)
    pl.close()
    return img


def _mesh_views(pv, poly, colors, views, window=(420, 420)) -> list[np.ndarray]:
    """Offscreen renders of ``poly`` with per-face ``colors`` (F x 3 uint8), one per view."""
    images = []
    for direction, up in views:
        pl = _plotter(pv, window)
        # smooth normals, flat colours: shading shows the form, each face keeps its symmetry's colour
        pl.add_mesh(poly, scalars=colors, rgb=True, preference="cell", smooth_shading=True, specular=0.0,
                    ambient=0.25, diffuse=0.75)
        images.append(_shoot(pl, poly, direction, up))
    return images


def _face_colors(shape, labels, k, scale):
    return label_colors(face_labels(shape.faces, labels.best[k]), _void(scale))


def _mesh_scale_figures(shape, labels, result, folder: Path, up: str) -> list[Path]:
    plt = _matplotlib()
    pv, poly = _mesh_plotter(shape, None)
    paths = []
    for k, scale in enumerate(result.scales):
        views = _mesh_views(pv, poly, _face_colors(shape, labels, k, scale), view_directions(up))
        fig, axes = plt.subplots(1, len(views), figsize=(4 * len(views), 4.3))
        for ax, img in zip(np.atleast_1d(axes), views):
            ax.imshow(img, interpolation="nearest")
            ax.set_axis_off()
        fig.suptitle(_title(k, scale), fontsize=10)
        paths.append(_save(fig, folder / f"scale_{k:02d}.png", plt))
    return paths


def _overview(shape, labels, result, folder: Path, up: str) -> Path:
    """All scales, largest first, in rows of at most eight (Fig. 1)."""
    plt = _matplotlib()
    n = max(len(result.scales), 1)
    cols = min(n, 8)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 3.0 * rows), squeeze=False)
    draw = _thumbnail(shape, labels, up)
    for k, ax in enumerate(axes.ravel()):
        ax.set_axis_off()
        if k >= len(result.scales):
            continue
        scale = result.scales[k]
        draw(ax, k, scale)
        ax.set_title(f"{k}: {scale.scale:.3g}", fontsize=8)
    return _save(fig, folder / "overview.png", plt)


@singledispatch
def _thumbnail(shape, labels, up: str):
    """``draw(ax, k, scale)``: scale k of the shape, small, into an axes (a cell of the overview)."""
    raise _cannot_draw(shape)


@_thumbnail.register
def _(shape: Mesh, labels, up: str):
    pv, poly = _mesh_plotter(shape, None)
    first = view_directions(up)[:1]

    def draw(ax, k, scale):
        ax.imshow(_mesh_views(pv, poly, _face_colors(shape, labels, k, scale), first, (300, 300))[0],
                  interpolation="nearest")
    return draw


@_thumbnail.register
def _(shape: Region2D, labels, up: str):
    return lambda ax, k, scale: _region_show(ax, shape, labels, k, scale)


@singledispatch
def _pairs(shape, result, folder: Path, up: str = "z") -> Path:
    """Symmetric pairs as segments coloured by scale cluster (Fig. 7, 8)."""
    raise _cannot_draw(shape)


@_pairs.register
def _mesh_pairs(shape: Mesh, result, folder: Path, up: str = "z", per_scale: int = 60, rng=0) -> Path:
    """Symmetric pairs as straight segments over the mesh, coloured by scale cluster (Fig. 7, 8).

    At most ``per_scale`` pairs of each scale (a random choice), so the
    mesh stays visible; the mesh is drawn light and half transparent.
    """
    from .._rng import as_generator

    plt = _matplotlib()
    pv, poly = _mesh_plotter(shape, None)
    gen = as_generator(rng)
    P = np.asarray(result.samples.positions, np.float64)
    images = []
    for direction, u in view_directions(up)[:2]:
        pl = _plotter(pv, (640, 640))
        pl.add_mesh(poly, color=(0.8, 0.8, 0.8), opacity=0.5, smooth_shading=True, specular=0.0)
        for k, scale in enumerate(result.scales):
            pick = scale.pairs if len(scale.pairs) <= per_scale else scale.pairs[
                gen.choice(len(scale.pairs), per_scale, replace=False)]
            if len(pick) == 0:
                continue
            # lines only (points given alone would also be drawn, as dots)
            lines = pv.PolyData(P, lines=np.column_stack([np.full(len(pick), 2), pick]).ravel())
            pl.add_mesh(lines, color=PALETTE[k % len(PALETTE)] / 255.0, line_width=1.5)
        images.append(_shoot(pl, poly, direction, u))
    fig, axes = plt.subplots(1, len(images), figsize=(6 * len(images), 6.3))
    for ax, img in zip(np.atleast_1d(axes), images):
        ax.imshow(img, interpolation="nearest")
        ax.set_axis_off()
    handles = [plt.Line2D([], [], color=PALETTE[k % len(PALETTE)] / 255.0, label=f"scale {k}")
               for k in range(len(result.scales))]
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 8), fontsize=7, frameon=False)
    fig.suptitle(f"symmetric pairs by scale cluster (at most {per_scale} per scale)", fontsize=10)
    return _save(fig, folder / "pairs.png", plt)


@_pairs.register
def _region_pairs(shape: Region2D, result, folder: Path, up: str = "z") -> Path:
    """The samples, each pair a segment between them."""
    plt = _matplotlib()
    xy = np.asarray(result.samples.positions)
    fig, ax = plt.subplots(figsize=(7, 7 * np.ptp(xy[:, 1]) / max(np.ptp(xy[:, 0]), 1e-12) + 0.5))
    ax.scatter(xy[:, 0], xy[:, 1], s=2, color="0.75", zorder=1)
    from matplotlib.collections import LineCollection

    for k, scale in enumerate(result.scales):
        seg = np.stack([xy[scale.pairs[:, 0]], xy[scale.pairs[:, 1]]], axis=1)
        ax.add_collection(LineCollection(seg, colors=[PALETTE[k % len(PALETTE)] / 255.0], linewidths=0.4,
                                         alpha=0.5, label=f"scale {k}"))
    if shape.pixel_count is not None:
        ax.invert_yaxis()  # image coordinates: y = row grows downwards
    ax.set_aspect("equal")
    ax.set_axis_off()
    if result.scales:
        ax.legend(loc="upper right", fontsize=7, frameon=False)
    ax.set_title("symmetric pairs by scale cluster", fontsize=9)
    return _save(fig, folder / "pairs.png", plt)


def _profiles(result, folder: Path, per_scale: int = 3, rng=0) -> Path:
    """Intrinsic distance profiles of a few pairs of each scale (Fig. 7d)."""
    from .._rng import as_generator

    plt = _matplotlib()
    gen = as_generator(rng)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    prof = np.asarray(result.profiles)
    for k, scale in enumerate(result.scales):
        if len(scale.pair_indices) == 0 or len(prof) == 0:
            continue
        pick = gen.choice(scale.pair_indices, size=min(per_scale, len(scale.pair_indices)), replace=False)
        for j, i in enumerate(pick):
            ax.plot(np.arange(prof.shape[1]), prof[i], color=PALETTE[k % len(PALETTE)] / 255.0, lw=1,
                    label=f"scale {k}" if j == 0 else None)
    ax.set_xlabel("bin (pair-to-pair distance / L_X)")
    ax.set_ylabel("weighted width")
    ax.legend(fontsize=7, frameon=False, ncol=2)
    ax.set_title("intrinsic distance profiles (Sec. 5)", fontsize=9)
    return _save(fig, folder / "profiles.png", plt)


def _best_maps(result, most: int):
    """(scale, symmetry, map) of the maps that carry the most samples, at most ``most``, largest first."""
    found = [(len(f.source), k, j, m) for k, sc in enumerate(result.scales) for j, s in enumerate(sc.symmetries)
             for m, f in enumerate(s.maps)]
    return [(k, j, m) for _, k, j, m in sorted(found, key=lambda t: (-t[0], t[1:]))[:most]]


def _hues(points: np.ndarray, where: np.ndarray) -> np.ndarray:
    """A colour per point: its coordinates along the principal directions of ``points[where]`` as red,
    green (and blue), so a map that mirrors the domain changes the colours (a mirror across the
    smallest direction turns blue into yellow)."""
    P = np.asarray(points, np.float64)
    c = P[where].mean(axis=0)
    _, _, vt = np.linalg.svd(P[where] - c, full_matrices=False)
    q = (P - c) @ vt.T
    lo, hi = q[where].min(axis=0), q[where].max(axis=0)
    rgb = 0.1 + 0.85 * np.clip((q - lo) / np.maximum(hi - lo, 1e-12), 0, 1)
    return rgb if rgb.shape[1] == 3 else np.c_[rgb, np.full(len(rgb), 0.5)]


def _maps(shape, result, labels, folder: Path, up: str = "z", most: int = 6) -> Path | None:
    """The self-maps that carry the most samples: the domain coloured by position (left) and each
    point coloured by where the map sends it (right, the colours pulled back along the map), and
    corresponding samples joined by lines (at most 40 per map)."""
    chosen = _best_maps(result, most)
    if not chosen:
        return None
    plt = _matplotlib()
    aspect, draw = _map_row(shape, result, labels, up)
    fig, axes = plt.subplots(len(chosen), 2, figsize=(8, (4 * aspect + 0.5) * len(chosen)), squeeze=False)
    for row, (k, j, m) in zip(axes, chosen):
        f = result.scales[k].symmetries[j].maps[m]
        draw(row, f)
        for ax in row:
            ax.set_axis_off()
        row[0].set_title(f"scale {k}, symmetry {j}, map {m}: {len(f.source)} samples", fontsize=8)
        row[1].set_title(f"carried by the map (distortion {f.distortion_mean:.3f} L_X)", fontsize=8)
    return _save(fig, folder / "maps.png", plt)


@singledispatch
def _map_row(shape, result, labels, up: str):
    """(height / width of a panel, ``draw(row, f)``: map f's two panels into a row of two axes)."""
    raise _cannot_draw(shape)


@_map_row.register
def _(shape: Mesh, result, labels, up: str):
    from ..outputs.transfer import dense_map

    pv, poly = _mesh_plotter(shape, None)
    first = view_directions(up)[:1]
    V = np.asarray(shape.vertices, np.float64)

    def draw(row, f):
        image = dense_map(result, labels, f)
        hue = _hues(V, image >= 0)
        for ax, col in zip(row, (hue, hue[np.maximum(image, 0)])):
            rgb = np.where((image >= 0)[:, None], col, 0.85)
            face = (rgb[np.asarray(shape.faces)].mean(axis=1) * 255).astype(np.uint8)
            ax.imshow(_mesh_views(pv, poly, face, first, (320, 320))[0], interpolation="nearest")
    return 1.0, draw


@_map_row.register
def _(shape: Region2D, result, labels, up: str):
    from ..sampling.farthest import farthest_point_sampling

    X = np.asarray(result.samples.positions, np.float64)

    def draw(row, f):
        hue = _hues(X, f.source)
        for ax, col in zip(row, (hue[f.source], hue[f.source])):
            pts = f.source if ax is row[0] else f.target
            ax.scatter(X[:, 0], X[:, 1], s=3, color="0.85")
            ax.scatter(X[pts, 0], X[pts, 1], s=9, c=col)
            ax.set_aspect("equal")
            if shape.pixel_count is not None:
                ax.invert_yaxis()
        pick = farthest_point_sampling(X[f.source], min(40, len(f.source)))
        for a, b in zip(f.source[pick], f.target[pick]):
            row[1].plot(*np.c_[X[a], X[b]], color="0.3", lw=0.5)
    return np.ptp(X[:, 1]) / max(np.ptp(X[:, 0]), 1e-12), draw


@singledispatch
def _scale_figures(shape, labels, result, folder: Path, up: str) -> list[Path]:
    """``scale_KK.png``, one per scale."""
    raise _cannot_draw(shape)


@_scale_figures.register
def _(shape: Mesh, labels, result, folder: Path, up: str) -> list[Path]:
    view_directions(up)  # a bad axis name fails before any rendering
    return _mesh_scale_figures(shape, labels, result, folder, up)


@_scale_figures.register
def _(shape: Region2D, labels, result, folder: Path, up: str) -> list[Path]:
    return _region_scale_figures(shape, labels, result, folder)


def render_figures(shape, result, folder, labels=None, *, up: str = "z") -> list[Path]:
    """Write the figures of a run into ``folder`` (created); returns their paths.

    ``scale_KK.png`` per scale, ``overview.png`` (all scales, largest
    first), ``pairs.png`` (symmetric pairs coloured by scale cluster) and
    ``profiles.png`` (a few IDPs of each scale), ``maps.png`` (the
    self-maps that carry the most samples, the colours of the domain
    carried along each). ``labels``: the run's
    :class:`~intrinsym.outputs.ShapeLabels` (computed when not given).
    ``up``: meshes, the axis that points up in the views (:func:`view_directions`).
    """
    from ..outputs.labels import shape_labels

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    labels = shape_labels(shape, result) if labels is None else labels
    paths = _scale_figures(shape, labels, result, folder, up)
    paths.append(_overview(shape, labels, result, folder, up))
    paths.append(_pairs(shape, result, folder, up))
    paths.append(_profiles(result, folder))
    maps = _maps(shape, result, labels, folder, up)
    if maps is not None:
        paths.append(maps)
    return paths
