"""Collections of shapes: one detection per shape, as tasks on Dask.distributed.

``intrinsym batch`` and :func:`detect_many` run :func:`intrinsym.detect` over many shapes on a
``distributed.LocalCluster`` of this machine or on an existing scheduler, one task per shape.
Each shape is isolated: its error (bad input, an internal error, its worker killed or out of
memory) is recorded and the rest go on. Each shape's folder ``DIR/<name>/`` is written as
``intrinsym detect`` writes one (atomically, result.json last) together with ``batch.json``, the
settings it was made with; a rerun skips every shape whose folder is complete for the same
settings and input file, and redoes the others.

Dask is an optional extra (``pip install "intrinsym[dask]"``); nothing here imports it before a
cluster is needed, so a rerun with nothing to do starts none.
"""

from __future__ import annotations

import glob
import hashlib
import json
import logging
import os
import shutil
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ._log import check_interrupt, logger, progress
from ._version import __version__
from .errors import InputError, IntrinsymError
from .shapes.io import IMAGE_EXTENSIONS, MESH_EXTENSIONS, POLYGON_EXTENSIONS

SHAPE_EXTENSIONS = MESH_EXTENSIONS + IMAGE_EXTENSIONS + POLYGON_EXTENSIONS
#: a text file listing inputs, one per line (a shape file can be .json or .csv, so not those)
LIST_EXTENSIONS = (".txt", ".lst")
#: a shape's settings file in its folder; with result.json it marks the shape complete
SETTINGS_FILE = "batch.json"


