"""result.json (format ``intrinsym/result@1``) and result.npz.

The keys below are stable; new keys may be added. Documented in
docs/result-format.md.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from functools import singledispatch
from pathlib import Path

import numpy as np

from ..shapes import Mesh

FORMAT = "intrinsym/result@1"
NPZ_LEVEL = 1  # deflate level of the .npz files: level 1 writes them 3x faster than numpy's default 6, 12% larger

logger = logging.getLogger("intrinsym")


def _py(x):
    """Plain Python values for json (numpy scalars and arrays included)."""
    if isinstance(x, dict):
        return {str(k): _py(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_py(v) for v in x]
    if isinstance(x, np.ndarray):  # tolist() gives Python scalars, except in object arrays
        return _py(x.tolist()) if x.dtype == object else x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def result_to_json(result) -> dict:
    s = result.samples
    samples = {"positions": np.asarray(s.positions).tolist(), "spacing": float(s.spacing)}
    if s.vertex is not None:
        samples["vertex"] = np.asarray(s.vertex).tolist()
        samples["face"] = np.asarray(s.face).tolist()
    # the large parts are built from tolist() and plain numbers; only the small mappings are walked by _py
    # (walking the lists again was a quarter of a 2D command's writing time)
    return {
        "format": FORMAT,
        "shape": _py(result.shape),
        "parameters": _py(result.parameters),
        "samples": samples,
        "diameter": float(result.diameter),
        "scales": _scales_json(result.scales, compact=bool(result.raw_scales)),
        **({"raw_scales": _scales_json(result.raw_scales)} if result.raw_scales else {}),
        "timings_s": _py(dict(result.timings)),
        "diagnostics": _py(result.diagnostics),
    }


def dumps(doc) -> str:
    """result.json's text: mappings and lists of mappings one entry a line, indented; every other list
    (positions, pairs, maps) on one line. The same JSON as ``json.dumps(doc, indent=1)``, two fifths of its
    size and written by the C encoder (indent=1 is the pure-Python one: 0.5 s of a 2D command)."""
    def dump(x, pad):
        inner = pad + " "
        if isinstance(x, dict) and x:
            return "{" + ",".join(f"\n{inner}{json.dumps(str(k))}: {dump(v, inner)}" for k, v in x.items()) \
                + f"\n{pad}}}"
        if isinstance(x, list) and x and isinstance(x[0], dict):
            return "[" + ",".join(f"\n{inner}{dump(v, inner)}" for v in x) + f"\n{pad}]"
        return json.dumps(x)

    return dump(doc, "")


def _scales_json(scales, compact: bool = False) -> list:
    # a compact result's symmetries name their raw ones and their parent (one found on a half: no raw ones)
    return [{"scale": float(sc.scale), "pairs": sc.pairs.tolist(),
             "symmetries": [{"samples": sym.samples.tolist(), "void": bool(sym.void), "coverage": int(sym.coverage),
                             **({"raw": [[int(v) for v in r] for r in sym.raw],
                                 "parent": None if sym.parent is None else [int(v) for v in sym.parent]}
                                if compact or sym.raw else {}),
                             **_map_keys(sym)} for sym in sc.symmetries]} for sc in scales]


def _scales_of(doc_scales, arrays, prefix: str) -> tuple:
    """Scales read back from result.json's list and result.npz's ``{prefix}{k}_*`` arrays."""
    from ..results import Scale, Symmetry

    out = []
    for k, sc in enumerate(doc_scales):
        syms = tuple(Symmetry(samples=np.asarray(s["samples"], np.int64), void=bool(s["void"]),
                              coverage=int(s.get("coverage", 0)), maps=_maps_of(s),
                              raw=tuple(tuple(r) for r in s.get("raw", [])),
                              parent=None if s.get("parent") is None else tuple(s["parent"]))
                     for s in sc["symmetries"])
        out.append(Scale(scale=float(sc["scale"]), pair_indices=arrays[f"{prefix}{k}_pair_indices"],
                         pairs=np.asarray(sc["pairs"], np.int64).reshape(-1, 2), points=arrays[f"{prefix}{k}_points"],
                         labels=arrays[f"{prefix}{k}_labels"], symmetries=syms))
    return tuple(out)


def _map_keys(sym) -> dict:
    """A symmetry's maps in result.json: every map's rows one after another, the map of each row, its
    confidence and whether it was voted, and each map's scores (NaN written as null)."""
    maps = sym.maps
    rows = np.concatenate([np.stack([f.source, f.target], 1) for f in maps]) if maps else np.zeros((0, 2), int)
    return {"map": rows.tolist(),
            "map_index": np.repeat(np.arange(len(maps)), [len(f.source) for f in maps]).tolist(),
            "map_confidence": [float(c) for f in maps for c in f.confidence],
            "map_voted": [bool(v) for f in maps for v in f.voted],
            "map_distortion": [{k: (None if v != v else float(v)) for k, v in f.quality().items()} for f in maps]}


