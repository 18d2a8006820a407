"""The command line's parser: the commands, their options and their help (``intrinsym --help``)."""

from __future__ import annotations

import argparse

from .._version import __version__
from ..parameters import AUTO, BY_NAME as _BY_NAME, FLAG_PARAMETERS as _FLAG_PARAMETERS, PerSample
from ..parameters import flag_help as _flag_help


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


def _pairs(text: str):
    """``auto``, a fraction of the pairs, or ``kn``: k pairs per sample (:class:`~intrinsym.parameters.PerSample`)."""
    if text == AUTO:
        return AUTO
    try:
        return PerSample(float(text[:-1])) if text.endswith("n") else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected auto, a fraction or kn (k pairs per sample), got {text!r}") from None


def _or_auto(convert):
    """``convert``, but ``auto`` stays (the kind's default)."""
    def parse(text: str):
        return AUTO if text == AUTO else convert(text)
    parse.__name__ = convert.__name__  # argparse names the type in its message
    return parse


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
    convert = {float: _float, int: _positive_int, PerSample: _pairs}
    for name in _FLAG_PARAMETERS:  # each from intrinsym.parameters' table
        q = _BY_NAME[name]
        auto = q.default == AUTO and q.type is not PerSample  # _pairs takes auto itself
        if q.type is bool:
            takes = dict(action="store_false" if q.default else "store_true")
        elif q.choices:
            takes = dict(choices=q.choices + ((AUTO,) if auto else ()))
        else:
            takes = dict(type=_or_auto(convert[q.type]) if auto else convert[q.type])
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


def _largest_blob_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--largest-blob", "--largest-part", action="store_true", dest="largest_blob",
                   help="images with several foreground blobs, meshes with several separate parts: "
                        "keep the largest")


def _one_shape(p: argparse.ArgumentParser) -> None:
    """INPUT, --out and the detector's options: what detect and segment share."""
    p.add_argument("input", metavar="INPUT", help="mesh, silhouette image or polygon file")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    _detection_options(p)
    _largest_blob_option(p)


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
    _one_shape(det)

    seg = sub.add_parser(
        "segment", parents=[common],
        help="symmetry-driven hierarchical segmentation (Sec. 7): segments in DIR/result.npz, the tree in result.json",
        description="Segment INPUT by the hierarchy of its symmetries (Xu et al. 2012, Sec. 7, Fig. 16) and write "
                    "DIR/result.json (with the tree), DIR/result.npz (with the segments) and, for a mesh, one "
                    "coloured PLY per level. A detection already in DIR for the same shape is reused; otherwise "
                    "the detector runs first, with the options below.",
    )
    seg.add_argument("--count", "-k", type=_positive_int, default=None, metavar="K",
                     help="segments wanted (default: the finest cut the hierarchy gives)")
    _one_shape(seg)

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
    w.add_argument("--kind", dest="kinds", choices=("all", "region2d", "mesh"), default="all",
                   help="the kernels of which runs (default: all)")
    w.add_argument("--processes", type=_positive_int, default=None, metavar="N",
                   help="processes (default: the machine's cores)")

    i = sub.add_parser("info", parents=[common],
                       help="describe a shape file (size, topology, the pre-processing a mesh would get)")
    i.add_argument("input", metavar="INPUT")
    _prepare_flags(i)
    _largest_blob_option(i)
    return parser
