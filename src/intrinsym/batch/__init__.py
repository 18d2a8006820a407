"""Collections of shapes: one detection per shape, as tasks on Dask.distributed.

``intrinsym batch`` and :func:`detect_many` run :func:`intrinsym.detect` over many shapes on a
``distributed.LocalCluster`` of this machine or on an existing scheduler, one task per shape.
Each shape is isolated: its error (bad input, an internal error, its worker killed or out of
memory) is recorded and the rest go on. Each shape's folder ``DIR/<name>/`` is written as
``intrinsym detect`` writes one (atomically, result.json last) together with ``batch.json``, the
settings it was made with; a rerun skips every shape whose folder is complete for the same
settings and input file, and redoes the others.

The modules, in the order a batch runs: ``inputs`` (what the arguments name, a folder name each),
``records`` (the settings, a shape's summary row, when a folder is complete), ``tasks`` (what a
worker runs), ``driver`` (the cluster, the tasks, the summary; :func:`detect_many`).

Dask is an optional extra (``pip install "intrinsym[dask]"``); nothing here imports it before a
cluster is needed, so a rerun with nothing to do starts none.
"""

from .driver import BatchError, BatchRun, detect_many, run_batch
from .inputs import LIST_EXTENSIONS, SHAPE_EXTENSIONS, expand_inputs, plan_items
from .records import SETTINGS_FILE, BatchSettings, Item, ShapeRecord, complete, recorded, settings_key
from .tasks import detect_task, shape_task, task_error

__all__ = ["BatchError", "BatchRun", "BatchSettings", "Item", "LIST_EXTENSIONS", "SETTINGS_FILE", "SHAPE_EXTENSIONS",
           "ShapeRecord", "complete", "detect_many", "detect_task", "expand_inputs", "plan_items", "recorded",
           "run_batch", "settings_key", "shape_task", "task_error"]
