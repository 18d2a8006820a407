"""The batch's driver: a cluster (local, by address, or a client's), one task per shape, the summary."""

from __future__ import annotations

import glob
import logging
import os
import shutil
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

from .._log import check_interrupt, logger, progress
from ..errors import InputError, IntrinsymError
from ..shapes.io import MESH_EXTENSIONS
from .inputs import expand_inputs, plan_items
from .records import BatchSettings, Item, ShapeRecord, complete, recorded, settings_key
from .tasks import cores as cores_here, detect_task, shape_task, task_error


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


#: our LocalCluster's Dask settings (docs/decisions.md, "Collections on Dask")
_LOCAL_CONFIG = {
    # a task whose worker dies (killed, crashed, out of memory) is tried once more, then recorded
    "distributed.scheduler.allowed-failures": 1,
    # Dask's defaults cost a detection 10-25% in a worker against a process of its own: its
    # statistical profiler (a stack sample of every thread each 10 ms), and MALLOC_TRIM_THRESHOLD_,
    # which pins glibc's mmap threshold so that every large numpy array is mapped and unmapped anew
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1},
}


class _Cluster:
    """A client on ``scheduler`` (an address), on ``client`` (given), or on a new LocalCluster."""

    def __init__(self, *, client=None, scheduler: str | None = None, workers: int | None = None,
                 todo: int = 1, dashboard: str | None = ":8787", memory_limit: str = "auto") -> None:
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
            cores = cores_here()
            n = workers or max(1, min(cores, todo))
            # a busy dashboard port: distributed takes another and warns; the link printed says which
            with dask.config.set(_LOCAL_CONFIG), warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
                self.cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                        memory_limit=memory_limit,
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


def _kinds(items) -> tuple:
    kinds = {"mesh" if i.path.suffix.lower() in MESH_EXTENSIONS else "region2d" for i in items}
    return tuple(k for k in ("region2d", "mesh") if k in kinds)


def _warm_local(kinds, say) -> None:
    """On fresh caches, compile the kernels once on every core before the workers start (each worker
    would otherwise compile all of them itself)."""
    if os.environ.get("INTRINSYM_WARMUP", "1") == "0":
        return
    from ..warmup import compiled, warmup

    need = tuple(k for k in kinds if not compiled(k))
    if need:
        say("first run: compiling the numba kernels once (`intrinsym warmup` does it ahead)")
        warmup(kinds=need)


def run_batch(items, out, settings: BatchSettings, *, client=None, scheduler: str | None = None,
              workers: int | None = None, overwrite: bool = False, dashboard: str | None = ":8787",
              memory_limit: str = "auto", say=lambda line: None) -> BatchRun:
    """Detect every item into ``out/<name>/``; skip the complete ones (unless ``overwrite``).

    ``workers``, ``dashboard`` and ``memory_limit`` (per worker: "auto", the machine's memory shared
    among them, or bytes such as "4GB") size a LocalCluster. ``say`` gets the lines a user reads
    (where it runs, the dashboard). Ctrl-C (a KeyboardInterrupt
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
    cluster = _Cluster(client=client, scheduler=scheduler, workers=workers, todo=len(todo), dashboard=dashboard,
                       memory_limit=memory_limit)
    say(f"running {len(todo)} shape{'s' if len(todo) > 1 else ''} on {cluster.where}"
        + (f" ({len(records)} complete from an earlier run)" if records else ""))
    if cluster.dashboard:
        say(f"dashboard: {cluster.dashboard}")
    try:
        if cluster.local:
            _warm_local(_kinds(todo), say)
        futures = {}
        for i in todo:
            # absolute paths: a worker's folder is not the client's
            f = cluster.client.submit(shape_task, os.path.abspath(i.path), os.path.abspath(out / i.name),
                                      keys[i.name], settings, cluster.host_threads,
                                      key=f"intrinsym-{i.name}-{keys[i.name]}", pure=False)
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
        from ..outputs.summary import write_summary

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
        return replace(future.result(), input=str(item.path))  # the input as given (the task's is absolute)
    return ShapeRecord(name=item.name, input=str(item.path), status="error", error=task_error(future.exception()))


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
    items = plan_items(expand_inputs([paths] if isinstance(paths, (str, os.PathLike)) else paths, exclude=out))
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
        futures = [cluster.client.submit(detect_task, os.path.abspath(i.path), settings, cluster.host_threads,
                                         pure=False) for i in items]
        values = []
        for f in futures:
            try:
                values.append(f.result())
            except Exception as exc:  # noqa: BLE001 - a shape's failure is its entry
                values.append(task_error(exc))
        return values
    finally:
        cluster.close()
