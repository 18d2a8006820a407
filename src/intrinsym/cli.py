"""The ``intrinsym`` command line.

Exit status: 0 success, 2 bad input or usage (one line on stderr, no
traceback, no output file), 1 internal error, 3 a batch that completed with
failed shapes (each recorded in its summary), 130 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from . import __version__
from ._log import check_interrupt, defer_interrupt, logger, reset_interrupts, set_progress
from .errors import InputError
from .parameters import BY_NAME as _BY_NAME, FLAG_PARAMETERS as _FLAG_PARAMETERS, flag_help as _flag_help


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line plus a hint, with status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    return value


def _common() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="no progress bars, no summary; errors only")
    p.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                   help="more diagnostics (-vv: debug); internal errors show a traceback")
    return p


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _overwrite_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--overwrite", action="store_true", help=f"replace {what} (otherwise an error)")


def _detection_options(p: argparse.ArgumentParser, *, batch: bool = False) -> None:
    """The options of a detection; ``batch``: of every shape of a batch (``--workers`` is then Dask's)."""
    if batch:
        p.add_argument("--overwrite", action="store_true",
                       help="redo every shape (otherwise shapes complete from an earlier run with the same "
                            "settings are skipped)")
    else:
        _overwrite_option(p, "the result in an output folder that already holds files")
    p.add_argument("--samples", "-n", type=_positive_int, default=None, metavar="N",
                   help="samples (default 500 for 2D, 3000 for 3D, as in the paper)")
    p.add_argument("--seed", type=_positive_int, default=0, help="random seed (default 0)")
    g = p.add_argument_group("parameters (defaults: intrinsym.pipeline.DEFAULTS; --paper: the paper's values)")
    g.add_argument("--paper", action="store_true",
                   help="start from the paper's literal values (intrinsym.pipeline.PAPER) instead of the defaults")
    convert = {float: _float, int: _positive_int}
    for name in _FLAG_PARAMETERS:  # each from intrinsym.parameters' table
        q = _BY_NAME[name]
        takes = (dict(action="store_false" if q.default else "store_true") if q.type is bool
                 else dict(type=convert.get(q.type), choices=q.choices or None))
        # a flag not given leaves the default (or the --paper value) in place
        g.add_argument(q.flag, dest=name, default=argparse.SUPPRESS, help=_flag_help(name), **takes)
    _distance_options(p, cores=not batch)
    p.add_argument("--figures", action="store_true",
                   help="also write DIR/figures/: a PNG per scale, an overview strip, the pairs and some "
                        "profiles (needs: pip install 'intrinsym[render]')")
    _up_option(p)
    p.add_argument("--report", action="store_true",
                   help="also write DIR/report.html: summary, figures and an interactive view, one file "
                        "usable offline (needs: pip install 'intrinsym[render]')")


def _up_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--up", default="z", choices=("x", "y", "z", "-x", "-y", "-z"),
                   help="meshes: the axis that points up in the figures (default z, as TOSCA and the "
                        "Princeton benchmark; y for SCAPE or FAUST)")


def _distance_options(p: argparse.ArgumentParser, cores: bool = True) -> None:
    p.add_argument("--method", choices=("auto", "fmm", "fmm-coarse", "exact", "heat"), default="auto",
                   help="3D geodesic method (default auto = fmm; fmm-coarse = fmm on a copy simplified to 5 "
                        "vertices per sample; exact = MMP, the paper's)")
    if cores:
        p.add_argument("--workers", type=_positive_int, default=None, metavar="W",
                       help="cores to use (default: all)")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the distance cache")
    _prepare_flags(p)


def _prepare_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("mesh pre-processing (paper Sec. 7; defaults: intrinsym.shapes.prepare.PREPARE_DEFAULTS)")
    g.add_argument("--repair", choices=("auto", "off"), default=None,
                   help="non-manifold edges and vertices: auto splits them (rejoined at length 0), off refuses")
    g.add_argument("--fuse", choices=("auto", "off"), default=None,
                   help="separate parts: auto joins parts closer than --fuse-tolerance by bridges, off refuses")
    g.add_argument("--fuse-tolerance", type=_float, default=None, metavar="T",
                   help="widest gap a bridge crosses, in mean edge lengths (default 2)")
    g.add_argument("--voxelize", choices=("auto", "on", "off"), default=None,
                   help="inner distance in the enclosed volume: auto when the mesh has more than "
                        "--max-parts parts (default auto)")
    g.add_argument("--max-parts", type=_positive_int, default=None, metavar="K",
                   help="more separate parts than this: voxelise (default 50)")
    g.add_argument("--voxel-resolution", type=_positive_int, default=None, metavar="R",
                   help="voxels along the longest side when voxelising (default 64)")


