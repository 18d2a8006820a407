"""A stand-in for the shared data folder, made of generated shapes in the real files' formats.

Only for checking the benchmark code (``python -m bench --quick --data
DIR`` in the tests): every file a quick run reads exists, with ground
truth that is right by construction (a mirror-symmetric mesh and its
mirror map), so the code paths that parse and score real data run where the
real data is absent. Its numbers mean nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _write_off(path: Path, vertices, faces) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        fh.write(f"OFF\n{len(vertices)} {len(faces)} 0\n")
        np.savetxt(fh, vertices, fmt="%.6f")
        np.savetxt(fh, np.c_[np.full(len(faces), 3), faces], fmt="%d")


def _write_ply(path: Path, vertices, faces) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        fh.write(f"ply\nformat ascii 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n"
                 f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
        np.savetxt(fh, vertices, fmt="%.6f")
        np.savetxt(fh, np.c_[np.full(len(faces), 3), faces], fmt="%d")


def _mirror_map(vertices: np.ndarray, x0: float) -> np.ndarray:
    """Each vertex's nearest vertex after reflection in the plane x = x0."""
    from scipy.spatial import cKDTree

    reflected = vertices * np.array([-1.0, 1.0, 1.0]) + np.array([2 * x0, 0.0, 0.0])
    return cKDTree(vertices).query(reflected)[1].astype(np.int64)


def _silhouette() -> np.ndarray:
    from skimage.draw import ellipse

    m = np.zeros((120, 140), bool)
    m[ellipse(60, 70, 40, 14, m.shape)] = True                     # body
    for side in (-1, 1):
        m[ellipse(45, 70 + side * 30, 22, 18, m.shape)] = True     # upper wings
        m[ellipse(85, 70 + side * 24, 14, 12, m.shape)] = True     # lower wings
    return m


def write_standin_data(root) -> Path:
    """Write the stand-in folder under ``root`` and return it."""
    from PIL import Image

    from intrinsym.shapes.generate import figures_on_base_mesh

    root = Path(root)
    mesh = figures_on_base_mesh(1, voxel=0.8)
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    x0 = 12.0  # the figure's mirror plane (spacing 24, one figure)
    mirror = _mirror_map(V, x0)
    rng = np.random.default_rng(0)
    # feature points: vertices well off the plane and their mirror images
    off = np.flatnonzero((V[:, 0] - x0 > 3.0) & (V[:, 2] > 8.0))
    picks = rng.choice(off, size=4, replace=False)
    points = np.r_[picks, mirror[picks]]
    pid = "".join(f"{v} 0 0 0\n" for v in points)
    sym = "".join(f"{k} {k + 4}\n" for k in range(4))
    for pose in range(3):
        moved = V + 0.02 * rng.standard_normal(V.shape) if pose else V  # "poses" of one numbering
        _write_off(root / "3d/tosca" / f"cat{pose}.off", moved, F)
    gt = root / "groundtruth"
    (gt / "tosca").mkdir(parents=True, exist_ok=True)
    (gt / "tosca/cat.pid").write_text(pid)
    (gt / "tosca/cat.sym.info").write_text(sym)
    _write_off(root / "3d/psb_shrec07/1.off", V, F)
    (gt / "shrec07_sym").mkdir(parents=True, exist_ok=True)
    (gt / "shrec07_sym/1.vts").write_text("".join(f"{v} {V[v, 0]:.6f} {V[v, 1]:.6f} {V[v, 2]:.6f}\n"
                                                  for v in points))
    (gt / "shrec07_sym/class01_human.sym.info").write_text(sym)
    # two "annotators" of the figure-on-a-bar: figure against bar, and head (above z = 16) on its own
    centroid_z = V[F].mean(axis=1)[:, 2]
    (gt / "psb_seg/1").mkdir(parents=True, exist_ok=True)
    np.savetxt(gt / "psb_seg/1/1_0.seg", (centroid_z > 2.0).astype(int), fmt="%d")
    np.savetxt(gt / "psb_seg/1/1_1.seg", (centroid_z > 2.0).astype(int) + (centroid_z > 16.0), fmt="%d")
    _write_off(root / "3d/kids/0001.null.0.off", V, F)
    (gt / "kids").mkdir(parents=True, exist_ok=True)
    np.savetxt(gt / "kids/kids_sym_0based.txt", mirror, fmt="%d")
    # "pyvista's ant": two copies of the mesh side by side, 0.3 apart (under one mean edge): two parts
    width = float(np.ptp(V[:, 0]))
    _write_ply(root / "3d/pip/pyvista_ant.ply", np.r_[V, V + [width + 0.3, 0.0, 0.0]], np.r_[F, F + len(V)])
    (root / "2d/mpeg7").mkdir(parents=True, exist_ok=True)
    Image.fromarray((_silhouette() * 255).astype(np.uint8)).save(root / "2d/mpeg7/beetle-2.gif")
    return root
