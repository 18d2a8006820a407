"""The warmup compiles, in parallel processes, every kernel a 2D and a 3D run use (issue 19).

The slow tests run in subprocesses on a numba cache of their own, empty at the start, so that what
they see is a fresh install's: the warmup (or a first run compiling with a helper ahead of it) and
then a run that a listener of numba's compile events watches.
"""

import json
import os
import subprocess
import sys

import pytest

from intrinsym.warmup import KINDS, _signature, kernels, shares

# a detection whose compiles of intrinsym's kernels are counted (numba's event API)
WATCH = r"""
import json, sys, tempfile
from numba.core import event
compiled = []
class Watch(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        if f.__module__.startswith("intrinsym"):
            compiled.append(f"{f.__module__}.{f.__name__}")
    def on_end(self, ev):
        pass
event.register("numba:compile", Watch())
from intrinsym import detect
from intrinsym.outputs import write_result
from intrinsym.shapes.generate import figures_on_base, figures_on_base_mesh
from intrinsym.warmup import compiled as is_compiled
kind = sys.argv[1]
shape = figures_on_base(3) if kind == "region2d" else figures_on_base_mesh()
before = is_compiled(kind)
# 1,000 samples in 3D: more pairs than the SSM's cap, as at the default 3,000
result = detect(shape, rng=1, cache=False, **({} if kind == "region2d" else {"n_samples": 1000}))
with tempfile.TemporaryDirectory() as folder:
    write_result(result, folder, shape=shape)
print(json.dumps({"compiled_before": before, "compiles": sorted(set(compiled))}))
"""


def _env(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), INTRINSYM_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("INTRINSYM_WARMUP", None)
    return env


def _watch(kind, env):
    out = subprocess.run([sys.executable, "-c", WATCH, kind], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_after_the_warmup_no_run_compiles(tmp_path):
    env = _env(tmp_path)
    # an empty cache is seen as one: without this the first run would not know to warm up
    probe = [sys.executable, "-c", "from intrinsym.warmup import compiled; print(compiled('region2d'), compiled('mesh'))"]
    assert subprocess.run(probe, env=env, capture_output=True, text=True, check=True).stdout.split() == ["False", "False"]
    done = subprocess.run([sys.executable, "-m", "intrinsym", "warmup", "--processes", "2"], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert f"compiled {len(kernels())} kernels in 2 processes" in done.stdout, done.stdout
    for kind in ("region2d", "mesh"):
        seen = _watch(kind, env)
        assert seen["compiled_before"] is True, kind
        assert seen["compiles"] == [], (kind, seen["compiles"])


@pytest.mark.slow
def test_a_first_run_compiles_ahead_and_says_so_in_one_line(tmp_path):
    env = _env(tmp_path)
    out = tmp_path / "demo"
    first = subprocess.run([sys.executable, "-m", "intrinsym", "demo", "--out", str(out), "--samples", "200"],
                           env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    said = [line for line in first.stderr.splitlines() if "compiling the numba kernels once" in line]
    assert len(said) == 1 and said[0].startswith("intrinsym: first run:"), first.stderr
    assert (out / "result.json").is_file()
    # the second run finds them compiled: no such line, and nothing compiled in a 2D detection
    again = subprocess.run([sys.executable, "-m", "intrinsym", "demo", "--out", str(out), "--overwrite",
                            "--samples", "200"], env=env, capture_output=True, text=True)
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr
    assert _watch("region2d", env)["compiles"] == []


def test_each_kernel_meets_one_kind_of_distance_matrix():
    # a run hands its kernels the read-only matrix of the whole shape and the parts' own sub-matrices
    # (maps.sub_distances): a writable one as well would compile and load every such kernel twice
    for kind in KINDS:
        seen = {}
        for name, args, _ in kernels((kind,)):
            key = (name, tuple(a.replace("True, aligned", "False, aligned") for a in args))
            assert key not in seen, f"{name} compiled for a writable and a read-only array"
            seen[key] = args


def test_the_kernel_list_names_kernels_and_types_that_exist():
    import importlib

    from numba.core.registry import CPUDispatcher

    for kind in KINDS:
        entries = kernels((kind,))
        assert len(entries) >= 20, kind  # a run reaches dozens; an empty or cut list warms nothing
        for name, args, seconds in entries:
            module, function = name.split(":")
            dispatcher = getattr(importlib.import_module(f"intrinsym.{module}"), function)
            assert isinstance(dispatcher, CPUDispatcher), name
            signature = _signature(args)
            assert len(signature) == dispatcher.py_func.__code__.co_argcount, name
            assert [repr(t) for t in signature] == args, name
            assert seconds > 0


def test_the_shares_hold_every_kernel_once_and_about_equal_seconds():
    entries = kernels()
    for n in (1, 2, 3, 5):
        parts = shares(entries, n)
        assert len(parts) == n
        assert sorted(map(repr, (e for part in parts for e in part))) == sorted(map(repr, entries))
        loads = [sum(e[2] for e in part) for part in parts]
        # longest first to the least loaded: no share exceeds the mean by more than one kernel
        assert max(loads) <= sum(loads) / n + max(e[2] for e in entries) + 1e-9, (n, loads)