def _maps_of(s: dict) -> tuple:
    """The SelfMaps of one result.json symmetry (:func:`_map_keys` read back)."""
    from ..symmetries.maps import SelfMap

    rows = np.asarray(s.get("map", []), np.int64).reshape(-1, 2)
    index = np.asarray(s.get("map_index", []), np.int64)
    conf = np.asarray(s.get("map_confidence", []), np.float64)
    voted = np.asarray(s.get("map_voted", []), bool)
    out = []
    for k, q in enumerate(s.get("map_distortion", [])):
        sel = index == k
        q = {key: float("nan") if v is None else float(v) for key, v in q.items()}
        out.append(SelfMap(source=rows[sel, 0], target=rows[sel, 1], confidence=conf[sel], voted=voted[sel],
                           distortion_mean=q["mean"], distortion_p90=q["p90"], involution_error=q["involution"],
                           coverage=q["coverage"], reach=q.get("reach", float("nan"))))
    return tuple(out)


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
    for prefix, scales in (("scale", result.scales), ("raw_scale", result.raw_scales)):
        for k, sc in enumerate(scales):
            out[f"{prefix}{k}_points"] = sc.points
            out[f"{prefix}{k}_labels"] = sc.labels
            out[f"{prefix}{k}_pair_indices"] = sc.pair_indices
    return out


def label_arrays(labels) -> dict:
    """The result.npz arrays of :class:`~intrinsym.outputs.labels.ShapeLabels`."""
    out = {f"{labels.element}_nearest_sample": labels.nearest_sample, f"{labels.element}_labels": labels.labels}
    if labels.enhanced is not None:
        out.update({f"{labels.element}_segments": labels.segments, f"{labels.element}_enhanced_labels": labels.enhanced})
    if labels.element == "pixel":
        out.update(pixel_grid_origin=np.asarray(labels.grid_origin), pixel_grid_step=np.asarray(labels.grid_step),
                   pixel_grid_shape=np.asarray(labels.grid_shape))
    return out


def _coloured_ply(mesh, colors, attributes: dict, path: Path) -> Path:
    """A binary PLY of ``mesh`` with per-vertex ``colors`` (V x 3 uint8) and int32 vertex ``attributes``."""
    import trimesh

    tm = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False,
                         vertex_colors=np.column_stack([colors, np.full(len(colors), 255, np.uint8)]))
    for name, values in attributes.items():
        tm.vertex_attributes[name] = np.asarray(values).astype(np.int32)
    path.write_bytes(tm.export(file_type="ply"))
    return path


def write_scale_meshes(mesh, result, labels, folder: Path) -> list[Path]:
    """One binary PLY per scale: per-vertex colour (of the enhanced labels when there are) and the
    symmetry labels (``label``, raw, and ``enhanced_label``, int32)."""
    from .colors import label_colors

    folder.mkdir(parents=True, exist_ok=True)
    return [_coloured_ply(mesh, label_colors(labels.best[k], [sym.void for sym in scale.symmetries]),
                          {"label": labels.labels[k], "enhanced_label": labels.best[k]}, folder / f"scale_{k:02d}.ply")
            for k, scale in enumerate(result.scales)]


def write_segment_meshes(mesh, segmentation, folder: Path) -> list[Path]:
    """One binary PLY per level of the segmentation's hierarchy: per-vertex colour and ``segment`` (int32)."""
    from .colors import label_colors

    folder.mkdir(parents=True, exist_ok=True)
    return [_coloured_ply(mesh, label_colors(row, [False] * (int(row.max(initial=-1)) + 1)), {"segment": row},
                          folder / f"segments_level_{k:02d}.ply")
            for k, row in enumerate(segmentation.levels)]


