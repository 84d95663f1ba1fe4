"""Where the cases of a sweep run: local worker processes (the default) or a Dask cluster.

An executor is a callable ``executor(fn, todo) -> iterator of (key, result)`` over ``(key, arg)``
pairs, yielding each ``fn(arg)`` as it finishes (in any order), or a :class:`LostTask` when the
task could not be run to its end. :func:`fwctl.sim.sweep.run_sweep` gives them
:func:`fwctl.sim.sweep.fly_case`, so a case gives the same flight wherever it runs.

* :func:`local_executor` — ``n`` spawned processes on this machine (``n = 1``: in this process).
  A worker process that dies (a crash, the out-of-memory killer) breaks the pool; the pool is
  started again and the unfinished tasks are retried, each at most :data:`MAX_ATTEMPTS` times.
* :func:`dask_executor` — a ``dask.distributed`` cluster (``tcp://host:8786``; the optional extra
  ``fwctl[cluster]``). The scheduler moves a lost worker's tasks to the others by itself; a task
  whose workers keep dying comes back as lost.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from fwctl.errors import ConfigError

MAX_ATTEMPTS = 3
"""Times a local task is started before a dying worker is recorded as its failure."""


@dataclass(frozen=True)
class LostTask:
    """A task that did not run to its end: why."""

    why: str


Executor = Callable[[Callable[[Any], Any], Sequence[tuple[str, Any]]], Iterator[tuple[str, Any]]]


def local_executor(n: int) -> Executor:
    """Run the tasks in ``n`` local processes (module docstring)."""

    def run(fn, todo):
        if n <= 1:
            for key, arg in todo:
                yield key, fn(arg)
            return
        pending = list(todo)
        attempts = {key: 0 for key, _ in todo}
        while pending:
            pool = cf.ProcessPoolExecutor(max_workers=min(n, len(pending)), mp_context=mp.get_context("spawn"))
            futures = {}
            for key, arg in pending:
                attempts[key] += 1
                futures[pool.submit(fn, arg)] = (key, arg)
            pending = []
            try:
                for fut in cf.as_completed(futures):
                    key, arg = futures[fut]
                    try:
                        result = fut.result()
                    except cf.process.BrokenProcessPool:
                        if attempts[key] < MAX_ATTEMPTS:
                            pending.append((key, arg))
                            continue
                        result = LostTask(f"the worker process died {MAX_ATTEMPTS} times running it")
                    yield key, result
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)

    return run


def dask_executor(address: str) -> Executor:
    """Run the tasks on the Dask cluster whose scheduler listens at ``address`` (module docstring)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install 'fwctl[cluster]'") from None

    def run(fn, todo):
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {address} ({exc})") from None
        try:
            run_id = uuid.uuid4().hex[:8]
            futures, tasks = [], {}
            for key, arg in todo:
                fut = client.submit(fn, arg, key=f"fwctl-{key[:16]}-{run_id}", pure=False, retries=1)
                futures.append(fut)
                tasks[fut.key] = key
            for fut in as_completed(futures):
                key = tasks[fut.key]
                try:
                    result = fut.result()
                except Exception as exc:  # a KilledWorker or a crash inside the task: record it, go on
                    result = LostTask(f"{type(exc).__name__}: {exc}")
                fut.release()
                yield key, result
        finally:
            client.close()

    return run