@dataclass(frozen=True)
class BatchSettings:
    """What every shape of a batch is detected with (the options of ``intrinsym detect``).

    Options that apply to meshes only (``distance_method``, ``prepare``) leave 2D shapes of a mixed
    collection alone. ``parameters`` are :func:`intrinsym.detect`'s keyword parameters.
    """

    n_samples: int | None = None
    seed: int = 0
    parameters: dict = field(default_factory=dict)
    distance_method: str = "auto"
    cache: bool = True
    prepare: dict | None = None
    largest_blob: bool = False
    figures: bool = False
    report: bool = False
    up: str = "z"

    def check(self) -> None:
        """Validate once, before any task runs: the same errors ``intrinsym detect`` gives."""
        from .parameters import check_parameters, resolve_parameters

        if self.n_samples is not None and (not isinstance(self.n_samples, int) or self.n_samples < 1):
            raise InputError(f"n_samples must be a positive integer or None, got {self.n_samples!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"the seed must be a non-negative integer, got {self.seed!r}")
        for kind in ("region2d", "mesh"):
            check_parameters(resolve_parameters(kind, **self.parameters))

    def as_json(self) -> dict:
        return json.loads(json.dumps(asdict(self), default=str))


@dataclass(frozen=True)
class Item:
    """One input of a batch: its file and the name of its folder under the output folder."""

    name: str
    path: Path


@dataclass(frozen=True)
class ShapeRecord:
    """One row of a batch's summary."""

    name: str
    input: str
    status: str  # "ok", "error", "skipped" (complete from an earlier run), "interrupted" (not run)
    kind: str = ""
    samples: int = 0
    scales: int = 0
    symmetries: int = 0
    timings: dict = field(default_factory=dict)  # the detection's stage times, s
    seconds: float = 0.0  # the task's wall time (loading, detection, writing), s
    worker: str = ""
    error: str = ""
    notes: tuple = ()  # the shape's log messages (repairs, fusing, ...)


# ---------------------------------------------------------------------------------------- inputs

def expand_inputs(inputs) -> list[Path]:
    """The shape files ``inputs`` name, in order, each once: files, folders (every shape file under
    them, sorted), globs (``**`` recursive) and text files listing paths (one per line; ``#``
    comments; relative to the list's folder). A file that does not exist stays in the list (its
    task records the error); a folder or glob that gives no shape file is an :class:`InputError`."""
    out: list[Path] = []
    for item in inputs:
        text = str(item)
        p = Path(text)
        if p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.suffix.lower() in SHAPE_EXTENSIONS and q.is_file()
                           and not any(part.startswith(".") for part in q.relative_to(p).parts))
            if not found:
                raise InputError(f"{text}: a folder with no shape file ({', '.join(SHAPE_EXTENSIONS)})")
            out += found
        elif p.suffix.lower() in LIST_EXTENSIONS and p.is_file():
            listed = [s for s in (line.strip() for line in p.read_text().splitlines()) if s and not s.startswith("#")]
            if not listed:
                raise InputError(f"{text}: the list names no file")
            out += expand_inputs([s if Path(s).is_absolute() else str(p.parent / s) for s in listed])
        elif not p.exists() and glob.has_magic(text):
            found = sorted(Path(q) for q in glob.glob(text, recursive=True) if Path(q).is_file())
            if not found:
                raise InputError(f"{text}: no file matches")
            out += found
        else:
            out.append(p)
    seen, unique = set(), []
    for p in out:
        key = os.path.abspath(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def plan_items(paths) -> list[Item]:
    """A folder name per input: its file's stem, made unique where stems repeat by the folders
    above it (``tosca/cat0.off`` and ``scape/cat0.off``: ``tosca-cat0``, ``scape-cat0``), and by
    the extension where only that differs (``cat0.off``, ``cat0.ply``: ``cat0-off``, ``cat0-ply``)."""
    paths = [Path(p) for p in paths]
    bases = [Path(os.path.abspath(p)).with_suffix("") for p in paths]
    depth = [1] * len(paths)
    suffixed = [False] * len(paths)

    def name(i):
        n = "-".join(bases[i].parts[-depth[i]:]).lstrip("/") or "shape"
        return f"{n}-{paths[i].suffix.lstrip('.').lower() or 'file'}" if suffixed[i] else n

    while True:
        names = [name(i) for i in range(len(paths))]
        clashes = [[i for i in range(len(paths)) if names[i] == n] for n in set(names) if names.count(n) > 1]
        if not clashes:
            break
        for group in clashes:
            for i in group:
                # the same name under a folder one level up, unless only the extension tells them apart
                if sum(bases[j] == bases[i] for j in group) > 1 and not suffixed[i]:
                    suffixed[i] = True
                elif depth[i] < len(bases[i].parts):
                    depth[i] += 1
                else:  # the same file twice (expand_inputs keeps one): a last guard
                    names[i] = f"{names[i]}-{i}"
        if all(names.count(n) == 1 for n in names):
            break
    return [Item(name=_safe(n), path=p) for n, p in zip(names, paths)]


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.+" else "_" for c in name).lstrip(".") or "shape"


def settings_key(item: Item, settings: BatchSettings) -> str:
    """What makes a shape's folder current: the input file (path, size, time), the settings, the version."""
    try:
        st = item.path.stat()
        ident = [os.path.abspath(item.path), st.st_size, st.st_mtime_ns]
    except OSError:
        ident = [os.path.abspath(item.path), None, None]
    text = json.dumps([ident, settings.as_json(), __version__], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def complete(folder: Path, key: str) -> bool:
    """``folder`` holds a whole result made with these settings from this file."""
    try:
        done = json.loads((folder / SETTINGS_FILE).read_text())
    except (OSError, ValueError):
        return False
    return done.get("key") == key and (folder / "result.json").is_file() and (folder / "result.npz").is_file()


def recorded(item: Item, folder: Path, status: str) -> ShapeRecord:
    """The summary row of a complete folder, from its result.json (``skipped``: an earlier run made it)."""
    doc = json.loads((folder / "result.json").read_text())
    done = json.loads((folder / SETTINGS_FILE).read_text())
    return ShapeRecord(name=item.name, input=str(item.path), status=status, kind=doc["shape"].get("kind", ""),
                       samples=len(doc["samples"]["positions"]), scales=len(doc["scales"]),
                       symmetries=sum(not s["void"] for sc in doc["scales"] for s in sc["symmetries"]),
                       timings=doc.get("timings_s", {}), seconds=float(done.get("seconds", 0.0)),
                       worker=done.get("worker", ""), notes=tuple(done.get("notes", ())))


# ------------------------------------------------------------------------------- in the worker

class _Notes(logging.Handler):
    """The package's log messages of one task (its thread), kept for the summary."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.thread = None
        self.lines: list[tuple[int, str]] = []

    def emit(self, record) -> None:
        import threading

        if record.thread == self.thread or self.thread == threading.get_ident():
            self.lines.append((record.levelno, record.getMessage()))


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return ""


def _task_threads(host_threads: dict | None) -> int:
    """Cores for one task: the cores this process may use shared among the task slots on its host."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    if not host_threads:
        return cores
    from urllib.parse import urlparse

    host = urlparse(_worker_name()).hostname
    return max(1, cores // max(1, host_threads.get(host, 1)))


def _detect_shape(path: str, settings: BatchSettings, threads: int):
    """Load and detect one shape as ``intrinsym detect`` does; the shape and its result."""
    from ._threads import using_threads
    from .pipeline import detect
    from .shapes import load_shape

    shape = load_shape(path, largest_blob=settings.largest_blob)
    mesh = shape.kind == "mesh"
    with using_threads(threads):
        result = detect(shape, n_samples=settings.n_samples, rng=settings.seed,
                        distance_method=settings.distance_method if mesh else "auto", workers=threads,
                        cache=settings.cache, prepare=settings.prepare if mesh else None, **settings.parameters)
    return shape, result


def detect_task(path: str, settings: BatchSettings, host_threads: dict | None = None):
    """A task: the :class:`~intrinsym.results.DetectionResult` of one shape (errors raised)."""
    from ._log import set_progress

    set_progress(False)
    return _detect_shape(path, settings, _task_threads(host_threads))[1]


def shape_task(path: str, folder: str, key: str, settings: BatchSettings,
               host_threads: dict | None = None) -> ShapeRecord:
    """A task: detect one shape and write ``folder`` (result, pictures asked for, batch.json) as one
    atomic step; every error the shape causes becomes its record instead of leaving the task."""
    import threading

    from ._log import set_progress

    set_progress(False)  # a worker's bars would interleave with the batch's
    t0 = time.perf_counter()
    notes = _Notes()
    notes.thread = threading.get_ident()
    logger.addHandler(notes)
    level = logger.level
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    worker = _worker_name()
    item = Item(name=Path(folder).name, path=Path(path))
    if complete(Path(folder), key):
        # already written: Dask reruns a finished task whose result died with its worker
        return recorded(item, Path(folder), "ok")
    try:
        shape, result = _detect_shape(path, settings, _task_threads(host_threads))
        _write_shape(shape, result, Path(folder), settings,
                     {"key": key, "input": os.path.abspath(path), "settings": settings.as_json(),
                      "version": __version__, "worker": worker,
                      "notes": [m for _, m in notes.lines]}, t0)
        return recorded(item, Path(folder), "ok")
    except Exception as exc:  # noqa: BLE001 - a shape's failure is its record
        return ShapeRecord(name=item.name, input=path, status="error", seconds=time.perf_counter() - t0,
                           worker=worker, error=task_error(exc), notes=tuple(m for _, m in notes.lines))
    finally:
        logger.removeHandler(notes)
        logger.setLevel(level)


def _write_shape(shape, result, folder: Path, settings: BatchSettings, done: dict, t0: float) -> None:
    from .outputs import write_result

    pictures = None
    if settings.figures or settings.report:
        from .render import pictures as make_pictures

        pictures = make_pictures(figures=True, report=settings.report, up=settings.up)

    def extra(shape, result, labels, tmp):
        names = list(pictures(shape, result, labels, tmp)) if pictures is not None else []
        # the task's time up to here; the last writes (npz, the renames) are not in it
        (Path(tmp) / SETTINGS_FILE).write_text(json.dumps({**done, "seconds": time.perf_counter() - t0}, indent=1))
        return names + [SETTINGS_FILE]

    (folder / SETTINGS_FILE).unlink(missing_ok=True)  # an old folder stops being complete before it changes
    write_result(result, folder, shape=shape, extra=extra)


# ------------------------------------------------------------------------------- the driver

@dataclass(frozen=True)
class BatchRun:
    """What :func:`run_batch` did: one record per input, in input order."""

    records: tuple
    seconds: float
    cluster: str  # the one line saying where it ran ("" when nothing was left to do)
    dashboard: str

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.records)


def _leftovers(out: Path, names) -> None:
    """Remove the temporary folders of writes a killed or interrupted run left (``.NAME.PID.HEX.tmp``)."""
    for name in names:
        for tmp in out.glob(f".{glob.escape(name)}.*.tmp"):
            shutil.rmtree(tmp, ignore_errors=True)


class _Cluster:
    """A client on ``scheduler`` (an address), on ``client`` (given), or on a new LocalCluster."""

    def __init__(self, *, client=None, scheduler: str | None = None, workers: int | None = None,
                 todo: int = 1, dashboard: str | None = ":8787") -> None:
        # dashboard None: none served (the scheduler's HTTP server then takes any free port, not 8787)
        try:
            import dask
            import distributed
        except ImportError:
            raise InputError("batch runs on Dask: pip install 'intrinsym[dask]'") from None
        self.own_client = self.cluster = None
        if client is not None:
            self.client, where = client, f"the client's scheduler {client.scheduler.address}"
        elif scheduler is not None:
            try:
                self.client = self.own_client = distributed.Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
            where = f"scheduler {scheduler}"
        else:
            cores = _cores()
            n = workers or max(1, min(cores, todo))
            # a task whose worker dies (killed, crashed, out of memory) is tried once more, then recorded
            # a busy dashboard port: distributed takes another and warns; the link printed says which
            with dask.config.set({"distributed.scheduler.allowed-failures": 1}), warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
                self.cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                        dashboard_address=dashboard or ":0", silence_logs=logging.ERROR,
                                                        scheduler_kwargs={"dashboard": dashboard is not None})
            self.client = self.own_client = distributed.Client(self.cluster)
            where = f"local cluster of {n} worker process{'es' if n > 1 else ''} x 1 thread"
            if n > cores:
                where += f" (this machine has {cores} cores)"
        info = self.client.scheduler_info()
        workers_info = info["workers"]
        self.host_threads: dict = {}
        for w in workers_info.values():
            self.host_threads[w["host"]] = self.host_threads.get(w["host"], 0) + int(w["nthreads"])
        slots = sum(self.host_threads.values())
        if self.cluster is None:
            where += f": {len(workers_info)} workers, {slots} threads"
        self.where = where
        self.local = self.cluster is not None
        # dashboard_link is filled in whether or not a scheduler of elsewhere serves the dashboard's pages
        self.dashboard = ("" if self.cluster is not None and dashboard is None else self.client.dashboard_link
                          + ("" if self.cluster is not None else " (if the scheduler serves one)"))

    def close(self) -> None:
        if self.own_client is not None:
            self.own_client.close()
        if self.cluster is not None:
            self.cluster.close()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _kinds(items) -> tuple:
    kinds = {"mesh" if i.path.suffix.lower() in MESH_EXTENSIONS else "region2d" for i in items}
    return tuple(k for k in ("region2d", "mesh") if k in kinds)


def _warm_local(kinds, say) -> None:
    """On fresh caches, compile the kernels once on every core before the workers start (each worker
    would otherwise compile all of them itself)."""
    if os.environ.get("INTRINSYM_WARMUP", "1") == "0":
        return
    from .warmup import compiled, warmup

    need = tuple(k for k in kinds if not compiled(k))
    if need:
        say("first run: compiling the numba kernels once (`intrinsym warmup` does it ahead)")
        warmup(kinds=need)


def run_batch(items, out, settings: BatchSettings, *, client=None, scheduler: str | None = None,
              workers: int | None = None, overwrite: bool = False, dashboard: str | None = ":8787",
              say=lambda line: None) -> BatchRun:
    """Detect every item into ``out/<name>/``; skip the complete ones (unless ``overwrite``).

    ``say`` gets the lines a user reads (where it runs, the dashboard). Ctrl-C (a KeyboardInterrupt
    at a progress step) cancels what runs; finished shapes stay complete, the rest are recorded as
    ``interrupted``, and the summary files are written either way.
    """
    settings.check()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    items = list(items)
    _leftovers(out, [i.name for i in items])
    t0 = time.perf_counter()
    keys = {i.name: settings_key(i, settings) for i in items}
    records: dict[str, ShapeRecord] = {}
    for i in items:
        if not overwrite and complete(out / i.name, keys[i.name]):
            records[i.name] = recorded(i, out / i.name, "skipped")
    todo = [i for i in items if i.name not in records]
    if not todo:
        return BatchRun(records=tuple(records[i.name] for i in items), seconds=time.perf_counter() - t0,
                        cluster="", dashboard="")
    cluster = _Cluster(client=client, scheduler=scheduler, workers=workers, todo=len(todo), dashboard=dashboard)
    say(f"running {len(todo)} shape{'s' if len(todo) > 1 else ''} on {cluster.where}"
        + (f" ({len(records)} complete from an earlier run)" if records else ""))
    if cluster.dashboard:
        say(f"dashboard: {cluster.dashboard}")
    try:
        if cluster.local:
            _warm_local(_kinds(todo), say)
        futures = {}
        for i in todo:
            f = cluster.client.submit(shape_task, str(i.path), str(out / i.name), keys[i.name], settings,
                                      cluster.host_threads, key=f"intrinsym-{i.name}-{keys[i.name]}", pure=False)
            futures[f] = i
        _gather(futures, records)
    finally:
        cluster.close()  # first: a task may finish its folder while its worker closes
        _leftovers(out, [i.name for i in todo])
        for i in todo:  # after Ctrl-C: what finished unseen is recorded, the rest said so
            if i.name not in records:
                records[i.name] = (recorded(i, out / i.name, "ok") if complete(out / i.name, keys[i.name])
                                   else ShapeRecord(name=i.name, input=str(i.path), status="interrupted"))
        run = BatchRun(records=tuple(records[i.name] for i in items), seconds=time.perf_counter() - t0,
                       cluster=cluster.where, dashboard=cluster.dashboard)
        from .outputs.summary import write_summary

        write_summary(run, out)
    return run


def _gather(futures: dict, records: dict) -> None:
    """Wait for the tasks, a progress bar over shapes, each finished one recorded as it lands."""
    from distributed import wait

    pending = set(futures)
    with progress(len(futures), "shapes", unit="shape") as bar:
        while pending:
            try:
                done, pending = wait(pending, timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none landed: a safe point for Ctrl-C
                check_interrupt()
                continue
            for f in done:
                item = futures.pop(f)
                records[item.name] = rec = _record_of(f, item)
                f.release()  # its result is here now: a worker's death later does not rerun it
                for line in rec.notes:
                    logger.info("%s: %s", item.name, line)
                if rec.status == "error":
                    logger.warning("%s: %s", item.name, rec.error)
                bar.update(1)
            check_interrupt()


def _record_of(future, item: Item) -> ShapeRecord:
    if future.status == "finished":
        return future.result()
    return ShapeRecord(name=item.name, input=str(item.path), status="error", error=task_error(future.exception()))


def task_error(exc: BaseException) -> str:
    """The one line a shape's failure is recorded as."""
    if isinstance(exc, IntrinsymError):
        return str(exc)
    if isinstance(exc, MemoryError):
        return "out of memory; try fewer samples"
    if type(exc).__name__ == "KilledWorker":  # distributed's: the scheduler gave up on the task
        return "its worker died running it, twice (killed, crashed or out of memory)"
    return f"internal error: {type(exc).__name__}: {exc}"


# ------------------------------------------------------------------------------- Python API

class BatchError(IntrinsymError):
    """Some shapes of :func:`detect_many` failed; ``errors`` maps their inputs to the messages and
    ``results`` holds every result in input order (None where one failed)."""

    def __init__(self, errors: dict, results: list) -> None:
        self.errors, self.results = errors, results
        first = next(iter(errors.items()))
        super().__init__(f"{len(errors)} of {len(results)} shapes failed; first {first[0]}: {first[1]}")


def detect_many(paths, client=None, *, out=None, n_samples: int | None = None, rng: int = 0,
                distance_method: str = "auto", cache: bool = True, prepare: dict | None = None,
                largest_blob: bool = False, errors: str = "raise", **parameters) -> list:
    """:func:`intrinsym.detect` on every shape in ``paths``, one Dask task per shape.

    Parameters
    ----------
    paths : shape files, folders, globs or text files listing paths (:func:`expand_inputs`).
    client : a ``distributed.Client`` (e.g. a notebook's); None starts a LocalCluster of this
        machine for the call.
    out : a folder: each shape is written to ``out/<name>/`` as ``intrinsym batch`` writes it
        (complete folders of the same settings are reused) and the folders are returned; None:
        the :class:`~intrinsym.results.DetectionResult` objects are returned.
    n_samples, rng, distance_method, cache, prepare, parameters : as :func:`intrinsym.detect`'s,
        the same for every shape (``rng`` an integer seed; mesh-only options leave 2D shapes alone).
    largest_blob : as :func:`intrinsym.load_shape`'s.
    errors : "raise": a :class:`BatchError` after every shape has run, if any failed; "return":
        a failed shape's entry is its error message (a str).

    Returns
    -------
    list, in the order of the inputs.
    """
    if errors not in ("raise", "return"):
        raise InputError(f"errors must be 'raise' or 'return', got {errors!r}")
    if isinstance(rng, bool) or not isinstance(rng, int):
        raise InputError(f"rng must be an integer seed here (each shape gets the same), got {type(rng).__name__}")
    settings = BatchSettings(n_samples=n_samples, seed=rng, parameters=dict(parameters),
                             distance_method=distance_method, cache=cache, prepare=prepare,
                             largest_blob=largest_blob)
    settings.check()
    items = plan_items(expand_inputs([paths] if isinstance(paths, (str, os.PathLike)) else paths))
    if not items:
        raise InputError("no shapes given")
    if out is not None:
        run = run_batch(items, out, settings, client=client, dashboard=None)
        values = [Path(out) / r.name if r.status in ("ok", "skipped") else r.error or r.status for r in run.records]
    else:
        values = _results(items, settings, client)
    failed = {str(i.path): v for i, v in zip(items, values) if isinstance(v, str)}
    if failed and errors == "raise":
        raise BatchError(failed, [None if isinstance(v, str) else v for v in values])
    return values


def _results(items, settings: BatchSettings, client) -> list:
    cluster = _Cluster(client=client, todo=len(items), dashboard=None)
    try:
        if cluster.local:
            _warm_local(_kinds(items), lambda line: logger.info(line))
        futures = [cluster.client.submit(detect_task, str(i.path), settings, cluster.host_threads, pure=False)
                   for i in items]
        values = []
        for f in futures:
            try:
                values.append(f.result())
            except Exception as exc:  # noqa: BLE001 - a shape's failure is its entry
                values.append(task_error(exc))
        return values
    finally:
        cluster.close()
