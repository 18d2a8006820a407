"""What every benchmark section shares: the run's settings, the machine line, tables, timing."""

from __future__ import annotations

import os
import platform
import resource
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

#: the shared data folder's default place, beside the project
DEFAULT_DATA = ROOT.parent / "shared" / "data"


@dataclass(frozen=True)
class Context:
    """One run of the benchmark command.

    ``quick`` shrinks every section (fewer shapes, seeds and samples) so that
    the whole command checks its own code in a few minutes; its figures are
    not the benchmark.
    """

    data: Path
    figures: Path
    quick: bool = False
    seed: int = 0

    def path(self, rel: str) -> Path:
        return self.data / rel

    def has(self, rel: str) -> bool:
        return (self.data / rel).exists()

    def pick(self, full, quick):
        """``full`` for the benchmark, ``quick`` for ``--quick``."""
        return quick if self.quick else full


def machine() -> str:
    cpu = "unknown cpu"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = ""
    try:
        with open("/proc/meminfo") as fh:
            kb = int(fh.readline().split()[1])
        mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, Python {platform.python_version()}"


def table(header: list[str], rows: list[list], align: str | None = None) -> str:
    """A Markdown table; ``align`` one letter per column, ``l`` or ``r`` (default: first left, rest right)."""
    align = align or "l" + "r" * (len(header) - 1)
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" if a == "l" else "---:" for a in align) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def f2(x, digits: int = 2) -> str:
    """A number to ``digits`` decimals, or a dash for a missing one."""
    return "-" if x is None or x != x else f"{x:.{digits}f}"


def span(values, digits: int = 2) -> str:
    """``lo-hi`` of some numbers (one number when they agree at that precision)."""
    vals = [v for v in values if v is not None and v == v]
    if not vals:
        return "-"
    lo, hi = f"{min(vals):.{digits}f}", f"{max(vals):.{digits}f}"
    return lo if lo == hi else f"{lo}-{hi}"


def peak_rss_gb() -> float:
    """Peak resident memory of this process and its finished children so far, GB."""
    self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(self, kids) * 1024 / 1e9


def progress(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def warm_up() -> None:
    """Load numba's compiled code (cached on disk) outside any timing: one tiny 2D and one tiny 3D run."""
    from intrinsym.pipeline import detect
    from intrinsym.shapes.generate import figures_on_base, figures_on_base_mesh

    detect(figures_on_base(2), n_samples=150, rng=0, cache=False)
    detect(figures_on_base_mesh(1, voxel=1.2), n_samples=150, rng=0, cache=False)
