"""The SSM (Sec. 5) against pyemd on the same profiles, measured in one run.

Usage::

    python bench/ssm_pyemd.py [--pairs 20000]

Profiles: the IDPs of the symmetric pairs the detector votes on the generated
three-figure scene (2D, 500 samples, seed 0). Ours computes the full M x M
SSM; pyemd (1.1.0, the paper's EMD-hat of Pele & Werman) computes a random
subset of its entries, timed, extrapolated to M(M-1)/2, and checked against
ours on that subset. Prints one Markdown table row.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from intrinsym import _log  # noqa: E402
from intrinsym.detect import detect  # noqa: E402
from intrinsym.scales.emd import emd_hat_matrix, ground_distance_matrix  # noqa: E402
from intrinsym.shapes.generate import figures_on_base  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20000, help="SSM entries pyemd computes")
    args = ap.parse_args()
    import pyemd

    _log.set_progress(False)
    res = detect(figures_on_base(3), n_samples=500, rng=0, cache=False)
    H = np.ascontiguousarray(res.profiles, np.float64)
    m = len(H)
    emd_hat_matrix(H[:10])  # compile outside the timing
    t = time.perf_counter()
    ssm = emd_hat_matrix(H)
    ours = time.perf_counter() - t
    G = ground_distance_matrix(H.shape[1])
    rng = np.random.default_rng(0)
    ij = rng.integers(m, size=(args.pairs, 2))
    t = time.perf_counter()
    ref = np.array([pyemd.emd(H[i], H[j], G) for i, j in ij])
    per_pair = (time.perf_counter() - t) / args.pairs
    full = per_pair * m * (m - 1) / 2
    err = float(np.abs(ref - ssm[ij[:, 0], ij[:, 1]]).max())
    print(f"`python bench/ssm_pyemd.py --pairs {args.pairs}`, {platform.processor() or platform.machine()}, "
          f"{time.strftime('%Y-%m-%d')}\n")
    print("| profiles M | ours, full SSM (s) | pyemd per entry (us) | pyemd, full SSM (s, extrapolated) | ratio | max abs diff |")
    print("|---:|---:|---:|---:|---:|---:|")
    print(f"| {m} | {ours:.3f} | {per_pair * 1e6:.0f} | {full:.0f} | {full / ours:.0f}x | {err:.1e} |")


if __name__ == "__main__":
    main()
