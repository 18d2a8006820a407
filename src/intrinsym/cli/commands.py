"""The commands: ``_cmd_NAME(args)`` runs ``intrinsym NAME`` on its parsed arguments and returns the exit
status; the checks of their options, and the summary a run prints."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from ..errors import InputError
from ..parameters import FLAG_PARAMETERS as _FLAG_PARAMETERS
from .options import _PREPARE_FLAGS


def _prepare_given(args) -> dict | None:
    """The pre-processing flags given; None when none was (so 2D inputs accept the defaults)."""
    return {k: getattr(args, k) for k in _PREPARE_FLAGS if getattr(args, k, None) is not None} or None


def _prepare_options(args, shape) -> dict | None:
    """:func:`_prepare_given`, refused on a 2D region."""
    from ..distances import distance_options

    given, offers = _prepare_given(args), distance_options(shape)
    if given and not offers.preprocessing:
        flags = ", ".join("--" + k.replace("_", "-") for k in given)
        raise InputError(f"{flags} apply to meshes; this is a {offers.name}")
    return given or None


def _check_method(args, shape, what: str) -> None:
    """``--method`` among those of the shape's kind (``what``: how the message names the shape)."""
    from ..distances import distance_options

    offers = distance_options(shape)
    if args.method != "auto" and args.method not in offers.methods:
        raise InputError(f"--method {args.method} applies to meshes; {what} is a {offers.name}"
                         + ("" if offers.methods != ("inner",) else " (its inner distance is always exact)"))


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
    from ..pipeline import detect

    params = _parameters_of(args)
    _check_method(args, shape, "this")
    _compile_first(shape.kind, args)
    return detect(shape, n_samples=args.samples, rng=args.seed, distance_method=args.method,
                  workers=args.workers, cache=not args.no_cache, prepare=_prepare_options(args, shape), **params)


def _parameters_of(args) -> dict:
    """The detection parameters the options give (seed and pictures checked first)."""
    from ..parameters import PAPER

    _check_seed(args.seed)
    if args.figures or args.report:
        _check_render_installed(args)
    # every value of the paper's reading (not only those with a flag), then the flags given
    params = dict(PAPER) if args.paper else {}
    params.update({name: getattr(args, name) for name in _FLAG_PARAMETERS if hasattr(args, name)})
    return params


def _write(shape, args, folder: Path, result, *, segmentation=None, say: bool = True) -> None:
    """Write the result (and the pictures asked for) into ``folder``; print its summary when ``say``."""
    from ..outputs import write_result

    extra = None
    if args.figures or args.report:
        from ..render import pictures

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
    from ..warmup import compile_ahead, compiled

    if os.environ.get("INTRINSYM_WARMUP", "1") == "0" or compiled(kind):
        return
    helpers = compile_ahead(kind)
    if not args.quiet:
        ahead = f", {helpers} more process{'es' if helpers > 1 else ''} compiling ahead of it" if helpers else ""
        print(f"intrinsym: first run: compiling the numba kernels once, as the run goes{ahead} "
              "(`intrinsym warmup` does it ahead)", file=sys.stderr, flush=True)


def _cmd_warmup(args) -> int:
    from ..warmup import KINDS, warmup

    if args.processes is not None and args.processes < 1:
        raise InputError(f"--processes must be at least 1, got {args.processes}")
    kinds = KINDS if args.kinds == "all" else (args.kinds,)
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
    from ..shapes import load_shape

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
    from ..outputs.result_json import save_npz

    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.",
                               suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            save_npz(fh, arrays)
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
    from ..outputs.result_json import check_shape_matches, read_result
    from ..segmentation.segment import segment
    from ..shapes import load_shape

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
              + (f", {folder / 'meshes'}/segments_level_*.ply" if (folder / "meshes").is_dir() else ""))
    return 0


def _cmd_batch(args) -> int:
    from ..batch import BatchSettings, expand_inputs, plan_items, run_batch
    from ..outputs.summary import summary_text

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
    from ..shapes.generate import figures_on_base

    folder = _check_output_folder(args.out, args.overwrite)
    shape = figures_on_base(3)
    code = _run_detection(shape, args, folder)
    if not args.quiet:
        print(f"demo shape: {shape.source} (three identical mirror-symmetric figures on a base)")
    return code


def _cmd_render(args) -> int:
    from ..outputs.result_json import check_shape_matches, read_result, shape_of_result
    from ..render import render_saved
    from ..shapes import load_shape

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
    from ..distances import intrinsic_distances
    from ..sampling import sample_shape
    from ..shapes import load_shape

    out = _check_output_path(args.out, ".npz", args.overwrite)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    _check_seed(args.seed)
    shape = load_shape(args.input, largest_blob=args.largest_blob)
    _check_method(args, shape, args.input)
    n = args.samples if args.samples is not None else shape.default_samples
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

    from ..shapes import load_shape

    shape = load_shape(args.input, largest_blob=args.largest_blob)
    doc = shape.describe()
    from ..distances import distance_options, prepared

    given = _prepare_options(args, shape)  # refuses the flags on a 2D region
    if distance_options(shape).preprocessing:
        # what detect and distances would do to it before its distances (or why they refuse it)
        try:
            doc["preparation"] = prepared(shape, given).describe()
        except InputError as e:
            doc["preparation"] = {"refused": str(e)}
    print(json.dumps(doc, indent=2))
    return 0
