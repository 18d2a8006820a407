"""One detection in its own process, for the scaling benchmark's time and peak memory.

``python -m bench._scaling_one MESH N SEED`` prints one JSON line: stage
times, counts and the process's peak resident memory.
"""

from __future__ import annotations

import json
import sys
import time

from ._common import peak_rss_gb, warm_up


def main() -> None:
    path, n, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    from intrinsym import _log, load_shape
    from intrinsym.pipeline import detect

    _log.set_progress(False)
    warm_up()
    shape = load_shape(path)
    base = peak_rss_gb()
    t = time.perf_counter()
    res = detect(shape, n_samples=n, rng=seed, cache=False)
    wall = time.perf_counter() - t
    print(json.dumps({"n": len(res.samples), "timings": res.timings, "wall": wall, "pairs": len(res.voting.pairs),
                      "scales": len(res.scales), "rounds": res.voting.rounds, "peak_gb": peak_rss_gb(),
                      "loaded_gb": base, "vertices": int(len(shape.vertices))}))


if __name__ == "__main__":
    main()
