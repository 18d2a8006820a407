"""A batch's inputs: the shape files its arguments name, and a folder name for each."""

from __future__ import annotations

import glob
import os
from pathlib import Path

from ..errors import InputError
from ..shapes.io import IMAGE_EXTENSIONS, MESH_EXTENSIONS, POLYGON_EXTENSIONS
from .records import Item

SHAPE_EXTENSIONS = MESH_EXTENSIONS + IMAGE_EXTENSIONS + POLYGON_EXTENSIONS
#: a text file listing inputs, one per line (a shape file can be .json or .csv, so not those)
LIST_EXTENSIONS = (".txt", ".lst")


def expand_inputs(inputs, exclude=None) -> list[Path]:
    """The shape files ``inputs`` name, in order, each once: files, folders (every shape file under
    them, sorted), globs (``**`` recursive) and text files listing paths (one per line; ``#``
    comments; relative to the list's folder). A file that does not exist stays in the list (its
    task records the error); a folder or glob that gives no shape file is an :class:`InputError`.
    Files under ``exclude`` (the batch's output folder: its result.json and summary.csv are
    polygon files by their extensions) are left out."""
    if exclude is not None:
        skip = os.path.abspath(exclude) + os.sep
        return [p for p in expand_inputs(inputs) if not os.path.abspath(p).startswith(skip)]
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
