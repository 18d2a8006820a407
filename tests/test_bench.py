"""The benchmark command itself (``python -m bench``): its quick run on stand-in data, and missing data."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.__main__ import SECTIONS, main  # noqa: E402
from bench._standin import write_standin_data  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    base = tmp_path_factory.mktemp("bench")
    data = write_standin_data(base / "data")
    out = base / "out"
    assert main(["--quick", "--data", str(data), "--dir", str(out), "--out", str(out / "BENCHMARKS.md")]) == 0
    return data, out


def _section(page: str, title: str) -> str:
    return page.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_quick_run_measures_every_section(quick):
    _, out = quick
    page = (out / "BENCHMARKS.md").read_text()
    assert page.startswith("# Benchmarks")
    for name, title in SECTIONS:
        meta = json.loads((out / "results" / f"{name}.json").read_text())["_meta"]
        assert meta["quick"] and meta["data_present"]
        text = _section(page, title)
        assert "Measured" in text and "Skipped" not in text and "Not measured" not in text, name
    assert (out / "figures" / "scaling.png").stat().st_size > 1000


def test_quick_scores_are_scores(quick):
    _, out = quick
    rows = json.loads((out / "results" / "features.json").read_text())["rows"]
    assert {r["shape"] for r in rows} == {"tosca/cat0", "psb/1"}
    for r in rows:
        assert 0 <= r["random"] <= 1 and 0 <= r["recall"] <= 1 and r["feature_pairs"] == 4
    scaling = json.loads((out / "results" / "speed.json").read_text())["scaling"]
    assert [r["n"] for r in scaling] == [200, 400] and all("error" not in r for r in scaling)
    comp = json.loads((out / "results" / "composites.json").read_text())["rows"]
    assert {r["kind"] for r in comp} == {"2D", "3D"}
    levels = json.loads((out / "results" / "levels.json").read_text())["rows"]
    assert all(0 <= d["own_map"] <= 1 for r in levels for d in r["diagnosis"])
    seg = json.loads((out / "results" / "segmentation.json").read_text())
    assert seg["methods"][0] == "ours" and seg["methods"][-1] == "minima + normalized cut"
    for r in seg["rows"]:
        assert set(r["scores"]) == set(seg["methods"])
        assert all(0 <= v["rand_index"] <= 1 for v in r["scores"].values())


def test_the_levels_own_map_counts_what_a_map_makes():
    from bench.levels import own_map
    from intrinsym.results import Scale, Symmetry
    from intrinsym.symmetries.maps import SelfMap

    X = np.c_[np.arange(10.0), np.zeros(10)]  # a row of samples, mirrored about x = 4.5
    truth = np.array([[0, 9], [1, 8], [2, 7]])

    def scales(target, source=np.arange(10)):
        f = SelfMap(source=source, target=np.asarray(target), confidence=np.ones(len(source)),
                    voted=np.ones(len(source), bool), distortion_mean=0.0, distortion_p90=0.0,
                    involution_error=0.0, coverage=1.0)
        sym = Symmetry(samples=np.arange(10), void=False, coverage=10, maps=(f,))
        return (Scale(scale=1.0, pair_indices=np.arange(1), pairs=truth[:1], points=np.arange(10),
                      labels=np.zeros(10, np.int64), symmetries=(sym,)),)

    assert own_map(scales(9 - np.arange(10)), truth, X, 1.0) == 1.0  # the mirror
    assert own_map(scales(np.arange(10)), truth, X, 1.0) == 0.0  # the identity makes none
    # within 2 h of the mate counts (0 -> 9, 1 -> 9, 2 -> 9), 3 h does not (9 -> 3, 8 -> 4, 7 -> 5); nor does a
    # source the map does not reach
    assert own_map(scales(np.minimum(12 - np.arange(10), 9)), truth, X, 1.0) == 0.5
    assert own_map(scales(9 - np.arange(5), np.arange(5)), truth, X, 1.0) == 0.5
    assert own_map((), truth, X, 1.0) == 0.0


def test_the_attachment_is_zero_on_the_axis_and_the_stem_offset_off_it():
    from bench.levels import attachment

    # a copy of two mirror points at x = -1 and 1 hanging from a line of samples below it by a stem at
    # x = s: intrinsic distances through the stem, |x - s| + the stem's length 1 + |s - z| along the line
    def D(s):
        pts = [-1.0, 1.0] + [float(z) for z in range(-5, 6)]
        n = len(pts)
        M = np.zeros((n, n))
        for i in range(n):
            for j in range(n):
                if (i < 2) != (j < 2):  # copy to line: through the stem
                    a, z = (pts[i], pts[j]) if i < 2 else (pts[j], pts[i])
                    M[i, j] = abs(a - s) + 1.0 + abs(s - z)
                else:
                    M[i, j] = abs(pts[i] - pts[j])
        return M

    pairs, off = np.array([[0, 1]]), np.arange(2, 13)
    assert attachment(D(0.0), pairs, off) == 0.0  # the stem on the axis: the mirror keeps every distance
    # the stem at x = 0.5: the two ends are 1.5 and 0.5 from it, off by 1 from every sample of the line
    assert attachment(D(0.5), pairs, off) == pytest.approx(1.0)


def test_absent_data_is_skipped_and_other_sections_kept(quick, tmp_path):
    _, out = quick
    page_before = (out / "BENCHMARKS.md").read_text()
    target = tmp_path / "B.md"
    assert main(["--quick", "--data", str(tmp_path / "nowhere"), "--dir", str(out), "--out", str(target),
                 "--only", "features", "kids", "noise"]) == 0
    page = target.read_text()
    for title in ("Against ground truth: symmetric feature points", "Against ground truth: the KIDS dense symmetry map",
                  "Vertex noise"):
        assert "Skipped" in _section(page, title)
    # the sections not measured again keep their stored results
    kept = "Composite scenes from real shapes"
    assert _section(page, kept) == _section(page_before, kept)
    assert main(["--assemble", "--dir", str(out), "--out", str(target)]) == 0
    assert "Skipped" in _section(target.read_text(), "Vertex noise")
