"""Run many independent jobs in parallel: locally in processes, or on a Ray cluster.

:func:`run_tasks` is the one entry point. ``etsearch sweep`` uses it, and so can any command
that runs many independent searches::

    from etsearch.experiments.executors import run_tasks

    results = run_tasks(square, [1, 2, 3], executor="local", workers=2)   # [1, 4, 9]

Both executors behave the same way:

* the results come back in job order, whatever order the jobs finish in;
* ``on_result(index, result)`` is called in the calling process as soon as a job finishes, so a
  caller can write each result to disk at once (``etsearch sweep --resume`` relies on it);
* a job that raises is run again, up to ``retries`` more times, and each retry is logged as a
  warning on the ``etsearch.experiments.executors`` logger;
* a job that still fails stops the whole call with :class:`~etsearch.errors.ExecutorError`,
  which names the job and the reason. No job is ever silently dropped. Before it is raised,
  the jobs that have not started are cancelled, Ray's running tasks are interrupted, and the
  local worker processes finish the job they are in; whatever finishes successfully meanwhile
  is still handed to ``on_result``.

Every job runs with BLAS, OpenMP and Pinocchio on ``ETSEARCH_THREADS`` threads (one by
default, :mod:`etsearch.threads`), resolved in the calling process: the parallelism is the
jobs', and a second thread per job only oversubscribes the cores.

The ``"local"`` executor runs the jobs in a :class:`~concurrent.futures.ProcessPoolExecutor`
with the *spawn* start method (a forked child inherits Pinocchio's OpenMP thread pool and can
deadlock in it), or in the calling process with ``workers=1``. The ``"ray"`` executor needs the
optional dependency Ray (``pip install "etsearch[ray]"``) and runs each job as one Ray task.
In both cases ``fn`` and the jobs must be picklable, and ``fn`` must be importable by its
module name in the workers (a module-level function, not a lambda); on a Ray cluster that means
etsearch must be installed on every node.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import multiprocessing
import os
import signal
import socket
import sys
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Generic, TypeVar

from etsearch.choices import Executor
from etsearch.errors import ExecutorError
from etsearch.threads import (
    THREADS_VARIABLE,
    apply_thread_limit,
    library_threads,
    limit_rasteriser_threads,
    limited_threads,
)

__all__ = ["EXECUTORS", "die_with_parent", "run_tasks"]

T = TypeVar("T")
R = TypeVar("R")

#: The executors that :func:`run_tasks` accepts (:class:`~etsearch.choices.Executor`).
EXECUTORS: tuple[str, ...] = tuple(e.value for e in Executor)

_log = logging.getLogger(__name__)

#: Ray addresses that name no host (``ray.init`` finds or starts the cluster itself); Ray's
#: spelling, not :class:`~etsearch.choices.Executor` (that ``"local"`` is a coincidence).
_RAY_HOSTLESS_ADDRESSES = frozenset({"auto", "local"})
#: The URL scheme of a Ray client address (``ray://host:port``), not the ``ray`` executor.
_RAY_CLIENT_SCHEME = "ray"

_RAY_MISSING = 'the "ray" executor needs Ray, which is not installed: pip install "etsearch[ray]"'


def run_tasks(
    fn: Callable[[T], R],
    jobs: Sequence[T],
    *,
    executor: Executor | str = Executor.LOCAL,
    workers: int | None = None,
    address: str | None = None,
    retries: int = 2,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[int, R], None] | None = None,
) -> list[R]:
    """Run ``fn(job)`` for every job, in parallel, and return the results in job order.

    Args:
        fn: The job function; a module-level function, importable in the workers.
        jobs: The jobs, each one picklable.
        executor: ``"local"`` (processes on this machine) or ``"ray"`` (Ray tasks).
        workers: Parallel jobs. ``"local"``: worker processes, all cores by default, and ``1``
            runs the jobs one after the other in this process (no pool). ``"ray"`` with
            ``address=None``: the CPUs of the local Ray runtime, all cores by default. ``"ray"``
            with an address: the most tasks in flight at once, no limit by default (Ray
            schedules one task per free CPU of the cluster).
        address: ``"ray"`` only: the address of a running Ray cluster (``"HEAD:6379"``,
            ``"auto"``, ``"ray://HEAD:10001"``). ``None`` starts a local Ray runtime for this
            call and shuts it down at the end. An already initialised Ray (``ray.init`` called
            by the caller) is used as it is, whatever ``address`` and ``workers`` say, and is
            left running.
        retries: How many times a failed job is run again before the call fails; ``0`` never
            retries. A failure is an exception raised by ``fn`` or, with Ray, a lost worker or
            node.
        progress: Called as ``progress(done, total)`` after each job finishes, in this process.
        on_result: Called as ``on_result(index, result)`` as soon as job ``index`` finishes,
            in this process, in completion order; exactly once for every job that succeeds.

    Returns:
        ``[fn(job) for job in jobs]``, in job order.

    Raises:
        ArgumentError: ``ETSEARCH_THREADS`` is set to a bad value.
        ExecutorError: A job still failed after ``retries`` retries (the message names the job
            index, the job, the attempts and the cause); an argument is out of range; or Ray is
            asked for but not installed, or cannot be started or reached.
    """
    if executor not in EXECUTORS:
        raise ExecutorError(f"executor {executor!r}: choose one of {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ExecutorError(f"workers = {workers}: must be at least 1")
    if retries < 0:
        raise ExecutorError(f"retries = {retries}: must be 0 or more")
    if address is not None and executor != Executor.RAY:
        raise ExecutorError(f"address {address!r} is only used by the 'ray' executor")
    jobs = list(jobs)
    if not jobs:
        return []
    threads = library_threads()  # resolved here: a bad ETSEARCH_THREADS fails before any job
    if executor == Executor.RAY:
        return _run_ray(fn, jobs, workers, address, retries, progress, on_result, threads)
    workers = min(workers or os.cpu_count() or 1, len(jobs))
    if workers == 1:
        with limited_threads(threads):
            return _drive(_Inline(fn), jobs, 1, retries, progress, on_result)
    # "spawn", not fork: a forked child inherits Pinocchio's OpenMP thread pool and can deadlock
    # in it.
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_start_worker,
        initargs=(threads, os.getpid()),
    )
    try:
        result = _drive(_Pool(fn, pool), jobs, len(jobs), retries, progress, on_result)
    except BaseException:
        # Interrupted or failed: do not wait for the jobs still running; stop the workers.
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return result


#: ``prctl`` option that sends a signal to a process when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> bool:
    """Make this process get SIGKILL when its parent dies (Linux); exit now if it already has.

    A worker of a killed sweep (``kill -9``, SIGTERM, SIGHUP) must not outlive it: it would keep
    computing and hold the caller's stdout and stderr open, so a caller reading them never sees
    their end. Elsewhere than Linux nothing is set; the parent's handlers stop the workers.

    Args:
        parent: The parent's process id, as the parent saw it when it started this process.

    Returns:
        Whether the parent-death signal was set.
    """
    armed = False
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    return armed


def _start_worker(threads: int, parent: int) -> None:
    """Worker initializer: die with the parent, ignore Ctrl-C, run on the parent's thread count.

    Ctrl-C is the parent's to handle (it stops the workers); the parent's death (any signal,
    SIGKILL included) kills the worker (:func:`die_with_parent`); BLAS, OpenMP and Pinocchio run
    on the parent's ``ETSEARCH_THREADS`` threads (one by default), and so does Mesa's rasteriser
    unless ``LP_NUM_THREADS`` is set.
    """
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    apply_thread_limit(threads)
    limit_rasteriser_threads(threads)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs, terminate the worker processes at once and close the pool.

    The pool is closed only once its workers are gone (killed if SIGTERM has not ended them
    within a second), so its manager thread ends and releases the pool's queues. Without that,
    Python 3.12 warns at exit of "leaked semaphore objects" (the queues' locks) after Ctrl-C.
    """
    processes = list(getattr(pool, "_processes", {}).values())
    # shutdown(wait=False) forgets the manager thread, so the later shutdown(wait=True) cannot
    # join it; joined here, it cannot race the interpreter's exit hook, which wakes every
    # manager thread still alive (a traceback from concurrent.futures after SIGTERM, seen once
    # on a loaded machine).
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=1.0)
        if process.is_alive():
            process.kill()
            process.join(timeout=1.0)
    pool.shutdown(wait=True)
    if manager is not None:
        manager.join(timeout=2.0)


# --- the driver loop, shared by every backend -----------------------------------------------

H = TypeVar("H")


class _Backend(Generic[H]):
    """Where jobs run: submit, wait for some to finish, fetch a result, cancel."""

    def submit(self, job: Any) -> H:
        raise NotImplementedError

    def wait(self, handles: list[H]) -> list[H]:
        """Block until at least one handle has finished; return the finished ones."""
        raise NotImplementedError

    def result(self, handle: H) -> Any:
        """The job's result; raises the job's exception."""
        raise NotImplementedError

    def cancel(self, handle: H) -> None:
        """Cancel a job that has not started, if the backend can."""

    def cause(self, exc: BaseException) -> BaseException:
        """The exception the job raised, unwrapped from the backend's wrapper."""
        return exc


def _drive(
    backend: _Backend[Any],
    jobs: list[Any],
    in_flight: int,
    retries: int,
    progress: Callable[[int, int], None] | None,
    on_result: Callable[[int, Any], None] | None,
) -> list[Any]:
    total = len(jobs)
    results: list[Any] = [None] * total
    attempts = [0] * total
    waiting = deque(range(total))
    running: dict[Any, int] = {}
    failure: ExecutorError | None = None
    done = 0
    while waiting or running:
        while waiting and len(running) < in_flight:
            index = waiting.popleft()
            attempts[index] += 1
            running[backend.submit(jobs[index])] = index
        for handle in backend.wait(list(running)):
            index = running.pop(handle)
            try:
                result = backend.result(handle)
            except Exception as exc:
                if failure is not None:
                    continue  # cancelled or failed after the call already failed
                cause = backend.cause(exc)
                reason = f"{type(cause).__name__}: {' '.join(str(cause).split())}"
                if attempts[index] <= retries:
                    _log.warning(
                        "job %d of %d failed (attempt %d of %d), retrying: %s",
                        index, total, attempts[index], retries + 1, reason,
                    )  # fmt: skip
                    waiting.appendleft(index)
                    continue
                failure = ExecutorError(
                    f"job {index} of {total} failed after {attempts[index]} attempt(s): {reason} "
                    f"(job: {_short(jobs[index])})",
                    index=index,
                    job=jobs[index],
                    attempts=attempts[index],
                )
                failure.__cause__ = cause
                waiting.clear()
                for other in running:
                    backend.cancel(other)
                continue
            results[index] = result
            done += 1
            if attempts[index] > 1:
                _log.info("job %d of %d succeeded on attempt %d", index, total, attempts[index])
            if on_result is not None:
                on_result(index, result)
            if progress is not None:
                progress(done, total)
    if failure is not None:
        raise failure
    return results


def _short(job: Any, limit: int = 240) -> str:
    text = " ".join(repr(job).split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


# --- local backends -------------------------------------------------------------------------


class _Outcome:
    """A finished in-process job: its result or its exception."""

    def __init__(self, fn: Callable[[Any], Any], job: Any) -> None:
        self.error: Exception | None = None
        self.value: Any = None
        try:
            self.value = fn(job)
        except Exception as exc:
            self.error = exc


class _Inline(_Backend[_Outcome]):
    """Runs each job at once, in this process."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn

    def submit(self, job: Any) -> _Outcome:
        return _Outcome(self.fn, job)

    def wait(self, handles: list[_Outcome]) -> list[_Outcome]:
        return handles

    def result(self, handle: _Outcome) -> Any:
        if handle.error is not None:
            raise handle.error
        return handle.value


class _Pool(_Backend[Future]):
    """Runs the jobs in a process pool."""

    def __init__(self, fn: Callable[[Any], Any], pool: ProcessPoolExecutor) -> None:
        self.fn = fn
        self.pool = pool

    def submit(self, job: Any) -> Future:
        return self.pool.submit(self.fn, job)

    def wait(self, handles: list[Future]) -> list[Future]:
        return list(wait(handles, return_when=FIRST_COMPLETED).done)

    def result(self, handle: Future) -> Any:
        return handle.result()

    def cancel(self, handle: Future) -> None:
        handle.cancel()


# --- Ray ------------------------------------------------------------------------------------


def _import_ray() -> Any:
    try:
        return importlib.import_module("ray")
    except ImportError as exc:
        raise ExecutorError(_RAY_MISSING) from exc


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast when nothing listens at a ``host:port`` address.

    ``ray.init`` keeps retrying an address where nothing answers for many minutes; one TCP
    connection attempt tells at once. ``"auto"`` and ``"local"`` are left to Ray, which reports
    a missing cluster quickly.

    Args:
        address: ``host:port``, ``host`` (port 6379) or ``ray://host[:port]`` (port 10001).
        timeout_s: Connection timeout in [s].

    Raises:
        ExecutorError: The host cannot be resolved or refuses or ignores the connection.
    """
    if address in _RAY_HOSTLESS_ADDRESSES:
        return
    rest, default_port = address, 6379
    if "://" in rest:
        scheme, rest = rest.split("://", 1)
        if scheme != _RAY_CLIENT_SCHEME:
            return  # some other transport: let Ray decide
        default_port = 10001
    host, sep, port = rest.rstrip("/").rpartition(":")
    if not sep or not port.isdigit():
        host, port = rest.rstrip("/"), str(default_port)
    host = host.strip("[]")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ExecutorError(
            f"cannot connect to {address!r}: nothing answers at {host}:{port} ({exc}); start "
            "the head node with `ray start --head` or check the address"
        ) from exc


def _call(fn: Callable[[Any], Any], job: Any, threads: int) -> Any:
    """The body of every Ray task (module level, so that workers import it by name).

    The job runs with BLAS and OpenMP on the driver's ``ETSEARCH_THREADS`` threads (one by
    default); a Ray worker process is shared by many tasks, so the limit holds for the call only.
    """
    os.environ[THREADS_VARIABLE] = str(threads)  # Pinocchio's count, read where it is used
    limit_rasteriser_threads(threads)  # before the worker's first GL context, if any
    with limited_threads(threads):
        return fn(job)


class _Ray(_Backend[Any]):
    """Runs each job as one Ray task; retries are done by the driver loop, not by Ray."""

    def __init__(self, ray: Any, fn: Callable[[Any], Any], threads: int) -> None:
        self.ray = ray
        self.fn_ref = ray.put(fn)
        self.threads = threads
        self.task = ray.remote(max_retries=0, retry_exceptions=False)(_call)

    def submit(self, job: Any) -> Any:
        return self.task.remote(self.fn_ref, job, self.threads)

    def wait(self, handles: list[Any]) -> list[Any]:
        ready, _ = self.ray.wait(handles, num_returns=1)
        return list(ready)

    def result(self, handle: Any) -> Any:
        return self.ray.get(handle)

    def cancel(self, handle: Any) -> None:
        # Already finished, or the cluster refuses: then it runs to its end.
        with contextlib.suppress(Exception):
            self.ray.cancel(handle)

    def cause(self, exc: BaseException) -> BaseException:
        # A task's own exception arrives wrapped in RayTaskError, which keeps it as .cause.
        cause = getattr(exc, "cause", None)
        return cause if isinstance(cause, BaseException) else exc


def _run_ray(
    fn: Callable[[Any], Any],
    jobs: list[Any],
    workers: int | None,
    address: str | None,
    retries: int,
    progress: Callable[[int, int], None] | None,
    on_result: Callable[[int, Any], None] | None,
    threads: int,
) -> list[Any]:
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        options: dict[str, Any] = {"logging_level": logging.WARNING}
        if address is None:
            # A local runtime: the workers are fresh processes on this machine; give them this
            # process's import path, as a spawned process pool would have.
            path = os.pathsep.join(p for p in sys.path if p)
            options |= {
                "num_cpus": workers or os.cpu_count() or 1,
                "include_dashboard": False,
                "runtime_env": {"env_vars": {"PYTHONPATH": path}},
            }
        else:
            _check_reachable(address)
            options["address"] = address
        try:
            ray.init(**options)
        except Exception as exc:
            where = "start a local Ray runtime" if address is None else f"connect to {address!r}"
            reason = " ".join(str(exc).split())
            raise ExecutorError(f"cannot {where}: {type(exc).__name__}: {reason}") from exc
        started = True
    try:
        in_flight = len(jobs) if address is None or workers is None else workers
        return _drive(_Ray(ray, fn, threads), jobs, in_flight, retries, progress, on_result)
    finally:
        if started:
            ray.shutdown()
