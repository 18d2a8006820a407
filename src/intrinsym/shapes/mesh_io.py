"""Mesh files: OBJ, OFF, PLY (ASCII and binary) and STL, read into a :class:`~intrinsym.shapes.mesh.Mesh`.

The loaders (:func:`load_mesh`) keep the file's vertices as they are:

- no vertex is merged, split or reordered, and unreferenced vertices are kept
  (they are reported by :meth:`Mesh.topology`, and never sampled);
- polygons with more than three corners are *fan-triangulated*: the polygon
  ``(p0, p1, ..., pk)`` becomes the triangles ``(p0, p1, p2), (p0, p2, p3),
  ..., (p0, pk-1, pk)``, in the file's face order (exact for convex polygons,
  which is what mesh files hold in practice);
- the one exception is STL, which stores a triangle soup (every triangle has
  its own three corners): there, and only there, corners with *bit-identical*
  coordinates are merged into one vertex, numbered in order of first
  appearance, so that the surface is connected at all.

OFF and OBJ are read by small parsers of our own (trimesh's OBJ reader splits
vertices that carry several normals or texture coordinates, which would cut
the surface apart). Binary PLY goes through :mod:`trimesh.exchange.ply`, with
the counts checked against the header; ASCII PLY is parsed here (trimesh's
ASCII reader silently accepts truncated files).

Every problem with the input raises :class:`~intrinsym.errors.InputError` with
a one-line message naming the file and what was wrong.
"""

from __future__ import annotations

import io
import logging
import os
import re
import warnings
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._text import is_number
from .mesh import Mesh, _one_line

logger = logging.getLogger("intrinsym")