def _move_into(tmp: Path, folder: Path, names) -> None:
    """Move ``tmp/name`` to ``folder/name`` for each name in order, replacing what was there."""
    for name in names:
        if (folder / name).is_dir():
            shutil.rmtree(folder / name)
        os.replace(tmp / name, folder / name)


def write_result(result, folder: str | os.PathLike, shape=None, *, extra=None, segmentation=None) -> Path:
    """Write ``folder/result.json`` and ``folder/result.npz`` atomically.

    With ``shape`` (the Mesh or Region2D the result came from), result.npz
    also holds the symmetries on every vertex or pixel
    (:func:`~intrinsym.outputs.labels.shape_labels`), and for a mesh
    ``folder/meshes/scale_KK.ply`` holds each scale coloured by symmetry.
    ``extra`` (with ``shape``) writes more into the result's temporary folder:
    ``extra(shape, result, labels, folder)`` returns the names it wrote, which
    move into place with the rest; :func:`intrinsym.render.pictures` makes one
    for the figures and the report (outputs know nothing of pictures).
    ``segmentation`` (a :class:`~intrinsym.segmentation.segment.Segmentation`
    of the result, with ``shape``) adds result.json's ``segmentation`` (the
    hierarchy), result.npz's ``segments`` and ``segment_levels``, and for a
    mesh ``folder/meshes/segments_level_LL.ply``. Everything is written into a temporary folder beside ``folder`` and
    moved into place, so ``folder`` holds either a complete result or none:
    a new (or empty) ``folder`` is the temporary one renamed, in one step;
    into an existing one, its old result.json is removed first and the new
    one moved in last (result.json marks a complete result).
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = _fresh_folder(folder)
    try:
        arrays = result_arrays(result)
        names = ["result.npz"]
        if shape is not None:
            from .labels import shape_labels

            from .transfer import dense_maps

            labels = shape_labels(shape, result)
            arrays.update(label_arrays(labels))
            t = time.perf_counter()
            keys, dense = dense_maps(result, labels)
            logger.info("dense maps: %d maps on %d %ss (%.1f s)", len(keys), int((labels.nearest_sample >= 0).sum()),
                        labels.element, time.perf_counter() - t)
            arrays.update(dense_map_keys=keys, dense_maps=dense)
            names += _coloured_copies(shape, result, labels, segmentation, tmp)
            if segmentation is not None:
                arrays.update(segments=segmentation.labels.astype(np.int32),
                              segment_levels=segmentation.levels.astype(np.int32))
            if extra is not None:
                names += list(extra(shape, result, labels, tmp))
        doc = result_to_json(result)
        if segmentation is not None:
            doc["segmentation"] = segmentation.as_json()
        (tmp / "result.json").write_text(dumps(doc))
        save_npz(tmp / "result.npz", arrays)
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()
        if not folder.exists():
            os.rename(tmp, folder)
        else:
            (folder / "result.json").unlink(missing_ok=True)
            _move_into(tmp, folder, names + ["result.json"])  # json last: its presence marks completion
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder


def save_npz(file, arrays: dict) -> None:
    """``np.savez_compressed(file, **arrays)`` at deflate level :data:`NPZ_LEVEL` (``np.load`` reads it).

    The per-pixel and per-vertex arrays are most of a result (53 MB raw on a 490K-pixel MPEG-7
    silhouette): numpy's level took 0.58 s of a 2D command, level 1 0.18 s (issue 19)."""
    import zipfile

    with zipfile.ZipFile(file, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=NPZ_LEVEL,
                         allowZip64=True) as zf:
        for name, a in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(a), allow_pickle=False)


@singledispatch
def _coloured_copies(shape, result, labels, segmentation, folder: Path) -> list[str]:
    """Copies of the shape coloured by symmetry (and segment) in ``folder``, the names written; per kind
    of shape (a region's are its label rasters in result.npz: none)."""
    return []


@_coloured_copies.register
def _(shape: Mesh, result, labels, segmentation, folder: Path) -> list[str]:
    write_scale_meshes(shape, result, labels, folder / "meshes")
    if segmentation is not None:
        write_segment_meshes(shape, segmentation, folder / "meshes")
    return ["meshes"]


