"""Where scenarios run: in this process, a local process pool, or a Dask cluster.

Every engine calls :func:`~wdr_control.sweep.worker.run_case` on a case file and yields
``(index, rows)`` as scenarios finish (in completion order; the caller writes each at once).
Jobs are taken from an iterable as they are submitted (a few per worker ahead), so a case
file is written just before its scenario is submitted.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from ..errors import ConfigError, WdrControlError
from .orphans import watch_parent
from .worker import init_worker, run_case

ENGINES = ("local", "dask")
#: seconds to reach a Dask scheduler given with --scheduler before giving up
CONNECT_TIMEOUT_S = 5.0
#: tries at starting a local Dask cluster (its event loop's start can time out on a busy machine)
CLUSTER_ATTEMPTS = 2


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def max_workers() -> int:
    """The most worker processes a sweep may start here: 4 per core, at most 256 (each is a
    Python process of ~160 MB)."""
    return min(256, 4 * default_workers())


def _init_local_worker() -> None:
    """Pool initialiser: leave Ctrl-C to the parent, exit when the parent dies."""
    init_worker()
    watch_parent()


#: the known constant-rudder reach of scenarios by index (:func:`~.worker.run_case`'s ``reach``)
KnownReach = dict[int, dict]


def run_inline(
    jobs: Iterable[tuple[int, Path]], allow_plugins: bool = True, reach: KnownReach | None = None
) -> Iterator[tuple[int, list[dict]]]:
    for index, path in jobs:
        yield index, run_case(path, allow_plugins=allow_plugins, reach=(reach or {}).get(index))


def _new_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` fresh Python processes ("spawn": CasADi objects are not inherited; each
    worker loads the compiled functions from the disk cache once)."""
    ctx = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_local_worker)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Shut the pool down and end its workers (a scenario under way is dropped)."""
    procs = _processes(pool)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:  # the workers this pool started
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


class LocalPool:
    """A process pool kept across several sweeps of one command (``tune``: one per search
    instead of one per trial, so the workers import the toolkit and build what the memo keeps
    once).  A context manager; a sweep that ends abnormally (interrupt, a dead worker) stops
    it, and the next sweep given it starts a fresh one."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = _new_pool(self.workers)
        return self._pool

    def stop(self) -> None:
        if self._pool is not None:
            _stop_pool(self._pool)
            self._pool = None

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def run_local(
    jobs: Iterable[tuple[int, Path]],
    workers: int,
    allow_plugins: bool = True,
    reach: KnownReach | None = None,
    kept: LocalPool | None = None,
) -> Iterator[tuple[int, list[dict]]]:
    """A pool of ``workers`` fresh Python processes (:func:`_new_pool`), or the processes of
    ``kept`` (a :class:`LocalPool` of as many workers), left running when the sweep ends
    normally.  A worker that dies (killed, out of memory) raises ``BrokenProcessPool`` here."""
    pool = kept.executor() if kept is not None else _new_pool(workers)
    # keep at most 2 per worker queued, so an interrupt leaves little to cancel
    pending = {}
    queue = iter(jobs)
    more = True
    finished = False
    try:
        while more or pending:
            while more and len(pending) < 2 * workers:
                try:
                    index, path = next(queue)
                except StopIteration:
                    more = False
                    break
                known = (reach or {}).get(index)
                pending[pool.submit(run_case, str(path), None, allow_plugins, known)] = index
            if not pending:
                break
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                index = pending.pop(fut)
                yield index, fut.result()
        finished = True
    finally:
        for fut in pending:
            fut.cancel()
        if kept is None:
            _stop_pool(pool)
        elif not finished:  # interrupted or a worker lost: a scenario under way is dropped
            kept.stop()


def _processes(pool: ProcessPoolExecutor) -> list:
    return list((getattr(pool, "_processes", None) or {}).values())


def _dask_case(path: str, text: str, allow_plugins: bool = True, reach: dict | None = None) -> list[dict]:
    """A task of the local Dask cluster: its worker exits when the sweep dies."""
    watch_parent()
    return run_case(path, text, allow_plugins, reach)