def _fan_triangulate(counts: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given by corner ``counts`` (all >= 3) and concatenated indices."""
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) and (counts == 3).all():
        return flat.reshape(-1, 3)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = counts - 2
    poly = np.repeat(np.arange(len(counts)), ntri)
    tri_start = np.concatenate([[0], np.cumsum(ntri)[:-1]])
    local = np.arange(int(ntri.sum())) - np.repeat(tri_start, ntri) + 1
    s = start[poly]
    return np.stack([flat[s], flat[s + local], flat[s + local + 1]], axis=1)


def _parse_polygon_lines(
    tokens: list[list[str]], where: str, linenos: list[int], allow_extra: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Parse ``n i1 ... in [extra]`` records into (counts, flat indices)."""
    try:
        counts = np.array([t[0] for t in tokens]).astype(np.int64)
    except ValueError:
        for t, ln in zip(tokens, linenos):
            try:
                int(t[0])
            except ValueError:
                raise InputError(f"{where}: line {ln}: cannot parse {t[0]!r} as a corner count") from None
        raise
    lens = np.fromiter(map(len, tokens), dtype=np.int64, count=len(tokens))
    bad = (counts < 3) | (lens < counts + 1) | ((lens != counts + 1) if not allow_extra else False)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        c = int(counts[i])
        if c < 3:
            raise InputError(
                f"{where}: line {linenos[i]}: face with {c} corners; expected at least 3"
            )
        raise InputError(
            f"{where}: line {linenos[i]}: face record declares {c} corners but has "
            f"{int(lens[i]) - 1} values"
        )
    if (counts == 3).all():
        strs = list(chain.from_iterable(t[1:4] for t in tokens))
    else:
        strs = list(chain.from_iterable(t[1 : c + 1] for t, c in zip(tokens, counts.tolist())))
    try:
        flat = np.array(strs).astype(np.int64)
    except ValueError:
        for t, c, ln in zip(tokens, counts.tolist(), linenos):
            for s in t[1 : c + 1]:
                try:
                    int(s)
                except ValueError:
                    raise InputError(f"{where}: line {ln}: cannot parse {s!r} as a vertex index") from None
        raise
    return counts, flat


def _parse_float_rows(
    tokens: list[list[str]], ncols: int, where: str, linenos: list[int], what: str
) -> np.ndarray:
    """The first ``ncols`` numbers of each token row as an (n, ncols) float64 array."""
    lens = np.fromiter(map(len, tokens), dtype=np.int64, count=len(tokens))
    if len(lens) and lens.min() < ncols:
        i = int(np.argmin(lens >= ncols))
        raise InputError(
            f"{where}: line {linenos[i]}: {what} record has {int(lens[i])} values; expected {ncols}"
        )
    strs = list(chain.from_iterable(t[:ncols] for t in tokens))
    try:
        return np.array(strs, dtype=np.float64).reshape(-1, ncols)
    except ValueError:
        for t, ln in zip(tokens, linenos):
            for s in t[:ncols]:
                try:
                    float(s)
                except ValueError:
                    raise InputError(f"{where}: line {ln}: cannot parse {s!r} as a number") from None
        raise


def _text_lines(data: bytes) -> list[str]:
    return data.decode("utf-8", errors="replace").splitlines()


_OFF_HEADER = re.compile(r"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def _read_off(path: Path, data: bytes) -> tuple[np.ndarray, np.ndarray, str]:
    where = str(path)
    lines = _text_lines(data)
    if any("#" in ln for ln in lines):
        lines = [ln.split("#", 1)[0] for ln in lines]
    keep = [i for i, ln in enumerate(lines) if ln and not ln.isspace()]
    if not keep:
        raise InputError(f"{where}: OFF file has no data (only blank lines or comments)")
    pos = 0
    first = lines[keep[0]].split()
    m = _OFF_HEADER.match(first[0])
    if m:
        if m.group(4) or m.group(5):
            raise InputError(f"{where}: {first[0]} (4D or n-dimensional OFF) is not supported; expected 3D OFF")
        rest = first[1:]
        if rest and rest[0].upper() == "BINARY":
            raise InputError(f"{where}: binary OFF is not supported; expected ASCII OFF")
        pos = 1
        if not rest:
            if len(keep) < 2:
                raise InputError(f"{where}: OFF header has no vertex/face counts")
            rest = lines[keep[1]].split()
            pos = 2
    elif re.fullmatch(r"[+-]?\d+", first[0]):
        rest = first  # no "OFF" keyword: the counts come first
        pos = 1
        logger.debug("%s: OFF file without the 'OFF' keyword", where)
    else:
        raise InputError(f"{where}: expected an 'OFF' header, got {first[0][:40]!r}")
    try:
        counts = [int(x) for x in rest[:3]]
    except ValueError:
        raise InputError(
            f"{where}: OFF counts line must be 'vertices faces [edges]', got {' '.join(rest)[:60]!r}"
        ) from None
    if len(counts) < 2 or min(counts) < 0:
        raise InputError(f"{where}: OFF counts line must be 'vertices faces [edges]', got {' '.join(rest)[:60]!r}")
    nv, nf = counts[0], counts[1]
    records = keep[pos:]
    if len(records) < nv + nf:
        raise InputError(
            f"{where}: truncated OFF: the header declares {nv} vertices and {nf} faces "
            f"({nv + nf} records) but only {len(records)} records follow"
        )
    if len(records) > nv + nf:
        logger.debug("%s: ignoring %d records after the faces", where, len(records) - nv - nf)
    vidx = records[:nv]
    fidx = records[nv : nv + nf]
    vtok = [lines[i].split() for i in vidx]
    verts = _parse_float_rows(vtok, 3, where, [i + 1 for i in vidx], "vertex")
    if nf == 0:
        raise InputError(f"{where}: OFF has {nv} vertices but no faces (a point set?)")
    ftok = [lines[i].split() for i in fidx]
    counts_, flat = _parse_polygon_lines(ftok, where, [i + 1 for i in fidx], allow_extra=True)
    return verts, _fan_triangulate(counts_, flat), f"{len(counts_)} polygons"


def _read_obj(path: Path, data: bytes) -> tuple[np.ndarray, np.ndarray, str]:
    where = str(path)
    text = data.decode("utf-8", errors="replace")
    if "\\" in text:
        text = re.sub(r"\\[ \t]*\r?\n", " ", text)  # line continuations
    vtok: list[list[str]] = []
    vline: list[int] = []
    ftok: list[list[str]] = []
    fline: list[int] = []
    fnv: list[int] = []  # vertices defined before each face (for relative indices)
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.lstrip()
        if len(s) < 2:
            continue
        c0, c1 = s[0], s[1]
        if c1 != " " and c1 != "\t":
            continue
        if c0 == "v":
            if "#" in s:
                s = s.split("#", 1)[0]
            vtok.append(s.split()[1:])
            vline.append(lineno)
        elif c0 == "f":
            if "#" in s:
                s = s.split("#", 1)[0]
            ftok.append(s.split()[1:])
            fline.append(lineno)
            fnv.append(len(vtok))
    nv = len(vtok)
    if nv == 0:
        raise InputError(f"{where}: OBJ has no vertices ('v' lines)")
    verts = _parse_float_rows(vtok, 3, where, vline, "vertex ('v')")
    if not ftok:
        raise InputError(f"{where}: OBJ has {nv} vertices but no faces (a point set?)")
    counts = np.fromiter(map(len, ftok), dtype=np.int64, count=len(ftok))
    if counts.min() < 3:
        i = int(np.argmin(counts))
        raise InputError(f"{where}: line {fline[i]}: face with {int(counts[i])} corners; expected at least 3")
    corners = [t.partition("/")[0] for t in chain.from_iterable(ftok)]
    try:
        idx = np.array(corners).astype(np.int64)
    except ValueError:
        for t, ln in zip(ftok, fline):
            for tok in t:
                try:
                    int(tok.partition("/")[0])
                except ValueError:
                    raise InputError(f"{where}: line {ln}: cannot parse {tok!r} as a vertex index") from None
        raise
    before = np.repeat(np.asarray(fnv, dtype=np.int64), counts)
    if (idx == 0).any():
        i = int(np.searchsorted(np.cumsum(counts), np.flatnonzero(idx == 0)[0], side="right"))
        raise InputError(f"{where}: line {fline[i]}: vertex index 0; OBJ indices start at 1 (or are negative)")
    flat = np.where(idx > 0, idx - 1, before + idx)
    badrel = (idx < 0) & (flat < 0)
    if badrel.any():
        j = int(np.flatnonzero(badrel)[0])
        i = int(np.searchsorted(np.cumsum(counts), j, side="right"))
        raise InputError(
            f"{where}: line {fline[i]}: relative index {int(idx[j])} refers before the first vertex "
            f"(only {int(before[j])} vertices are defined before it)"
        )
    return verts, _fan_triangulate(counts, flat), f"{len(counts)} polygons"


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


@dataclass
class _PlyElement:
    name: str
    count: int
    props: list[tuple[str, str | None, str]] = field(default_factory=list)  # (name, list count type, type)


def _ply_header(where: str, data: bytes) -> tuple[str, list[_PlyElement], int]:
    """Parse a PLY header: (format, elements, byte offset of the body)."""
    if not data.startswith(b"ply"):
        raise InputError(f"{where}: not a PLY file (expected 'ply' on the first line)")
    m = re.search(rb"end_header[ \t]*\r?\n", data)
    if m is None:
        raise InputError(f"{where}: PLY header is not terminated by 'end_header'")
    header = data[: m.start()].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements: list[_PlyElement] = []
    for ln, line in enumerate(header[1:], 2):
        t = line.split()
        if not t or t[0] in ("comment", "obj_info"):
            continue
        try:
            if t[0] == "format":
                fmt = t[1]
            elif t[0] == "element":
                elements.append(_PlyElement(t[1], int(t[2])))
            elif t[0] == "property":
                if not elements:
                    raise InputError(f"{where}: PLY header line {ln}: property before any element")
                if t[1] == "list":
                    elements[-1].props.append((t[4], _PLY_TYPES[t[2]], _PLY_TYPES[t[3]]))
                else:
                    elements[-1].props.append((t[2], None, _PLY_TYPES[t[1]]))
            else:
                raise InputError(f"{where}: PLY header line {ln}: unknown keyword {t[0]!r}")
        except InputError:
            raise
        except (IndexError, ValueError, KeyError):
            raise InputError(f"{where}: PLY header line {ln}: cannot parse {line.strip()!r}") from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"{where}: PLY format must be ascii or binary_little/big_endian, got {fmt!r}")
    return fmt, elements, m.end()


def _ply_find(where: str, elements: list[_PlyElement]) -> tuple[_PlyElement, _PlyElement | None]:
    byname = {e.name: e for e in elements}
    ve = byname.get("vertex")
    if ve is None or ve.count == 0:
        raise InputError(f"{where}: PLY has no vertices (no 'element vertex' or zero of them)")
    names = [p[0] for p in ve.props]
    for c in "xyz":
        if c not in names:
            raise InputError(f"{where}: PLY vertices have no {c!r} property (have {', '.join(names)})")
    fe = byname.get("face")
    if fe is None or fe.count == 0:
        raise InputError(f"{where}: PLY has {ve.count} vertices but no faces (a point set?)")
    lists = [p for p in fe.props if p[1] is not None and p[0] in ("vertex_indices", "vertex_index")]
    if not lists:
        lists = [p for p in fe.props if p[1] is not None]
    if not lists:
        raise InputError(f"{where}: PLY faces have no vertex-index list property")
    return ve, fe


def _read_ply_ascii(where: str, data: bytes, elements: list[_PlyElement], body: int):
    ve, fe = _ply_find(where, elements)
    header_lines = data[:body].count(b"\n")
    lines = data[body:].decode("utf-8", errors="replace").splitlines()
    keep = [i for i, ln in enumerate(lines) if ln and not ln.isspace()]
    total = sum(e.count for e in elements)
    if len(keep) < total:
        raise InputError(
            f"{where}: truncated PLY: the header declares {total} records "
            f"({', '.join(f'{e.count} {e.name}' for e in elements)}) but only {len(keep)} lines follow"
        )
    pos = 0
    verts = faces = None
    info = ""
    for e in elements:
        idx = keep[pos : pos + e.count]
        pos += e.count
        linenos = [header_lines + i + 1 for i in idx]
        if e is ve:
            if any(p[1] is not None for p in e.props):
                raise InputError(f"{where}: PLY vertex element with list properties is not supported")
            tok = [lines[i].split() for i in idx]
            rows = _parse_float_rows(tok, len(e.props), where, linenos, "vertex")
            names = [p[0] for p in e.props]
            verts = rows[:, [names.index(c) for c in "xyz"]]
        elif e is fe:
            tok = [lines[i].split() for i in idx]
            li = next(k for k, p in enumerate(e.props) if p[1] is not None)
            if sum(p[1] is not None for p in e.props) > 1:
                raise InputError(f"{where}: PLY faces with several list properties are not supported")
            if li > 0:  # leading scalar properties take one value each
                tok = [t[li:] for t in tok]
            counts, flat = _parse_polygon_lines(tok, where, linenos, allow_extra=True)
            faces = _fan_triangulate(counts, flat)
            info = f"{len(counts)} polygons"
    return verts, faces, info


def _read_ply_binary(where: str, data: bytes, elements: list[_PlyElement]):
    import trimesh.exchange.ply as tply

    ve, fe = _ply_find(where, elements)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            kw = tply.load_ply(io.BytesIO(data), fix_texture=False, skip_materials=True)
    except ValueError as e:
        if "unexpected length" in str(e):
            raise InputError(
                f"{where}: binary PLY body does not match its header (truncated file, or faces with "
                f"mixed corner counts, which binary PLY reading does not support)"
            ) from None
        raise
    verts = np.asarray(kw.get("vertices", np.zeros((0, 3))), dtype=np.float64)
    if len(verts) != ve.count:
        raise InputError(f"{where}: PLY header declares {ve.count} vertices but {len(verts)} were read")
    raw = kw["metadata"]["_ply_raw"]["face"]["data"]
    lists = [p[0] for p in fe.props if p[1] is not None]
    lname = next((n for n in lists if n in ("vertex_indices", "vertex_index")), lists[0])
    if isinstance(raw, np.ndarray) and raw.dtype.names and lname in raw.dtype.names:
        cnt = np.asarray(raw[lname]["f0"], dtype=np.int64)
        poly = np.asarray(raw[lname]["f1"], dtype=np.int64)
        if poly.ndim == 1:
            poly = poly[:, None]
    else:
        raise InputError(f"{where}: could not read the faces of this binary PLY")
    if len(poly) != fe.count:
        raise InputError(f"{where}: PLY header declares {fe.count} faces but {len(poly)} were read")
    k = poly.shape[1]
    if (cnt != k).any():
        raise InputError(
            f"{where}: binary PLY faces have mixed corner counts ({k} and {int(cnt[cnt != k][0])}); not supported"
        )
    if k < 3:
        raise InputError(f"{where}: PLY faces have {k} corners; expected at least 3")
    faces = _fan_triangulate(np.full(len(poly), k), poly.ravel())
    return verts, faces, f"{len(poly)} polygons"


def _read_ply(path: Path, data: bytes) -> tuple[np.ndarray, np.ndarray, str]:
    where = str(path)
    fmt, elements, body = _ply_header(where, data)
    if fmt == "ascii":
        return _read_ply_ascii(where, data, elements, body)
    return _read_ply_binary(where, data, elements)


def _read_stl_ascii(where: str, data: bytes) -> np.ndarray:
    tok = np.array(data.decode("utf-8", errors="replace").split())
    low = np.char.lower(tok)
    at = np.flatnonzero(low == "vertex")
    n_facets = int((low == "facet").sum())
    if len(at) == 0:
        if n_facets:
            raise InputError(f"{where}: ASCII STL has {n_facets} facets but no 'vertex' records")
        raise InputError(f"{where}: STL has no triangles")
    if len(at) != 3 * n_facets:
        raise InputError(
            f"{where}: ASCII STL has {n_facets} facets but {len(at)} vertices; expected 3 per facet"
        )
    if at[-1] + 3 >= len(tok):
        raise InputError(f"{where}: truncated ASCII STL: the last 'vertex' record has fewer than 3 numbers")
    vals = tok[at[:, None] + np.arange(1, 4)]
    try:
        return vals.astype(np.float64)
    except ValueError:
        bad = next(x for x in vals.ravel() if not is_number(x))
        raise InputError(f"{where}: ASCII STL: cannot parse {str(bad)!r} as a number") from None


def _read_stl(path: Path, data: bytes) -> tuple[np.ndarray, np.ndarray, str]:
    import trimesh.exchange.stl as tstl

    where = str(path)
    n_bin = int(np.frombuffer(data[80:84], dtype="<u4")[0]) if len(data) >= 84 else -1
    if len(data) >= 84 and len(data) == 84 + 50 * n_bin:
        if n_bin == 0:
            raise InputError(f"{where}: STL has no triangles")
        try:
            kw = tstl.load_stl_binary(io.BytesIO(data))
        except Exception as e:  # trimesh raises assorted errors on bad STL
            raise InputError(f"{where}: cannot read as binary STL: {type(e).__name__}: {_one_line(e)}") from None
        soup = np.asarray(kw["vertices"], dtype=np.float64).reshape(-1, 3)
    elif data.lstrip()[:5].lower() == b"solid":
        soup = _read_stl_ascii(where, data)
    elif len(data) >= 84:
        raise InputError(
            f"{where}: cannot read as STL: not ASCII ('solid ...'), and as binary STL the header "
            f"declares {n_bin} triangles ({84 + 50 * n_bin} bytes) but the file has {len(data)} bytes "
            "(truncated?)"
        )
    else:
        raise InputError(f"{where}: cannot read as STL: {len(data)} bytes is shorter than a binary STL header")
    soup = soup + 0.0  # -0.0 -> 0.0, so that the two zeros merge
    # STL is a triangle soup: merge bit-identical corners, numbered by first appearance
    _, first, inverse = np.unique(soup, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    verts = soup[first[order]]
    faces = rank[inverse.ravel()].reshape(-1, 3).astype(np.int64)
    return verts, faces, f"{len(faces)} triangles (soup of {len(soup)} corners merged to {len(verts)} vertices)"


_READERS = {".off": _read_off, ".obj": _read_obj, ".ply": _read_ply, ".stl": _read_stl}


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Load a triangle mesh from an OBJ, OFF, PLY (ASCII or binary) or STL file.

    The mesh is exactly what the file holds: vertex order kept, nothing
    merged or split, unreferenced vertices kept; polygons with more than three
    corners are fan-triangulated. STL is the exception: a triangle soup whose
    bit-identical corners are merged (see the module docstring).

    Raises :class:`InputError` naming the file for any unreadable, empty,
    truncated or invalid file.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in _READERS:
        raise InputError(f"{p}: unknown mesh extension {ext or '(none)'!r}; expected one of .obj, .off, .ply, .stl")
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{p}: not a regular file") from None
    except OSError as e:
        raise InputError(f"{p}: cannot read: {_one_line(e)}") from None
    if not data.strip():
        raise InputError(f"{p}: file is empty")
    try:
        verts, faces, info = _READERS[ext](p, data)
    except InputError:
        raise
    except Exception as e:  # any library or parsing failure becomes one line
        raise InputError(f"{p}: cannot read as {ext[1:].upper()}: {type(e).__name__}: {_one_line(e)}") from None
    try:
        mesh = Mesh.from_arrays(verts, faces, source=str(path))
    except InputError as e:
        raise InputError(f"{p}: {e}") from None
    logger.debug("%s: %d vertices, %s -> %d triangles", p, len(verts), info, len(faces))
    return mesh
