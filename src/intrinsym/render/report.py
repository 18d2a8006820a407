"""``report.html``: one self-contained page per run, usable offline.

Summary (shape, samples, scales, symmetries per scale, timings,
parameters), the PNG figures when they were rendered (embedded), and an
interactive view: the mesh (rotate, zoom) or the region's pixels, coloured
by the symmetries of the scale chosen in a list. plotly.js is embedded
whole (about 4.6 MB), so the page needs no network. ``report.html#scale=K``
opens on scale K.
"""

from __future__ import annotations

import base64
import html
import json
import os
from dataclasses import dataclass
from functools import singledispatch
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..outputs.colors import COLOURS, colour_index
from ..outputs.labels import face_labels
from ..shapes import Mesh, Region2D

__all__ = ["write_report"]

def _colorscale():
    """A stepwise plotly colorscale: index i (0..n-1) is exactly colour i."""
    n = len(COLOURS)
    scale = []
    for i, c in enumerate(COLOURS):
        rgb = f"rgb({int(c[0])},{int(c[1])},{int(c[2])})"
        scale += [[i / n, rgb], [(i + 1) / n, rgb]]
    return scale, -0.5, n - 0.5


def _view_data(shape, result, labels) -> dict:
    voids = [[sym.void for sym in sc.symmetries] for sc in result.scales]
    colorscale, cmin, cmax = _colorscale()
    data = {"kind": shape.kind, "colorscale": colorscale, "cmin": cmin, "cmax": cmax, "scales": []}
    data.update(_geometry(shape, labels))
    view = _views(shape, labels)
    data["scales"] += [view.colours(labels.best[s], void) for s, void in enumerate(voids)]
    return data


def _no_view(shape) -> InputError:
    return InputError(f"no report view for shapes of kind {getattr(shape, 'kind', type(shape).__name__)!r}")


@singledispatch
def _geometry(shape, labels) -> dict:
    """What the page's view draws the shape with (plotly's mesh3d arrays, or the raster's placement)."""
    raise _no_view(shape)


@_geometry.register
def _(shape: Mesh, labels) -> dict:
    V, F = np.asarray(shape.vertices), np.asarray(shape.faces)
    return dict(x=np.round(V[:, 0], 5).tolist(), y=np.round(V[:, 1], 5).tolist(), z=np.round(V[:, 2], 5).tolist(),
                i=F[:, 0].tolist(), j=F[:, 1].tolist(), k=F[:, 2].tolist())


@_geometry.register
def _(shape: Region2D, labels) -> dict:
    (ox, oy), step = labels.grid_origin, labels.grid_step
    return dict(x0=ox, y0=oy, dx=step, dy=step, y_down=shape.pixel_count is not None)


@dataclass(frozen=True)
class _View:
    """How one labelling of the shape's elements becomes the page's colours (``colours``), and where a
    segmentation's element k lies among them (``element``: its index in the labels' elements)."""

    colours: object
    element: object


@singledispatch
def _views(shape, labels) -> _View:
    raise _no_view(shape)


@_views.register
def _(shape: Mesh, labels) -> _View:
    F = np.asarray(shape.faces)
    return _View(colours=lambda row, void: colour_index(face_labels(F, row), void).tolist(),
                 element=lambda inside, nodes: nodes)


@_views.register
def _(shape: Region2D, labels) -> _View:
    def colours(row, void):
        ci = colour_index(row, void).astype(float)
        ci[row == -2] = np.nan  # outside: transparent
        return [[None if np.isnan(v) else int(v) for v in r] for r in ci.reshape(labels.grid_shape)]
    return _View(colours=colours, element=lambda inside, nodes: inside[nodes])


