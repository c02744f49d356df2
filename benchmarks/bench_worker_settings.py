"""What the workers of ``--jobs`` are set to, measured: Dask's defaults against the engine's, interleaved, on one batch.

Run: ``python benchmarks/bench_worker_settings.py [--photos 20] [--megapixels 4] [--repeat 2]`` (about 3 min on
two idle cores). In one run, on the same 4 MP photos as ``bench_scale.py``: the sequential loop
(``crackvision.measure.measure``, one after another in this process, OpenCV's default threads), a plain
``multiprocessing`` pool of two one-thread processes (no Dask), and ``measure_batch(jobs=2)`` on a LocalCluster
with Dask's default settings and with ``crackvision.engine.LOCAL_CLUSTER_CONFIG`` (as ``--jobs`` starts it); each
Dask configuration ``--repeat`` times, interleaved.

Prints a Markdown table: throughput against the loop, the CPU seconds per photo of the thread that runs the
tasks, and the CPU seconds of the event loops over the batch (the workers' main threads, and the thread of this
process that runs the scheduler and the nannies), read from ``/proc/self/task`` before and after the tasks (the
benchmark wraps the engine's hand-off of the results, ``crackvision.engine._collect``, to read them). Linux only.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import threading
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_scale import make_photos  # noqa: E402
import crackvision.engine as engine  # noqa: E402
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


def thread_cpu() -> dict:
    """CPU seconds (user + system) of each thread of this process so far, by thread name (run on each worker too)."""
    tick = os.sysconf("SC_CLK_TCK")
    names = {t.native_id: t.name for t in threading.enumerate()}
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat", encoding="ascii") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        name = names.get(int(tid), tid)
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


class ThreadClock:
    """Wraps the engine's hand-off of results to read every thread's CPU time before and after the tasks."""

    def __init__(self):
        self.original, self.last = engine._collect, {}

    def __call__(self, tasks, finished):
        before, here = tasks.client.run(thread_cpu), thread_cpu()
        self.original(tasks, finished)
        after, there = tasks.client.run(thread_cpu), thread_cpu()
        delta = {w: {n: v - before[w].get(n, 0.0) for n, v in after[w].items()} for w in after}
        self.last = {
            "tasks": sum(v for d in delta.values() for n, v in d.items() if "Dask-Default-Threads" in n),
            "worker_loops": sum(d.get("MainThread", 0.0) for d in delta.values()),
            "cluster_loop": there.get("IO loop", 0.0) - here.get("IO loop", 0.0),
        }


def _batch(paths, folder: Path, settings: dict, clock: ThreadClock) -> dict:
    saved = engine.LOCAL_CLUSTER_CONFIG
    engine.LOCAL_CLUSTER_CONFIG = settings
    try:
        b = measure_batch(paths, results=Path(tempfile.mkdtemp(dir=folder)) / "r.csv", jobs=2, n_boot=1000)
    finally:
        engine.LOCAL_CLUSTER_CONFIG = saved
    return {"seconds": b.seconds, **clock.last}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=20)
    ap.add_argument("--megapixels", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_workers."))
    paths = make_photos(folder, args.photos, args.megapixels)
    print(f"Load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"Command: python benchmarks/bench_worker_settings.py {' '.join(sys.argv[1:])}".rstrip())
    measure(paths[0], n_boot=10)
    t, c = time.perf_counter(), _cpu()
    for p in paths:
        measure(p, n_boot=1000)
    loop, loop_cpu = time.perf_counter() - t, (_cpu() - c) / len(paths)
    rows = [("sequential loop (OpenCV's default threads)", "1.00", f"{loop_cpu:.3f}", "–")]
    with mp.get_context("spawn").Pool(2, initializer=_pool_init, initargs=(paths[0],)) as pool:
        pool.map(_pool_task, paths[:2], chunksize=1)   # both processes started and warm, as the loop is
        t = time.perf_counter()
        cpu = pool.map(_pool_task, paths, chunksize=1)
        rows.append(("multiprocessing pool, 2 one-thread processes (no Dask)",
                     f"{loop / (time.perf_counter() - t):.2f}", f"{sum(cpu) / len(cpu):.3f}", "–"))
    configs = {"measure_batch, 2 workers, Dask's default settings": {},
               "measure_batch, 2 workers as --jobs starts them (LOCAL_CLUSTER_CONFIG)": engine.LOCAL_CLUSTER_CONFIG}
    results = {k: [] for k in configs}
    clock = ThreadClock()
    engine._collect = clock
    try:
        for _ in range(args.repeat):
            for name, cfg in configs.items():
                results[name].append(_batch(paths, folder, cfg, clock))
    finally:
        engine._collect = clock.original
    for name, runs in results.items():
        rows.append((name, " / ".join(f"{loop / r['seconds']:.2f}" for r in runs),
                     " / ".join(f"{r['tasks'] / len(paths):.3f}" for r in runs),
                     " / ".join(f"{r['worker_loops']:.2f} + {r['cluster_loop']:.2f}" for r in runs)))
    print()
    print(f"**{len(paths)} photos of {args.megapixels:g} MP, balanced, n_boot 1000** (each of {args.repeat} "
          "interleaved runs)")
    print()
    print("| how | × loop | CPU s per photo (the tasks' thread) | event loops' CPU s over the batch (workers + "
          "scheduler and nannies) |\n|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()
    print(f"Load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
