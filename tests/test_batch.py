"""Collections on Dask (intrinsym batch, detect_many): real LocalClusters of 2 worker processes, results
equal to detect's, a bad file recorded, a worker killed mid-batch, Ctrl-C, resume and nothing to do."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from intrinsym import BatchError, InputError, detect_many  # noqa: E402
from intrinsym.batch import BatchRun, BatchSettings, Item, ShapeRecord, expand_inputs, plan_items, task_error  # noqa: E402
from intrinsym.batch.driver import _Cluster  # noqa: E402
from intrinsym.cli import main  # noqa: E402
from intrinsym.outputs.summary import write_summary  # noqa: E402
from intrinsym.pipeline import detect  # noqa: E402
from intrinsym.shapes import load_shape  # noqa: E402

N = 150  # samples: small shapes, a few tenths of a second each


def _shapes(folder: Path) -> list[Path]:
    """Three 2D scenes (polygon files) and a small mesh (OFF), each with symmetries by construction."""
    import trimesh

    from intrinsym.shapes.generate import figures_on_base, figures_on_base_mesh
    from intrinsym.shapes.region_io import save_region2d

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, (n, spacing) in enumerate([(2, 24.0), (3, 24.0), (2, 30.0)]):
        save_region2d(figures_on_base(n, spacing=spacing), folder / f"figures{k}.json")
        paths.append(folder / f"figures{k}.json")
    m = figures_on_base_mesh(2, voxel=1.2)
    trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.faces), process=False).export(folder / "mesh.off")
    paths.append(folder / "mesh.off")
    return paths


@pytest.fixture(scope="module")
def shapes(tmp_path_factory):
    return _shapes(tmp_path_factory.mktemp("shapes"))


@pytest.fixture(scope="module")
def references(shapes):
    """detect() in this process, as `intrinsym detect` runs it (it also compiles the kernels into numba's
    cache, so that the workers load them instead of each compiling them)."""
    return {p.stem: detect(load_shape(p), n_samples=N, rng=0, cache=False) for p in shapes}


def _without_timings(doc: dict) -> dict:
    doc = dict(doc)
    doc.pop("timings_s")
    return doc


def _state(folder: Path) -> dict:
    """Every file under ``folder`` with its modification time and bytes (what a rerun must not touch)."""
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_batch_matches_detect_records_a_bad_file_and_resumes(shapes, references, tmp_path, capsys):
    from intrinsym.outputs import result_to_json

    bad = tmp_path / "in" / "broken.json"
    bad.parent.mkdir()
    bad.write_text("{not json")
    out = tmp_path / "out"
    argv = ["batch", *map(str, shapes), str(bad), "--out", str(out), "-n", str(N), "--workers", "2",
            "--no-cache", "--dashboard", ":0"]
    code = main(argv)
    stdout, stderr = capsys.readouterr()
    assert code == 3, stderr  # some shape failed
    assert "local cluster of 2 worker processes x 1 thread" in stderr and "dashboard: http://" in stderr
    summary = json.loads((out / "summary.json").read_text())
    by_name = {s["name"]: s for s in summary["shapes"]}
    assert summary["counts"] == {"ok": 4, "error": 1, "skipped": 0, "interrupted": 0}
    assert by_name["broken"]["status"] == "error" and "not valid JSON" in by_name["broken"]["error"]
    assert not (out / "broken").exists()  # a failed shape leaves no folder
    for stem, ref in references.items():
        doc = json.loads((out / stem / "result.json").read_text())
        # result for result, timings aside: the worker ran detect with 1 thread, this process with 2
        assert _without_timings(doc) == _without_timings(result_to_json(ref))
        row = by_name[stem]
        assert row["status"] == "ok" and row["scales"] == len(ref.scales) == len(doc["scales"])
        assert row["symmetries"] == sum(not s.void for sc in ref.scales for s in sc.symmetries)
        assert set(row["timings"]) >= {"distances", "voting", "total"} and row["worker"].startswith("tcp://")
    assert (out / "mesh" / "meshes").is_dir()  # written as `intrinsym detect` writes a mesh's result
    csv = (out / "summary.csv").read_text().splitlines()
    assert csv[0].startswith("shape,input,status,kind,samples,scales,symmetries,distances_s,")
    assert len(csv) == 6 and sum(",error," in line for line in csv) == 1
    index = (out / "index.html").read_text()
    assert all(f'href="{stem}/result.json"' in index for stem in references)
    assert "5 shapes" in stdout and "4 ok, 1 error" in stdout

    # the same command again: the four complete shapes are skipped, untouched; the broken one is retried
    before = {stem: _state(out / stem) for stem in references}
    assert main(argv) == 3
    stdout, stderr = capsys.readouterr()
    assert "running 1 shape" in stderr and "(4 complete from an earlier run)" in stderr
    assert {stem: _state(out / stem) for stem in references} == before
    assert json.loads((out / "summary.json").read_text())["counts"] == {"ok": 0, "error": 1, "skipped": 4,
                                                                        "interrupted": 0}
    # without the broken file nothing is left to do: no cluster, no file written
    t = time.perf_counter()
    everything = _state(out)
    assert main(argv[:1] + [str(p) for p in shapes] + argv[1 + len(shapes) + 1:]) == 0
    stdout, stderr = capsys.readouterr()
    assert stdout.startswith("nothing to do: all 4 shapes") and stderr == ""
    assert _state(out) == everything and time.perf_counter() - t < 5

    # other settings: every shape is redone with them
    assert main(argv[:1] + [str(shapes[0]), "--out", str(out), "-n", str(N), "--seed", "1", "--workers", "2",
                            "--no-cache", "--dashboard", ":0", "-q"]) == 0
    capsys.readouterr()
    doc = json.loads((out / shapes[0].stem / "result.json").read_text())
    again = result_to_json(detect(load_shape(shapes[0]), n_samples=N, rng=1, cache=False))
    assert _without_timings(doc) == _without_timings(again)
    assert doc["samples"] != json.loads(json.dumps(result_to_json(references[shapes[0].stem])["samples"]))


def _worker_pids(batch_pid: int) -> list[int]:
    """The worker processes of a LocalCluster started by ``batch_pid`` (spawned children, not the
    resource tracker)."""
    import psutil

    pids = []
    for child in psutil.Process(batch_pid).children(recursive=True):
        try:
            cmd = " ".join(child.cmdline())
        except psutil.Error:
            continue
        if "spawn_main" in cmd and "resource_tracker" not in cmd:
            pids.append(child.pid)
    return pids


def _complete(out: Path) -> list[str]:
    return sorted(p.parent.name for p in out.glob("[!.]*/batch.json") if (p.parent / "result.json").is_file())


def _start_batch(inputs, out: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, INTRINSYM_WARMUP="0")
    return subprocess.Popen([sys.executable, "-m", "intrinsym", "batch", *map(str, inputs), "--out", str(out),
                             "-n", "400", "--workers", "2", "--dashboard", ":0", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(condition, proc, seconds: float = 120.0):
    deadline = time.monotonic() + seconds
    while not condition():
        if proc.poll() is not None:
            raise AssertionError(f"batch ended early ({proc.returncode}): {proc.communicate()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("timed out")
        time.sleep(0.05)


def _many(shapes, folder: Path, copies: int) -> list[Path]:
    """``copies`` files of each 2D scene (copies are distinct shapes to the batch: their own names)."""
    folder.mkdir(exist_ok=True)
    out = []
    for k in range(copies):
        for p in shapes[:3]:
            q = folder / f"{p.stem}_{k}.json"
            q.write_bytes(p.read_bytes())
            out.append(q)
    return out


def test_a_killed_worker_loses_nothing_complete_and_a_rerun_completes(shapes, references, tmp_path):
    inputs = _many(shapes, tmp_path / "in", 3)
    out = tmp_path / "out"
    proc = _start_batch(inputs, out)
    _wait_for(lambda: len(_complete(out)) >= 2 and len(_worker_pids(proc.pid)) == 2, proc)
    done_before = {name: _state(out / name) for name in _complete(out)}
    victim = _worker_pids(proc.pid)[0]
    os.kill(victim, signal.SIGKILL)  # a real process kill, mid-batch
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode in (0, 3), stderr
    import psutil

    assert not psutil.pid_exists(victim) or psutil.Process(victim).status() == psutil.STATUS_ZOMBIE
    # what was complete before the kill is untouched, and every shape is recorded
    assert {name: _state(out / name) for name in done_before} == done_before
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["shapes"]) == len(inputs)
    for row in summary["shapes"]:
        assert row["status"] == "ok" or "worker died" in row["error"], row
    assert not list(out.glob(".*.tmp"))  # the killed write's temporary folder is gone
    # a rerun completes the batch, redoing nothing that was complete
    rerun = _start_batch(inputs, out)
    stdout, stderr = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, stderr
    assert len(_complete(out)) == len(inputs)
    assert {name: _state(out / name) for name in done_before} == done_before
    # copies of one file: the same result, whichever worker ran them and however often
    for stem in ("figures0", "figures1", "figures2"):
        docs = [json.loads((out / f"{stem}_{k}" / "result.json").read_text()) for k in range(3)]
        assert docs[0]["scales"] == docs[1]["scales"] == docs[2]["scales"] and docs[0]["scales"]


def test_ctrl_c_keeps_the_finished_shapes_and_a_rerun_does_the_rest(shapes, references, tmp_path):
    inputs = _many(shapes, tmp_path / "in", 4)
    out = tmp_path / "out"
    proc = _start_batch(inputs, out)
    _wait_for(lambda: len(_complete(out)) >= 1, proc)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == (f"intrinsym: interrupted; the shapes finished in {out} are "
                                               "complete; run it again for the rest")
    finished = _complete(out)
    summary = json.loads((out / "summary.json").read_text())
    statuses = {row["name"]: row["status"] for row in summary["shapes"]}
    assert {n for n, s in statuses.items() if s == "ok"} == set(finished)
    assert set(statuses.values()) <= {"ok", "interrupted"} and "interrupted" in statuses.values()
    assert not list(out.glob(".*.tmp"))
    before = {name: _state(out / name) for name in finished}
    rerun = _start_batch(inputs, out, "-q")
    rerun.communicate(timeout=300)
    assert rerun.returncode == 0
    assert len(_complete(out)) == len(inputs)
    assert {name: _state(out / name) for name in finished} == before


@pytest.fixture(scope="module")
def client(references):
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0",
                                       silence_logs=40)
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def test_detect_many_returns_results_in_order(shapes, references, client):
    from intrinsym.outputs import result_to_json

    results = detect_many(shapes[::-1], client, n_samples=N, cache=False)
    for path, result in zip(shapes[::-1], results):
        assert _without_timings(result_to_json(result)) == _without_timings(result_to_json(references[path.stem]))


def test_detect_many_errors(shapes, references, client, tmp_path):
    bad = tmp_path / "bad.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")  # a truncated file
    with pytest.raises(BatchError) as e:
        detect_many([shapes[0], bad], client, n_samples=N, cache=False)
    assert list(e.value.errors) == [str(bad)] and e.value.results[1] is None
    assert e.value.results[0].shape == references[shapes[0].stem].shape
    got = detect_many([bad, shapes[0]], client, n_samples=N, cache=False, errors="return")
    assert isinstance(got[0], str) and str(bad) in got[0] and got[1].shape == references[shapes[0].stem].shape
    # with a folder, the folders written are returned (as `intrinsym batch` writes them)
    folders = detect_many(shapes[:2], client, out=tmp_path / "out", n_samples=N, cache=False)
    assert folders == [tmp_path / "out" / p.stem for p in shapes[:2]]
    assert all((f / "result.json").is_file() and (f / "batch.json").is_file() for f in folders)


@pytest.mark.parametrize("kwargs, message", [
    pytest.param(dict(errors="ignore"), "errors must be 'raise' or 'return'", id="errors"),
    pytest.param(dict(rng=np.random.default_rng(0)), "rng must be an integer seed", id="rng not a seed"),
    pytest.param(dict(n_samples=0), "n_samples must be a positive integer", id="n_samples 0"),
    pytest.param(dict(eps_d=-1.0), "eps_d must be a positive number", id="bad parameter"),
    pytest.param(dict(no_such_parameter=1), "unknown parameter(s) no_such_parameter", id="unknown parameter"),
])
def test_detect_many_checks_its_arguments_before_any_task(shapes, kwargs, message):
    # no client: an error here comes before a cluster would start
    with pytest.raises(InputError) as e:
        detect_many(shapes[:1], **kwargs)
    assert message in str(e.value)


def test_inputs_folders_globs_and_lists(tmp_path):
    for rel in ("a/x.off", "a/b/y.png", "a/b/z.txt", "a/.hidden/w.off", "c/x.off", "c/x.json"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    listing = tmp_path / "list.txt"
    listing.write_text("# shapes\nc/x.off\n\n" + str(tmp_path / "a" / "x.off") + "\n")
    got = expand_inputs([tmp_path / "a", str(tmp_path / "c" / "*.json"), listing, tmp_path / "missing.off"])
    rel = [str(p.relative_to(tmp_path)) if p.is_absolute() else str(p) for p in got]
    # the folder's shape files sorted, hidden folders and non-shape files left out; duplicates once
    assert rel == ["a/b/y.png", "a/x.off", "c/x.json", "c/x.off", "missing.off"]
    assert [i.name for i in plan_items(got)] == ["y", "a-x", "x-json", "x-off", "missing"]
    with pytest.raises(InputError, match="no file matches"):
        expand_inputs([str(tmp_path / "*.nothing")])
    # the output folder inside an input folder: its result.json and summary.csv are no inputs
    (tmp_path / "a" / "runs" / "x").mkdir(parents=True)
    (tmp_path / "a" / "runs" / "x" / "result.json").write_text("{}")
    (tmp_path / "a" / "runs" / "summary.csv").write_text("")
    assert expand_inputs([tmp_path / "a"], exclude=tmp_path / "a" / "runs") == [tmp_path / "a" / "b" / "y.png",
                                                                                 tmp_path / "a" / "x.off"]
    (tmp_path / "none").mkdir()
    with pytest.raises(InputError, match="a folder with no shape file"):
        expand_inputs([tmp_path / "none"])
    (tmp_path / "empty.lst").write_text("# nothing\n")
    with pytest.raises(InputError, match="the list names no file"):
        expand_inputs([tmp_path / "empty.lst"])


def test_names_unique_by_parent_folders_then_extension(tmp_path):
    paths = [tmp_path / "tosca" / "cat0.off", tmp_path / "scape" / "cat0.off", tmp_path / "tosca" / "cat0.ply",
             tmp_path / "dog.off"]
    assert [i.name for i in plan_items(paths)] == ["cat0-off", "scape-cat0", "cat0-ply", "dog"]


def test_task_errors_are_one_line():
    from distributed.scheduler import KilledWorker

    assert task_error(InputError("x.off: no such file")) == "x.off: no such file"
    assert task_error(MemoryError()) == "out of memory; try fewer samples"
    assert "worker died" in task_error(KilledWorker("task", "worker", 1))
    assert task_error(ValueError("boom")) == "internal error: ValueError: boom"


def test_summary_files(tmp_path):
    (tmp_path / "a" / "figures").mkdir(parents=True)
    (tmp_path / "a" / "figures" / "overview.png").write_bytes(b"")
    (tmp_path / "a" / "report.html").write_text("")
    run = BatchRun(records=(
        ShapeRecord(name="a", input="a.off", status="ok", kind="mesh", samples=10, scales=2, symmetries=3,
                    timings={"voting": 1.0, "distances": 2.0, "total": 3.5}, seconds=4.0, worker="tcp://w"),
        ShapeRecord(name="b", input="b.off", status="error", error="b.off: <bad> & worse"),
    ), seconds=5.0, cluster="local cluster", dashboard="")
    write_summary(run, tmp_path)
    lines = (tmp_path / "summary.csv").read_text().splitlines()
    assert lines[0] == ("shape,input,status,kind,samples,scales,symmetries,distances_s,voting_s,total_s,"
                        "seconds,worker,error")
    assert lines[1] == "a,a.off,ok,mesh,10,2,3,2.0,1.0,3.5,4.0,tcp://w,"
    assert lines[2] == "b,b.off,error,,0,0,0,,,,0.0,,b.off: <bad> & worse"
    index = (tmp_path / "index.html").read_text()
    assert 'href="a/report.html"' in index and 'src="a/figures/overview.png"' in index
    assert "b.off: &lt;bad&gt; &amp; worse" in index and 'href="b/' not in index
    assert json.loads((tmp_path / "summary.json").read_text())["counts"]["error"] == 1
    assert not list(tmp_path.glob(".*.tmp"))


def test_without_dask_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(InputError, match=r"pip install 'intrinsym\[dask\]'"):
        _Cluster()


def test_a_shape_too_large_for_its_worker_is_refused_with_the_numbers(shapes, references, tmp_path, capsys):
    out = tmp_path / "out"
    # 5,000 samples need about 0.5 + 3 x 0.2 GB: more than 90% of a 1 GB worker
    code = main(["batch", str(shapes[0]), "--out", str(out), "-n", "5000", "--workers", "1", "--memory-limit", "1GB",
                 "--dashboard", "none", "-q"])
    capsys.readouterr()
    assert code == 3
    row = json.loads((out / "summary.json").read_text())["shapes"][0]
    assert row["status"] == "error" and row["error"] == (
        "detection with 5000 samples needs about 1.1 GB of memory (3 n x n matrices), 0.9 GB are available "
        "(90% of this Dask worker's memory limit); use fewer samples")


def test_memory_cap_bounds_what_is_available():
    from intrinsym._resources import available_bytes, check_memory, memory_cap

    with memory_cap(1e9, "a test's limit"):
        assert available_bytes() <= 1e9
        check_memory(1000, 3, "detection")  # 0.5 + 0.024 GB fit
        with pytest.raises(InputError, match=r"needs about 1\.1 GB .* 1\.0 GB are available \(a test's limit\)"):
            check_memory(5000, 3, "detection")
    check_memory(5000, 3, "detection")  # the cap is gone after the block (these machines have 24 GB)


@pytest.mark.parametrize("extra, message", [
    pytest.param(["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
                 "--workers and --memory-limit size a local cluster", id="workers with a scheduler"),
    pytest.param(["--memory-limit", "4GB", "--scheduler", "tcp://127.0.0.1:1"],
                 "--workers and --memory-limit size a local", id="memory limit with a scheduler"),
    pytest.param(["--memory-limit", "lots"], "--memory-limit must be a size such as 4GB", id="memory limit text"),
    pytest.param(["--memory-limit=-1GB"], "--memory-limit must be a size such as 4GB", id="memory limit negative"),
    pytest.param(["--scheduler", "tcp://127.0.0.1:1"], "--scheduler tcp://127.0.0.1:1: cannot connect",
                 id="no scheduler there"),
    pytest.param(["--eps-d", "-1"], "eps_d must be a positive number", id="bad parameter"),
    pytest.param(["--seed", "-1"], "--seed must be non-negative", id="negative seed"),
])
def test_batch_bad_options_one_line(shapes, tmp_path, capsys, extra, message):
    code = main(["batch", str(shapes[0]), "--out", str(tmp_path / "out"), *extra])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.parametrize("argv, message", [
    pytest.param(["{shape}", "--out", "{tmp}/file"], "exists and is not a folder", id="out is a file"),
    pytest.param(["{tmp}/*.nothing", "--out", "{tmp}/o"], "no file matches", id="glob matches nothing"),
    pytest.param(["{tmp}/empty", "--out", "{tmp}/o"], "a folder with no shape file", id="folder without shapes"),
    pytest.param(["{tmp}/empty.lst", "--out", "{tmp}/o"], "the list names no file", id="empty list"),
    pytest.param(["{tmp}/o", "--out", "{tmp}/o"], "every input lies in the output folder", id="inputs only in out"),
    pytest.param(["{shape}", "--out", "{tmp}/no/o"], "parent", id="out's parent missing"),
    pytest.param(["{shape}", "--out", "{tmp}/o", "--workers", "0"], "--workers must be at least 1", id="workers 0"),
])
def test_batch_bad_inputs_one_line(shapes, tmp_path, capsys, argv, message):
    (tmp_path / "file").write_text("")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty.lst").write_text("# nothing\n")
    (tmp_path / "o" / "x").mkdir(parents=True)
    (tmp_path / "o" / "x" / "result.json").write_text("{}")
    code = main(["batch", *(a.format(shape=shapes[0], tmp=tmp_path) for a in argv)])
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_settings_are_checked_before_running():
    with pytest.raises(InputError, match="the seed must be a non-negative integer"):
        BatchSettings(seed=-1).check()
    with pytest.raises(InputError, match="scm_coverage must be a fraction"):
        BatchSettings(parameters={"scm_coverage": 2.0}).check()
    assert Item(name="a", path=Path("a.off")).name == "a"
