"""Memory needed against memory available, checked before the n x n work starts."""

from __future__ import annotations

import os

from .errors import InputError

#: the process before any n x n array (numpy, scipy, numba, the shape): measured 0.5 GB
BASE_BYTES = 0.5e9


def available_bytes() -> float:
    """Memory the process may still take: MemAvailable of /proc/meminfo, else free physical pages."""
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
        raise InputError(f"{what} with {n} samples needs about {need / 1e9:.1f} GB of memory "
                         f"({matrices:g} n x n matrices), {have / 1e9:.1f} GB are available; use fewer samples")
