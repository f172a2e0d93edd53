"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REALDATA = ROOT.parent / "shared" / "realdata"

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def realdata() -> Path:
    """``../shared/realdata`` beside the project; tests using it skip with a reason where absent."""
    if not REALDATA.is_dir():
        pytest.skip(f"real recordings not present: {REALDATA} is missing (it sits beside the clone in CI)")
    return REALDATA


@pytest.fixture()
def rng():
    import numpy as np

    return np.random.default_rng(20261213)


@pytest.fixture(scope="module")
def loopback_cluster():
    """A dask.distributed cluster of 2 worker processes on 127.0.0.1, no dashboard."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    )
    try:
        yield cluster
    finally:
        cluster.close()