_PREPARE_FLAGS = ("repair", "fuse", "fuse_tolerance", "voxelize", "max_parts", "voxel_resolution")


def _prepare_given(args) -> dict | None:
    """The pre-processing flags given; None when none was (so 2D inputs accept the defaults)."""
    return {k: getattr(args, k) for k in _PREPARE_FLAGS if getattr(args, k, None) is not None} or None


def _prepare_options(args, shape) -> dict | None:
    """:func:`_prepare_given`, refused on a 2D region."""
    given = _prepare_given(args)
    if given and shape.kind != "mesh":
        flags = ", ".join("--" + k.replace("_", "-") for k in given)
        raise InputError(f"{flags} apply to meshes; this is a 2D region")
    return given or None


def _largest_blob_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--largest-blob", "--largest-part", action="store_true", dest="largest_blob",
                   help="images with several foreground blobs, meshes with several separate parts: "
                        "keep the largest")


def _check_render_installed(args) -> None:
    """Refuse --figures/--report up front (before the run) when the optional packages are missing."""
    import importlib.util

    need = (["matplotlib", "pyvista"] if args.figures else []) + (["plotly"] if args.report else [])
    missing = [m for m in need if importlib.util.find_spec(m) is None]
    if missing:
        flags = " and ".join(f for f, on in (("--figures", args.figures), ("--report", args.report)) if on)
        raise InputError(f"{flags} need(s) {', '.join(missing)}: pip install 'intrinsym[render]'")


def _run_detection(shape, args, folder: Path) -> int:
    _write(shape, args, folder, _detected(shape, args))
    return 0


def _detected(shape, args):
    """The detection the options ask for (checked first)."""
    from .pipeline import detect

    params = _parameters_of(args)
    if args.method != "auto" and shape.kind != "mesh":
        raise InputError(f"--method {args.method} applies to meshes; this is a 2D region")
    _compile_first(shape.kind, args)
    return detect(shape, n_samples=args.samples, rng=args.seed, distance_method=args.method,
                  workers=args.workers, cache=not args.no_cache, prepare=_prepare_options(args, shape), **params)


def _parameters_of(args) -> dict:
    """The detection parameters the options give (seed and pictures checked first)."""
    from .parameters import PAPER

    _check_seed(args.seed)
    if args.figures or args.report:
        _check_render_installed(args)
    # every value of the paper's reading (not only those with a flag), then the flags given
    params = dict(PAPER) if args.paper else {}
    params.update({name: getattr(args, name) for name in _FLAG_PARAMETERS if hasattr(args, name)})
    return params


def _write(shape, args, folder: Path, result, *, segmentation=None, say: bool = True) -> None:
    """Write the result (and the pictures asked for) into ``folder``; print its summary when ``say``."""
    from .outputs import write_result

    extra = None
    if args.figures or args.report:
        from .render import pictures

        extra = pictures(figures=args.figures, report=args.report, up=args.up, segmentation=segmentation)
    write_result(result, folder, shape=shape, extra=extra, segmentation=segmentation)
    args.written = folder / "result.json"
    if say and not args.quiet:
        print(summary(result, folder))


def _compile_first(kind: str, args) -> None:
    """On a first run (no compiled kernels in numba's cache) compile them as the run goes and, on the
    other cores, ahead of it (:func:`~.warmup.compile_ahead`), and say so.

    ``INTRINSYM_WARMUP=0`` turns this off (the run then compiles what it uses, in one process, silently).
    """
    from .warmup import compile_ahead, compiled

    if os.environ.get("INTRINSYM_WARMUP", "1") == "0" or compiled(kind):
        return
    helpers = compile_ahead(kind)
    if not args.quiet:
        ahead = f", {helpers} more process{'es' if helpers > 1 else ''} compiling ahead of it" if helpers else ""
        print(f"intrinsym: first run: compiling the numba kernels once, as the run goes{ahead} "
              "(`intrinsym warmup` does it ahead)", file=sys.stderr, flush=True)


