"""Per-stage detection times and counts on real shapes, next to the paper's Table 1.

Usage::

    python bench/detect_real.py [--data ../shared/data] [--seed 0] [--set NAME=VALUE ...] [--shapes REL ...]

Shapes (skipped when absent): MPEG-7 beetle-2, butterfly-1 (2D, 500
samples); PSB 121 (octopus), TOSCA centaur0 (3D, 3,000 samples). Distances
come from the on-disk cache when present and are not part of Table 1's
times. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from intrinsym import _log, load_shape  # noqa: E402
from intrinsym.detect import detect  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detect_scenes import _overrides, add_overrides_option  # noqa: E402

SHAPES = ["2d/mpeg7/beetle-2.gif", "2d/mpeg7/butterfly-1.gif", "3d/psb_shrec07/121.off", "3d/tosca/centaur0.off"]

#: Table 1 of the paper: model, #s, t_vote, #sp, t_ssm, #l, t_scm (seconds, 3.4 GHz, 2012)
PAPER_TABLE_1 = [("Ballet", 3260, 59, 6045, 915, 5, 571), ("Family", 500, 7, 2294, 234, 4, 16),
                 ("Birds", 500, 5, 1760, 189, 4, 13), ("Children", 2933, 50, 5845, 852, 4, 417),
                 ("Octopus", 3045, 58, 6175, 939, 2, 273)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"))
    ap.add_argument("--seed", type=int, default=0)
    add_overrides_option(ap)
    ap.add_argument("--shapes", nargs="*", default=SHAPES, help="paths under --data (default: the four above)")
    args = ap.parse_args()
    overrides = _overrides(args.set)
    _log.set_progress(False)
    print(f"`python {' '.join(sys.argv)}`, {time.strftime('%Y-%m-%d')}\n")
    print("| model | #s | t_vote s | #sp | t_ssm s | #l | t_scm s | after distances s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, s, tv, sp, ts, nl, tc in PAPER_TABLE_1:
        print(f"| paper: {name} | {s:,} | {tv} | {sp:,} | {ts} | {nl} | {tc} | {tv + ts + tc} |")
    for rel in args.shapes:
        path = Path(args.data) / rel
        if not path.exists():
            print(f"| {rel} (absent) | | | | | | | |")
            continue
        shape = load_shape(path, largest_blob=True)
        res = detect(shape, rng=args.seed, **overrides)
        t = res.timings
        after = t["voting"] + t["ssm"] + t["scm"]
        print(f"| {rel} | {len(res.samples):,} | {t['voting']:.2f} | {len(res.voting.pairs):,} | {t['ssm']:.2f} | "
              f"{len(res.scales)} | {t['scm']:.2f} | {after:.2f} |", flush=True)


if __name__ == "__main__":
    main()
