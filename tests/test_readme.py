"""The README's Python section runs as written, and the package's top level has what it promises."""

import inspect
import re
from pathlib import Path

import numpy as np

import intrinsym

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readmes_python_section_runs_as_written(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for code in blocks:
        exec(compile(code, str(README), "exec"), ns)
    D = ns["dist"].matrix
    np.testing.assert_allclose(D, D.T)
    assert ns["dist"].diameter == D.max()
    f, moved, values = ns["f"], ns["moved"], ns["values"]
    # the values (x) pulled back along the map: at a sample's vertex, the value at the vertex the map's
    # local isometry sends it to, near its image's vertex (the samples' map, not quantised to it)
    vertex = np.asarray(ns["res"].samples.vertex)
    ok = f.confidence >= 0.5
    # (the fit on the sample's ring moves it off f(s)'s vertex where the ring's images disagree with f(s):
    # here median 0.29 h, at most 1.3 h; a map sent anywhere else would be off by many spacings)
    off = np.abs(moved[vertex[f.source[ok]]] - values[vertex[f.target[ok]]]) / ns["res"].samples.spacing
    assert np.median(off) <= 0.5 and off.max() <= 1.5, (np.median(off), off.max())
    # the segmentation: the count asked for, every vertex in one segment, every level a cut of the whole
    seg = ns["seg"]
    assert seg.n_segments == 6 and set(np.unique(seg.labels)) == set(range(6))
    assert seg.levels.shape[1] == len(seg.labels) and (seg.levels >= 0).all()
    # the collection: results in the order of the inputs, folders written as `intrinsym batch` writes them
    from intrinsym.shapes import load_shape

    results = ns["results"]
    assert [r.shape["source"] for r in results] == [str(tmp_path / "figures2.json"), str(tmp_path / "figures3.json")]
    again = intrinsym.detect(load_shape("figures3.json"), n_samples=200, rng=0)
    assert [sc.pairs.tolist() for sc in results[1].scales] == [sc.pairs.tolist() for sc in again.scales]
    assert [f.name for f in ns["folders"]] == ["figures2", "figures3"]
    assert all((f / "result.json").is_file() and (f / "batch.json").is_file() for f in ns["folders"])


def test_the_detector_and_its_result_are_at_the_top_level():
    from intrinsym.pipeline import detect
    from intrinsym.results import DetectionResult

    assert intrinsym.detect is detect and intrinsym.DetectionResult is DetectionResult
    doc = inspect.getdoc(intrinsym.detect)
    for name, p in inspect.signature(detect).parameters.items():
        if p.kind is p.KEYWORD_ONLY or p.kind is p.POSITIONAL_OR_KEYWORD:
            assert re.search(rf"^{name} :", doc, re.M), name
