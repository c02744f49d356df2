"""Test configuration: matplotlib without a screen, reproducible hypothesis runs, one Dask cluster."""

import os

import matplotlib
import pytest
from hypothesis import settings

matplotlib.use("Agg")

# Property tests draw the same examples on every run (CI included), so a failure can be
# reproduced; set HYPOTHESIS_PROFILE=explore locally to search with fresh randomness.
settings.register_profile("ci", derandomize=True, database=None, deadline=None)
settings.register_profile("explore", deadline=None, max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def cluster():
    """A LocalCluster of two worker processes (one thread each), shared by the batch and ensemble tests."""
    distributed = pytest.importorskip("distributed")
    import logging

    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=logging.ERROR)
    yield cl
    cl.close()
