"""Where scenarios run: in this process, a local process pool, or a Dask cluster.

Every engine calls :func:`~wdr_control.sweep.worker.run_case` on a case file and yields
``(index, rows)`` as scenarios finish (in completion order; the caller writes each at once).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from ..errors import ConfigError
from .worker import init_worker, run_case

ENGINES = ("local", "dask")


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_inline(jobs: list[tuple[int, Path]]) -> Iterator[tuple[int, list[dict]]]:
    for index, path in jobs:
        yield index, run_case(path)


def run_local(jobs: list[tuple[int, Path]], workers: int) -> Iterator[tuple[int, list[dict]]]:
    """A pool of ``workers`` fresh Python processes ("spawn": CasADi objects are not
    inherited; each worker loads the compiled functions from the disk cache once)."""
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=init_worker)
    # keep at most 2 per worker queued, so an interrupt leaves little to cancel
    pending = {}
    queue = list(jobs)
    try:
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                index, path = queue.pop(0)
                pending[pool.submit(run_case, str(path))] = index
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                index = pending.pop(fut)
                yield index, fut.result()
    finally:
        for fut in pending:
            fut.cancel()
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # the workers this pool started; a scenario under way is dropped
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)


def run_dask(
    jobs: list[tuple[int, Path]], workers: int, scheduler: str | None = None
) -> Iterator[tuple[int, list[dict]]]:
    """Dask distributed: submit to the cluster at ``scheduler`` (``tcp://host:8786``) or start
    a ``LocalCluster`` of ``workers`` single-threaded processes.  Each task carries its case
    file's text, so a worker needs only the model and controller files the case names."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            None, None, "--engine dask needs Dask distributed: python -m pip install 'wdr-control[dask]'"
        ) from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
        client = Client(cluster)
    futures = []
    try:
        futures = [
            client.submit(
                run_case, str(path), Path(path).read_text(), key=f"wdr-case-{index}-{os.getpid()}", pure=False
            )
            for index, path in jobs
        ]
        index_of = {f.key: i for f, (i, _) in zip(futures, jobs)}
        for fut in as_completed(futures):
            yield index_of[fut.key], fut.result()
    finally:
        for f in futures:
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
