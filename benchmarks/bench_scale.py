"""Scale-out on Dask: batch measure and ensembles with 1 and 2 workers against the plain sequential loop.

Run: ``python benchmarks/bench_scale.py`` (the issue's sizes: 40 photos of ~4 MP and 24 paper-size runs; about
20-30 min on two loaded cores), or smaller with ``--photos 12 --megapixels 1 --runs 8``.

In one run, on the same inputs:

1. the sequential loop (``crackvision.measure.measure`` / ``run_simulation`` + ``write_run`` one after another,
   no Dask), :func:`crackvision.batch.measure_batch` / :func:`sim.ensemble.run_ensemble` with ``jobs=1`` and
   ``jobs=2`` (a LocalCluster of that many worker processes, one thread each);
2. throughput (tasks per minute) and its ratio to the loop; the cluster's start-up is reported apart and
   not counted in the throughput (it is paid once per command);
3. the per-task overhead of Dask: (time with 1 worker - loop time) / tasks;
4. the CPU time per task and the cores kept busy (CPU time of the loop's process, or of the workers together,
   over the wall time): a loop that keeps more than one core busy (OpenCV's threads) cannot be sped up by
   2 / 1 on two cores, at most by 2 / its cores;
5. the peak resident memory of each worker (``VmHWM``: ``ru_maxrss`` survives ``exec`` and would give a worker
   the peak of the process it was started from).

Prints a Markdown table with the machine and the command line.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from _machine import machine_line  # noqa: E402
from crackvision.batch import measure_batch  # noqa: E402
from crackvision.engine import _peak_rss  # noqa: E402
from crackvision.measure import measure  # noqa: E402
from crackvision.render import render_mosaic  # noqa: E402
from crackvision.synth import centroidal_voronoi  # noqa: E402
from sim.ensemble import run_ensemble, run_member  # noqa: E402


def make_photos(folder: Path, count: int, megapixels: float) -> list[str]:
    side = int(round(np.sqrt(megapixels * 1e6)))
    paths = []
    for k in range(count):
        cells = 250 + 10 * (k % 7)
        img, _ = render_mosaic(centroidal_voronoi(cells, size=(side, side), rng=k, tol=1e-4), crack_width=5,
                               blur=0.8, rng=k)
        p = folder / f"photo{k:03d}.jpg"
        cv2.imwrite(str(p), img, [cv2.IMWRITE_JPEG_QUALITY, 92])
        paths.append(str(p))
    return paths


def timed_cluster_start(jobs: int) -> float:
    from distributed import Client, LocalCluster

    t = time.perf_counter()
    with LocalCluster(n_workers=jobs, threads_per_worker=1, dashboard_address=":0") as cl, Client(cl):
        pass
    return time.perf_counter() - t


def bench_photos(folder: Path, paths: list[str], n_boot: int) -> list[dict]:
    rows = []
    measure(paths[0], n_boot=10)  # the imports, as a worker does them before its first task
    t, cpu = time.perf_counter(), time.process_time()
    for p in paths:
        measure(p, n_boot=n_boot)
    loop, cpu = time.perf_counter() - t, time.process_time() - cpu
    rows.append({"how": "sequential loop", "seconds": loop, "cpu": cpu,
                 "peak": _peak_rss()})
    for jobs in (1, 2):
        b = measure_batch(paths, results=folder / f"results-{jobs}.csv", jobs=jobs, n_boot=n_boot)
        assert b.failed == 0, [r["error"] for r in b.rows if r["error"]]
        rows.append({"how": f"measure_batch, {jobs} worker(s)", "seconds": b.seconds, "cpu": b.cpu_seconds,
                     "jobs": jobs, "peak": _worker_peak(b)})
    return rows


def _worker_peak(result) -> float:
    return max(getattr(result, "worker_peak", {0: 0}).values())


def bench_runs(folder: Path, runs: int) -> list[dict]:
    rows = []
    run_member({"name": "warm", "out": str(folder / "warm"), "seed": 0, "options": {"max_cycles": 2}})  # imports
    t, cpu = time.perf_counter(), time.process_time()
    for seed in range(1, runs + 1):  # the task of run_ensemble, one after another (a run that inverts is kept)
        run_member({"name": f"seed-{seed}", "out": str(folder / f"loop-{seed}"), "seed": seed, "options": {}})
    loop, cpu = time.perf_counter() - t, time.process_time() - cpu
    rows.append({"how": "sequential loop", "seconds": loop, "cpu": cpu,
                 "peak": _peak_rss()})
    for jobs in (1, 2):
        e = run_ensemble(folder / f"ens-{jobs}", ensemble=runs, rng_seed=1, jobs=jobs)
        rows.append({"how": f"run_ensemble, {jobs} worker(s)", "seconds": e.seconds, "cpu": e.cpu_seconds,
                     "jobs": jobs, "peak": _worker_peak(e)})
    return rows


def table(title: str, rows: list[dict], tasks: int, start: dict) -> str:
    loop = rows[0]["seconds"]
    one = next(r["seconds"] for r in rows if r.get("jobs") == 1)
    out = [f"**{title}** ({tasks} tasks)", "",
           "| how | wall s | tasks/min | × loop | CPU s per task | cores busy | cluster start s "
           "| peak MB per process |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = f"{start[r['jobs']]:.1f}" if "jobs" in r else "–"
        out.append(f"| {r['how']} | {r['seconds']:.1f} | {60 * tasks / r['seconds']:.1f} | {loop / r['seconds']:.2f} "
                   f"| {r['cpu'] / tasks:.2f} | {r['cpu'] / r['seconds']:.2f} | {st} | {r['peak'] / 1e6:.0f} |")
    out.append("")
    out.append(f"Per-task overhead of Dask (1 worker - loop, per task): {1000 * (one - loop) / tasks:+.0f} ms")
    cores = rows[0]["cpu"] / loop
    bound = min(2.0, os.cpu_count() or 2) / max(cores, 1e-9) * rows[0]["cpu"] / max(rows[-1]["cpu"], 1e-9)
    out.append(f"Bound for 2 workers from the CPU times: 2 cores / {cores:.2f} cores of the loop × (loop CPU / "
               f"2-worker CPU per task) = {bound:.2f}× the loop")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=40)
    ap.add_argument("--megapixels", type=float, default=4.0)
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--n-boot", type=int, default=1000)
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_scale."))
    try:
        import dask
        import distributed

        start = {j: timed_cluster_start(j) for j in (1, 2)}
        paths = make_photos(folder, args.photos, args.megapixels) if args.photos else []
        h, w = cv2.imread(paths[0], cv2.IMREAD_GRAYSCALE).shape if paths else (0, 0)
        print(f"Machine: {machine_line(dask=dask.__version__, distributed=distributed.__version__)}")
        print(f"Load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        print(f"Command: python benchmarks/bench_scale.py {' '.join(sys.argv[1:])}".rstrip())
        print()
        if paths:
            print(table(f"Batch measure: {len(paths)} photos of {w}x{h} px ({w * h / 1e6:.1f} MP, JPEG), preset "
                        f"balanced, n_boot {args.n_boot}", bench_photos(folder, paths, args.n_boot), len(paths), start))
            print()
        if args.runs:
            print(table(f"Ensemble: {args.runs} paper-size runs (M = 120, L = 100, to convergence, run directories "
                        "with figures)", bench_runs(folder, args.runs), args.runs, start))
        print()
        print(f"Load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
