"""Memory needed against memory available, checked before the n x n work starts."""

from __future__ import annotations

import os
from contextlib import contextmanager

from .errors import InputError

#: the process before any n x n array (numpy, scipy, numba, the shape): measured 0.5 GB
BASE_BYTES = 0.5e9


#: the open memory_cap blocks: (bytes, what it is), innermost last
_CAPS: list = []


@contextmanager
def memory_cap(limit: float | None, what: str):
    """Inside, :func:`check_memory` counts at most ``limit`` bytes as available (e.g. a Dask worker's
    memory limit, past which its nanny kills it); None: no change."""
    if limit is None:
        yield
        return
    _CAPS.append((float(limit), what))
    try:
        yield
    finally:
        _CAPS.pop()


def available_bytes() -> float:
    """Memory the process may still take: MemAvailable of /proc/meminfo, else free physical pages
    (at most the innermost :func:`memory_cap`)."""
    have = _system_available()
    return min(have, _CAPS[-1][0]) if _CAPS else have


def _system_available() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return float("inf")  # unknown: no refusal


def check_memory(n: int, matrices: float, what: str) -> None:
    """Refuse, with the numbers, when ``matrices`` n x n float64 arrays would not fit.

    ``matrices`` is the peak number of n x n arrays alive at once: the
    detector's peak resident memory was 0.5 GB + 2.7 x 8 n^2 bytes at n =
    3,000-10,000 (BENCHMARKS.md, scaling), so it asks for 3.
    """
    need = BASE_BYTES + matrices * 8.0 * n * n
    have = available_bytes()
    if need > have:
        capped = f" ({_CAPS[-1][1]})" if _CAPS and have == _CAPS[-1][0] else ""
        raise InputError(f"{what} with {n} samples needs about {need / 1e9:.1f} GB of memory "
                         f"({matrices:g} n x n matrices), {have / 1e9:.1f} GB are available{capped}; "
                         "use fewer samples")
