"""The executor seam of the sweeps: a local process pool or a dask.distributed cluster.

`open_pool` returns an object with the four methods `lf_sim.sweep.sweep` uses of a
``multiprocessing.Pool``: ``imap_unordered(fn, tasks)`` (results as they finish, in any order),
``close()`` (no more work), ``terminate()`` (cancel what is not finished) and ``join()`` (wait,
release the workers). Both backends run the same task function on the same tasks, so a sweep
writes the same rows whichever runs it (only ``wall_s`` and the row order differ).

- ``local``: ``multiprocessing.Pool`` of ``jobs`` processes (fork on Linux, each worker ignoring
  SIGINT: the parent terminates them).
- ``dask``: a ``distributed.Client`` of the scheduler at ``scheduler`` (any dask cluster, e.g.
  one started by dask-jobqueue on Slurm or PBS; docs/REPRODUCTION.md), or without an address a
  ``LocalCluster`` of ``jobs`` single-threaded worker processes bound to 127.0.0.1 and without a
  dashboard. Workers import the task function by name: they need the same checkout and
  environment (``source scripts/env.sh``).
"""

from __future__ import annotations

import logging
import signal
import sys
from typing import Any, Callable, Iterable, Iterator, Sequence

from lf_nav.errors import InputError

__all__ = ["BACKENDS", "DaskPool", "check_backend", "local_cluster", "open_pool"]

BACKENDS = ("local", "dask")
#: How long a ``--scheduler`` may take to answer [s].
CONNECT_TIMEOUT_S = 20.0


def check_backend(backend: str, scheduler: str | None) -> None:
    """Refuse an unknown backend, or a scheduler address without the dask backend.

    Raises
    ------
    InputError
        Naming the flag and the rule.
    """
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if scheduler is not None and backend != "dask":
        raise InputError("--scheduler goes with --backend dask")
    if scheduler is not None and not scheduler.strip():
        raise InputError("--scheduler needs an address, e.g. tcp://10.0.0.5:8786")


def open_pool(backend: str, jobs: int, scheduler: str | None = None,
              initializer: Callable[[], None] | None = None) -> Any:
    """A pool of the ``backend`` (see the module docstring).

    Parameters
    ----------
    backend : {"local", "dask"}
    jobs : int
        Worker processes of a local pool or of the dask ``LocalCluster``; unused with
        ``scheduler`` (the cluster has its own workers).
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://HOST:PORT``).
    initializer : callable, optional
        Run in each local worker process at its start.

    Raises
    ------
    InputError
        The backend is unknown, or the scheduler does not answer within `CONNECT_TIMEOUT_S`.
    """
    check_backend(backend, scheduler)
    if backend == "local":
        import multiprocessing as mp
        ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        return ctx.Pool(max(1, jobs), initializer=initializer)
    return DaskPool(jobs, scheduler)


def local_cluster(workers: int) -> Any:
    """A dask ``LocalCluster`` of ``workers`` single-threaded processes on this machine.

    Everything on loopback: the scheduler at 127.0.0.1 on a free port, no dashboard (its HTTP
    endpoint, which dask always starts, on a free loopback port too); the cluster's own logs
    below CRITICAL are silenced: a cancelled task is not news after Ctrl-C, nor is a worker's
    heartbeat to a scheduler that is shutting down (an ERROR with a traceback when the
    scheduler closes first), and every failure of a task reaches the sweep through its future
    (`DaskPool.imap_unordered` re-raises it).
    """
    from distributed import LocalCluster
    return LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None,
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                        silence_logs=logging.CRITICAL)


class DaskPool:
    """The pool interface of `open_pool` over a ``distributed.Client``.

    Parameters
    ----------
    jobs : int
        Workers of the ``LocalCluster`` started when ``scheduler`` is None (one thread each).
    scheduler : str, optional
        Address of a running scheduler; the pool then only connects (and never stops it).
    """

    def __init__(self, jobs: int, scheduler: str | None = None) -> None:
        from distributed import Client
        self.cluster = None
        self.futures: list[Any] = []
        if scheduler is None:
            # The parent's SIGINT handler must not be what the workers start with: they are
            # stopped by terminate()/join(), as the local pool's are.
            old = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                self.cluster = local_cluster(jobs)
            finally:
                signal.signal(signal.SIGINT, old)
            self.client = Client(self.cluster)
            return
        try:
            self.client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as e:
            raise InputError(f"--scheduler {scheduler!r}: no dask scheduler answered within "
                             f"{CONNECT_TIMEOUT_S:g} s ({type(e).__name__}: {e})") from None

    def imap_unordered(self, fn: Callable[[Any], Any], tasks: Sequence[Any],
                       chunksize: int = 1) -> Iterator[Any]:
        """Submit every task; yield the results in the order they finish.

        A task that raised re-raises here, as in ``multiprocessing.Pool.imap_unordered``.
        """
        from distributed import as_completed
        self.futures = self.client.map(fn, list(tasks), pure=False)
        for future in as_completed(self.futures):
            yield future.result()

    def close(self) -> None:
        """No more tasks (they were all submitted by `imap_unordered`)."""

    def terminate(self) -> None:
        """Cancel every task that has not finished (running ones too)."""
        if self.futures:
            self.client.cancel(self.futures, force=True)

    def join(self) -> None:
        """Release the client, and stop the ``LocalCluster`` this pool started."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    @property
    def workers(self) -> Iterable[str]:
        """The addresses of the cluster's workers now."""
        return list(self.client.scheduler_info().get("workers", {}))
