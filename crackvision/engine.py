"""Where many independent tasks run: in this process, or on a Dask cluster.

One engine for batches of photos (:mod:`crackvision.batch`) and ensembles of runs
(:mod:`sim.ensemble`): :func:`run_tasks` calls a library function once per item
and hands each result back, in the order they finish, to the caller, which writes
it. Without `jobs` or `scheduler` the tasks run one after another in this process
and Dask is not imported; with ``jobs=N`` a ``dask.distributed.LocalCluster`` of N
worker processes (one thread each) is started for the call and closed after it;
with ``scheduler="tcp://host:8786"`` an existing cluster is used.

What is sent to a worker is the task function (by reference: it must be importable
there) and its small arguments (paths and options, never pixels); what comes back
is the task's small return value. A worker that dies is replaced and its tasks are
run again by the scheduler; each item's result is handed back once. A task whose
workers keep dying (Dask gives it up after ``distributed.scheduler.allowed-failures``
deaths, 3 by default: the fourth raises ``KilledWorker``) is handed to ``on_killed``
with a one-line reason, and the other tasks go on.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable

from .errors import ParameterError

__all__ = ["run_tasks", "check_engine", "scheduler_workers", "killed_message", "EngineStats", "DASK_MISSING"]

DASK_MISSING = ("--jobs and --scheduler need dask.distributed, which is not installed: "
                "pip install 'crackvision[dask]' (or pip install 'dask[distributed]')")
#: Seconds to wait for a scheduler given by address before saying it cannot be reached.
CONNECT_TIMEOUT = 10.0
#: Seconds to wait for a finished task's (small) result to reach this process before asking for it again.
FETCH_TIMEOUT = 60.0
#: Dask settings of the LocalCluster that ``jobs`` starts (a cluster given by ``scheduler`` keeps its own).
#: Dask's defaults wake each worker's event loop every 10 ms for the dashboard's statistical profile and
#: every 20 ms for the watchdog of a blocked loop: on two cores the event loops then take about 7 % of the
#: CPU from the tasks (``benchmarks/bench_worker_settings.py``). Here nobody watches the dashboard of a
#: cluster that lives for one command: no profile, the watchdog every second (a loop blocked for more than
#: Dask's 3 s is still reported), the system monitor every 2 s and the worker's memory check every second
#: (pausing at 80 % and the nanny's restart at 95 % of the memory limit react within a second).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}


@dataclass
class EngineStats:
    """What :func:`run_tasks` did: where, how many tasks, and the wall time.

    Attributes
    ----------
    where : str
        ``"this process"``, ``"LocalCluster of N workers"`` or the scheduler address.
    tasks : int
    seconds : float
        Wall time from the first submission to the last result.
    workers : int
    worker_peak_rss : dict
        Peak resident memory (bytes) of each worker, or of this process.
    cpu_seconds : float
        CPU time (user + system, all threads) of this process over `seconds`, or of
        the workers' processes over their tasks, summed: ``cpu_seconds / seconds``
        is the number of cores the tasks kept busy.
    """

    where: str = "this process"
    tasks: int = 0
    seconds: float = 0.0
    workers: int = 1
    worker_peak_rss: dict = field(default_factory=dict)
    cpu_seconds: float = 0.0


def check_engine(*, jobs: int | None = None, scheduler: str | None = None) -> None:
    """Refuse, before any work, a `jobs` or `scheduler` that cannot work.

    Raises
    ------
    ParameterError
        `jobs` not a positive integer, both given, or Dask not installed.

    Examples
    --------
    >>> check_engine(jobs=0)
    Traceback (most recent call last):
    ...
    crackvision.errors.ParameterError: jobs must be a positive number of worker processes, got 0
    """
    if jobs is not None and scheduler is not None:
        raise ParameterError("give --jobs (a cluster on this machine) or --scheduler (an existing cluster), not both")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ParameterError(f"jobs must be a positive number of worker processes, got {jobs!r}")
    if scheduler is not None and not str(scheduler).strip():
        raise ParameterError("scheduler must be an address such as tcp://10.0.0.5:8786, got an empty string")
    if jobs is not None or scheduler is not None:
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise ParameterError(DASK_MISSING)


def killed_message(workers: int | None) -> str:
    """The one-line reason of a task given up because the worker processes running it died.

    Parameters
    ----------
    workers : int or None
        How many workers died running it (Dask's allowed-failures + 1), if known.

    Examples
    --------
    >>> killed_message(4)[:59]
    'killed 4 worker processes (each died while running it: out '
    """
    how_many = f"{workers} worker processes" if workers else "the worker processes that ran it"
    return (f"killed {how_many} (each died while running it: out of the worker's memory, or a crash in compiled "
            "code), so Dask gave it up (distributed.scheduler.allowed-failures); the other tasks went on. Give the "
            "workers more memory, or run it alone without --jobs/--scheduler to see the error")


def scheduler_workers(scheduler: str) -> int:
    """The number of workers connected to the Dask scheduler at `scheduler` now (0 on a cluster still scaling up).

    Raises
    ------
    ParameterError
        The scheduler cannot be reached (after :data:`CONNECT_TIMEOUT` seconds), or Dask is not installed.
    """
    check_engine(scheduler=scheduler)
    with _client(jobs=None, scheduler=scheduler, memory_limit=None, stats=EngineStats()) as client:
        return len(client.scheduler_info().get("workers", {}))


def _cpu_seconds() -> float:
    """The CPU time (user + system, all threads) of this process so far, seconds (run on each worker)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _accounted(func: Callable, item):
    """``func(item)`` on a worker, with the CPU time of the worker's process over it and the worker's peak memory.

    The accounting travels with each result (no call to every worker after the tasks, which would wait on a
    worker that is being replaced).
    """
    from distributed import get_worker

    cpu = _cpu_seconds()
    result = func(item)
    return result, _cpu_seconds() - cpu, (get_worker().address, _peak_rss())


def _import_module(name: str) -> None:
    """Import a module (run on each worker before the tasks, so that the first task does not pay for it)."""
    import importlib

    importlib.import_module(name)


def _peak_rss() -> int:
    """The peak resident memory of this process, bytes (run on each worker).

    On Linux the high-water mark of this process's own memory (``VmHWM``):
    ``ru_maxrss`` survives ``exec``, so a worker would report the peak of the
    process it was started from when that was larger.
    """
    import resource
    import sys

    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


def run_tasks(func: Callable, items: Iterable, *, on_result: Callable, on_killed: Callable | None = None,
              jobs: int | None = None, scheduler: str | None = None, memory_limit="auto",
              preload: tuple = (), stats: EngineStats | None = None) -> EngineStats:
    """Call ``func(item)`` for every item and ``on_result(index, result)`` as each one finishes.

    Parameters
    ----------
    func : callable
        A module-level library function (importable on the workers). It should
        catch its own expected errors and return them as values: an exception that
        escapes is raised here after the results before it were handed back.
    items : iterable
        Small, picklable arguments (paths and options).
    on_result : callable
        ``on_result(index, result)`` in this process, once per item, in the order
        the tasks finish (a worker's death does not repeat it).
    on_killed : callable, optional
        ``on_killed(index, reason)`` for a task that Dask gave up because the
        workers running it died (``KilledWorker``; `reason` is
        :func:`killed_message`), after which the other tasks go on. Without it,
        such a task stops the call with a :class:`~crackvision.errors.ParameterError`
        carrying the reason.
    jobs : int, optional
        Start a LocalCluster of this many worker processes for the call.
    scheduler : str, optional
        Address of an existing Dask scheduler.
    memory_limit : str or int
        Memory limit per worker of a LocalCluster (Dask's ``memory_limit``).
    preload : tuple of str
        Modules each worker of a new LocalCluster (`jobs`) imports before the clock
        of `stats` starts (with the module of `func`), so that the first task on a
        worker does not pay for them.
    stats : EngineStats, optional
        Filled in (and returned).

    Returns
    -------
    EngineStats

    Examples
    --------
    >>> out = []
    >>> s = run_tasks(abs, [-2, 3], on_result=lambda i, r: out.append((i, r)))
    >>> out, s.where
    ([(0, 2), (1, 3)], 'this process')
    """
    check_engine(jobs=jobs, scheduler=scheduler)
    stats = stats or EngineStats()
    items = list(items)
    stats.tasks = len(items)
    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    if jobs is None and scheduler is None:
        for i, item in enumerate(items):
            on_result(i, func(item))
        stats.seconds, stats.cpu_seconds = time.perf_counter() - t0, _cpu_seconds() - cpu0
        stats.worker_peak_rss = {"this process": _peak_rss()}
        return stats
    if not items:
        return stats
    with _client(jobs=jobs, scheduler=scheduler, memory_limit=memory_limit, stats=stats) as client:
        from distributed import as_completed

        if jobs is not None:  # workers just started, all alive: the task's imports before the clock
            module = getattr(func, "__module__", None)
            for name in ((module,) if module and module != "__main__" else ()) + tuple(preload):
                client.run(_import_module, name)
        t0 = time.perf_counter()
        tasks = _Tasks(client, func, items, on_result, on_killed, stats)
        for i in range(len(items)):
            tasks.submit(i)
        try:
            _collect(tasks, as_completed(list(tasks.futures)))
        finally:
            stats.seconds = time.perf_counter() - t0
            stats.worker_peak_rss = tasks.peaks
            for fut in tasks.futures:
                fut.cancel()
    return stats


@dataclass
class _Tasks:
    """The tasks of one :func:`run_tasks` call on a cluster: what each future computes and who gets its result."""

    client: object
    func: Callable
    items: list
    on_result: Callable
    on_killed: Callable | None
    stats: EngineStats
    futures: dict = field(default_factory=dict)  # future -> index of its item
    peaks: dict = field(default_factory=dict)  # worker address -> its peak resident memory

    def submit(self, i: int):
        """Submit the task of item `i` (again) and return its future."""
        fut = self.client.submit(_accounted, self.func, self.items[i], pure=False)
        self.futures[fut] = i
        return fut


def _collect(tasks: _Tasks, finished) -> None:
    """Hand each finished task's result to `on_result` once, resubmitting a task whose result cannot be fetched.

    A result is fetched within :data:`FETCH_TIMEOUT` seconds of its task finishing (it is small). When the
    worker holding it dies first, Dask computes the task again and the fetch waits for that; a fetch that
    times out is put back among the tasks to wait for (it is being computed again) or, when Dask still says it
    is finished, submitted anew (distributed 2026.11 has been seen to wait for good on such a result).
    """
    done: set = set()
    for fut in finished:
        i = tasks.futures[fut]
        if i in done:
            continue
        if fut.status == "error" and _is_killed_worker(exc := fut.exception()):
            reason = killed_message(_killed_count(exc))
            if tasks.on_killed is None:
                raise ParameterError(f"task {i}: {reason}")
            done.add(i)
            tasks.on_killed(i, reason)
            continue
        try:
            result, cpu, (worker, peak) = fut.result(timeout=FETCH_TIMEOUT)
        except TimeoutError:
            # computed again after its worker died: wait for it; else submitted anew
            finished.add(fut if fut.status != "finished" else tasks.submit(i))
            continue
        done.add(i)
        tasks.stats.cpu_seconds += cpu
        tasks.peaks[worker] = max(tasks.peaks.get(worker, 0), peak)
        tasks.on_result(i, result)
        fut.release()


def _is_killed_worker(exc) -> bool:
    from distributed.scheduler import KilledWorker

    return isinstance(exc, KilledWorker)


def _killed_count(exc) -> int | None:
    """How many workers died running the task: Dask's allowed-failures + 1."""
    try:
        return int(exc.allowed_failures) + 1
    except (AttributeError, TypeError, ValueError):
        return None


class _client:
    """A distributed.Client on a new LocalCluster (closed on exit) or on an existing scheduler."""

    def __init__(self, *, jobs, scheduler, memory_limit, stats):
        self.jobs, self.scheduler, self.memory_limit, self.stats = jobs, scheduler, memory_limit, stats
        self.cluster = self.client = self.environ = None

    def __enter__(self):
        import logging

        from distributed import Client, LocalCluster

        # the cluster's own log lines (workers restarted, ...) are not the command's output
        logging.getLogger("distributed").setLevel(logging.ERROR)
        if self.jobs is not None:
            # the dashboard on a free port: the fixed 8787 of another cluster would be a warning (an error under -W error)
            # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which makes glibc hand
            # every large array back to the system and fault it in again: a 4 MP photo then takes
            # 0.9 s of CPU instead of 0.66 s. The workers keep glibc's default; the one-thread limits of
            # OpenMP and BLAS stay, and OpenCV's thread pool gets one too (OPENCV_FOR_THREADS_NUM):
            # N one-thread workers on N cores, not N pools of N threads each.
            import dask

            dask_environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
            environ = {k: v for k, v in dask_environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
            environ.setdefault("OPENCV_FOR_THREADS_NUM", 1)
            # a nanny writes its pre-spawn variables into this process's own environment (os.environ) and
            # every later worker inherits them from there: Dask's trim threshold left by an earlier cluster
            # of this process goes, and what this cluster sets is put back as it was when it closes
            self.environ = _EnvironRestorer(environ)
            dask_trim = dask_environ.get("MALLOC_TRIM_THRESHOLD_")
            if dask_trim is not None and os.environ.get("MALLOC_TRIM_THRESHOLD_") == str(dask_trim):
                del os.environ["MALLOC_TRIM_THRESHOLD_"]
            with dask.config.set({**LOCAL_CLUSTER_CONFIG, "distributed.nanny.pre-spawn-environ": environ}):
                self.cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", memory_limit=self.memory_limit,
                                            silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.stats.where, self.stats.workers = f"LocalCluster of {self.jobs} workers", self.jobs
        else:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            except Exception as exc:  # OSError, TimeoutError, ValueError; under load also distributed's own asserts
                raise ParameterError(f"scheduler {self.scheduler}: cannot be reached ({type(exc).__name__}: "
                                     f"{' '.join(str(exc).split())[:200]}); start it (dask scheduler) or check the "
                                     "address, e.g. tcp://10.0.0.5:8786") from None
            self.stats.where = self.scheduler
            self.stats.workers = len(self.client.scheduler_info().get("workers", {}))
        return self.client

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self.environ is not None:
            self.environ.restore()
        return False


class _EnvironRestorer:
    """The values that the variables `names` have in os.environ now, to put back with :meth:`restore`."""

    def __init__(self, names):
        self.saved = {k: os.environ.get(k) for k in names}

    def restore(self) -> None:
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
