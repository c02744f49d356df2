"""CPU time of ``measure`` on the main thread against a second thread of the same process (as a Dask task runs).

Run: ``python benchmarks/bench_task_thread.py [--photos 3] [--megapixels 4]``; set ``OPENCV_FOR_THREADS_NUM=1``
(as in the workers of ``--jobs``) and optionally ``MALLOC_ARENA_MAX=1``. Prints the wall time, user and system CPU
seconds and minor page faults per photo, twice on each thread.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_scale import make_photos  # noqa: E402
from crackvision.measure import measure  # noqa: E402


def _usage():
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime, u.ru_stime, u.ru_minflt


def _measure_all(paths, label: str, n_boot: int) -> None:
    u0, s0, f0 = _usage()
    t = time.perf_counter()
    for p in paths:
        measure(p, n_boot=n_boot)
    u1, s1, f1 = _usage()
    k = len(paths)
    print(f"| {label} | {(time.perf_counter() - t) / k:.2f} | {(u1 - u0) / k:.2f} | {(s1 - s0) / k:.2f} "
          f"| {(f1 - f0) / k:.0f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=3)
    ap.add_argument("--megapixels", type=float, default=4.0)
    ap.add_argument("--n-boot", type=int, default=1000)
    args = ap.parse_args()
    paths = make_photos(Path(tempfile.mkdtemp(prefix="bench_thread.")), args.photos, args.megapixels)
    measure(paths[0], n_boot=10)  # imports
    print("| thread | wall s per photo | user s | system s | minor faults |\n|---|---|---|---|---|")
    for _ in range(2):
        _measure_all(paths, "main", args.n_boot)
    for _ in range(2):
        worker = threading.Thread(target=_measure_all, args=(paths, "second", args.n_boot))
        worker.start()
        worker.join()


if __name__ == "__main__":
    main()