def _cmd_warmup(args) -> int:
    from .warmup import KINDS, warmup

    if args.processes is not None and args.processes < 1:
        raise InputError(f"--processes must be at least 1, got {args.processes}")
    kinds = KINDS if args.kind == "all" else (args.kind,)
    if not args.quiet:
        print("compiling the numba kernels of " + " and ".join(kinds) + " runs ...", file=sys.stderr, flush=True)
    done = warmup(kinds=kinds, processes=args.processes)
    if not args.quiet:
        print(f"compiled {done['kernels']} kernels in {len(done['processes'])} processes "
              f"({', '.join(f'{s:.0f}' for s in done['processes'])} s): {done['total']:.0f} s")
    return 0


def summary(result, folder) -> str:
    """The one-screen summary printed at the end of a run."""
    t = result.timings
    lines = [f"{result.shape.get('kind')} {result.shape.get('source')}: {len(result.samples)} samples, "
             f"{len(result.voting.pairs)} symmetric pairs in {result.voting.kept} sets, "
             f"{len(result.scales)} scales (largest first)"
             + (f", from {len(result.raw_scales)} before the compaction" if result.raw_scales else "")]
    for k, sc in enumerate(result.scales):
        real = [s for s in sc.symmetries if not s.void]
        sizes = ", ".join(str(len(s.samples)) + ("" if s.parent is None else f" in {s.parent[0]}.{s.parent[1]}")
                          for s in real) or "none"
        void = len(sc.symmetries) - len(real)
        lines.append(f"  scale {k}: {sc.scale:.4g}  {len(sc.pairs)} pairs, {len(real)} symmetries "
                     f"(samples: {sizes})" + (f", {void} void" if void or not result.raw_scales else ""))
    lines.append("  time: " + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()))
    extra = [f"{name}/" for name in ("meshes", "figures") if (Path(folder) / name).is_dir()]
    extra += ["report.html"] if (Path(folder) / "report.html").is_file() else []
    lines.append(f"wrote {Path(folder) / 'result.json'}, result.npz" + "".join(f", {e}" for e in extra))
    return "\n".join(lines)


def _cmd_detect(args) -> int:
    from .shapes import load_shape

    folder = _check_output_folder(args.out, args.overwrite)
    shape = load_shape(args.input, largest_blob=args.largest_blob)
    return _run_detection(shape, args, folder)


