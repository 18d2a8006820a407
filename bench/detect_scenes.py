"""Detection quality on generated scenes with known symmetries, paper values vs defaults.

Usage::

    python bench/detect_scenes.py [--seeds 0 1 2] [--mesh] [--base-depth 0.4 0.8] [--parameters paper defaults]
                                  [--mesh-section 1.0] [--mesh-base slab] [--set alpha_sampling=sweep ...]

Scenes: 2 and 3 identical mirror-symmetric figures on a base (2D, 500
samples; with --mesh also the 3D version, 3000 samples). For each run: the
best IoU (over samples) of a non-void detected symmetry with all figures
together ("group"), and with each figure at a smaller scale than the group's
best match ("copies"); stage times. The last lines count the runs that meet
issue 3's criterion (IoU >= 0.5) per scene and parameter set.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from intrinsym import _log  # noqa: E402
from intrinsym.detect import PAPER, detect  # noqa: E402
from intrinsym.evaluation import best_match  # noqa: E402
from intrinsym.shapes.generate import figure_index, figures_on_base, figures_on_base_mesh  # noqa: E402


def run(shape, n_figures, seed, params, voxel=None, n_samples=None):
    res = detect(shape, n_samples=n_samples, rng=seed, cache=False, **params)
    lab = figure_index(res.samples.positions, n_figures=n_figures, voxel=voxel)
    g = best_match(res, np.flatnonzero(lab > 0))
    below = res.scales[g[1]].scale if g[1] >= 0 else None
    copies = [best_match(res, np.flatnonzero(lab == f), max_scale=below)[0] for f in range(1, n_figures + 1)]
    return res, g[0], copies


def add_overrides_option(ap: argparse.ArgumentParser) -> None:
    """``--set NAME=VALUE ...``: detector parameters over the defaults (read back with :func:`_overrides`)."""
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                    help="override defaults, e.g. alpha_sampling=sweep pairs_per_sample=3 (values read as JSON "
                         "where they parse)")


def _overrides(items) -> dict:
    """``["name=value", ...]`` -> {name: value}, values read as JSON where they parse."""
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            out[name] = json.loads(value)
        except ValueError:
            out[name] = value
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    ap.add_argument("--mesh", action="store_true", help="also the 3D scene (slower)")
    ap.add_argument("--base-depth", type=float, nargs=2, default=(0.4, 0.8), metavar=("ENDS", "MIDDLE"),
                    help="2D base depth (default 0.4 0.8, figures_on_base's)")
    ap.add_argument("--parameters", nargs="*", choices=("paper", "defaults"), default=["paper", "defaults"])
    ap.add_argument("--mesh-section", type=float, default=1.6, help="figures_on_base_mesh(section=...), default 1.6")
    ap.add_argument("--mesh-base", choices=("slab", "bar"), default="bar",
                    help="figures_on_base_mesh(base=...), default bar")
    add_overrides_option(ap)
    args = ap.parse_args()
    overrides = _overrides(args.set)
    _log.set_progress(False)
    print(f"`python {' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d')}\n")
    print("| scene | parameters | seed | scales | group IoU | copy IoUs | voting s | ssm s | scm s | total s |")
    print("|---|---|---:|---:|---:|---|---:|---:|---:|---:|")
    depth = tuple(args.base_depth)
    scenes = [(f"2D, {k} figures", figures_on_base(k, base_depth=depth), k, None, None) for k in (2, 3)]
    if args.mesh:
        mesh = figures_on_base_mesh(3, section=args.mesh_section, base=args.mesh_base)
        scenes.append(("3D, 3 figures", mesh, 3, 0.6, 3000))
    met = {}
    for name, shape, k, voxel, n in scenes:
        for label in args.parameters:
            params = PAPER if label == "paper" else dict(overrides)  # detect() fills in the defaults of the kind
            for seed in args.seeds:
                res, g, copies = run(shape, k, seed, params, voxel, n)
                tally = met.setdefault((name, label), [0, 0, 0])
                tally[0] += g >= 0.5
                tally[1] += min(copies) >= 0.5
                tally[2] += 1
                t = res.timings
                print(f"| {name} | {label} | {seed} | {len(res.scales)} | {g:.2f} | "
                      f"{' '.join(f'{c:.2f}' for c in copies)} | {t['voting']:.2f} | {t['ssm']:.2f} | "
                      f"{t['scm']:.2f} | {t['total']:.2f} |", flush=True)
    print()
    for (name, label), (g, c, runs) in met.items():
        print(f"- {name}, {label}: figures together {g}/{runs}, each figure {c}/{runs}")


if __name__ == "__main__":
    main()
