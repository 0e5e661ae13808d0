"""Run independent tasks in-process, on local worker processes or on a Dask cluster.

Dataset generation (one task per shard) and replay verification (one task per block
of episodes) share this: `map_tasks(fn, tasks, ...)` calls ``fn(*task)`` for every
task and hands each result to `on_done` as it finishes (in completion order).

- ``executor="local"``, ``workers=1``: in this process, in order.
- ``executor="local"``, ``workers=K``: a spawned `ProcessPoolExecutor`. Each worker
  watches its parent (`watch_parent`): if the parent dies, even by SIGKILL, the
  worker exits at once instead of writing on as an orphan.
- ``executor="dask"``: a `distributed` LocalCluster on 127.0.0.1 (or the cluster at
  `scheduler`). Dask's own INFO logging is silenced unless `dask_log_level` asks for
  it, and the cluster is shut down in order (client, then workers, then scheduler).

Each worker caps numba's threads at cores / workers so K workers do not oversubscribe
the machine; results never depend on the thread count.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from navdata.sim.threads import set_threading

log = logging.getLogger(__name__)

EXECUTORS = ("local", "dask")
DASK_LOG_LEVELS = ("debug", "info", "warning", "error")
"""Accepted `dask_log_level` values; "warning" (the default) hides Dask's INFO lines."""

_PR_SET_PDEATHSIG = 1
_PARENT_POLL_S = 0.5
"""Period of the fallback parent check [s] (where prctl is unavailable)."""


def check_executor(executor: str, workers: int, scheduler: str | None) -> None:
    """Raise a one-line ValueError for a bad executor / workers / scheduler combination."""
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if executor not in EXECUTORS:
        raise ValueError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if scheduler is not None and executor != "dask":
        raise ValueError("--scheduler needs --executor dask")