def connect(scheduler: str):
    """A Dask client of the scheduler at ``scheduler`` (one line naming ``--scheduler`` if the
    address is malformed or nothing answers within :data:`CONNECT_TIMEOUT_S`)."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (ValueError, TypeError) as exc:
        raise ConfigError(
            None, "--scheduler", f"{scheduler!r}: not a scheduler address (expected e.g. tls://host:8786): {exc}"
        ) from None
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            None, "--scheduler", f"{scheduler}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s ({exc})"
        ) from None


def local_cluster(workers: int, dashboard: bool = False):
    """A ``LocalCluster`` of ``workers`` single-threaded processes that only this process can
    use: TLS with a temporary certificate (``Security.temporary()``; a plain-TCP client, or a
    TLS client without the certificate, is refused), no dashboard unless ``dashboard``."""
    import dask
    from distributed import LocalCluster
    from distributed.security import Security

    try:
        security = Security.temporary()
    except ImportError:
        raise ConfigError(
            None, None, "--engine dask needs the 'cryptography' package: python -m pip install 'wdr-control[dask]'"
        ) from None
    quiet = {} if dashboard else {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
    options = dict(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        protocol="tls://",
        host="127.0.0.1",
        security=security,
        dashboard_address="127.0.0.1:8787" if dashboard else "127.0.0.1:0",
        scheduler_kwargs={} if dashboard else {"dashboard": False},
        worker_dashboard_address=None,
        silence_logs=40,
    )
    with dask.config.set(quiet):  # without a dashboard, an HTTP server with no routes on a random local port
        for attempt in range(1, CLUSTER_ATTEMPTS + 1):
            try:
                return LocalCluster(**options)
            except AssertionError:
                # distributed's LoopRunner gives its event-loop thread 10 s to start, then asserts
                # (seen once on a busy 2-core machine in a full test run): start it again
                if attempt == CLUSTER_ATTEMPTS:
                    raise WdrControlError(
                        f"the local Dask cluster did not start ({CLUSTER_ATTEMPTS} attempts): is the machine "
                        "overloaded?"
                    ) from None


def run_dask(
    jobs: Iterable[tuple[int, Path]],
    workers: int,
    scheduler: str | None = None,
    dashboard: bool = False,
    allow_plugins: bool = True,
    reach: KnownReach | None = None,
) -> Iterator[tuple[int, list[dict]]]:
    """Dask distributed: submit to the cluster at ``scheduler`` or start a TLS-secured
    ``LocalCluster`` of ``workers`` single-threaded processes (:func:`local_cluster`).  Each
    task carries its case file's text, so a worker needs only the model and controller files
    the case names.  The results are unpickled from the scheduler: give ``scheduler`` only a
    cluster you control."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError(
            None, None, "--engine dask needs Dask distributed: python -m pip install 'wdr-control[dask]'"
        ) from None
    cluster = None
    if scheduler:
        client = connect(scheduler)
        task = run_case
    else:
        cluster = local_cluster(workers, dashboard)
        client = Client(cluster, security=cluster.security)
        task = _dask_case
    if dashboard and client.dashboard_link:
        print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)  # stdout may carry --json
    futures = {}
    queue = iter(jobs)
    try:
        ahead = 2 * max(workers, sum(client.nthreads().values()) if scheduler else workers)
        done_iter = as_completed()

        def submit() -> bool:
            try:
                index, path = next(queue)
            except StopIteration:
                return False
            fut = client.submit(
                task,
                str(path),
                Path(path).read_text(),
                allow_plugins,
                (reach or {}).get(index),
                key=f"wdr-case-{index}-{os.getpid()}",
                pure=False,
            )
            futures[fut.key] = (index, fut)
            done_iter.add(fut)
            return True

        more = True
        while more and len(futures) < ahead:
            more = submit()
        for fut in done_iter:
            index, _ = futures.pop(fut.key)
            rows = fut.result()
            if more:
                more = submit()
            yield index, rows
    finally:
        for _, f in futures.values():
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
