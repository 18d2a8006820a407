"""Robustness to vertex noise (the paper's Fig. 11): pair recall on TOSCA feature points against noise level.

Usage::

    python bench/quality_noise.py [--data ../shared/data] [--meshes cat0 michael0] [--levels 0 0.25 0.5 1.0]

Gaussian vertex noise (``Mesh.with_noise``: mean displacement over mean edge
length), the defaults, seed 0; recall as in bench/quality_features.py
(tolerance 2 h). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from intrinsym import _log, load_shape  # noqa: E402
from intrinsym.detect import detect  # noqa: E402
from intrinsym.evaluation import pair_recall, symmetric_feature_pairs  # noqa: E402
from quality_features import _orbits, _pid  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--meshes", nargs="*", default=["cat0", "michael0"])
    ap.add_argument("--levels", type=float, nargs="*", default=[0.0, 0.25, 0.5, 1.0])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    _log.set_progress(False)
    data = Path(args.data)
    print(f"`python {' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d')}\n")
    print("| mesh | " + " | ".join(f"noise {lv:g}" for lv in args.levels) + " |")
    print("|---|" + "---:|" * len(args.levels))
    for name in args.meshes:
        path = data / "3d/tosca" / f"{name}.off"
        if not path.exists():
            print(f"| {name} (absent) |" + " |" * len(args.levels))
            continue
        cls = name.rstrip("0123456789")
        gt_dir = data / "groundtruth/tosca"
        vertices, gt = _pid(gt_dir / f"{cls}.pid"), symmetric_feature_pairs(_orbits(gt_dir / f"{cls}.sym.info"))
        clean = load_shape(path)
        cells = []
        for level in args.levels:
            mesh = clean.with_noise(level, rng=args.seed) if level > 0 else clean
            res = detect(mesh, rng=args.seed)
            cells.append(f"{pair_recall(mesh, res, vertices, gt):.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
