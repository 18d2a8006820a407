"""The ``intrinsym`` command line.

Exit status: 0 success, 2 bad input or usage (one line on stderr, no
traceback, no output file), 1 internal error, 3 a batch that completed with
failed shapes (each recorded in its summary), 130 interrupted, 143 terminated.

``options`` builds the parser, ``commands`` runs each command; here: logging,
the signals, and the one line every failure ends with.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading

from .._log import check_interrupt, defer_interrupt, logger, reset_interrupts, set_progress
from ..errors import InputError
from .commands import (_cmd_batch, _cmd_demo, _cmd_detect, _cmd_distances, _cmd_info, _cmd_render, _cmd_segment,
                       _cmd_warmup, summary)
from .options import build_parser

__all__ = ["build_parser", "main", "summary"]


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
    from ..warmup import finish_ahead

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