def _check_output_folder(out: str, overwrite: bool) -> Path:
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--out {out!r} exists and is not a folder")
    if folder.is_dir() and not overwrite and any(folder.iterdir()):
        raise InputError(f"output folder {out!r} already holds files; pass --overwrite to replace its result")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output folder's parent {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK) or (folder.exists() and not os.access(folder, os.W_OK)):
        raise InputError(f"output folder {out!r} is not writable")
    return folder


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = _Parser(
        prog="intrinsym",
        description="Multi-scale partial intrinsic symmetry detection (Xu et al. 2012) "
                    "for 2D silhouettes and polygons and 3D triangle meshes.",
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"intrinsym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    d = sub.add_parser(
        "distances", parents=[common],
        help="sample a shape and write its intrinsic distance matrix (NPZ)",
        description="Sample INPUT uniformly and write the samples and their n x n intrinsic "
                    "distance matrix (inner distance in 2D, geodesic in 3D) to an NPZ file.",
    )
    d.add_argument("input", metavar="INPUT",
                   help="mesh (.obj .off .ply .stl), silhouette image (.png .gif .bmp) "
                        "or polygon (.json .csv)")
    d.add_argument("--samples", "-n", type=_positive_int, default=None, metavar="N",
                   help="number of samples (default: 500 for 2D, 3000 for 3D, as in the paper)")
    d.add_argument("--out", "-o", required=True, metavar="FILE.npz", help="output file")
    _overwrite_option(d, "an existing output file")
    d.add_argument("--seed", type=_positive_int, default=0, help="random seed (default 0)")
    _distance_options(d)
    d.add_argument("--cache-dir", default=None, help="distance cache folder")
    _largest_blob_option(d)

    det = sub.add_parser(
        "detect", parents=[common],
        help="detect multi-scale partial intrinsic symmetries; write DIR/result.json and result.npz",
        description="Run the detector (Xu et al. 2012) on INPUT and write DIR/result.json and "
                    "DIR/result.npz.",
    )
    det.add_argument("input", metavar="INPUT", help="mesh, silhouette image or polygon file")
    det.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    _detection_options(det)
    _largest_blob_option(det)

    seg = sub.add_parser(
        "segment", parents=[common],
        help="symmetry-driven hierarchical segmentation (Sec. 7): segments in DIR/result.npz, the tree in result.json",
        description="Segment INPUT by the hierarchy of its symmetries (Xu et al. 2012, Sec. 7, Fig. 16) and write "
                    "DIR/result.json (with the tree), DIR/result.npz (with the segments) and, for a mesh, one "
                    "coloured PLY per level. A detection already in DIR for the same shape is reused; otherwise "
                    "the detector runs first, with the options below.",
    )
    seg.add_argument("input", metavar="INPUT", help="mesh, silhouette image or polygon file")
    seg.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    seg.add_argument("--count", "-k", type=_positive_int, default=None, metavar="K",
                     help="segments wanted (default: the finest cut the hierarchy gives)")
    _detection_options(seg)
    _largest_blob_option(seg)

    b = sub.add_parser(
        "batch", parents=[common],
        help="detect on a collection of shapes, one Dask task per shape: DIR/<name>/, DIR/summary.csv, index.html",
        description="Run the detector on every shape INPUTS name, one task per shape on a Dask LocalCluster of "
                    "this machine or on an existing scheduler (--scheduler), and write DIR/<name>/ for each (as "
                    "detect writes it), DIR/summary.csv, DIR/summary.json and DIR/index.html. A failing shape is "
                    "recorded and the rest go on; a rerun skips the shapes complete with the same settings. Mesh "
                    "options (--method, pre-processing) leave 2D shapes alone. Exit status 3: some shapes failed. "
                    "Needs: pip install 'intrinsym[dask]'.",
    )
    b.add_argument("inputs", nargs="+", metavar="INPUTS",
                   help="shape files, folders (every shape file under them), globs ('data/**/*.off') or text "
                        "files (.txt, .lst) listing paths, one per line")
    b.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder (made if missing)")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:8786); default: a LocalCluster of this machine")
    b.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                   help="local cluster: worker processes of one thread each (default: the cores, at most one "
                        "per shape); each detection uses the cores divided among them")
    b.add_argument("--memory-limit", default="auto", metavar="BYTES",
                   help="local cluster: memory per worker (default auto: the machine's shared among them; e.g. "
                        "4GB); a shape that would need more is refused with the numbers")
    b.add_argument("--dashboard", default=":8787", metavar="ADDRESS",
                   help="local cluster: the dashboard's address (default :8787; :0 any free port; none: off)")
    _detection_options(b, batch=True)
    _largest_blob_option(b)

    demo = sub.add_parser(
        "demo", parents=[common],
        help="run the pipeline on a built-in shape (three figures on a base)",
        description="Run the detector on the demo shape (three identical mirror-symmetric figures "
                    "standing on a base) and write DIR/result.json and DIR/result.npz.",
    )
    demo.add_argument("--out", "-o", default="intrinsym-demo", metavar="DIR",
                      help="output folder (default ./intrinsym-demo)")
    _detection_options(demo)

    r = sub.add_parser(
        "render", parents=[common],
        help="draw a saved result: DIR/figures/ and, with --report, DIR/report.html",
        description="Render the figures (and the report) of a result that detect or demo wrote to DIR. "
                    "The shape is read back from the result's source (a file, or the generator call of "
                    "the demo) unless --shape gives it.",
    )
    r.add_argument("folder", metavar="DIR", help="a folder written by intrinsym detect or demo")
    r.add_argument("--shape", default=None, metavar="INPUT", help="the shape the result was computed on")
    r.add_argument("--report", action="store_true", help="also write DIR/report.html")
    _up_option(r)
    _largest_blob_option(r)

    w = sub.add_parser(
        "warmup", parents=[common],
        help="compile the numba kernels once, on every core (a first run does it too)",
        description="Compile the numba kernels of 2D and 3D runs into numba's cache, in parallel "
                    "processes, so that no later run waits for them (for install scripts and images).",
    )
    w.add_argument("--kind", choices=("all", "region2d", "mesh"), default="all",
                   help="the kernels of which runs (default: all)")
    w.add_argument("--processes", type=_positive_int, default=None, metavar="N",
                   help="processes (default: the machine's cores)")

    i = sub.add_parser("info", parents=[common],
                       help="describe a shape file (size, topology, the pre-processing a mesh would get)")
    i.add_argument("input", metavar="INPUT")
    _prepare_flags(i)
    _largest_blob_option(i)
    return parser