def _table(rows, header) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _summary(shape, result) -> str:
    d = result.shape
    def symmetries(sc):
        sizes = ", ".join(str(len(sym.samples)) for sym in sc.symmetries if not sym.void) or "none"
        void = [len(sym.samples) for sym in sc.symmetries if sym.void]
        return sizes + (f"; {len(void)} void ({sum(void)} samples)" if void else "")

    scales = [(k, f"{sc.scale:.4g}", len(sc.pairs), len(sc.points), symmetries(sc))
              for k, sc in enumerate(result.scales)]
    maps = [(k, j, m, len(f.source), f"{f.coverage:.2f}", f"{f.distortion_mean:.4f}", f"{f.distortion_p90:.4f}",
             f"{f.involution_error:.4f}") for k, sc in enumerate(result.scales) for j, sym in enumerate(sc.symmetries)
            for m, f in enumerate(sym.maps)]
    timings = [(name, f"{value:.2f}") for name, value in result.timings.items()]
    params = [(name, json.dumps(value)) for name, value in sorted(result.parameters.items())]
    return (f"<p><b>{html.escape(str(d.get('kind')))}</b> {html.escape(str(d.get('source')))}: "
            f"{len(result.samples.positions)} samples, {len(result.voting.pairs)} symmetric pairs in "
            f"{result.voting.kept} voted sets, {len(result.scales)} scales (largest first).</p>"
            + _table(scales, ["scale", "value (median pair width)", "pairs", "samples",
                             "symmetries (samples each)"])
            # folded, as the parameters: a mesh has a hundred maps, and the view must stay in sight
            + f"<details><summary>Self-maps ({len(maps)})</summary><p>Which sample goes where: each "
              "non-void symmetry's maps (one per reflection or transposition of parts), scored by intrinsic "
              "distances alone (in units of L_X; <code>maps.png</code> shows the colours each carries).</p>"
            + _table(maps, ["scale", "symmetry", "map", "samples mapped", "share of the domain",
                            "distortion (mean)", "distortion (p90)", "involution error"]) + "</details>"
            + "<h2>Time per stage (s)</h2>" + _table(timings, ["stage", "seconds"])
            + "<details><summary>Parameters</summary>" + _table(params, ["name", "value"]) + "</details>")


def _figures_html(figures_dir: Path | None) -> str:
    if figures_dir is None or not figures_dir.is_dir():
        return "<p>No figures in this run (<code>--figures</code> renders them).</p>"
    parts = []
    for png in sorted(figures_dir.glob("*.png"), key=lambda p: (not p.name.startswith("overview"), p.name)):
        b64 = base64.b64encode(png.read_bytes()).decode("ascii")
        parts.append(f'<figure><img alt="{png.stem}" src="data:image/png;base64,{b64}">'
                     f"<figcaption>{png.stem}</figcaption></figure>")
    return "".join(parts)


_SCRIPT = """
const D = JSON.parse(document.getElementById('view-data').textContent);
const view = document.getElementById('view');
const pick = document.getElementById('scale');
function trace(k) {
  const common = {colorscale: D.colorscale, cmin: D.cmin, cmax: D.cmax, showscale: false};
  if (D.kind === 'mesh') {
    return Object.assign({type: 'mesh3d', x: D.x, y: D.y, z: D.z, i: D.i, j: D.j, k: D.k,
      intensity: D.scales[k], intensitymode: 'cell', flatshading: false,
      lighting: {ambient: 0.6, diffuse: 0.5, specular: 0.0}, hoverinfo: 'skip'}, common);
  }
  return {type: 'heatmap', z: D.scales[k], x0: D.x0, y0: D.y0, dx: D.dx, dy: D.dy, hoverinfo: 'skip',
    colorscale: D.colorscale, zmin: D.cmin, zmax: D.cmax, showscale: false};
}
function layout() {
  if (D.kind === 'mesh') {
    return {margin: {l: 0, r: 0, t: 0, b: 0}, scene: {aspectmode: 'data',
      camera: {eye: {x: 0.4, y: -2.4, z: 0.9}, up: {x: 0, y: 0, z: 1}},
      xaxis: {visible: false}, yaxis: {visible: false}, zaxis: {visible: false}}};
  }
  return {margin: {l: 0, r: 0, t: 0, b: 0}, xaxis: {visible: false, scaleanchor: 'y'},
    yaxis: {visible: false, autorange: D.y_down ? 'reversed' : true}, plot_bgcolor: 'white'};
}
function show(k) {
  k = Math.max(0, Math.min(D.scales.length - 1, k | 0));
  pick.value = String(k);
  view.dataset.scale = String(k);
  if (D.kind === 'mesh') { Plotly.restyle(view, {intensity: [D.scales[k]]}); }
  else { Plotly.restyle(view, {z: [D.scales[k]]}); }
}
const start = (/scale=(\\d+)/.exec(location.hash) || [0, 0])[1] | 0;
if (D.scales.length) {
  Plotly.newPlot(view, [trace(Math.min(start, D.scales.length - 1))], layout(), {responsive: true})
    .then(function () { show(start); view.dataset.ready = '1'; });
  pick.addEventListener('change', function () { show(parseInt(pick.value, 10)); });
}
"""

_STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: left; }
figure { display: inline-block; margin: 0.5em; } figure img { max-width: 100%; }
#view { width: 100%; height: 70vh; border: 1px solid #ddd; }
"""


def _segmentation_views(shape, segmentation, labels, data) -> list[str]:
    """Append the segmentation's views to ``data["scales"]`` (the cut, then each node of the hierarchy on
    its own, largest level first); their option names."""
    tree = segmentation.hierarchy
    inside = np.flatnonzero(segmentation.labels >= 0)
    view = _views(shape, labels)

    def colours(row):
        # outside the region: marked as the labels mark it (-2), drawn transparent
        return view.colours(np.where(segmentation.labels < 0, -2, row), [False] * (int(row.max(initial=-1)) + 1))

    names = []
    data["scales"].append(colours(segmentation.labels))
    names.append(f"segmentation: {segmentation.n_segments} segments")
    for j in np.lexsort((-tree.area, tree.level)):
        row = np.full(len(segmentation.labels), -1, np.int64)
        row[view.element(inside, tree.nodes[j])] = 0
        data["scales"].append(colours(row))
        what = "the whole shape" if j == 0 else f"a piece of symmetry {tree.source[j][0]}.{tree.source[j][1]}"
        names.append(f"node {j} (level {tree.level[j]}, parent {tree.parent[j]}): {what}, "
                     f"{100 * tree.area[j] / tree.area[0]:.0f}% of the area")
    return names


def write_report(shape, result, labels, path, figures_dir=None, segmentation=None) -> Path:
    """Write the self-contained ``report.html`` of a run (written under a temporary name, then renamed).

    With ``segmentation`` the view's list also holds the segmentation and each node of its hierarchy
    (pick a node, see its segment)."""
    from plotly.offline import get_plotlyjs

    path = Path(path)
    options = "".join(f'<option value="{k}">scale {k}: {sc.scale:.4g} ({sum(not s.void for s in sc.symmetries)} '
                      f"symmetries)</option>" for k, sc in enumerate(result.scales))
    view = _view_data(shape, result, labels)
    if segmentation is not None:
        names = _segmentation_views(shape, segmentation, labels, view)
        options += "".join(f'<option value="{len(result.scales) + i}">{html.escape(n)}</option>'
                           for i, n in enumerate(names))
    data = json.dumps(view, separators=(",", ":")).replace("</", "<\\/")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>intrinsym: {html.escape(str(result.shape.get('source')))}</title>
<style>{_STYLE}</style>
<script>{get_plotlyjs()}</script></head>
<body>
<h1>Partial intrinsic symmetries</h1>
{_summary(shape, result)}
<h2>View</h2>
<p><label for="scale">Scale </label><select id="scale">{options}</select>
 each non-void symmetry in its own colour, void ones grey, the rest light grey.</p>
<div id="view"></div>
<h2>Figures</h2>
{_figures_html(Path(figures_dir) if figures_dir else None)}
<script type="application/json" id="view-data">{data}</script>
<script>{_SCRIPT}</script>
</body></html>
"""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, path)
    return path