def watch_parent(parent_pid: int) -> None:
    """Make this (worker) process exit when `parent_pid` dies.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the kernel kills us with the parent);
    everywhere, a daemon thread also polls ``os.getppid()`` and exits when the process
    has been re-parented. Used as the pool initializer.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def poll() -> None:
        while os.getppid() == parent_pid:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=poll, name="navdata-parent-watch", daemon=True).start()


def _call(fn: Callable[..., Any], args: Sequence[Any], threads: int | None) -> Any:
    """Worker side: numba's threading layer (`navdata.sim.set_threading`) and threads,
    then the task."""
    set_threading()
    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    return fn(*args)


def threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def map_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[Sequence[Any]],
    on_done: Callable[[int, Any], None],
    *,
    executor: str = "local",
    workers: int = 1,
    scheduler: str | None = None,
    keys: Sequence[str] | None = None,
    dask_log_level: str = "warning",
) -> None:
    """Run ``fn(*tasks[i])`` for every i; call ``on_done(i, result)`` as each finishes.

    `fn` must be a top-level function (workers import it). `keys` are the Dask task
    keys, one per task (distinct jobs on one scheduler must use distinct keys; default
    ``navdata-<fn>-<i>``). A task's exception is raised here (the remaining tasks are
    cancelled).
    """
    check_executor(executor, workers, scheduler)
    if not tasks:
        return
    set_threading()
    if executor == "dask":
        keys = list(keys) if keys is not None else [
            f"navdata-{fn.__name__}-{i}" for i in range(len(tasks))]
        if len(keys) != len(tasks):
            raise ValueError(f"{len(keys)} keys for {len(tasks)} tasks")
        _map_dask(fn, tasks, on_done, workers, scheduler, keys, dask_log_level)
    elif workers == 1:
        for i, t in enumerate(tasks):
            on_done(i, fn(*t))
    else:
        _map_pool(fn, tasks, on_done, workers)


def _map_pool(fn: Callable[..., Any], tasks: Sequence[Sequence[Any]],
              on_done: Callable[[int, Any], None], workers: int) -> None:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    th = threads_per_worker(workers)
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=watch_parent, initargs=(os.getpid(),)) as pool:
        futs = {pool.submit(_call, fn, tuple(t), th): i for i, t in enumerate(tasks)}
        try:
            for f in as_completed(futs):
                on_done(futs[f], f.result())
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


@contextlib.contextmanager
def quiet_dask(level: str = "warning") -> Iterator[None]:
    """Dask's loggers at `level` in this process and in the worker processes it starts.

    Worker processes read ``DASK_LOGGING__DISTRIBUTED`` at import; this process's
    loggers are set directly and restored on exit.
    """
    if level not in DASK_LOG_LEVELS:
        raise ValueError(f"--dask-log-level must be one of {', '.join(DASK_LOG_LEVELS)}, "
                         f"got {level!r}")
    num = getattr(logging, level.upper())
    names = ("distributed", "distributed.client", "distributed.nanny", "distributed.worker",
             "distributed.scheduler", "distributed.core", "distributed.comm",
             "distributed.batched", "tornado", "tornado.application")
    old_levels = {n: logging.getLogger(n).level for n in names}
    env_keys = ("DASK_LOGGING__DISTRIBUTED", "DASK_DISTRIBUTED__ADMIN__LOG_LENGTH")
    old_env = {k: os.environ.get(k) for k in env_keys}
    os.environ["DASK_LOGGING__DISTRIBUTED"] = level
    # at shutdown, comms closing in flight are expected: only real errors above "error"
    quiet = max(num, logging.ERROR) if num >= logging.WARNING else num
    for n in names:
        logging.getLogger(n).setLevel(num if not n.startswith("tornado") else quiet)
    try:
        yield
    finally:
        for n, lv in old_levels.items():
            logging.getLogger(n).setLevel(lv)
        for k, v in old_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _map_dask(fn: Callable[..., Any], tasks: Sequence[Sequence[Any]],
              on_done: Callable[[int, Any], None], workers: int, scheduler: str | None,
              keys: list[str], level: str) -> None:
    from navdata.dataset._optional import require

    require("dask", "--executor dask", extra="dist")
    require("distributed", "--executor dask", extra="dist")
    with quiet_dask(level):
        from distributed import Client, LocalCluster, as_completed

        with contextlib.ExitStack() as stack:
            if scheduler is None:
                # no dashboard; the scheduler's HTTP routes on a free port (the default,
                # 8787, warns when another cluster holds it)
                cluster = stack.enter_context(LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address="127.0.0.1:0",
                    scheduler_kwargs={"dashboard": False},
                    silence_logs=getattr(logging, level.upper())))
                stack.callback(_close_workers, cluster)
                client = stack.enter_context(Client(cluster))
            else:
                client = stack.enter_context(Client(scheduler))
            n = len(client.scheduler_info().get("workers", {})) or workers
            th = threads_per_worker(n)
            futs = [client.submit(_call, fn, tuple(t), th, key=k, pure=False)
                    for k, t in zip(keys, tasks, strict=True)]
            index = {f.key: i for i, f in enumerate(futs)}
            try:
                for f in as_completed(futs):
                    on_done(index[f.key], f.result())
            finally:
                client.cancel([f for f in futs if not f.done()])


_WORKER_CLOSE_S = 60.0
"""Time a LocalCluster worker process gets to exit on its own at shutdown [s] (Dask's
default, 4 s, is less than a loaded machine needs to tear down numba and pyarrow, and
ends in a "still alive ... killing" warning)."""


def _close_workers(cluster: Any) -> None:
    """Close a LocalCluster's nannies with a generous timeout before the cluster closes."""
    import asyncio

    async def close_all(nannies: list[Any]) -> None:
        await asyncio.gather(*(n.close(timeout=_WORKER_CLOSE_S) for n in nannies))

    with contextlib.suppress(Exception):
        cluster.sync(close_all, list(cluster.workers.values()))
