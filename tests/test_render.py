"""Figures: files written, one colour per symmetry, and the plotting packages kept optional."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from intrinsym.outputs.colors import PALETTE

pytest.importorskip("matplotlib")


def _png(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    return np.round(img[..., :3] * 255).astype(np.int64)


def _palette_colours_in(img, min_pixels=30):
    """Palette entries present in a flat (unshaded) image."""
    flat = img.reshape(-1, 3)
    return {k for k, c in enumerate(PALETTE) if np.sum(np.all(flat == c.astype(np.int64), axis=1)) >= min_pixels}


def _palette_colours_shaded(img, min_pixels=30):
    """Palette entries present in a lit render: diffuse light without specular scales a colour's
    channels together, so hue and saturation stay; each lit pixel goes to the nearest palette
    (hue, saturation), and only clear matches count."""
    import matplotlib.colors as mc

    hsv = mc.rgb_to_hsv(img.reshape(-1, 3) / 255.0)
    lit = (hsv[:, 2] > 0.25) & (hsv[:, 1] > 0.2)
    pal = mc.rgb_to_hsv(PALETTE / 255.0)
    dh = np.abs(hsv[lit, None, 0] - pal[None, :, 0])
    dh = np.minimum(dh, 1 - dh)
    d = dh + 0.5 * np.abs(hsv[lit, None, 1] - pal[None, :, 1])
    best = np.argmin(d, axis=1)
    close = d[np.arange(len(best)), best] < 0.03
    counts = np.bincount(best[close], minlength=len(PALETTE))
    return {k for k in range(len(PALETTE)) if counts[k] >= min_pixels}


def _expected(labels_row, scale):
    return {int(v) % len(PALETTE) for v in np.unique(labels_row) if v >= 0 and not scale.symmetries[v].void}


def test_region_figures_show_one_colour_per_symmetry(tmp_path):
    from intrinsym.pipeline import detect
    from intrinsym.outputs import shape_labels
    from intrinsym.render import render_figures
    from intrinsym.shapes.generate import figures_on_base

    shape = figures_on_base(3)
    res = detect(shape, n_samples=300, rng=0, cache=False)
    paths = render_figures(shape, res, tmp_path / "f")
    names = {p.name for p in paths}
    assert {"overview.png", "pairs.png", "profiles.png", "maps.png"} <= names
    labels = shape_labels(shape, res)
    for k, scale in enumerate(res.scales):
        got = _palette_colours_in(_png(tmp_path / "f" / f"scale_{k:02d}.png"))
        assert got == _expected(labels.labels[k], scale), k


def test_mesh_figures_show_one_colour_per_symmetry(tmp_path):
    pytest.importorskip("pyvista")
    from intrinsym.pipeline import detect
    from intrinsym.outputs import shape_labels
    from intrinsym.render import render_figures
    from intrinsym.shapes.generate import figures_on_base_mesh

    mesh = figures_on_base_mesh(2, voxel=1.0)
    res = detect(mesh, n_samples=400, rng=0, cache=False)
    render_figures(mesh, res, tmp_path / "f")
    from intrinsym.render.figures import face_labels

    labels = shape_labels(mesh, res)
    for k, scale in enumerate(res.scales):
        img = _png(tmp_path / "f" / f"scale_{k:02d}.png")
        assert img.std() > 10  # not blank
        want = _expected(face_labels(mesh.faces, labels.labels[k]), scale)
        got = _palette_colours_shaded(img)
        # a symmetry owning only a few hidden vertices may not show; none may appear that is not there
        assert got <= want and len(got) >= len(want) - 1, (k, got, want)


def test_cli_figures_flag_writes_them(tmp_path):
    from intrinsym.cli import main

    assert main(["demo", "--out", str(tmp_path / "d"), "-n", "200", "-q", "--figures"]) == 0
    figs = sorted(p.name for p in (tmp_path / "d" / "figures").iterdir())
    assert "overview.png" in figs and "scale_00.png" in figs


def test_views_stand_on_the_axis_asked_for():
    from intrinsym.render.figures import view_directions

    for up, axis in (("z", 2), ("y", 1), ("-x", 0)):
        views = view_directions(up)
        assert len(views) == 3
        for direction, u in views:
            assert np.isclose(np.linalg.norm(direction), 1.0) and abs(u[axis]) == 1.0
            assert direction @ u < 0.6  # looking at the shape from the side or above at an angle, not from the top
    with pytest.raises(ValueError, match="up must be"):
        view_directions("w")


def test_face_labels_follow_the_majority_of_corners():
    from intrinsym.render.figures import face_labels

    faces = np.array([[0, 1, 2], [0, 1, 3], [1, 3, 4], [2, 3, 4]])
    np.testing.assert_array_equal(face_labels(faces, np.array([5, 5, 7, 7, -1])), [5, 5, 5, 7])


def test_import_intrinsym_loads_no_plotting_package():
    code = ("import sys, intrinsym, intrinsym.pipeline, intrinsym.outputs, intrinsym.cli; "
            "print(sorted(m for m in ('matplotlib', 'pyvista', 'plotly', 'vtk') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_map_colours_tell_a_mirror_from_the_identity():
    # maps.png colours the domain by position along its principal directions: a mirror across the
    # smallest one must change the colours (blue), keep the other channels, and map the colours back
    from intrinsym.render.figures import _hues

    P = np.random.default_rng(0).normal(size=(400, 3)) * [3.0, 2.0, 1.0]
    P = np.r_[P, P * [1, 1, -1]]  # exactly symmetric across z = 0, the smallest direction
    mirror = np.r_[np.arange(400, 800), np.arange(400)]
    c = _hues(P, np.arange(len(P)))
    assert np.abs(c - c[mirror])[:, :2].max() < 1e-9
    assert np.mean(np.abs(c - c[mirror])[:, 2]) > 0.15
    assert (c >= 0.1 - 1e-12).all() and (c <= 0.95 + 1e-12).all()


def test_result_json_text_is_that_json_with_flat_lists():
    import json

    from intrinsym.outputs.result_json import dumps

    doc = {"format": "f", "shape": {"bbox": [1.5, 2], "empty": {}}, "scales": [
        {"pairs": [[0, 1], [2, 3]], "symmetries": [{"map": [[0, 1]], "void": False, "parent": None}]}],
        "none": [], "text": "a\"b"}
    text = dumps(doc)
    assert json.loads(text) == json.loads(json.dumps(doc, indent=1)) == doc
    lines = text.splitlines()
    assert ' "shape": {' in lines and '  "bbox": [1.5, 2],' in lines  # mappings indented, a line an entry
    assert '   "pairs": [[0, 1], [2, 3]],' in lines  # lists of numbers on one line
    assert '     "map": [[0, 1]],' in lines  # inside a list of mappings, one level deeper
    assert len(lines) == 21


def test_saved_result_reads_back_whole(tmp_path):
    from intrinsym.pipeline import detect
    from intrinsym.outputs import result_arrays, result_to_json, write_result
    from intrinsym.outputs.result_json import read_result, shape_of_result
    from intrinsym.shapes.generate import figures_on_base_mesh

    mesh = figures_on_base_mesh(2, voxel=1.0)
    res = detect(mesh, n_samples=300, rng=0, cache=False)
    write_result(res, tmp_path / "r")
    back = read_result(tmp_path / "r")
    assert result_to_json(back) == result_to_json(res)
    for name, arr in result_arrays(res).items():
        np.testing.assert_array_equal(result_arrays(back)[name], arr, err_msg=name)
    # the generator call in the result's source rebuilds the same mesh (voxel included)
    again = shape_of_result(back)
    np.testing.assert_array_equal(again.vertices, mesh.vertices)


def test_render_command_draws_a_saved_result_and_refuses_a_wrong_shape(tmp_path, capsys):
    from intrinsym.cli import main
    from intrinsym.shapes.region2d import save_region2d
    from intrinsym.shapes.generate import figures_on_base

    assert main(["demo", "--out", str(tmp_path / "d"), "-n", "200", "-q"]) == 0
    assert main(["render", str(tmp_path / "d"), "--report", "-q"]) == 0
    assert (tmp_path / "d" / "figures" / "overview.png").is_file() and (tmp_path / "d" / "report.html").is_file()
    other = tmp_path / "two.json"
    save_region2d(figures_on_base(2), other)
    capsys.readouterr()
    for argv in (["render", str(tmp_path / "d"), "--shape", str(other)], ["render", str(tmp_path / "none")]):
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, argv
