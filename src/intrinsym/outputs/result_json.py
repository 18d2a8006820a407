"""result.json (format ``intrinsym/result@1``) and result.npz.

The keys below are stable; new keys may be added. Documented in
docs/result-format.md.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

FORMAT = "intrinsym/result@1"


def _py(x):
    """Plain Python values for json (numpy scalars and arrays included)."""
    if isinstance(x, dict):
        return {str(k): _py(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_py(v) for v in x]
    if isinstance(x, np.ndarray):
        return _py(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def result_to_json(result) -> dict:
    s = result.samples
    samples = {"positions": np.asarray(s.positions).tolist(), "spacing": s.spacing}
    if s.vertex is not None:
        samples["vertex"] = np.asarray(s.vertex).tolist()
        samples["face"] = np.asarray(s.face).tolist()
    scales = []
    for sc in result.scales:
        scales.append({
            "scale": sc.scale,
            "pairs": sc.pairs.tolist(),
            "symmetries": [{"samples": sym.samples.tolist(), "void": bool(sym.void), "coverage": sym.coverage}
                           for sym in sc.symmetries],
        })
    timings = dict(result.timings)
    return _py({
        "format": FORMAT,
        "shape": result.shape,
        "parameters": result.parameters,
        "samples": samples,
        "diameter": result.diameter,
        "scales": scales,
        "timings_s": timings,
        "diagnostics": result.diagnostics,
    })


def result_arrays(result) -> dict:
    """The arrays of result.npz."""
    s = result.samples
    v = result.voting
    out = {
        "positions": np.asarray(s.positions),
        "pairs": v.pairs,
        "support": v.support,
        "set_ptr": v.set_ptr,
        "set_members": v.set_members,
        "representatives": v.representatives,
        "profiles": result.profiles,
        "scale_labels": result.scale_labels,
        "scale_values": np.array([sc.scale for sc in result.scales]),
    }
    if s.vertex is not None:
        out.update(vertex=np.asarray(s.vertex), face=np.asarray(s.face), barycentric=np.asarray(s.barycentric))
    for k, sc in enumerate(result.scales):
        out[f"scale{k}_points"] = sc.points
        out[f"scale{k}_labels"] = sc.labels
        out[f"scale{k}_pair_indices"] = sc.pair_indices
    return out


def label_arrays(labels) -> dict:
    """The result.npz arrays of :class:`~intrinsym.outputs.labels.ShapeLabels`."""
    out = {f"{labels.element}_nearest_sample": labels.nearest_sample, f"{labels.element}_labels": labels.labels}
    if labels.element == "pixel":
        out.update(pixel_grid_origin=np.asarray(labels.grid_origin), pixel_grid_step=np.asarray(labels.grid_step),
                   pixel_grid_shape=np.asarray(labels.grid_shape))
    return out


def write_scale_meshes(mesh, result, labels, folder: Path) -> list[Path]:
    """One binary PLY per scale: per-vertex colour and the symmetry label (``label``, int32)."""
    import trimesh

    from .colors import label_colors

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, scale in enumerate(result.scales):
        lab = labels.labels[k]
        colors = label_colors(lab, [sym.void for sym in scale.symmetries])
        tm = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False,
                             vertex_colors=np.column_stack([colors, np.full(len(lab), 255, np.uint8)]))
        tm.vertex_attributes["label"] = lab.astype(np.int32)
        path = folder / f"scale_{k:02d}.ply"
        path.write_bytes(tm.export(file_type="ply"))
        paths.append(path)
    return paths


def write_result(result, folder: str | os.PathLike, shape=None, *, figures: bool = False,
                 report: bool = False) -> Path:
    """Write ``folder/result.json`` and ``folder/result.npz`` atomically.

    With ``shape`` (the Mesh or Region2D the result came from), result.npz
    also holds the symmetries on every vertex or pixel
    (:func:`~intrinsym.outputs.labels.shape_labels`), and for a mesh
    ``folder/meshes/scale_KK.ply`` holds each scale coloured by symmetry.
    With ``figures`` (and ``shape``), ``folder/figures/`` holds the PNG
    figures of :func:`intrinsym.render.render_figures` (needs the
    ``render`` extra); with ``report``, ``folder/report.html``
    (:func:`intrinsym.render.report.write_report`, the figures embedded
    when rendered).
    Everything is written into a temporary folder beside ``folder`` and
    moved into place, so ``folder`` holds either a complete result or none.
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        arrays = result_arrays(result)
        names = ["result.npz"]
        if shape is not None:
            from .labels import shape_labels

            labels = shape_labels(shape, result)
            arrays.update(label_arrays(labels))
            if shape.kind == "mesh":
                write_scale_meshes(shape, result, labels, tmp / "meshes")
                names.insert(0, "meshes")
            if figures:
                from ..render import render_figures

                render_figures(shape, result, tmp / "figures", labels=labels)
                names.insert(0, "figures")
            if report:
                from ..render.report import write_report

                write_report(shape, result, labels, tmp / "report.html",
                             figures_dir=tmp / "figures" if figures else None)
                names.insert(0, "report.html")
        (tmp / "result.json").write_text(json.dumps(result_to_json(result), indent=1))
        np.savez_compressed(tmp / "result.npz", **arrays)
        folder.mkdir(exist_ok=True)
        for name in names + ["result.json"]:  # json last: its presence marks completion
            if (folder / name).is_dir():
                shutil.rmtree(folder / name)
            os.replace(tmp / name, folder / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder
