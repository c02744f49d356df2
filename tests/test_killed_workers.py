"""The workers of the engine (issue 16). Tasks that kill their workers: Dask gives such a task up after allowed-failures
deaths; the command ends with one line naming the photo or member, keeps every other row or member, exit code 1.
A LocalCluster's workers run OpenCV on one thread, and their CPU time is counted."""

from __future__ import annotations

import logging

import cv2
import pytest

from cli_helpers import results_file_rows, run
from crackvision.batch import measure_batch
from crackvision.render import render_mosaic
from crackvision.synth import hexagon_lattice

distributed = pytest.importorskip("distributed")
dask = pytest.importorskip("dask")

from dask_helpers import KILL_SEED, KillingTasks  # noqa: E402

#: Dask gives a task up when it has been on more than this many workers that died: 3 deaths here.
ALLOWED_FAILURES = 2
SMALL = ["--seeds", "30", "--size", "20", "--max-cycles", "3", "--tol", "2e-4", "--no-hausdorff", "--quiet"]


@pytest.fixture(scope="module")
def killing_cluster():
    """Two worker processes whose tasks on *killer* photos and seed 2 end the worker. One task per worker at a
    time (worker-saturation 1), so a death takes no other task with it."""
    config = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
              "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config):
        cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                      silence_logs=logging.ERROR)
        with distributed.Client(cl) as client:
            client.register_plugin(KillingTasks())
        yield cl
        cl.close()


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    d = tmp_path_factory.mktemp("killing")
    names = []
    for k, name in enumerate(["a.png", "killer.png", "b.png", "c.png"]):
        img, _ = render_mosaic(hexagon_lattice(domain=(0, 0, 160, 160), side=16.0 + k), crack_width=3, rng=k)
        cv2.imwrite(str(d / name), img)
        names.append(str(d / name))
    return names


def test_a_photo_that_kills_its_workers_is_one_line_and_the_batch_goes_on(killing_cluster, photos, tmp_path, capsys):
    results = tmp_path / "r.csv"
    code = run(["measure", *photos, "--results", results, "--n-boot", "0", "--scheduler",
                killing_cluster.scheduler_address])
    out, err = capsys.readouterr()
    assert code == 1 and "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("crackvision: error: ")]
    assert len(errors) == 1, err
    assert photos[1] in errors[0] and f"killed {ALLOWED_FAILURES + 1} worker processes" in errors[0]
    assert "3 measured, 0 skipped, 1 failed" not in err  # the killed photo is a row too:
    assert "4 measured, 0 skipped, 1 failed" in err.splitlines()[-1]
    rows = {r["source"]: r for r in results_file_rows(results)}
    assert sorted(rows) == sorted(photos)
    assert rows[photos[1]]["status"] == "failed" and "killed 3 worker processes" in rows[photos[1]]["error"]
    assert all(rows[p]["status"] == "ok" and float(rows[p]["n"]) == pytest.approx(3.0, abs=0.05)
               for p in photos if p != photos[1])  # hexagons: n = 3
    # the same command again skips the failed row; --retry-failed measures it again (here in this process,
    # where it does not kill) and replaces its row
    assert measure_batch(photos, results=results, n_boot=0).skipped == 4
    b = measure_batch(photos, results=results, n_boot=0, retry_failed=True)
    assert (b.retried, b.measured, b.skipped, b.failed) == (1, 1, 3, 0)
    rows = results_file_rows(results)
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)


def test_a_member_that_kills_its_workers_is_one_line_and_the_others_are_kept(killing_cluster, tmp_path, capsys):
    out_dir = tmp_path / "ens"
    code = run(["simulate", "--out", out_dir, "--ensemble", "3", "--rng-seed", "1", *SMALL, "--scheduler",
                killing_cluster.scheduler_address])
    out, err = capsys.readouterr()
    assert code == 1 and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("crackvision: error: "), err
    assert f"members/seed-{KILL_SEED}:" in lines[0] and "killed 3 worker processes" in lines[0]
    done = sorted(p.name for p in (out_dir / "members").iterdir() if (p / "run.json").is_file())
    assert done == ["seed-1", "seed-3"]
    assert "2 runs" in out or "3 runs" in out  # the summary of the members that ran
    assert (out_dir / "summary.csv").is_file()


