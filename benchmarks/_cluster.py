"""Shared by the scale-out benchmarks: a warmed local cluster and the client's peak memory."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from typing import Any

import psutil

from torsionlab.cluster import cluster_client


def _import_torsionlab() -> bool:
    """Run on each worker before timing: the imports a task would otherwise pay first."""
    import torsionlab.model.study
    import torsionlab.processing.runprocess
    import torsionlab.workflows.campaign  # noqa: F401

    return True


@contextlib.contextmanager
def warm_cluster(workers: int) -> Iterator[tuple[Any, float]]:
    """A local cluster of ``workers`` processes with torsionlab imported on each, and the
    seconds its start took."""
    started = time.perf_counter()
    with cluster_client(workers=workers) as client:
        client.run(_import_torsionlab)
        yield client, time.perf_counter() - started


class PeakRss:
    """The peak resident memory of this process while the block runs (sampled at 50 Hz),
    MB, and its rise over the memory at the start."""

    def __init__(self) -> None:
        self.process = psutil.Process()
        self.start_mb = self.peak_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.wait(0.02):
            self.peak_mb = max(self.peak_mb, self.process.memory_info().rss / 1e6)

    def __enter__(self) -> PeakRss:
        self.start_mb = self.peak_mb = self.process.memory_info().rss / 1e6
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.peak_mb = max(self.peak_mb, self.process.memory_info().rss / 1e6)

    @property
    def rise_mb(self) -> float:
        return self.peak_mb - self.start_mb