def _fresh_folder(folder: Path) -> Path:
    """A new folder beside ``folder`` (hidden, unique), made with the umask's permissions:
    renamed into place it becomes ``folder`` (``mkdtemp`` would make it private)."""
    for _ in range(100):
        tmp = folder.parent / f".{folder.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
        try:
            tmp.mkdir()
            return tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {folder}")


def read_result(folder: str | os.PathLike):
    """The :class:`~intrinsym.results.DetectionResult` saved by :func:`write_result` in ``folder``.

    Everything the later outputs need comes back (samples, voting, profiles,
    scales with their symmetries, timings, parameters); the shape does not
    (:func:`shape_of_result`).
    """
    from ..errors import InputError
    from ..results import DetectionResult
    from ..sampling import Samples
    from ..voting.vote import Voting

    folder = Path(folder)
    try:
        doc = json.loads((folder / "result.json").read_text())
        arrays = np.load(folder / "result.npz")
    except (OSError, ValueError) as exc:
        raise InputError(f"{str(folder)!r} holds no readable result.json and result.npz ({exc})") from None
    if doc.get("format") != FORMAT:
        raise InputError(f"{str(folder / 'result.json')!r} is not {FORMAT}, got format {doc.get('format')!r}")
    get = arrays.get if hasattr(arrays, "get") else (lambda k, d=None: arrays[k] if k in arrays.files else d)
    samples = Samples(positions=arrays["positions"], spacing=float(doc["samples"]["spacing"]),
                      face=get("face"), barycentric=get("barycentric"), vertex=get("vertex"))
    diag = doc.get("diagnostics", {})
    voting = Voting(pairs=arrays["pairs"], support=arrays["support"], set_ptr=arrays["set_ptr"],
                    set_members=arrays["set_members"], representatives=arrays["representatives"],
                    rounds=int(diag.get("voting_rounds", 0)), kept=int(diag.get("sets_kept", 0)))
    scales = _scales_of(doc["scales"], arrays, "scale")
    raw = _scales_of(doc.get("raw_scales", []), arrays, "raw_scale")
    return DetectionResult(shape=doc["shape"], samples=samples, diameter=float(doc.get("diameter", 0.0)),
                           voting=voting, profiles=arrays["profiles"], scale_labels=arrays["scale_labels"],
                           scales=scales, timings=doc.get("timings_s", {}), parameters=doc["parameters"],
                           diagnostics=diag, raw_scales=raw)


def shape_of_result(result, *, largest_blob: bool = False):
    """Load the shape a saved result came from: its source file, or the generator call that made it."""
    import ast

    from ..errors import InputError
    from ..shapes import generate, load_shape

    source = result.shape.get("source")
    if not source:
        raise InputError("the result names no source shape; give it with --shape")
    call = None
    try:
        call = ast.parse(source, mode="eval").body
    except SyntaxError:
        pass
    if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id in generate.GENERATORS:
        try:
            args = [ast.literal_eval(a) for a in call.args]
            kwargs = {kw.arg: ast.literal_eval(kw.value) for kw in call.keywords}
        except ValueError:
            raise InputError(f"cannot rebuild {source!r}; give the shape with --shape") from None
        shape = getattr(generate, call.func.id)(*args, **kwargs)
    elif not Path(source).exists():
        raise InputError(f"the result's source shape {source!r} is not there; give it with --shape")
    else:
        shape = load_shape(source, largest_blob=largest_blob)
    check_shape_matches(shape, result)
    return shape


def check_shape_matches(shape, result) -> None:
    """Refuse a shape that is not the one the result was computed on (its summary differs)."""
    from ..errors import InputError

    now, then = _py(shape.describe()), result.shape

    def same(k):
        a, b = now.get(k), then[k]
        return a == b or (isinstance(b, float) and isinstance(a, float) and abs(a - b) <= 1e-9 * abs(b))

    differ = [k for k in ("kind", "n_vertices", "n_faces", "area") if k in then and not same(k)]
    if differ:
        what = ", ".join(f"{k}: {now.get(k)!r} vs {then[k]!r}" for k in differ)
        raise InputError(f"the shape is not the one of this result ({what})")
