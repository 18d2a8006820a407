"""Compile the numba kernels once, ahead of a first run, on every core.

A fresh install has no compiled kernels: a first run would compile the ~40 it uses one after the
other (numba compiles under one lock per process), 35-45 s of the first ``intrinsym demo`` on the
benchmark machine (issue 19). :func:`warmup` compiles them in parallel instead, the calling
process and ``processes - 1`` others each taking a share, and numba's on-disk cache
(``cache=True`` on every kernel) keeps the result for later runs and processes.

What to compile is a list, ``_kernels.json`` beside this module: each kernel a run of a kind calls
from Python, with the argument types of that call and the seconds its compiling took (nested
kernels are compiled with their callers). The shares are balanced by those seconds (longest
first, each to the least loaded process). :func:`record` writes the list from runs that reach
every kernel of a 2D or a 3D run, in a fresh cache (``python -m intrinsym.warmup --record``,
after a kernel or its call changes):

- the stages: voting, scales, clustering, symmetries, the compaction and the outputs, on the demo
  shape's (or the demo mesh's) samples with *Euclidean* distances (only the kernels' types matter
  here, and they are those of a real run: a read-only float64 matrix);
- the intrinsic distances (inner distances of the demo shape; fast marching on the demo mesh).

``tests/test_warmup.py`` checks that after the warmup a 2D and a 3D detection compile nothing, so
a list that falls behind the code fails there.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

#: samples of the warmup jobs: enough for every stage to find something to work on
WARM_SAMPLES = 150

KINDS = ("region2d", "mesh")


def _demo_shape(kind: str):
    """The shape a kind's kernels are compiled on (``kind``: a name of :data:`KINDS`, as result.json's)."""
    from .shapes.generate import figures_on_base, figures_on_base_mesh

    return {"region2d": lambda: figures_on_base(3), "mesh": figures_on_base_mesh}[kind]()


def _stages(kind: str) -> None:
    """Every stage after the distances, and the outputs, on Euclidean distances of the demo samples."""
    import numpy as np
    from scipy.spatial.distance import cdist

    from .distances import DistanceMatrix
    from .outputs import write_result
    from .parameters import KIND_DEFAULTS
    from .pipeline import detect_on_distances
    from .sampling import sample_shape

    shape = _demo_shape(kind)
    gen = np.random.default_rng(0)
    samples = sample_shape(shape, WARM_SAMPLES, rng=gen)
    positions = np.asarray(samples.positions, np.float64)
    D = np.ascontiguousarray(cdist(positions, positions))
    dist = DistanceMatrix(matrix=D, method="euclidean", diameter=float(D.max()), seconds=0.0)
    cap = KIND_DEFAULTS[kind]["ssm_max_pairs"]
    # the cap's path (the SSM of a subset, the rest by nearest profile), as at 3,000 samples
    extra = {"ssm_max_pairs": 100} if cap else {}
    result = detect_on_distances(shape, samples, dist, rng=gen, **extra)
    with tempfile.TemporaryDirectory(prefix="intrinsym-warmup-") as folder:
        write_result(result, folder, shape=shape)
    _branches()


def _branches() -> None:
    """Kernels on paths that depend on the data more than a small run shows."""
    import numpy as np

    from .clustering.eigen import _sparse_if_worth_it

    _sparse_if_worth_it(np.eye(4))  # a sparse Laplacian (most affinities underflow on large runs)


def _distances(kind: str) -> None:
    """The intrinsic distances of the demo shape (2D) or mesh (3D, the default method)."""
    from .distances import intrinsic_distances
    from .sampling import sample_shape

    shape = _demo_shape(kind)
    samples = sample_shape(shape, WARM_SAMPLES, rng=0)
    intrinsic_distances(shape, samples, cache=False, workers=1)


#: the list :func:`warmup` compiles (:func:`record` writes it)
KERNELS = Path(__file__).with_name("_kernels.json")


def _record_kind(kind: str) -> list:
    """The kernels a run on a shape of ``kind`` compiles, with their argument types and seconds
    (in a process whose numba cache is empty)."""
    from numba.core import event

    from ._log import set_progress

    set_progress(False)
    logging.getLogger("intrinsym").setLevel(logging.ERROR)
    seen, stack = [], []

    class Watch(event.Listener):
        def on_start(self, ev):
            stack.append(time.perf_counter())

        def on_end(self, ev):
            seconds = time.perf_counter() - stack.pop()
            f = ev.data["dispatcher"].py_func
            if not stack and f.__module__.startswith("intrinsym."):  # nested ones compile with their callers
                seen.append([f"{f.__module__[len('intrinsym.'):]}:{f.__name__}",
                             [repr(t) for t in ev.data["args"]], round(seconds, 2)])

    event.register("numba:compile", Watch())
    _distances(kind)  # in a run's order: the distances, then the stages
    _stages(kind)
    return seen


def record(path=KERNELS) -> dict:
    """Write the kernel list (:data:`KERNELS`) from one fresh-cache process per kind; returns it."""
    listing = {}
    for kind in KINDS:
        with tempfile.TemporaryDirectory(prefix="intrinsym-record-") as cache:
            os.environ["NUMBA_CACHE_DIR"] = cache  # read by the spawned process at its numba import
            try:
                with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
                    listing[kind] = pool.submit(_record_kind, kind).result()
            finally:
                del os.environ["NUMBA_CACHE_DIR"]
    rows = {kind: ",\n".join("  " + json.dumps(entry) for entry in entries) for kind, entries in listing.items()}
    Path(path).write_text("{\n" + ",\n".join(f' "{kind}": [\n{text}\n ]' for kind, text in rows.items()) + "\n}\n")
    return listing


def kernels(kinds=KINDS) -> list:
    """The (kernel, argument types, seconds) entries of runs on shapes of ``kinds``, each once, in
    the order a run compiles them (the first kind's run first)."""
    listing = json.loads(KERNELS.read_text())
    merged = {}
    for kind in kinds:
        for name, args, seconds in listing[kind]:
            key = (name, tuple(args))
            merged[key] = max(seconds, merged.get(key, 0.0))
    return [(name, list(args), seconds) for (name, args), seconds in merged.items()]


def shares(entries: list, processes: int) -> list:
    """``entries`` split into ``processes`` lists of about equal seconds (longest first, each to the
    least loaded list)."""
    bins = [[] for _ in range(max(1, processes))]
    load = [0.0] * len(bins)
    for entry in sorted(entries, key=lambda e: -e[2]):
        k = load.index(min(load))
        bins[k].append(entry)
        load[k] += entry[2]
    return bins


def _signature(args: list) -> tuple:
    from numba.core import types

    names = dict(vars(types), bool=types.boolean)
    return tuple(eval(text, {"__builtins__": {}}, names) for text in args)  # noqa: S307 - our own list


def _dispatcher(name: str):
    """The numba dispatcher a list entry names (``"module:function"`` under intrinsym)."""
    import importlib

    module, function = name.split(":")
    return getattr(importlib.import_module(f"intrinsym.{module}"), function)


def _compile(entries: list) -> float:
    """Compile each entry's kernel for its argument types (into numba's cache); returns the seconds."""
    t = time.perf_counter()
    for name, args, _ in entries:
        _dispatcher(name).compile(_signature(args))
    return time.perf_counter() - t


def process_count(kinds=KINDS, processes: int | None = None) -> int:
    """The processes :func:`warmup` uses: ``processes`` (default: the cores), at most one a kernel."""
    return max(1, min(processes or os.cpu_count() or 1, len(kernels(tuple(kinds)))))


def warmup(kinds=KINDS, processes: int | None = None) -> dict:
    """Compile the kernels a run on shapes of ``kinds`` uses, in ``processes`` processes (default:
    the cores): this one and ``processes - 1`` others, each a share.

    Returns ``{"kernels": count, "processes": [seconds of each], "total": seconds}``. An error in a
    share is raised here: a kernel that does not compile would fail the real run too.
    """
    entries = kernels(tuple(kinds))
    n = process_count(kinds, processes)
    parts = shares(entries, n)
    t = time.perf_counter()
    if n == 1:
        seconds = [_compile(parts[0])]
    else:
        # spawn: a fork of a process that has started numba's threads may hang
        with ProcessPoolExecutor(max_workers=n - 1, mp_context=multiprocessing.get_context("spawn")) as pool:
            others = [pool.submit(_compile, part) for part in parts[1:]]
            seconds = [_compile(parts[0])] + [f.result() for f in others]
    return {"kernels": len(entries), "processes": seconds, "total": time.perf_counter() - t}


#: the processes compiling ahead of this process's run (:func:`compile_ahead`)
_AHEAD: list = []


def _compile_behind_a_run(entries: list) -> None:
    """:func:`_compile` in a helper process: Ctrl-C is the run's to handle (it stops us), and a kernel
    that fails here is the run's to report (it compiles what it reaches itself)."""
    import signal
    import sys

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        _compile(entries)
    except Exception:  # noqa: BLE001 - see the docstring
        sys.exit(1)


def compile_ahead(kind: str, processes: int | None = None) -> int:
    """Start compiling the kernels of a run on a shape of ``kind`` in ``processes - 1`` other
    processes (default: the cores), from the last one a run reaches backwards, while the run
    compiles what it reaches first itself; :func:`finish_ahead` waits for them. Returns how many
    it started (none on one core).

    The run and the helpers meet about halfway: each kernel is compiled by whichever gets to it
    first and found in numba's cache by the other (a dispatcher looks there before compiling).
    """
    entries = kernels((kind,))[::-1]
    n = max(0, min((processes or os.cpu_count() or 1) - 1, len(entries)))
    context = multiprocessing.get_context("spawn")  # a fork of a process with numba's threads may hang
    for i in range(n):
        helper = context.Process(target=_compile_behind_a_run, args=(entries[i::n],), daemon=True)
        helper.start()
        _AHEAD.append((kind, helper))
    return n


def finish_ahead(cancel: bool = False) -> None:
    """Wait for the processes :func:`compile_ahead` started, so that numba's cache holds every kernel
    for the next run (``cancel``: stop them instead, as a run that failed or was interrupted does)."""
    log = logging.getLogger(__name__)
    kinds = set()
    while _AHEAD:
        kind, helper = _AHEAD.pop()
        kinds.add(kind)
        if cancel:
            helper.terminate()
        helper.join()
        if helper.exitcode and not cancel:
            log.warning("the process compiling kernels ahead of the run failed (exit %s); the run compiled "
                        "what it needed itself", helper.exitcode)
    if not cancel and any(not compiled(kind) for kind in kinds):
        log.warning("numba's cache did not keep the compiled kernels (is its folder writable? "
                    "NUMBA_CACHE_DIR sets it): every run compiles them again")


def compiled(kind: str) -> bool:
    """Whether numba's cache holds code for every kernel of the list of a run on a shape of ``kind``
    (False when the cache cannot be read)."""
    import numba

    if numba.config.DISABLE_JIT:
        return True  # nothing is compiled, nothing to wait for
    for name in dict.fromkeys(entry[0] for entry in kernels((kind,))):
        try:
            index = _dispatcher(name)._cache._cache_file._load_index()  # {} when absent or stale
        except Exception:  # noqa: BLE001 - numba's private cache API moved: assume cold
            return False
        if not index:
            return False
    return True


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python -m intrinsym.warmup --record   (writes intrinsym/_kernels.json)")
    for kind, entries in record().items():
        print(f"{kind}: {len(entries)} kernels, {sum(e[2] for e in entries):.0f} s compiling in one process")
