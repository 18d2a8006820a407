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


def write_result(result, folder: str | os.PathLike) -> Path:
    """Write ``folder/result.json`` and ``folder/result.npz`` atomically.

    Both files are written into a temporary folder beside ``folder`` and
    moved into place, so ``folder`` holds either a complete result or none.
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        (tmp / "result.json").write_text(json.dumps(result_to_json(result), indent=1))
        np.savez_compressed(tmp / "result.npz", **result_arrays(result))
        folder.mkdir(exist_ok=True)
        for name in ("result.npz", "result.json"):  # json last: its presence marks completion
            os.replace(tmp / name, folder / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder
