"""Independent jobs side by side, in worker processes.

The book's trainings and evaluations are single-threaded (one torch thread,
see :mod:`locsafe_core.runtime`), and the machines that build it have two
cores. :func:`map_jobs` runs independent jobs (several agents' trainings, the
evaluations of several seeds) in a pool of worker processes and returns their
results in job order; each job computes exactly what it would compute in the
main process, since every job seeds itself from its own arguments and runs
with one torch thread, as the main process does by default (a main process
given more threads by ``LOCSAFE_TORCH_THREADS`` may sum in another order).

Workers are *spawned*, never forked: a fork of a process whose torch/OpenMP
thread pool has started (any Jupyter kernel that has trained something) can
deadlock in the child. A spawned worker starts a fresh interpreter, imports
the job function's module and inherits the parent's ``os.environ``
(``LOCSAFE_BUDGET``, ``LOCSAFE_CACHE_DIR``, ``LOCSAFE_OUTPUT_DIR``, ...), so
the job function must be a module-level function of an importable module.

``LOCSAFE_WORKERS`` sets the number of workers (default: the CPU count).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Sequence, TypeVar

ENV_VAR = "LOCSAFE_WORKERS"

J = TypeVar("J")
R = TypeVar("R")


class JobError(RuntimeError):
    """A job of :func:`map_jobs` raised; ``index`` and ``job`` name it and the
    original exception is the ``__cause__`` (with the worker's traceback)."""

    def __init__(self, index: int, job: Any, error: BaseException):
        self.index = index
        self.job = job
        super().__init__(f"job {index} ({_describe(job)}) failed: {type(error).__name__}: {error}")


def workers() -> int:
    """Worker processes to use: ``LOCSAFE_WORKERS`` (a positive integer) if
    set, else the CPU count (at least 1)."""
    raw = os.environ.get(ENV_VAR)
    if raw is None or raw.strip() == "":
        return max(os.cpu_count() or 1, 1)
    try:
        value = int(raw.strip())
    except ValueError:
        raise ValueError(f"{ENV_VAR} must be a positive integer, got {raw!r}") from None
    if value < 1:
        raise ValueError(f"{ENV_VAR} must be a positive integer, got {raw!r}")
    return value


def map_jobs(fn: Callable[[J], R], jobs: Sequence[J], *, workers: int | None = None,
             desc: str | None = None) -> list[R]:
    """``[fn(job) for job in jobs]``, the jobs run side by side in ``workers``
    spawned processes (default :func:`workers`).

    Runs in this process when ``workers`` is 1 or there is at most one job.
    ``fn`` and the jobs must be picklable (``fn`` a module-level function);
    results come back in job order. If a job raises, the jobs not started yet
    are cancelled, the running ones finish, and :class:`JobError` naming the
    job is raised from the job's exception. An interrupt (``KeyboardInterrupt``,
    Jupyter's stop button) terminates the workers at once. ``desc`` shows a
    progress bar of finished jobs (silent when ``LOCSAFE_PROGRESS=0``).
    """
    jobs = list(jobs)
    count = _worker_count(workers)
    if count == 1 or len(jobs) <= 1:
        return _in_process(fn, jobs, desc)
    _check_spawnable(fn)
    pool = ProcessPoolExecutor(max_workers=min(count, len(jobs)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker)
    try:
        with _progress(len(jobs), desc) as bar:
            futures = [pool.submit(fn, job) for job in jobs]
            index_of = {future: i for i, future in enumerate(futures)}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                failed = sorted(index_of[f] for f in done if f.exception() is not None)
                if failed:  # the jobs already running finish (their results may be stored); no new one starts
                    error = futures[failed[0]].exception()
                    raise JobError(failed[0], jobs[failed[0]], error) from error
                bar.update(len(done))
        return [future.result() for future in futures]
    except KeyboardInterrupt:  # an interrupted notebook cell must not wait for the running jobs
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's own worker processes (it has no public way to)."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive():
            process.terminate()


def _in_process(fn: Callable[[J], R], jobs: list[J], desc: str | None) -> list[R]:
    results = []
    with _progress(len(jobs), desc) as bar:
        for i, job in enumerate(jobs):
            try:
                results.append(fn(job))
            except Exception as error:
                raise JobError(i, job, error) from error
            bar.update(1)
    return results


def _worker_count(requested: int | None) -> int:
    if requested is None:
        return workers()
    if isinstance(requested, bool) or not isinstance(requested, int) or requested < 1:
        raise ValueError(f"workers must be a positive integer, got {requested!r}")
    return requested


def _check_spawnable(fn: Callable) -> None:
    """A clear error before any worker starts for a job function a spawned
    worker could not import (a lambda, a closure, a function of a notebook)."""
    try:
        pickle.dumps(fn)
    except Exception as err:
        raise TypeError(f"map_jobs needs a module-level function for worker processes, got {fn!r} ({err})") from None
    main = sys.modules.get("__main__")
    if getattr(fn, "__module__", None) == "__main__" and getattr(main, "__file__", None) is None:
        raise TypeError(f"map_jobs: {fn!r} is defined interactively (in a notebook or a shell); worker "
                        "processes cannot import it, so define it in a module")


def _init_worker() -> None:
    """Each worker computes as the main process does: one torch thread and
    denormals flushed (:func:`locsafe_core.runtime.configure_torch`)."""
    try:
        import torch  # noqa: F401
    except ImportError:  # pragma: no cover - torch is a dependency of the library
        return
    from ..runtime import configure_torch

    configure_torch(1)


def _describe(job: Any, limit: int = 200) -> str:
    text = repr(job)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def __enter__(self) -> "_NoBar":
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def _progress(total: int, desc: str | None):
    if desc is None or os.environ.get("LOCSAFE_PROGRESS", "1") == "0":
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="job")
