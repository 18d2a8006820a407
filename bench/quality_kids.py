"""Agreement with the KIDS dense symmetry map: the share of detected pairs the map confirms.

Usage::

    python bench/quality_kids.py [--data ../shared/data] [--seed 0] [--tolerance 2.0]

For each KIDS mesh: pair (i, j) agrees when sample j lies within
``tolerance`` sample spacings (over the mesh) of the map's image of sample
i's nearest vertex. Scored for the largest scale's pairs, for the scale
that agrees best (of those with at least 100 pairs), for all of Phi, and
for as many random sample pairs (chance). Prints a Markdown table.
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
from intrinsym.evaluation import map_agreement  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tolerance", type=float, default=2.0, help="in sample spacings (default 2)")
    args = ap.parse_args()
    _log.set_progress(False)
    data = Path(args.data)
    print(f"`python {' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d')}\n")
    sym_file = data / "groundtruth/kids/kids_sym_0based.txt"
    if not sym_file.exists():
        print("KIDS ground truth absent")
        return
    sym = np.loadtxt(sym_file, dtype=np.int64)
    print("| mesh | largest scale: pairs, agreement | best scale: index, pairs, agreement | Phi: pairs, agreement "
          "| random pairs | scales |")
    print("|---|---:|---:|---:|---:|---:|")
    for path in sorted((data / "3d/kids").glob("*.off")):
        mesh = load_shape(path)
        res = detect(mesh, rng=args.seed)
        largest = res.scales[0].pairs if res.scales else np.zeros((0, 2), np.int64)
        phi = res.voting.pairs
        rand = np.random.default_rng(args.seed).integers(0, len(res.samples.positions), size=(len(phi), 2))
        scores = [map_agreement(mesh, res, sym, p, tolerance=args.tolerance) for p in (largest, phi, rand)]
        per_scale = [(map_agreement(mesh, res, sym, sc.pairs, tolerance=args.tolerance), k, len(sc.pairs))
                     for k, sc in enumerate(res.scales) if len(sc.pairs) >= 100]
        best = max(per_scale) if per_scale else (float("nan"), -1, 0)
        print(f"| {path.name} | {len(largest):,}, {scores[0]:.2f} | {best[1]}, {best[2]:,}, {best[0]:.2f} | "
              f"{len(phi):,}, {scores[1]:.2f} | {scores[2]:.2f} | {len(res.scales)} |", flush=True)


if __name__ == "__main__":
    main()
