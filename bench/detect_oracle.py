"""The 3D scene's later stages fed with perfect voting: which stage loses the figures?

Usage::

    python bench/detect_oracle.py [--seed 0] [--sets M R T G FB]

The supporting sets are built from the scene's construction instead of by
voting: for each kind of symmetry, every sample paired with the sample
nearest to its image (within h/2), pairs narrower than the near-identity
guard left out. Kinds: M = each figure's own mirror (x -> 2 x0 - x), R = its
180-degree rotation about its own vertical axis (x -> 2 x0 - x, y -> -y),
T = the translations between figures, G = the scene's global mirror, FB = its
front-back mirror (y -> -y). Then the profiles, the scale clustering and the
SCM run with the defaults, and the figures are scored as in
``bench/detect_scenes.py``. Prints Markdown.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from intrinsym import _log  # noqa: E402
from intrinsym.detect import resolve_parameters, scales_and_symmetries  # noqa: E402
from intrinsym.distances import intrinsic_distances  # noqa: E402
from intrinsym.evaluation import iou  # noqa: E402
from intrinsym.sampling import sample_shape  # noqa: E402
from intrinsym.shapes.generate import figure_index, figures_on_base_mesh  # noqa: E402
from intrinsym.voting.vote import _assemble  # noqa: E402

VOXEL = 0.6


def true_sets(P, D, h, lab, kinds):
    """{name: (k, 2) pairs} for the requested kinds of symmetry."""
    n = len(P)
    step = round(24.0 / VOXEL) * VOXEL
    tree = cKDTree(P)

    def pairs(image, domain):
        dist, j = tree.query(image)
        ok = domain & (dist < 0.5 * h) & (j != np.arange(n))
        i, j = np.flatnonzero(ok), j[ok]
        keep = D[i, j] >= resolve_parameters("mesh")["min_width"] * h
        return np.unique(np.sort(np.stack([i[keep], j[keep]], axis=1), axis=1), axis=0)

    out = {}
    for f in (1, 2, 3):
        x0 = (f - 0.5) * step
        image = P.copy()
        image[:, 0] = 2 * x0 - image[:, 0]
        if "M" in kinds:
            out[f"M{f}"] = pairs(image, lab == f)
        image[:, 1] *= -1
        if "R" in kinds:
            out[f"R{f}"] = pairs(image, lab == f)
    if "T" in kinds:
        for a, b in ((1, 2), (2, 3), (1, 3)):
            image = P.copy()
            image[:, 0] += (b - a) * step
            out[f"T{a}{b}"] = pairs(image, lab == a)
    everywhere = np.ones(n, bool)
    if "G" in kinds:
        image = P.copy()
        image[:, 0] = 3 * step - image[:, 0]
        out["G"] = pairs(image, everywhere)
    if "FB" in kinds:
        image = P.copy()
        image[:, 1] *= -1
        out["FB"] = pairs(image, everywhere)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sets", nargs="*", default=["M", "R", "T", "G", "FB"], choices=["M", "R", "T", "G", "FB"])
    args = ap.parse_args()
    _log.set_progress(False)
    print(f"`python {' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d')}\n")
    mesh = figures_on_base_mesh(3, voxel=VOXEL, section=1.0, base="slab")  # the scene of results/detect_oracle.md
    gen = np.random.default_rng(args.seed)
    samples = sample_shape(mesh, 3000, rng=gen)
    D = np.asarray(intrinsic_distances(mesh, samples).matrix)
    P = np.asarray(samples.positions)
    n = len(P)
    lab = figure_index(P, voxel=VOXEL)
    sets = true_sets(P, D, samples.spacing, lab, set(args.sets))
    names = list(sets)
    print("sets: " + ", ".join(f"{k} {len(v)} pairs" for k, v in sets.items()) + "\n")
    S = [sets[k] for k in names]
    reps = [(tuple(s[0]), tuple(s[len(s) // 2])) for s in S]
    codes = np.unique(np.concatenate([s[:, 0] * n + s[:, 1] for s in S]))
    voting = _assemble(S, reps, codes, n, 0, {})
    _, _, scales = scales_and_symmetries(D, P, voting, resolve_parameters("mesh"), np.random.default_rng(args.seed), {})
    print("| scale | value | pairs by supporting set | symmetry: samples | IoU figures together | IoU figure 1, 2, 3 |")
    print("|---:|---:|---|---|---:|---|")
    together = np.flatnonzero(lab > 0)
    for k, sc in enumerate(scales):
        by_set = ", ".join(f"{names[s]} {c}" for s, c in Counter(voting.support[sc.pair_indices].tolist()).items())
        for sym in sc.symmetries:
            if sym.void:
                continue
            figs = " ".join(f"{iou(sym.samples, np.flatnonzero(lab == f)):.2f}" for f in (1, 2, 3))
            print(f"| {k} | {sc.scale:.1f} | {by_set} | {len(sym.samples)} | {iou(sym.samples, together):.2f} | {figs} |")


if __name__ == "__main__":
    main()
