"""What the workers of ``--jobs`` are set to, measured: each setting against the default, interleaved, on one batch.

Run: ``python benchmarks/bench_worker_settings.py [--photos 16] [--megapixels 4] [--repeat 2]`` (about 4 min on
two idle cores). In one run, on the same 4 MP photos as ``bench_scale.py``: the sequential loop
(``crackvision.measure.measure``, one after another in this process, OpenCV's default threads), a plain
``multiprocessing`` pool of two one-thread processes (no Dask), and ``measure_batch(jobs=2)`` with the workers as
``crackvision.engine`` starts them, then with two OpenCV threads per worker; each configuration ``--repeat``
times, interleaved.
Prints a Markdown table: throughput against the loop and CPU seconds per photo.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_scale import make_photos  # noqa: E402
from crackvision.batch import measure_batch  # noqa: E402
from crackvision.measure import measure  # noqa: E402


def _cpu() -> float:
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime + u.ru_stime


def _pool_task(path: str) -> float:
    c = _cpu()
    measure(path, n_boot=1000)
    return _cpu() - c


def _pool_init(first: str) -> None:
    import cv2

    cv2.setNumThreads(1)
    measure(first, n_boot=10)


def _batch(paths, folder: Path, config: dict) -> tuple[float, float]:
    import dask

    with dask.config.set(config):
        b = measure_batch(paths, results=Path(tempfile.mkdtemp(dir=folder)) / "r.csv", jobs=2, n_boot=1000)
    return b.seconds, b.cpu_seconds / len(paths)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=16)
    ap.add_argument("--megapixels", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    import dask
    import distributed  # noqa: F401  (its configuration defaults)

    folder = Path(tempfile.mkdtemp(prefix="bench_workers."))
    paths = make_photos(folder, args.photos, args.megapixels)
    print(f"Load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"Command: python benchmarks/bench_worker_settings.py {' '.join(sys.argv[1:])}".rstrip())
    measure(paths[0], n_boot=10)
    t, c = time.perf_counter(), _cpu()
    for p in paths:
        measure(p, n_boot=1000)
    loop, loop_cpu = time.perf_counter() - t, (_cpu() - c) / len(paths)
    rows = [("sequential loop (OpenCV's default threads)", 1.0, loop_cpu)]
    with mp.get_context("spawn").Pool(2, initializer=_pool_init, initargs=(paths[0],)) as pool:
        pool.map(_pool_task, paths[:2], chunksize=1)   # both processes started and warm, as the loop is
        t = time.perf_counter()
        cpu = pool.map(_pool_task, paths, chunksize=1)
        rows.append(("multiprocessing pool, 2 one-thread processes (no Dask)", loop / (time.perf_counter() - t),
                     sum(cpu) / len(cpu)))
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    configs = {"measure_batch, 2 workers as --jobs starts them": {},
               "measure_batch, 2 workers, 2 OpenCV threads each": {"distributed.nanny.pre-spawn-environ":
                                                                   {**environ, "OPENCV_FOR_THREADS_NUM": 2}}}
    results = {k: [] for k in configs}
    for _ in range(args.repeat):
        for name, cfg in configs.items():
            results[name].append(_batch(paths, folder, cfg))
    for name, runs in results.items():
        rows.append((name, " / ".join(f"{loop / s:.2f}" for s, _ in runs), " / ".join(f"{c:.3f}" for _, c in runs)))
    print()
    print(f"**{len(paths)} photos of {args.megapixels:g} MP, balanced, n_boot 1000** (× loop and CPU s per photo "
          f"of each of {args.repeat} interleaved runs)")
    print()
    print("| how | × loop | CPU s per photo |\n|---|---|---|")
    for name, x, c in rows:
        xs = x if isinstance(x, str) else f"{x:.2f}"
        cs = c if isinstance(c, str) else f"{c:.3f}"
        print(f"| {name} | {xs} | {cs} |")
    print()
    print(f"Load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
