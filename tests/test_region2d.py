"""Planar regions: validation, image tracing, polygon files, sampling."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from intrinsym.errors import InputError
from intrinsym.shapes.region2d import DEFAULT_SAMPLE_CAPACITY, Region2D, load_region2d, save_region2d

SQUARE = [(0, 0), (4, 0), (4, 4), (0, 4)]
L_SHAPE = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]


def blob_mask():
    """A 'C' shape (non-convex) on a 40 x 50 background."""
    m = np.zeros((40, 50), bool)
    m[5:35, 8:40] = True
    m[15:25, 20:45] = False
    return m


def ring_mask():
    m = np.zeros((30, 30), bool)
    m[4:26, 4:26] = True
    m[10:18, 12:20] = False  # a 64-pixel hole
    return m


def save(mask, path, fg=255, bg=0, mode="L"):
    img = np.where(mask, fg, bg).astype(np.uint8)
    Image.fromarray(img, mode="L").convert(mode).save(path)
    return path


# ----------------------------------------------------------------------------
# from_polygon
# ----------------------------------------------------------------------------


def test_from_polygon_normalises_orientation_and_drops_duplicates():
    cw = [(0, 0), (0, 4), (0, 4), (4, 4), (4, 0), (0, 0)]  # clockwise, closed, a duplicate
    hole_ccw = [(1, 1), (2, 1), (2, 2), (1, 2)]
    r = Region2D.from_polygon(cw, [hole_ccw])
    assert r.outer.shape == (4, 2)
    assert r.area == pytest.approx(16 - 1, abs=1e-12)
    x, y = r.outer[:, 0], r.outer[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise
    hx, hy = r.holes[0][:, 0], r.holes[0][:, 1]
    assert 0.5 * np.sum(hx * np.roll(hy, -1) - np.roll(hx, -1) * hy) < 0  # clockwise
    assert not r.outer.flags.writeable and not r.holes[0].flags.writeable
    with pytest.raises(ValueError):
        r.outer[0, 0] = 9.0
    assert [len(a) for a in r.rings] == [4, 4]
    assert r.kind == "region2d" and r.dim == 2
    assert r.extent == pytest.approx(math.sqrt(32))


@pytest.mark.parametrize(
    "outer, holes, pattern",
    [
        ([(0, 0), (1, 0), (1, 0), (0, 0)], (), r"outer ring has 2 distinct point\(s\); expected at least 3"),
        ([(0, 0), (1, 0)], (), r"outer ring has 2 distinct point"),
        ([(0, 0), (1, 0), (float("nan"), 1)], (), r"outer ring point 2 is \(nan, 1.0\); expected finite"),
        ([(0, 0), (1, 0), (2, float("inf"))], (), r"outer ring point 2 is \(2.0, inf\)"),
        ([(0, 0), (1, 1), (2, 2), (3, 3)], (), r"outer ring encloses zero area"),
        ([(0, 0), (4, 4), (4, 0), (0, 4)], (), r"outer ring: polygon self-intersects at \(2.0, 2.0\)"),
        ([[0, 0, 0]], (), r"outer ring: expected an array of shape \(k, 2\)"),
        (SQUARE, [[(5, 5), (6, 5), (6, 6)]], r"hole 0 is not inside the outer boundary"),
        (SQUARE, [[(3, 1), (5, 1), (5, 2)]], r"hole 0 is not inside the outer boundary"),
        (SQUARE, [[(1, 1), (3, 1), (3, 3)], [(2, 1.5), (3.5, 1.5), (3.5, 3.5)]], r"holes 0 and 1 overlap"),
        (SQUARE, [[(1, 1), (3, 1), (3, 3), (1, 3)], [(1.5, 1.5), (2, 1.5), (2, 2)]], r"holes 0 and 1 overlap"),
        (SQUARE, [[(1, 1), (2, 1), (np.nan, 2)]], r"hole 0 point 2 is \(nan, 2.0\)"),
        (SQUARE, [[(1, 1), (3, 3), (3, 1), (1, 3)]], r"hole 0: polygon self-intersects at \(2.0, 2.0\)"),
    ],
)
def test_from_polygon_errors(outer, holes, pattern):
    with pytest.raises(InputError, match=pattern):
        Region2D.from_polygon(outer, holes)


def test_from_polygon_error_names_the_source():
    with pytest.raises(InputError, match=r"^shape.json: outer ring"):
        Region2D.from_polygon([(0, 0), (1, 0)], source="shape.json")


def test_error_messages_are_one_line():
    for outer in ([(0, 0), (1, 0)], [(0, 0), (4, 4), (4, 0), (0, 4)], [(0, 0), (1, 1), (2, 2)]):
        with pytest.raises(InputError) as ei:
            Region2D.from_polygon(outer)
        assert "\n" not in str(ei.value)


# ----------------------------------------------------------------------------
# geometry and the shape interface
# ----------------------------------------------------------------------------


def test_contains_closed_region():
    r = Region2D.from_polygon(L_SHAPE)
    pts = np.array([(0.5, 0.5), (1.5, 1.5), (1.0, 1.0), (2.0, 0.5), (1.5, 1.0), (-0.1, 0)])
    assert r.contains(pts).tolist() == [True, False, True, True, True, False]


def test_uniform_points_inside_uniform_and_reproducible():
    r = Region2D.from_polygon(L_SHAPE)
    a = r.uniform_points(30000, np.random.default_rng(7))
    b = r.uniform_points(30000, np.random.default_rng(7))
    assert a.shape == (30000, 2) and a.dtype == np.float64
    assert np.array_equal(a, b)
    assert r.contains(a).all()
    # the L is three unit squares: each gets a third of the points
    sq = np.floor(a).astype(int)
    frac = [np.mean((sq[:, 0] == i) & (sq[:, 1] == j)) for i, j in [(0, 0), (1, 0), (0, 1)]]
    assert np.allclose(frac, 1 / 3, atol=0.015)
    assert r.uniform_points(0, np.random.default_rng(0)).shape == (0, 2)


def test_uniform_points_in_a_thin_region():
    # acceptance rate ~1%: the batch loop must still deliver exactly m points
    r = Region2D.from_polygon([(0, 0), (100, 100), (100, 101)])
    p = r.uniform_points(500, np.random.default_rng(0))
    assert p.shape == (500, 2) and r.contains(p).all()


def test_hash_describe_capacity():
    r = Region2D.from_polygon(SQUARE, [[(1, 1), (2, 1), (2, 2), (1, 2)]], source="sq")
    h = r.content_hash()
    assert len(h) == 64 and h == Region2D.from_polygon(SQUARE, [[(1, 1), (2, 1), (2, 2), (1, 2)]]).content_hash()
    assert h != Region2D.from_polygon(SQUARE).content_hash()
    assert h != Region2D.from_polygon([(0, 0), (4, 0), (4, 4.5), (0, 4)]).content_hash()
    d = r.describe()
    assert json.loads(json.dumps(d)) == d
    assert d == {"kind": "region2d", "source": "sq", "n_vertices": 8, "n_holes": 1, "area": 15.0,
                 "bbox": [0.0, 0.0, 4.0, 4.0]}
    assert r.sample_capacity() == DEFAULT_SAMPLE_CAPACITY == 10**6
    m = Region2D.from_mask(blob_mask())
    assert m.sample_capacity() == m.pixel_count == int(blob_mask().sum())
    assert m.describe()["pixel_count"] == m.pixel_count


# ----------------------------------------------------------------------------
# masks and images
# ----------------------------------------------------------------------------


def test_from_mask_coordinates_are_column_row():
    m = np.zeros((20, 30), bool)
    m[2:6, 10:21] = True  # rows 2..5, columns 10..20
    r = Region2D.from_mask(m)
    x0, y0, x1, y1 = r.bbox
    # the level-0.5 contour runs half a pixel outside the pixel centres
    assert (x0, y0, x1, y1) == pytest.approx((9.5, 1.5, 20.5, 5.5), abs=1e-9)
    assert r.contains(np.array([(10.0, 2.0), (20.0, 5.0), (15.0, 3.0)])).all()
    assert not r.contains(np.array([(2.0, 10.0)])).any()  # (row 10, col 2) is background
    # half-pixel simplification is coarse on a 4-pixel-high bar (10% of its area)
    assert r.area == pytest.approx(m.sum(), rel=0.15)
    assert Region2D.from_mask(m, simplify=0).area == 44 - 4 / 8  # four corners cut by 1/8 pixel
    assert r.pixel_count == 44


def test_from_mask_encloses_every_foreground_pixel_centre():
    rng = np.random.default_rng(0)
    for _ in range(5):
        m = np.zeros((40, 40), bool)
        m[5:35, 5:35] = rng.random((30, 30)) < 0.8
        r = Region2D.from_mask(m, largest_blob=True)
        from scipy import ndimage

        lab, _ = ndimage.label(m, structure=np.ones((3, 3)))
        keep = lab == np.argmax(np.bincount(lab.ravel())[1:]) + 1
        centres = np.argwhere(keep)[:, ::-1].astype(float)
        assert r.contains(centres).all()


def test_simplify_keeps_vertex_count_small():
    yy, xx = np.mgrid[:200, :200]
    disk = (xx - 100) ** 2 + (yy - 100) ** 2 < 80**2
    raw = Region2D.from_mask(disk, simplify=0)
    r = Region2D.from_mask(disk)
    assert len(r.outer) < len(raw.outer) / 3
    assert r.area == pytest.approx(disk.sum(), rel=0.01)
    assert r.contains(np.argwhere(disk)[:, ::-1].astype(float)).all()


def test_mask_hole_gives_one_hole_and_small_holes_are_filled():
    m = ring_mask()
    r = Region2D.from_mask(m)
    assert len(r.holes) == 1
    # corners are cut by the level-0.5 contour: a few percent on so small a shape
    assert r.area == pytest.approx(m.sum(), rel=0.05)
    assert not r.contains(np.array([(15.0, 13.0)])).any()  # a hole pixel
    m2 = m.copy()
    m2[20, 7] = False  # a one-pixel speck inside the foreground
    r2 = Region2D.from_mask(m2)
    assert len(r2.holes) == 1  # the speck (< min_hole_area) is filled
    assert len(Region2D.from_mask(m2, min_hole_area=1).holes) == 2


def test_single_pixel_is_a_small_diamond():
    m = np.zeros((5, 5), bool)
    m[2, 3] = True
    r = Region2D.from_mask(m)
    assert r.area == pytest.approx(0.5)
    assert r.contains(np.array([(3.0, 2.0)])).all()
    assert r.pixel_count == 1


def test_diagonal_pixels_are_one_8_connected_blob():
    m = np.zeros((6, 6), bool)
    m[1, 1] = m[2, 2] = m[3, 3] = True
    r = Region2D.from_mask(m)
    assert r.contains(np.array([(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)])).all()


def test_two_blobs_error_and_largest_blob():
    m = np.zeros((30, 40), bool)
    m[2:10, 2:10] = True  # 64 pixels
    m[15:28, 20:35] = True  # 195 pixels
    with pytest.raises(InputError, match=r"image has 2 separate foreground blobs; pass largest_blob=True \(CLI: --largest-blob\)"):
        Region2D.from_mask(m)
    r = Region2D.from_mask(m, largest_blob=True)
    assert r.pixel_count == 195
    assert r.contains(np.array([(25.0, 20.0)])).all() and not r.contains(np.array([(5.0, 5.0)])).any()


def test_mask_errors():
    with pytest.raises(InputError, match="no foreground pixels"):
        Region2D.from_mask(np.zeros((10, 10), bool))
    with pytest.raises(InputError, match="foreground covers the whole 12x10 image"):
        Region2D.from_mask(np.ones((10, 12), bool))
    framed = np.ones((10, 10), bool)
    framed[0, :] = framed[-1, :] = framed[:, 0] = framed[:, -1] = False
    with pytest.raises(InputError, match="foreground covers the whole"):
        Region2D.from_mask(framed)
    with pytest.raises(InputError, match=r"expected a 2D mask"):
        Region2D.from_mask(np.zeros((3, 3, 3), bool))
    with pytest.raises(InputError, match="simplify must be a finite number"):
        Region2D.from_mask(blob_mask(), simplify=-1)
    with pytest.raises(InputError, match="min_hole_area must be"):
        Region2D.from_mask(blob_mask(), min_hole_area=float("nan"))


def test_white_on_black_and_black_on_white_give_the_same_region(tmp_path):
    m = blob_mask()
    a = load_region2d(save(m, tmp_path / "wob.png", fg=255, bg=0))
    b = load_region2d(save(m, tmp_path / "bow.png", fg=0, bg=255))
    c = Region2D.from_mask(m)
    assert np.array_equal(a.outer, b.outer) and np.array_equal(a.outer, c.outer)
    assert a.source == str(tmp_path / "wob.png")
    assert a.pixel_count == b.pixel_count == m.sum()


def test_gif_bmp_and_rgb_load(tmp_path):
    m = ring_mask()
    ref = Region2D.from_mask(m)
    for name, mode in [("s.gif", "P"), ("s.bmp", "L"), ("s_rgb.png", "RGB"), ("s1.png", "1")]:
        r = load_region2d(save(m, tmp_path / name, mode=mode))
        assert np.array_equal(r.outer, ref.outer), name
        assert len(r.holes) == 1
    # colour silhouette on a coloured background
    rgb = np.zeros(m.shape + (3,), np.uint8)
    rgb[:] = (10, 200, 30)
    rgb[m] = (200, 10, 30)
    Image.fromarray(rgb, "RGB").save(tmp_path / "colour.png")
    assert np.array_equal(load_region2d(tmp_path / "colour.png").outer, ref.outer)


def test_image_with_several_blobs_and_largest_blob(tmp_path):
    m = np.zeros((30, 40), bool)
    m[2:10, 2:10] = True
    m[15:28, 20:35] = True
    p = save(m, tmp_path / "two.png")
    with pytest.raises(InputError, match=r"two.png: image has 2 separate foreground blobs"):
        load_region2d(p)
    assert load_region2d(p, largest_blob=True).pixel_count == 195


def test_image_errors(tmp_path):
    p = save(blob_mask(), tmp_path / "t.png")
    data = p.read_bytes()
    (tmp_path / "trunc.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"trunc.png: cannot read as an image"):
        load_region2d(tmp_path / "trunc.png")
    (tmp_path / "junk.gif").write_bytes(b"not an image at all")
    with pytest.raises(InputError, match=r"junk.gif: cannot read as an image"):
        load_region2d(tmp_path / "junk.gif")
    with pytest.raises(InputError, match=r"empty.png: image has no foreground"):
        load_region2d(save(np.zeros((8, 8), bool), tmp_path / "empty.png"))
    with pytest.raises(InputError, match="no such file"):
        load_region2d(tmp_path / "missing.png")
    with pytest.raises(InputError, match=r"unknown extension '.tif'"):
        load_region2d(tmp_path / "x.tif")


# ----------------------------------------------------------------------------
# polygon files
# ----------------------------------------------------------------------------


def test_polygon_json_and_csv_round_trip(tmp_path):
    r = Region2D.from_polygon([(0, 0), (4.25, 0), (4, 4), (0, 4.1)], [[(1, 1), (2, 1), (2, 2.5)]])
    for name in ("r.json", "r.csv"):
        save_region2d(r, tmp_path / name)
        back = load_region2d(tmp_path / name)
        assert back.content_hash() == r.content_hash(), name
        assert back.source == str(tmp_path / name)


def test_polygon_json_plain_list_and_csv_without_header(tmp_path):
    (tmp_path / "l.json").write_text(json.dumps(L_SHAPE))
    assert load_region2d(tmp_path / "l.json").area == pytest.approx(3.0)
    (tmp_path / "l.csv").write_text("\n".join(f"{x},{y}" for x, y in L_SHAPE) + "\n")
    assert load_region2d(tmp_path / "l.csv").area == pytest.approx(3.0)
    (tmp_path / "h.csv").write_text("x, y\n0,0\n4,0\n4,4\n0,4\n\n\n1,1\n1,2\n2,2\n2,1\n")
    r = load_region2d(tmp_path / "h.csv")
    assert len(r.holes) == 1 and r.area == pytest.approx(15.0)


@pytest.mark.parametrize(
    "name, text, pattern",
    [
        ("a.json", '{"outer": [[0, 0], [1, 0]', r"a.json: not valid JSON \(line 1"),
        ("b.json", '"hello"', r"b.json: expected a JSON list of \[x, y\] points or an object"),
        ("c.json", '[[0, 0], [1, "x"], [1, 1]]', r"c.json: outer ring point 1 is \[1, \"x\"\]; expected \[x, y\]"),
        ("d.json", '{"holes": []}', r"d.json: JSON object has no 'outer' key"),
        ("e.json", '{"outer": [[0,0],[1,0],[1,1]], "holes": 3}', r"e.json: 'holes' must be a list"),
        ("f.json", '{"outer": [[0,0],[1,0],[1,1]], "wat": 1}', r"f.json: unknown key\(s\) 'wat'"),
        ("g.json", '[[0, 0], [1, 0], [NaN, 1]]', r"g.json: outer ring point 2 is \(nan, 1.0\)"),
        ("h.json", '[[0, 0], [4, 4], [4, 0], [0, 4]]', r"h.json: outer ring: polygon self-intersects at \(2.0, 2.0\)"),
        ("i.json", '[[0, 0], [1, 1]]', r"i.json: outer ring has 2 distinct point"),
        ("a.csv", "x,y\n0,0\n1,zero\n1,1\n", r"a.csv: line 3: expected 'x,y' with two numbers, got '1,zero'"),
        ("b.csv", "0,0\n1,0,5\n1,1\n", r"b.csv: line 2: expected 'x,y'"),
        ("c.csv", "x,y\nx,y\n0,0\n", r"c.csv: line 2: expected 'x,y'"),
        ("d.csv", "x,y\n\n", r"d.csv: no coordinates found"),
        ("e.csv", "0,0\n1,0\nnan,1\n", r"e.csv: outer ring point 2 is \(nan, 1.0\)"),
        ("f.csv", "0,0\n1,1\n2,2\n", r"f.csv: outer ring encloses zero area"),
    ],
)
def test_polygon_file_errors(tmp_path, name, text, pattern):
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=pattern):
        load_region2d(tmp_path / name)


def test_polygon_file_not_utf8(tmp_path):
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(InputError, match="bin.csv: cannot read as UTF-8 text"):
        load_region2d(tmp_path / "bin.csv")


# ----------------------------------------------------------------------------
# real silhouettes from the shared data folder
# ----------------------------------------------------------------------------


def _data_root() -> Path:
    root = Path(os.environ.get("INTRINSYM_DATA", "../shared/data"))
    if not root.is_absolute():
        root = Path(__file__).resolve().parent.parent / root
    return root


@pytest.mark.shared_data
def test_mpeg7_and_kimia_silhouettes():
    from intrinsym.distances.inner2d import InnerDistanceSolver

    root = _data_root() / "2d"
    files = [root / "mpeg7" / f for f in ("apple-1.gif", "beetle-2.gif", "Bone-1.gif")]
    files.append(root / "kimia99" / "trainimage1_1.png")
    if not all(f.is_file() for f in files):
        pytest.skip(f"shared 2D data not found under {root}")
    for f in files:
        r = load_region2d(f)
        assert r.area == pytest.approx(r.pixel_count, rel=0.03), f.name
        assert 10 < r.n_vertices < 1500, f.name
        P = r.uniform_points(200, np.random.default_rng(0))
        D = InnerDistanceSolver(r, P).matrix()
        assert D.shape == (200, 200) and np.isfinite(D).all()
        assert np.array_equal(D, D.T) and np.all(np.diag(D) == 0)
        E = np.hypot(*(P[:, None] - P[None]).transpose(2, 0, 1))
        assert np.all(D >= E - 1e-9)
