"""The figure of a segmentation's hierarchy (the paper's Fig. 16): the tree, each node drawn on the shape."""

from __future__ import annotations

from functools import singledispatch
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..outputs.colors import PALETTE
from ..shapes import Mesh, Region2D
from .figures import _matplotlib, _mesh_plotter, _mesh_views, _save, view_directions

__all__ = ["hierarchy_figure"]

_GREY = np.array([225, 225, 225], np.uint8)


def _shown(tree, most: int) -> list[int]:
    """The nodes drawn: the root, then the largest of each level first, up to ``most``, each with its parent."""
    order = np.lexsort((-tree.area, tree.level))
    keep: list[int] = []
    for j in order:
        if len(keep) >= most:
            break
        if j == 0 or tree.parent[j] in keep:
            keep.append(int(j))
    return keep


@singledispatch
def _node_picture(shape, segmentation, labels, up: str):
    """``picture(elements, colour)``: a small image of the shape with those elements in ``colour``."""
    raise InputError(f"no figures for shapes of kind {getattr(shape, 'kind', type(shape).__name__)!r}")


@_node_picture.register
def _(shape: Mesh, segmentation, labels, up: str):
    pv, poly = _mesh_plotter(shape, (240, 240))
    view = [view_directions(up)[0]]
    faces = np.asarray(shape.faces)

    def picture(elements, colour):
        on = np.zeros(len(shape.vertices), bool)
        on[elements] = True
        face_on = on[faces].sum(axis=1) >= 2
        return _mesh_views(pv, poly, np.where(face_on[:, None], colour[None, :], _GREY[None, :]), view,
                           (240, 240))[0]
    return picture


@_node_picture.register
def _(shape: Region2D, segmentation, labels, up: str):
    inside = np.flatnonzero(segmentation.labels >= 0)

    def picture(elements, colour):
        img = np.full((len(segmentation.labels), 3), 255, np.uint8)
        img[inside] = _GREY
        img[inside[elements]] = colour
        return img.reshape(*labels.grid_shape, 3)[::-1]
    return picture


def hierarchy_figure(shape, segmentation, labels, folder, *, up: str = "z", most: int = 24) -> Path:
    """Write ``folder/hierarchy.png``: one row per level of the hierarchy (the whole shape on top), each
    node a small picture of the shape with the node in colour, a line from each node to its parent.

    ``labels``: the run's :class:`~intrinsym.outputs.ShapeLabels` (2D: its pixel grid);
    ``most``: at most this many nodes are drawn (the largest of each level first).
    """
    plt = _matplotlib()
    tree = segmentation.hierarchy
    nodes = _shown(tree, most)
    picture = _node_picture(shape, segmentation, labels, up)
    pictures = {}
    for i, j in enumerate(nodes):
        colour = np.asarray(PALETTE[i % len(PALETTE)], np.uint8) if j else np.array([120, 150, 200], np.uint8)
        pictures[j] = picture(tree.nodes[j], colour)
    levels = sorted({int(tree.level[j]) for j in nodes})
    rows = {lv: [j for j in nodes if tree.level[j] == lv] for lv in levels}
    width = max(len(r) for r in rows.values())
    fig = plt.figure(figsize=(1.6 * width, 1.8 * len(levels)))
    centre = {}
    for r, lv in enumerate(levels):
        for c, j in enumerate(rows[lv]):
            x0 = (c + 0.5 * (width - len(rows[lv]))) / width
            y0 = 1.0 - (r + 1) / len(levels)
            ax = fig.add_axes([x0 + 0.05 / width, y0 + 0.12 / len(levels), 0.9 / width, 0.75 / len(levels)])
            ax.imshow(pictures[j], interpolation="nearest")
            ax.set_axis_off()
            share = tree.area[j] / tree.area[0]
            what = "whole" if j == 0 else f"{tree.source[j][0]}.{tree.source[j][1]}"
            ax.set_title(f"{what}, {100 * share:.0f}%", fontsize=7, pad=1)
            centre[j] = (x0 + 0.5 / width, y0 + 0.12 / len(levels), y0 + 0.87 / len(levels))
    lines = fig.add_axes([0, 0, 1, 1], zorder=-1)
    lines.set_xlim(0, 1)
    lines.set_ylim(0, 1)
    lines.set_axis_off()
    for j in nodes[1:]:
        p = int(tree.parent[j])
        if p in centre:
            lines.plot([centre[p][0], centre[j][0]], [centre[p][1], centre[j][2]], color="0.6", lw=0.8)
    return _save(fig, Path(folder) / "hierarchy.png", plt)
