"""The command line: commands, outputs, and every bad input as one line with status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import data_path, icosphere

from intrinsym.cli import main

SQUARE = [[0, 0], [40, 0], [40, 30], [0, 30]]


def _off(path, V, F):
    lines = ["OFF", f"{len(V)} {len(F)} 0"] + [" ".join(map(repr, map(float, v))) for v in V]
    lines += ["3 " + " ".join(map(str, f)) for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    assert "distances" in capsys.readouterr().out


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    from importlib.metadata import version

    # the version written in the package is the installed distribution's (pyproject reads it from there)
    assert capsys.readouterr().out.strip() == f"intrinsym {version('intrinsym')}"


def test_console_script_and_module():
    for cmd in (["intrinsym", "--help"], [sys.executable, "-m", "intrinsym", "--help"]):
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0 and "distances" in r.stdout, r.stderr


def test_distances_polygon(tmp_path, capsys):
    src = tmp_path / "square.json"
    src.write_text(json.dumps(SQUARE))
    out = tmp_path / "d.npz"
    code, stdout, _ = _run(["distances", str(src), "--samples", "60", "--out", str(out), "-q"], capsys)
    assert code == 0 and out.exists() and stdout == ""
    z = np.load(out)
    P, D = z["positions"], z["distances"]
    # a convex region: inner distance is the Euclidean distance
    np.testing.assert_allclose(D, np.linalg.norm(P[:, None] - P[None], axis=2), atol=1e-9)
    assert str(z["kind"]) == "region2d" and float(z["diameter"]) == D.max()


def test_distances_mesh_and_seed(tmp_path, capsys):
    V, F = icosphere(2)
    src = _off(tmp_path / "ball.off", V, F)
    a, b, c = (tmp_path / f"{k}.npz" for k in "abc")
    for out, seed in ((a, 1), (b, 1), (c, 2)):
        code, stdout, _ = _run(["distances", str(src), "-n", "50", "--seed", str(seed), "--out", str(out)], capsys)
        assert code == 0 and "50 samples" in stdout
    za, zb, zc = (np.load(p) for p in (a, b, c))
    np.testing.assert_array_equal(za["distances"], zb["distances"])
    assert not np.array_equal(za["positions"], zc["positions"])
    assert za["face"].shape == (50,) and za["vertex"].max() < len(V)
    assert str(za["method"]) == "fmm"
    assert json.loads(str(za["preparation"])) == {"parts": 1, "nonmanifold_edges": 0, "nonmanifold_vertices": 0,
                                                  "split_vertices": 0, "bridges": 0, "largest_gap": 0.0,
                                                  "voxelize": False, "voxel_resolution": None, "actions": []}


def _bad_inputs(tmp):
    """(name, argv-builder, pattern of the message) for every bad input of the foundation issue."""
    cases = {}
    V, F = icosphere(1)

    def off(name, text):
        p = tmp / name
        p.write_text(text)
        return p

    cases["missing file"] = (tmp / "nope.off", "no such file")
    cases["unknown extension"] = (off("shape.xyz", "1 2 3\n"), "unknown extension")
    cases["empty file"] = (off("empty.off", ""), "empty")
    cases["truncated file"] = (off("trunc.off", "OFF\n8 2 0\n0 0 0\n1 0 0\n"), "8 vertices|truncated|expected")
    cases["unparseable"] = (off("junk.off", "OFF\n3 1 0\n0 0 zero\n1 0 0\n0 1 0\n3 0 1 2\n"), "zero|parse|number")
    cases["nan coordinates"] = (off("nan.off", "OFF\n3 1 0\n0 0 nan\n1 0 0\n0 1 0\n3 0 1 2\n"), "NaN|finite")
    cases["inf coordinates"] = (off("inf.off", "OFF\n3 1 0\n0 0 inf\n1 0 0\n0 1 0\n3 0 1 2\n"), "NaN|finite|inf")
    cases["face index out of range"] = (off("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 99\n"),
                                        "99.*3 vertices")
    cases["negative face index"] = (off("neg.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n"), "negative|>= 0")
    cases["no faces"] = (off("nofaces.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"), "no faces")
    cases["zero-area mesh"] = (off("flat.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n"), "zero area|area")
    cases["zero-area region"] = (off("line.json", json.dumps([[0, 0], [1, 1], [2, 2]])), "area|distinct|collinear")
    cases["self-intersecting polygon"] = (off("bowtie.json", json.dumps([[0, 0], [4, 3], [4, 0], [0, 2]])),
                                          "self-intersect")
    cases["unparseable polygon"] = (off("bad.json", "{not json"), "JSON|parse")
    cases["too many samples"] = (_off(tmp / "small.off", V, F), "at most 42")
    head = (b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\n"
            b"property float z\nelement face 50\nproperty list uchar int vertex_indices\nend_header\n")
    (tmp / "trunc.ply").write_bytes(head + np.arange(9, dtype="<f4").tobytes())
    cases["truncated binary PLY"] = (tmp / "trunc.ply", "does not match its header")
    cases["OBJ with only points"] = (off("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"),
                                     "4 vertices but no faces")
    return cases


def _images(tmp):
    from PIL import Image

    cases = {}
    blank = np.zeros((20, 20), np.uint8)
    Image.fromarray(blank).save(tmp / "blank.png")
    cases["no foreground"] = (tmp / "blank.png", "no foreground")
    full = np.full((20, 20), 255, np.uint8)
    full[0, :] = full[-1, :] = full[:, 0] = full[:, -1] = 0
    Image.fromarray(full).save(tmp / "full.png")
    cases["all foreground"] = (tmp / "full.png", "covers the whole")
    two = np.zeros((30, 30), np.uint8)
    two[3:10, 3:10] = 255
    two[15:25, 15:25] = 255
    Image.fromarray(two).save(tmp / "two.png")
    cases["several blobs"] = (tmp / "two.png", "2 separate foreground blobs")
    pixel = np.zeros((20, 20), np.uint8)
    pixel[10, 10] = 255
    Image.fromarray(pixel).save(tmp / "pixel.png")
    cases["single foreground pixel"] = (tmp / "pixel.png", "holds 1 sample at most.*too small")
    (tmp / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    cases["unreadable image"] = (tmp / "broken.png", "broken.png")
    return cases


@pytest.fixture(scope="module")
def bad_cases(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    cases = _bad_inputs(tmp)
    cases.update(_images(tmp))
    return cases


BAD = ["missing file", "unknown extension", "empty file", "truncated file", "unparseable", "nan coordinates",
       "inf coordinates", "face index out of range", "negative face index", "no faces", "zero-area mesh",
       "zero-area region", "self-intersecting polygon", "unparseable polygon", "too many samples",
       "no foreground", "all foreground", "several blobs", "unreadable image", "truncated binary PLY",
       "OBJ with only points", "single foreground pixel"]


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_line_status_2_no_output(case, bad_cases, tmp_path, capsys):
    path, pattern = bad_cases[case]
    out = tmp_path / "out.npz"
    n = "50" if case == "too many samples" else "20"
    code, stdout, err = _run(["distances", str(path), "-n", n, "--out", str(out)], capsys)
    assert code == 2, (case, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("intrinsym: error:"), err
    assert "Traceback" not in err
    import re

    assert re.search(pattern, lines[0], re.IGNORECASE), (pattern, lines[0])
    assert not out.exists() and not list(tmp_path.glob(".out.npz*"))


@pytest.mark.parametrize("argv, pattern", [
    (["-n", "1"], "at least 2"),
    (["-n", "0"], "at least 2"),
    (["-n", "many"], "expected an integer"),
    (["--method", "dijkstra"], "invalid choice"),
    (["--seed", "-3"], "non-negative"),
    (["--workers", "0"], "at least 1"),
], ids=["one sample", "zero samples", "samples not a number", "unknown method", "negative seed", "zero workers"])
def test_bad_options(argv, pattern, tmp_path, capsys):
    src = tmp_path / "sq.json"
    src.write_text(json.dumps(SQUARE))
    with pytest.raises(SystemExit) if "invalid choice" in pattern or "integer" in pattern else _nullctx() as e:
        code = main(["distances", str(src), "--out", str(tmp_path / "o.npz"), *argv])
    err = capsys.readouterr().err
    status = e.value.code if e is not None and hasattr(e, "value") else code
    assert status == 2
    assert pattern in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o.npz").exists()


class _nullctx:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("case", ["output folder missing", "output not .npz", "output is a folder",
                                  "output file exists", "output folder not writable",
                                  "distance matrix too large for memory"])
def test_bad_output_paths(case, tmp_path, capsys, monkeypatch):
    src = tmp_path / "sq.json"
    src.write_text(json.dumps(SQUARE))
    out, pattern = {"output folder missing": (tmp_path / "missing" / "o.npz", "does not exist"),
                    "output not .npz": (tmp_path / "o.txt", "must end in .npz"),
                    "output is a folder": (tmp_path / "dir.npz", "is a folder"),
                    "output file exists": (tmp_path / "old.npz", "exists; pass --overwrite"),
                    "output folder not writable": (tmp_path / "o.npz", "not writable"),
                    "distance matrix too large for memory": (tmp_path / "o.npz", "the distance matrix with 3000 "
                                                             "samples needs about 0.6 GB of memory (2 n x n")}[case]
    extra = []
    if case == "distance matrix too large for memory":
        import intrinsym._resources as res

        monkeypatch.setattr(res, "available_bytes", lambda: 0.3e9)
        extra = ["-n", "3000"]
    if case == "output is a folder":
        out.mkdir()
    if case == "output file exists":
        out.write_bytes(b"old")
    if case == "output folder not writable":  # (root may write anywhere: os.access answers as for a user)
        monkeypatch.setattr("os.access", lambda path, mode: False)
    code, _, err = _run(["distances", str(src), "--out", str(out), *extra], capsys)
    assert code == 2 and pattern in err and len(err.strip().splitlines()) == 1, err
    assert case == "output file exists" or not out.is_file()
    if case == "output file exists":
        assert out.read_bytes() == b"old"
        assert _run(["distances", str(src), "--out", str(out), "--overwrite", "-q"], capsys)[0] == 0
        assert np.load(out)["distances"].shape == (500, 500)


@pytest.mark.parametrize("case", ["result folder holds files", "result folder not writable",
                                  "too large for memory"])
def test_bad_result_folders_and_sizes(case, tmp_path, capsys, monkeypatch):
    out = tmp_path / "res"
    argv = ["demo", "--out", str(out), "-n", "200", "-q", "--no-cache"]
    if case == "result folder holds files":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
        pattern = "already holds files; pass --overwrite"
    elif case == "result folder not writable":
        monkeypatch.setattr("os.access", lambda path, mode: False)
        pattern = "not writable"
    else:
        import intrinsym._resources as res

        monkeypatch.setattr(res, "available_bytes", lambda: 2e9)
        argv = ["demo", "--out", str(out), "-n", "20000", "-q"]
        pattern = "with 20000 samples needs about 10.1 GB of memory (3 n x n matrices), 2.0 GB are available"
    code, _, err = _run(argv, capsys)
    assert code == 2 and pattern in err and len(err.strip().splitlines()) == 1, err
    assert not (out / "result.json").exists()
    if case == "result folder holds files":
        assert (out / "notes.txt").read_text() == "mine"
        assert _run(argv + ["--overwrite"], capsys)[0] == 0 and (out / "result.json").exists()


def _two_balls(path, gap):
    V1, F1 = icosphere(2)
    return _off(path, np.r_[V1, V1 + [2.0 + gap, 0, 0]], np.r_[F1, F1 + len(V1)])


def _three_page_book(path):
    # three triangles sharing the edge 0-1: a non-manifold edge
    V = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0.5], [-0.5, 0.8, 0.5], [-0.5, -0.8, 0.5]], float)
    return _off(path, V, np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]))


@pytest.mark.parametrize("case", ["separate parts, fusing off", "parts farther apart than the tolerance",
                                  "non-manifold mesh, repair off", "voxelised volume falls apart",
                                  "pre-processing flag on a 2D region", "fuse tolerance zero",
                                  "voxel resolution too small", "max parts zero"])
def test_bad_mesh_preprocessing(case, tmp_path, capsys):
    far, near = _two_balls(tmp_path / "far.off", 1.0), _two_balls(tmp_path / "near.off", 0.05)
    book = _three_page_book(tmp_path / "book.off")
    sq = tmp_path / "sq.json"
    sq.write_text(json.dumps(SQUARE))
    src, flags, pattern = {
        "separate parts, fusing off": (near, ["--fuse", "off"], "2 separate parts and fusing is off"),
        "parts farther apart than the tolerance": (far, [], "farther apart than the fusing tolerance"),
        "non-manifold mesh, repair off": (book, ["--repair", "off"], "1 non-manifold edge(s)"),
        "voxelised volume falls apart": (far, ["--voxelize", "on"], "falls apart into 2 pieces"),
        "pre-processing flag on a 2D region": (sq, ["--fuse", "off"], "--fuse apply to meshes"),
        "fuse tolerance zero": (near, ["--fuse-tolerance", "0"], "fuse_tolerance must be a positive number"),
        "voxel resolution too small": (near, ["--voxelize", "on", "--voxel-resolution", "4"],
                                       "voxel_resolution must be at least 8"),
        "max parts zero": (near, ["--max-parts", "0"], "max_parts must be a positive integer"),
    }[case]
    out = tmp_path / "res"
    code, _, err = _run(["detect", str(src), "-n", "20", "--out", str(out), *flags], capsys)
    assert code == 2 and pattern in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_largest_part_keeps_the_larger_ball_and_its_vertex_numbers(tmp_path, capsys):
    V1, F1 = icosphere(2)
    src = _off(tmp_path / "two.off", np.r_[V1, 0.5 * V1 + [5.0, 0, 0]], np.r_[F1, F1 + len(V1)])
    out = tmp_path / "res"
    code, _, err = _run(["detect", str(src), "-n", "60", "--out", str(out), "--largest-part"], capsys)
    assert code == 0 and "kept the largest of its 2 separate parts (80.0% of the area)" in err
    doc = json.loads((out / "result.json").read_text())
    assert doc["shape"]["n_faces"] == len(F1) and doc["shape"]["n_vertices"] == 2 * len(V1)
    assert max(doc["samples"]["vertex"]) < len(V1)  # every sample on the unit ball
    # the result's shape is the largest part: render needs the same flag to load it
    assert _run(["render", str(out), "--largest-part"], capsys)[0] == 0
    code, _, err = _run(["render", str(out)], capsys)
    assert code == 2 and "not the one of this result" in err


def test_info_tells_the_pre_processing_a_mesh_would_get(tmp_path, capsys):
    src = _two_balls(tmp_path / "near.off", 0.05)
    code, out, _ = _run(["info", str(src)], capsys)
    prep = json.loads(out)["preparation"]
    assert code == 0 and prep["parts"] == 2 and prep["bridges"] >= 1 and not prep["voxelize"]
    code, out, _ = _run(["info", str(src), "--fuse", "off"], capsys)
    assert code == 0 and "fusing is off" in json.loads(out)["preparation"]["refused"]


def test_fused_mesh_result_records_its_preparation(tmp_path, capsys):
    src = _two_balls(tmp_path / "near.off", 0.05)
    out = tmp_path / "res"
    code, _, err = _run(["detect", str(src), "-n", "120", "--out", str(out)], capsys)
    assert code == 0 and "fused 2 separate parts" in err
    prep = json.loads((out / "result.json").read_text())["diagnostics"]["preparation"]
    assert prep["parts"] == 2 and prep["bridges"] >= 1 and prep["largest_gap"] == pytest.approx(0.05, rel=0.05)
    assert "fused 2 separate parts" in prep["actions"][0]


def test_method_on_a_region_is_refused(tmp_path, capsys):
    src = tmp_path / "sq.json"
    src.write_text(json.dumps(SQUARE))
    code, _, err = _run(["distances", str(src), "--method", "heat", "--out", str(tmp_path / "o.npz")], capsys)
    assert code == 2 and "applies to meshes" in err


def test_internal_error_is_status_1(tmp_path, capsys, monkeypatch):
    import intrinsym.sampling

    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(intrinsym.sampling, "sample_shape", boom)
    src = tmp_path / "sq.json"
    src.write_text(json.dumps(SQUARE))
    code, _, err = _run(["distances", str(src), "--out", str(tmp_path / "o.npz")], capsys)
    assert code == 1 and "internal error" in err and "Traceback" not in err


@pytest.mark.shared_data
@pytest.mark.parametrize("rel, n", [("2d/mpeg7/beetle-2.gif", 200), ("3d/tosca/wolf0.off", 300)])
def test_real_shapes(rel, n, tmp_path, capsys):
    out = tmp_path / "d.npz"
    code, _, err = _run(["distances", str(data_path(rel)), "-n", str(n), "--out", str(out), "-q"], capsys)
    assert code == 0, err
    D = np.load(out)["distances"]
    assert D.shape == (n, n) and np.array_equal(D, D.T) and np.isfinite(D).all()


def _leftovers(parent, out):
    # anything in the output's parent but the output folder itself: a temporary folder left behind
    return sorted(p.name for p in parent.iterdir() if p.name != out.name)


def _complete_or_none(out):
    if not out.exists():
        return "none"
    from intrinsym.outputs.result_json import read_result

    names = sorted(p.name for p in out.iterdir())
    if "result.json" not in names:
        assert names == [], names  # a folder without its result.json holds nothing
        return "none"
    read_result(out)  # loads: both files whole
    assert names == ["result.json", "result.npz"]
    return "complete"


def test_sigterm_during_detection_leaves_nothing(tmp_path, capsys, monkeypatch):
    import os
    import signal

    import intrinsym.pipeline as det

    real = det.scales_and_symmetries

    def killed_midway(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler raises at the next bytecode
        return real(*a, **k)

    monkeypatch.setattr(det, "scales_and_symmetries", killed_midway)
    out = tmp_path / "out"
    before = signal.getsignal(signal.SIGTERM)
    assert main(["demo", "--out", str(out), "-n", "200", "-q", "--no-cache"]) == 143
    err = capsys.readouterr().err
    assert err == "intrinsym: terminated (SIGTERM); no output written\n"
    assert _complete_or_none(out) == "none" and _leftovers(tmp_path, out) == []
    assert signal.getsignal(signal.SIGTERM) is before  # main's handlers were for its own run only


def test_interrupt_while_replacing_a_result_leaves_none(tmp_path, capsys, monkeypatch):
    import intrinsym.outputs.result_json as rj

    out = tmp_path / "out"
    assert main(["demo", "--out", str(out), "-n", "200", "-q", "--no-cache"]) == 0
    real = rj._move_into

    def ctrl_c_after_first(tmp, folder, names):
        real(tmp, folder, names[:1])
        raise KeyboardInterrupt

    monkeypatch.setattr(rj, "_move_into", ctrl_c_after_first)
    assert main(["demo", "--out", str(out), "-n", "200", "-q", "--no-cache", "--seed", "2", "--overwrite"]) == 130
    assert capsys.readouterr().err == "intrinsym: interrupted; no output written\n"
    # the old result.json went first, the new one never came: no result, and no temporary folder
    assert not (out / "result.json").exists() and _leftovers(tmp_path, out) == []


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_killed_run_leaves_a_complete_result_or_none(tmp_path, sig):
    # real signals to a real process, at several points of its run (measured first)
    import signal
    import time

    cmd = [sys.executable, "-m", "intrinsym", "demo", "-n", "400", "-q", "--no-cache", "--out"]
    t = time.perf_counter()
    subprocess.run(cmd + [str(tmp_path / "full")], check=True)
    whole = time.perf_counter() - t
    seen = set()
    for k, share in enumerate((0.1, 0.5, 0.8, 0.95, 1.5)):
        parent = tmp_path / f"run{k}"
        parent.mkdir()
        out = parent / "out"
        proc = subprocess.Popen(cmd + [str(out)], stderr=subprocess.PIPE, text=True)
        time.sleep(share * whole)
        proc.send_signal(getattr(signal, sig))
        try:
            err = proc.communicate(timeout=60)[1]
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            pytest.fail(f"still running 60 s after {sig} at {share} of its run")
        state = _complete_or_none(out)
        assert _leftovers(parent, out) == []
        if proc.returncode == 0:  # finished before the signal came
            assert state == "complete" and err == ""
        elif proc.returncode < 0:
            # the default way: the signal came while the interpreter started
            # or shut down, outside intrinsym's code (README), and the output
            # is untouched or complete
            assert proc.returncode == -getattr(signal, sig)
        else:
            assert proc.returncode == (130 if sig == "SIGINT" else 143), err
            assert len(err.splitlines()) == 1 and "Traceback" not in err
            assert err.endswith("no output written\n" if state == "none" else "result.json is complete\n")
        seen.add(proc.returncode)
    assert seen - {0}, "no run was interrupted"


def test_interrupt_after_writing_says_the_result_is_complete(tmp_path, capsys, monkeypatch):
    import intrinsym.cli.commands as commands

    def ctrl_c(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "summary", ctrl_c)  # printed after the result is in place
    out = tmp_path / "out"
    assert main(["demo", "--out", str(out), "-n", "200", "--no-cache"]) == 130
    assert capsys.readouterr().err.endswith(f"intrinsym: interrupted; {out / 'result.json'} is complete\n")
    assert _complete_or_none(out) == "complete" and _leftovers(tmp_path, out) == []


@pytest.mark.parametrize("method, shape", [("fmm", "ellipsoid"), ("exact", "ellipsoid"), ("fmm", "two fused parts")])
def test_same_result_with_one_or_two_workers(method, shape, tmp_path, capsys):
    # identical result.json apart from the timings: the distances' rows split over 1 or 2
    # workers (threads for fmm, processes for exact), and everything after them; also with the
    # bridge ends of a fused mesh among the rows
    V, F = icosphere(2)
    V = V * [1.0, 0.8, 0.6]  # an ellipsoid: three mirror planes, not a sphere's every rotation
    if shape == "ellipsoid":
        src = _off(tmp_path / "ellipsoid.off", V, F)
    else:
        src = _two_balls(tmp_path / "two.off", 0.05)
    got = []
    for w in ("1", "2"):
        out = tmp_path / f"w{w}"
        code, _, err = _run(["detect", str(src), "--out", str(out), "-n", "150", "--method", method,
                             "--workers", w, "--seed", "4", "--no-cache", "-q"], capsys)
        assert code == 0, err
        d = json.loads((out / "result.json").read_text())
        d.pop("timings_s")
        got.append(d)
    assert got[0] == got[1] and got[0]["scales"]
    assert (got[0]["diagnostics"]["preparation"]["bridges"] > 0) == (shape != "ellipsoid")


def _abort(*args):
    import os

    # a failed C++ assert ends its process with SIGABRT (status 134); _exit ends it
    # the same sudden way, without the faulthandler dump abort() prints under pytest
    os._exit(134)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_crash_of_the_exact_geodesic_code_is_a_one_line_error(workers, tmp_path, capsys, monkeypatch):
    import intrinsym.distances.geodesic3d as g

    monkeypatch.setattr(g, "_worker_init", _abort)  # the workers are forked: they run the patched one
    V, F = icosphere(2)
    src = _off(tmp_path / "sphere.off", V, F)
    out = tmp_path / "d.npz"
    code, _, err = _run(["distances", str(src), "--method", "exact", "-n", "30", "--workers", workers, "--no-cache",
                         "-q", "--out", str(out)], capsys)
    assert code == 2 and err == ("intrinsym: error: the exact geodesic code crashed on this mesh (its worker "
                                 "process died); try --method fmm\n"), err
    assert not out.exists()


def test_destructor_errors_after_a_signal_are_not_printed(monkeypatch):
    import intrinsym.cli as cli

    seen = []
    hook = cli._quiet_after_signal(seen.append)
    monkeypatch.setattr(cli, "_SIGNALLED", [])
    hook("before")  # no signal yet: printed as Python would
    cli._SIGNALLED.append(2)
    hook("after")  # an echo of the interrupt (a half-built object's __del__): not printed
    assert seen == ["before"]


@pytest.mark.parametrize("argv, pattern", [
    (["--processes", "0"], "--processes must be at least 1, got 0"),
    (["--kind", "points"], "invalid choice"),
], ids=["zero processes", "unknown kind"])
def test_bad_warmup_options(argv, pattern, capsys):
    with pytest.raises(SystemExit) if "invalid choice" in pattern else _nullctx() as e:
        code = main(["warmup", *argv])
    err = capsys.readouterr().err
    status = e.value.code if e is not None and hasattr(e, "value") else code
    assert status == 2
    assert pattern in err and len(err.strip().splitlines()) == 1, err


def _figures_mesh(path):
    from intrinsym.shapes.generate import figures_on_base_mesh

    m = figures_on_base_mesh(3)
    return _off(path, np.asarray(m.vertices), np.asarray(m.faces))


def test_segment_detects_then_reuses_the_detection(tmp_path, capsys):
    src = _figures_mesh(tmp_path / "figures.off")
    out = tmp_path / "seg"
    code, stdout, _ = _run(["segment", str(src), "--out", str(out), "-n", "600", "--count", "4"], capsys)
    assert code == 0 and "4 segments (asked 4)" in stdout
    doc = json.loads((out / "result.json").read_text())
    first = doc["timings_s"]
    seg = doc["segmentation"]
    assert seg["count"] == 4 and seg["n_segments"] == 4 and seg["nodes"][0]["parent"] == -1
    assert all(0 <= n["parent"] < len(seg["nodes"]) for n in seg["nodes"][1:])
    arrays = np.load(out / "result.npz")
    assert set(np.unique(arrays["segments"])) == {0, 1, 2, 3}
    assert arrays["segment_levels"].shape == (len(seg["levels"]), len(arrays["segments"]))
    assert len(list((out / "meshes").glob("segments_level_*.ply"))) == len(seg["levels"])
    # again with another count: the detection in the folder is reused, not run again
    code, stdout, _ = _run(["segment", str(src), "--out", str(out), "--count", "6"], capsys)
    doc = json.loads((out / "result.json").read_text())
    assert code == 0 and doc["timings_s"] == first and doc["segmentation"]["count"] == 6
    assert len(np.unique(np.load(out / "result.npz")["segments"])) == doc["segmentation"]["n_segments"] <= 6


@pytest.mark.parametrize("case", ["zero count", "another shape's result"])
def test_bad_segment_options(case, tmp_path, capsys):
    src = _figures_mesh(tmp_path / "figures.off")
    out = tmp_path / "seg"
    if case == "zero count":
        argv, pattern = ["segment", str(src), "--out", str(out), "--count", "0"], "--count must be at least 1, got 0"
    else:
        other = _off(tmp_path / "tet.off", np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]),
                     np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
        assert _run(["segment", str(src), "--out", str(out), "-n", "300", "--count", "3"], capsys)[0] == 0
        before = (out / "result.json").read_text()
        argv, pattern = ["segment", str(other), "--out", str(out)], "the shape is not the one of this result"
    code, _, err = _run(argv, capsys)
    assert code == 2 and pattern in err and len(err.strip().splitlines()) == 1, err
    if case == "zero count":
        assert not out.exists()
    else:
        assert (out / "result.json").read_text() == before  # nothing written over it