def test_local_cluster_workers_are_one_thread_and_count_their_cpu():
    """--jobs N: each worker runs OpenCV on one thread (N one-thread workers on N cores, no oversubscription),
    and the CPU time the tasks burn is counted (0.4 s of busy loop per task, two tasks)."""
    from crackvision.engine import run_tasks
    from dask_helpers import opencv_threads_and_cpu

    out = []
    stats = run_tasks(opencv_threads_and_cpu, [0.4, 0.4], on_result=lambda i, r: out.append(r), jobs=2)
    assert [threads for threads, _ in out] == [1, 1]
    burnt = sum(cpu for _, cpu in out)
    assert burnt >= 0.8 and burnt <= stats.cpu_seconds < burnt + 0.5 * stats.seconds + 0.5
    local = run_tasks(opencv_threads_and_cpu, [0.2], on_result=lambda i, r: out.append(r))  # this process
    assert out[-1][0] == __import__("cv2").getNumThreads() and 0.2 <= local.cpu_seconds < 0.2 + local.seconds


def test_a_result_that_does_not_arrive_is_asked_for_again_and_handed_back_once(cluster, monkeypatch):
    """A finished task whose result cannot be fetched (its worker died holding it, and Dask waits for good) is
    submitted again after FETCH_TIMEOUT: every item's result is handed back exactly once, with its own value.
    The fetch of the first two results is made to time out, as a lost result's would."""
    from crackvision.engine import run_tasks

    real_result = distributed.Future.result
    timed_out = []

    def result(fut, timeout=None):
        assert timeout is not None  # a fetch never waits for good
        if len(timed_out) < 2:
            timed_out.append(fut.key)
            raise TimeoutError("the result did not arrive")
        return real_result(fut, timeout=timeout)

    monkeypatch.setattr(distributed.Future, "result", result)
    out = []
    run_tasks(abs, [-1, -2, -3, -4, -5], on_result=lambda i, r: out.append((i, r)),
              scheduler=cluster.scheduler_address)
    assert len(timed_out) == 2
    assert sorted(out) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]


def test_local_cluster_workers_keep_glibc_trim_and_leave_this_environment_alone(monkeypatch):
    """A Dask nanny writes its pre-spawn variables into this process's os.environ, where later workers inherit
    them: Dask's MALLOC_TRIM_THRESHOLD_=65536 left by an earlier cluster does not reach the workers of --jobs
    (glibc's own, dynamic threshold: 0.66 s of CPU per 4 MP photo, not 0.9 s), and the OpenCV thread limit the
    workers get is not left behind in this process's environment."""
    import os

    from crackvision.engine import run_tasks

    dask_trim = str(dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"])
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", dask_trim)  # as an earlier default LocalCluster leaves it
    monkeypatch.delenv("OPENCV_FOR_THREADS_NUM", raising=False)
    out = {}
    run_tasks(os.getenv, ["MALLOC_TRIM_THRESHOLD_", "OPENCV_FOR_THREADS_NUM"],
              on_result=lambda i, r: out.__setitem__(i, r), jobs=1)
    assert out == {0: None, 1: "1"}
    assert "OPENCV_FOR_THREADS_NUM" not in os.environ


def test_local_cluster_workers_run_without_the_dashboard_timers():
    """The workers of --jobs take the engine's settings, not Dask's defaults: no statistical profile (Dask samples
    every worker's stack every 10 ms for its dashboard) and the event-loop watchdog every second instead of every
    20 ms, which on two cores gave the tasks about 7 % of the CPU back (benchmarks/bench_worker_settings.py).
    Dask's own defaults are the other values, so a cluster started without the settings fails this test."""
    from crackvision.engine import LOCAL_CLUSTER_CONFIG, run_tasks

    keys = sorted(LOCAL_CLUSTER_CONFIG)
    assert dask.config.get("distributed.worker.profile.enabled") is True  # Dask's default here, in this process
    assert dask.config.get("distributed.admin.tick.interval") == "20ms"
    out = {}
    run_tasks(dask.config.get, keys, on_result=lambda i, r: out.__setitem__(i, r), jobs=1)
    assert {keys[i]: v for i, v in out.items()} == {
        "distributed.admin.system-monitor.interval": "2s", "distributed.admin.tick.interval": "1s",
        "distributed.worker.memory.monitor-interval": "1s", "distributed.worker.profile.enabled": False}
