"""A Dask worker plugin for the tests of tasks that kill their workers (tests/test_killed_workers.py).

It lives in a module of its own, importable by name on the workers (pytest's pythonpath holds tests/ and the
workers inherit sys.path), because Dask sends a plugin by reference.
"""

from __future__ import annotations

import os
import signal
import time

from distributed import WorkerPlugin

#: A photo whose file name holds this kills the worker measuring it (os._exit); so does a run of seed KILL_SEED
#: (SIGKILL of its own process). Each waits KILL_DELAY seconds first, so that the result of the task the worker
#: ran before has reached the client: a result lost with its worker is computed again, and a client waiting on it
#: has been seen to wait for good (distributed 2026.11: in two of three runs of the batch, ensemble and engine tests).
KILL_DELAY = 1.0
KILL_NAME = "killer"
KILL_SEED = 2


class KillingTasks(WorkerPlugin):
    """On every worker, also on those that replace a dead one: measuring a photo named *killer* or running seed 2
    ends the worker's process from inside the task."""

    name = "crackvision-killing-tasks"

    def setup(self, worker):
        import importlib

        # the modules (the packages' `measure` and `run` names may be functions)
        measure_module = importlib.import_module("crackvision.measure")
        run_module = importlib.import_module("sim.run")

        measure, run_simulation = measure_module.measure, run_module.run_simulation

        def killing_measure(source, **kwargs):
            if KILL_NAME in os.path.basename(str(source)):
                time.sleep(KILL_DELAY)
                os._exit(3)
            return measure(source, **kwargs)

        def killing_run(initial=None, **kwargs):
            if kwargs.get("rng") == KILL_SEED:
                time.sleep(KILL_DELAY)
                os.kill(os.getpid(), signal.SIGKILL)
            return run_simulation(initial, **kwargs)

        measure_module.measure, run_module.run_simulation = killing_measure, killing_run


def opencv_threads_and_cpu(seconds: float) -> tuple[int, float]:
    """The size of OpenCV's thread pool in the process that runs this task, and `seconds` of this thread's CPU
    time burnt in a busy loop (returned as measured)."""
    import time

    import cv2

    start = time.thread_time()
    while time.thread_time() - start < seconds:
        pass
    return cv2.getNumThreads(), time.thread_time() - start
