"""Worker processes that exit when the sweep that started them dies.

A sweep's parent process stops its workers itself after Ctrl-C, SIGTERM or an error; after a
``kill -9`` it cannot, and the workers (~160 MB each) would run on as orphans.  Each worker
therefore watches its parent:

* on Linux the kernel sends it SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``);
* everywhere, a daemon thread waits on the parent's process sentinel
  (:func:`multiprocessing.parent_process`) or polls :func:`os.getppid`, and ends the worker
  with ``os._exit`` when the parent is gone (at most :data:`POLL_S` later).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading

#: seconds between two looks at the parent (the fallback)
POLL_S = 1.0
#: exit status of a worker whose parent died
EXIT_ORPHANED = 3

_watching = False


def _pdeathsig() -> None:
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError, TypeError):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)


def watch_parent(parent_pid: int | None = None) -> None:
    """End this process when its parent dies (idempotent).

    Parameters
    ----------
    parent_pid : int, optional
        The parent to watch (default: the :mod:`multiprocessing` parent, else ``os.getppid()``).
    """
    global _watching
    if _watching:
        return
    _watching = True
    parent = multiprocessing.parent_process()
    if parent_pid is None:
        parent_pid = parent.pid if parent is not None else os.getppid()
    _pdeathsig()
    if os.getppid() != parent_pid:  # it died before the watch was set
        os._exit(EXIT_ORPHANED)
    sentinel = getattr(parent, "sentinel", None) if parent is not None and parent.pid == parent_pid else None

    def watch() -> None:
        from multiprocessing.connection import wait

        watched = sentinel
        while True:
            if watched is not None:
                try:
                    if wait([watched], timeout=POLL_S):
                        os._exit(EXIT_ORPHANED)
                except (OSError, ValueError):
                    watched = None
            else:
                threading.Event().wait(POLL_S)
            if os.getppid() != parent_pid:
                os._exit(EXIT_ORPHANED)

    threading.Thread(target=watch, name="wdr-control-parent-watch", daemon=True).start()
