"""Which parts of the fast-marching method buy its accuracy (against exact MMP).

Usage::

    python bench/fmm_ablation.py [--data ../shared/data] [--samples 300] [meshes ...]

For each mesh, n samples (seed 0) are inserted into the mesh; the exact
sample-to-sample matrix (MMP) is the reference. Variants: the point-source
update alone on the refined mesh ("strict"), plus passing beside free
vertices (reach 1), plus the intrinsic Delaunay flips, each with and without
symmetrisation by averaging D and D^T. Errors in % of L_X.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from intrinsym import _log, intrinsic_distances, load_mesh, sample_shape  # noqa: E402
from intrinsym.distances.fmm import (corner_incidence, fmm_distance_rows, free_vertices,  # noqa: E402
                                     opposite_edge_lengths2)
from intrinsym.distances.geodesic3d import insert_points  # noqa: E402
from intrinsym.distances.intrinsic import intrinsic_delaunay  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", default=["psb_shrec07/21", "psb_shrec07/1", "tosca/centaur0",
                                                  "scape/mesh000"])
    ap.add_argument("--data", default=os.environ.get("INTRINSYM_DATA", str(ROOT.parent / "shared" / "data")))
    ap.add_argument("--samples", type=int, default=300)
    args = ap.parse_args()
    _log.set_progress(False)
    print(f"Command: `python bench/fmm_ablation.py --samples {args.samples} {' '.join(args.meshes)}`, "
          f"{time.strftime('%Y-%m-%d')}\n")
    print("| mesh | variant | mean err % | max err % |\n|---|---|---:|---:|")
    for rel in args.meshes:
        mesh = load_mesh(Path(args.data) / "3d" / f"{rel}.off")
        s = sample_shape(mesh, args.samples, rng=0)
        exact = intrinsic_distances(mesh, s, method="exact", cache=False).matrix
        V, F, pv = insert_points(mesh.vertices, mesh.faces, s.face, s.barycentric)
        len2 = opposite_edge_lengths2(V, F)
        free = free_vertices(V, F)
        Fd, Ld, _ = intrinsic_delaunay(F, np.sqrt(len2))
        for name, faces, l2, reach in (("strict point source", F, len2, 0.0),
                                       ("+ reach 1 beside free vertices", F, len2, 1.0),
                                       ("+ intrinsic Delaunay (default)", Fd, Ld**2, 1.0)):
            D = fmm_distance_rows(*corner_incidence(faces, l2, len(V)), free, reach, pv, pv)
            for sym, M in (("one-sided", np.minimum(D, np.inf)), ("averaged", 0.5 * (D + D.T))):
                np.fill_diagonal(M, 0)
                err = np.abs(M - exact) / exact.max()
                print(f"| {rel} | {name}, {sym} | {100 * err.mean():.3f} | {100 * err.max():.3f} |", flush=True)


if __name__ == "__main__":
    main()