def _configure_logging(verbosity: int, quiet: bool) -> None:
    level = logging.WARNING
    if quiet:
        level = logging.ERROR
    elif verbosity >= 2:
        level = logging.DEBUG
    elif verbosity == 1:
        level = logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("intrinsym: %(message)s"))
    logger.handlers[:] = [handler]
    logger.setLevel(level)


def _check_output_path(out: str, suffix: str, overwrite: bool) -> Path:
    path = Path(out)
    if path.suffix.lower() != suffix:
        raise InputError(f"output file must end in {suffix}, got {out!r}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"output folder {str(parent)!r} is not writable")
    if path.is_dir():
        raise InputError(f"output {out!r} is a folder, expected a file name")
    if path.exists() and not overwrite:
        raise InputError(f"output file {out!r} exists; pass --overwrite to replace it")
    return path


def _write_npz_atomic(path: Path, arrays: dict) -> None:
    import numpy as np

    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.",
                               suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _distance_arrays(shape, samples, dist, source: str, seed: int) -> dict:
    """What a distances NPZ holds (documented in the README)."""
    import numpy as np

    arrays = {
        "positions": np.asarray(samples.positions),
        "distances": np.asarray(dist.matrix),
        "diameter": np.float64(dist.diameter),
        "spacing": np.float64(samples.spacing),
        "method": np.str_(dist.method),
        "kind": np.str_(shape.kind),
        "source": np.str_(source),
        "seed": np.int64(seed),
    }
    if samples.face is not None:
        arrays.update(face=np.asarray(samples.face), barycentric=np.asarray(samples.barycentric),
                      vertex=np.asarray(samples.vertex))
    if dist.preparation is not None:
        import json

        arrays["preparation"] = np.str_(json.dumps(dist.preparation))
    return arrays


def _check_seed(seed: int) -> None:
    if seed < 0:
        raise InputError(f"--seed must be non-negative, got {seed}")


def _cmd_segment(args) -> int:
    from .outputs.result_json import check_shape_matches, read_result
    from .segmentation.segment import segment
    from .shapes import load_shape

    if args.count is not None and args.count < 1:
        raise InputError(f"--count must be at least 1, got {args.count}")
    folder = Path(args.out)
    shape = load_shape(args.input, largest_blob=args.largest_blob)
    reused = (folder / "result.json").is_file() and not args.overwrite
    if reused:
        # a detection of this shape is reused (the detection options then do not apply)
        result = read_result(folder)
        check_shape_matches(shape, result)
        if args.figures or args.report:
            _check_render_installed(args)
    else:
        folder = _check_output_folder(args.out, args.overwrite)
        result = _detected(shape, args)
    seg = segment(shape, result, args.count)
    _write(shape, args, folder, result, segmentation=seg, say=not reused)
    if not args.quiet:
        asked = "" if args.count is None else f" (asked {args.count})"
        print(f"{seg.n_segments} segments{asked} from a hierarchy of {len(seg.hierarchy.nodes)} nodes in "
              f"{len(seg.levels)} levels: {folder / 'result.npz'} (segments)"
              + (f", {folder / 'meshes'}/segments_level_*.ply" if shape.kind == "mesh" else ""))
    return 0


def _cmd_batch(args) -> int:
    from .batch import BatchSettings, expand_inputs, plan_items, run_batch
    from .outputs.summary import summary_text

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if args.scheduler is not None and (args.workers is not None or args.memory_limit != "auto"):
        raise InputError("--workers and --memory-limit size a local cluster; an existing scheduler (--scheduler) "
                         "has its own workers")
    if args.memory_limit != "auto":
        _check_bytes(args.memory_limit)
    folder = Path(args.out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--out {args.out!r} exists and is not a folder")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output folder's parent {str(parent)!r} does not exist")
    if not os.access(folder if folder.exists() else parent, os.W_OK):
        raise InputError(f"output folder {args.out!r} is not writable")
    if args.report:
        args.figures = True  # the index shows each shape's overview picture
    settings = BatchSettings(n_samples=args.samples, seed=args.seed, parameters=_parameters_of(args),
                             distance_method=args.method, cache=not args.no_cache, prepare=_prepare_given(args),
                             largest_blob=args.largest_blob, figures=args.figures, report=args.report, up=args.up)
    items = plan_items(expand_inputs(args.inputs, exclude=folder))
    if not items:
        raise InputError(f"no shape to run: every input lies in the output folder {args.out!r}")
    args.left = f"the shapes finished in {folder} are complete; run it again for the rest"
    dashboard = None if args.dashboard.lower() == "none" else args.dashboard
    run = run_batch(items, folder, settings, scheduler=args.scheduler, workers=args.workers,
                    overwrite=args.overwrite, dashboard=dashboard, memory_limit=args.memory_limit,
                    say=(lambda line: None) if args.quiet else
                        (lambda line: print(f"intrinsym: {line}", file=sys.stderr, flush=True)))
    if not args.quiet:
        print(summary_text(run, folder))
    return 3 if run.count("error") else 0


def _check_bytes(text: str) -> None:
    try:
        from dask.utils import parse_bytes
    except ImportError:
        return  # the batch then says Dask is missing
    try:
        ok = parse_bytes(text) > 0
    except (ValueError, TypeError):
        ok = False
    if not ok:
        raise InputError(f"--memory-limit must be a size such as 4GB or 500MB (or auto), got {text!r}")


def _cmd_demo(args) -> int:
    from .shapes.generate import figures_on_base

    folder = _check_output_folder(args.out, args.overwrite)
    shape = figures_on_base(3)
    code = _run_detection(shape, args, folder)
    if not args.quiet:
        print(f"demo shape: {shape.source} (three identical mirror-symmetric figures on a base)")
    return code


def _cmd_render(args) -> int:
    from .outputs.result_json import check_shape_matches, read_result, shape_of_result
    from .render import render_saved
    from .shapes import load_shape

    args.figures = True
    _check_render_installed(args)
    folder = Path(args.folder)
    result = read_result(folder)
    if args.shape is not None:
        shape = load_shape(args.shape, largest_blob=args.largest_blob)
        check_shape_matches(shape, result)
    else:
        shape = shape_of_result(result, largest_blob=args.largest_blob)
    written = render_saved(folder, shape, result, report=args.report, up=args.up)
    args.written = folder / "figures"
    if not args.quiet:
        print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _cmd_distances(args) -> int:
    from .distances import intrinsic_distances
    from .sampling import sample_shape
    from .shapes import load_shape

    out = _check_output_path(args.out, ".npz", args.overwrite)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    _check_seed(args.seed)
    shape = load_shape(args.input, largest_blob=args.largest_blob)
    if args.method not in ("auto",) and shape.kind != "mesh":
        raise InputError(f"--method {args.method} applies to meshes; {args.input} is a 2D region "
                         "(its inner distance is always exact)")
    n = args.samples if args.samples is not None else (3000 if shape.kind == "mesh" else 500)
    samples = sample_shape(shape, n, rng=args.seed)
    prepare = _prepare_options(args, shape)
    dist = intrinsic_distances(shape, samples, method=args.method, workers=args.workers,
                               cache=not args.no_cache, cache_dir=args.cache_dir, prepare=prepare)
    arrays = _distance_arrays(shape, samples, dist, str(args.input), args.seed)
    _write_npz_atomic(out, arrays)
    args.written = out
    if not args.quiet:
        how = "from cache" if dist.from_cache else f"in {dist.seconds:.1f} s"
        print(f"wrote {out}: {len(samples)} samples of {shape.kind} {args.input}, "
              f"{dist.method} distances {how}, L_X = {dist.diameter:.6g}")
    return 0


def _cmd_info(args) -> int:
    import json

    from .shapes import load_shape

    shape = load_shape(args.input, largest_blob=args.largest_blob)
    doc = shape.describe()
    given = _prepare_options(args, shape)  # refuses the flags on a 2D region
    if shape.kind == "mesh":
        # what detect and distances would do to it before its distances (or why they refuse it)
        from .shapes.prepare import prepare_mesh

        try:
            doc["preparation"] = prepare_mesh(shape, **(given or {})).describe()
        except InputError as e:
            doc["preparation"] = {"refused": str(e)}
    print(json.dumps(doc, indent=2))
    return 0


class _Terminated(KeyboardInterrupt):
    """SIGTERM as a KeyboardInterrupt (raised at a progress step, as Ctrl-C's): the same clean-up runs."""


_SIGNALLED = []


def _on_signal(signum, frame):
    """Ctrl-C or SIGTERM: stop at the next progress step (:func:`intrinsym._log.defer_interrupt`);
    a second signal stops at once."""
    exc = _Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
    again = bool(_SIGNALLED)
    _SIGNALLED.append(signum)
    if again:
        raise exc
    defer_interrupt(exc)


def _quiet_after_signal(default):
    """An unraisable-exception hook: after a signal, errors in destructors (of an object the
    interrupt left half built, e.g. llvmlite's during a numba compilation) are its echoes and are
    not printed, as the run's one line says it all; before one, ``default`` prints them."""
    def hook(unraisable):
        if not _SIGNALLED:
            default(unraisable)
    return hook


def _interrupted(exc: KeyboardInterrupt, args) -> int:
    """The one line an interrupted run ends with: what it leaves behind (outputs are atomic)."""
    term = isinstance(exc, _Terminated)
    written = getattr(args, "written", None)
    left = getattr(args, "left", None) or (f"{written} is complete" if written is not None else "no output written")
    print(f"intrinsym: {'terminated (SIGTERM)' if term else 'interrupted'}; {left}", file=sys.stderr)
    return 143 if term else 130


def _main(argv, run: dict) -> int:
    """:func:`main` inside its handlers; ``run["args"]`` gets the parsed arguments (for them)."""
    parser = build_parser()
    args = run["args"] = parser.parse_args(argv)
    args.quiet = getattr(args, "quiet", False)
    args.verbose = getattr(args, "verbose", 0) or 0
    _configure_logging(args.verbose, args.quiet)
    set_progress(not args.quiet)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    handler = {"batch": _cmd_batch, "demo": _cmd_demo, "detect": _cmd_detect, "distances": _cmd_distances,
               "info": _cmd_info, "render": _cmd_render, "segment": _cmd_segment,
               "warmup": _cmd_warmup}[args.command]
    from .warmup import finish_ahead

    try:
        code = handler(args)
    except BaseException:
        finish_ahead(cancel=True)
        raise
    finish_ahead()  # the kernels the run did not reach, for the next run
    return code


def _chained_interrupt(exc: BaseException):
    """The KeyboardInterrupt in ``exc``'s chain of causes and contexts, if any."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C and SIGTERM (a scheduler's kill, `timeout`) stop the run at its
    # next progress step (a second one at once) and unwind, so the temporary
    # outputs are removed; from the first line on, as a run's first steps
    # import numpy and numba (seconds). Handlers live in the main thread only.
    in_main = threading.current_thread() is threading.main_thread()
    _SIGNALLED.clear()
    reset_interrupts()
    previous = {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGTERM, signal.SIGINT)} if in_main else {}
    hook = sys.unraisablehook
    sys.unraisablehook = _quiet_after_signal(hook)
    run = {}
    try:
        code = _main(argv, run)
        check_interrupt()  # a signal after the last progress step: the run is done, and says so
        return code
    except InputError as exc:
        print(f"intrinsym: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        return _interrupted(exc, run.get("args"))
    except MemoryError:
        print("intrinsym: error: out of memory; try fewer samples", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - the last line of defence
        # a signal that lands inside a compiled (numba) call comes back as a
        # SystemError whose context is the KeyboardInterrupt
        interrupt = _chained_interrupt(exc)
        if interrupt is not None:
            return _interrupted(interrupt, run.get("args"))
        if getattr(run.get("args"), "verbose", 0):
            raise
        print(f"intrinsym: internal error: {type(exc).__name__}: {exc} "
              "(rerun with --verbose for the traceback)", file=sys.stderr)
        return 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        sys.unraisablehook = hook
