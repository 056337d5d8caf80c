"""How many threads etsearch's BLAS, OpenMP and Pinocchio pools use: one, unless told otherwise.

etsearch's parallelism is processes (``--workers``, Ray tasks), not threads: every batched call
it makes (a row of energies, a frame's noise estimate, a Gaussian-process solve) is small, and
on a busy machine a second BLAS thread spins instead of working. Measured on a 2-core machine
with a competing 2-thread load, README command 1 (``etsearch run scenarios/paper.yaml``, warm)
took 403.8 s of CPU with OpenBLAS on two threads and 46.7 s on one, with the same result; the
``liu2013`` estimator at 1080p 0.22–9.7 s against 55–65 ms. So the library runs on
:data:`DEFAULT_THREADS` threads, and ``ETSEARCH_THREADS`` (an integer >= 1) changes it.

* :func:`library_threads` reads the setting (a bad value is an
  :class:`~etsearch.errors.ArgumentError` naming the variable and the valid values);
* :func:`apply_thread_limit` applies it for the rest of a process (the CLI calls it first thing,
  the worker processes of :mod:`etsearch.experiments.executors` when they start): BLAS and
  OpenMP pools already loaded are limited with threadpoolctl, and ``OPENBLAS_NUM_THREADS``,
  ``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` are set so that libraries loaded later, and child
  processes, start with that many threads;
* :func:`limited_threads` limits the pools while a block runs: the library's hot entry points
  use it, so a caller of the API gets the limit without the CLI;
* Pinocchio's batched calls (``rneaInParallel``) take their thread count from
  :func:`library_threads` too.
* :func:`limit_rasteriser_threads` gives Mesa's software rasteriser (llvmpipe, which renders
  the MuJoCo frames on a machine without a GPU) the same count in worker processes, unless
  ``LP_NUM_THREADS`` is set: a sweep's workers already fill the cores, and two workers with one
  rasteriser thread per core each would ask for twice the cores. A single run keeps Mesa's
  default (a thread per core), which halves a frame's wall time for about 4 % more CPU.

The results do not depend on the thread count: each energy is one sample's inverse dynamics,
and the energy matrices and ``result.json`` are the same to the bit on one thread and on two.

A base module: it imports only :mod:`etsearch.errors`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

from etsearch.errors import ArgumentError

__all__ = [
    "BLAS_THREAD_VARIABLES",
    "DEFAULT_THREADS",
    "THREADS_VARIABLE",
    "apply_thread_limit",
    "library_threads",
    "limit_rasteriser_threads",
    "limited_threads",
]

#: The variable Mesa's llvmpipe reads for its rasteriser threads when a GL context is made.
RASTERISER_THREADS_VARIABLE = "LP_NUM_THREADS"

#: The environment variable that sets etsearch's thread count.
THREADS_VARIABLE = "ETSEARCH_THREADS"

#: Threads per process when ``ETSEARCH_THREADS`` is not set: one (measured fastest on a busy
#: 2-core machine; see docs/cli.md, "Threads").
DEFAULT_THREADS = 1

#: The variables that BLAS and OpenMP libraries read when they are loaded.
BLAS_THREAD_VARIABLES: tuple[str, ...] = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
)


def library_threads(environ: dict[str, str] | None = None) -> int:
    """The thread count of etsearch's pools: ``ETSEARCH_THREADS``, or :data:`DEFAULT_THREADS`.

    Args:
        environ: The environment to read; ``os.environ`` by default.

    Returns:
        Threads per process, >= 1.

    Raises:
        ArgumentError: ``ETSEARCH_THREADS`` is set but not an integer >= 1 (an empty value counts
            as unset).
    """
    env = os.environ if environ is None else environ
    text = env.get(THREADS_VARIABLE, "").strip()
    if not text:
        return DEFAULT_THREADS
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ArgumentError(
            f"{THREADS_VARIABLE}={text!r}: must be an integer >= 1 (threads per process; "
            f"unset for the default, {DEFAULT_THREADS})"
        )
    return value


def _controller() -> Any:
    """A threadpoolctl controller of the pools loaded now (0.6 ms to build, so it is kept).

    Built again after a module import, which may have loaded another pool (scipy's OpenBLAS).
    """
    return _controller_for(len(sys.modules))


@cache
def _controller_for(modules: int) -> Any:
    del modules  # the cache key only
    from threadpoolctl import ThreadpoolController  # imported on first use (10 ms)

    _controller_for.cache_clear()  # keep one controller, the newest
    return ThreadpoolController()


def apply_thread_limit(threads: int | None = None) -> int:
    """Limit this process's BLAS and OpenMP pools for the rest of its life.

    Sets ``ETSEARCH_THREADS`` and :data:`BLAS_THREAD_VARIABLES` (for Pinocchio's calls, for
    libraries loaded later and for child processes) and limits the pools already loaded.

    Args:
        threads: Threads, >= 1; :func:`library_threads` by default.

    Returns:
        The thread count applied.

    Raises:
        ArgumentError: ``threads`` is None and ``ETSEARCH_THREADS`` is bad.
    """
    n = library_threads() if threads is None else _checked(threads)
    os.environ[THREADS_VARIABLE] = str(n)  # what library_threads() reads from now on
    for name in BLAS_THREAD_VARIABLES:
        os.environ[name] = str(n)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n)  # not as a context: it holds until the process ends
    return n


def limit_rasteriser_threads(threads: int | None = None) -> int:
    """Give llvmpipe ``threads`` threads in this process, unless ``LP_NUM_THREADS`` is set.

    Call before the process makes its first GL context (Mesa reads the variable then).

    Returns:
        The count now in ``LP_NUM_THREADS``.
    """
    n = library_threads() if threads is None else _checked(threads)
    value = os.environ.setdefault(RASTERISER_THREADS_VARIABLE, str(n))
    try:
        return int(value)
    except ValueError:
        return n


@contextmanager
def limited_threads(threads: int | None = None) -> Iterator[int]:
    """Limit the BLAS and OpenMP pools while the block runs; yields the thread count.

    Args:
        threads: Threads, >= 1; :func:`library_threads` by default.

    Raises:
        ArgumentError: ``threads`` is None and ``ETSEARCH_THREADS`` is bad.
    """
    n = library_threads() if threads is None else _checked(threads)
    with _controller().limit(limits=n):
        yield n


def _checked(threads: int) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ArgumentError(f"threads = {threads!r}: must be an integer >= 1")
    return threads
