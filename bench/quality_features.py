"""Pair recall on ground-truth symmetric feature points (TOSCA, SCAPE, SHREC'07), defaults, no per-shape tuning.

Usage::

    python bench/quality_features.py [--data ../shared/data] [--seed 0] [--tolerance 2.0] [--only tosca scape psb]

For each mesh with feature points (formats in ../shared/README.md): the
share of ground-truth symmetric feature pairs (reflection pairs and every
pair of a rotational orbit) matched by a detected symmetric pair with both
ends within ``tolerance`` sample spacings (intrinsic, over the mesh), for
all of Phi and for the same number of random sample pairs (what chance
gives). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from intrinsym import _log, load_shape  # noqa: E402
from intrinsym.detect import detect  # noqa: E402
from intrinsym.evaluation import pair_recall, symmetric_feature_pairs  # noqa: E402

TOSCA = ["cat0", "centaur0", "david0", "dog0", "gorilla1", "horse0", "michael0", "victoria0", "wolf0"]
PSB_CLASSES = {1: "human", 2: "cup", 3: "glasses", 4: "airplane", 5: "ant", 6: "chair", 7: "octopus", 9: "teddy",
               10: "hand", 11: "plier", 12: "fish", 13: "bird", 15: "armadillo", 20: "fourleg"}


def _orbits(path: Path):
    return [line.split() for line in path.read_text().splitlines() if line.strip()]


def _pid(path: Path) -> np.ndarray:
    return np.array([int(line.split()[0]) for line in path.read_text().splitlines() if line.strip()], np.int64)


def cases(data: Path, only):
    gt = data / "groundtruth"
    if "tosca" in only:
        for name in TOSCA:
            cls = name.rstrip("0123456789")
            yield f"tosca/{name}", data / "3d/tosca" / f"{name}.off", _pid(gt / "tosca" / f"{cls}.pid"), \
                _orbits(gt / "tosca" / f"{cls}.sym.info")
    if "scape" in only:
        yield "scape/mesh000", data / "3d/scape/mesh000.off", _pid(gt / "scape/scape.pid"), \
            _orbits(gt / "scape/scape.sym.info")
    if "psb" in only:
        for vts in sorted((gt / "shrec07_sym").glob("*.vts"), key=lambda p: int(p.stem)):
            cls = (int(vts.stem) - 1) // 20 + 1
            sym = gt / "shrec07_sym" / f"class{cls:02d}_{PSB_CLASSES.get(cls, '?')}.sym.info"
            if sym.exists():
                yield f"psb/{vts.stem} ({PSB_CLASSES[cls]})", data / "3d/psb_shrec07" / f"{vts.stem}.off", _pid(vts), \
                    _orbits(sym)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tolerance", type=float, default=2.0, help="in sample spacings (default 2)")
    ap.add_argument("--only", nargs="*", default=["tosca", "scape", "psb"], choices=("tosca", "scape", "psb"))
    args = ap.parse_args()
    _log.set_progress(False)
    print(f"`python {' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d')}\n")
    print("| shape | samples | feature pairs | recall, Phi | recall, random pairs | pairs | scales |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    found = []
    for name, path, vertices, orbits in cases(Path(args.data), args.only):
        if not path.exists():
            print(f"| {name} (absent) | | | | | | |")
            continue
        mesh = load_shape(path)
        gt = symmetric_feature_pairs(orbits)
        gt = gt[(gt < len(vertices)).all(axis=1)]
        # 3,000 samples (the paper's), or one per vertex on the few smaller meshes
        res = detect(mesh, n_samples=min(3000, mesh.sample_capacity()), rng=args.seed)
        rec = pair_recall(mesh, res, vertices, gt, tolerance=args.tolerance)
        n = len(res.samples.positions)
        rng = np.random.default_rng(args.seed)
        rand = rng.integers(0, n, size=(len(res.voting.pairs), 2))
        chance = pair_recall(mesh, res, vertices, gt, tolerance=args.tolerance, pairs=rand[rand[:, 0] != rand[:, 1]])
        found.append((rec, chance))
        print(f"| {name} | {n:,} | {len(gt)} | {rec:.2f} | {chance:.2f} | {len(res.voting.pairs):,} | "
              f"{len(res.scales)} |", flush=True)
    if found:
        r = np.array(found)
        print(f"\n- mean recall {r[:, 0].mean():.2f} (random pairs {r[:, 1].mean():.2f}) over {len(r)} meshes, "
              f"tolerance {args.tolerance:g} h")


if __name__ == "__main__":
    main()
