"""The whole energy matrix as distributed work: chunks of rows on an executor, joined in the cache.

A search asks only for the rows it visits (:class:`etsearch.dynamics.energy_rows.EnergyRows`
computes them on demand and keeps them in the cache folder). Some work needs every row: the
oracle, the brute-force policy, ``etsearch bench policies`` (its oracle regret and multi-hop
return check). :func:`compute_matrix` then splits the rows the cache does not hold yet into
chunks (:func:`etsearch.dynamics.energy_rows.plan_chunks`), runs them through
:func:`etsearch.experiments.executors.run_tasks` (in this process, on a local process pool, or
as Ray tasks on a running cluster), writes each chunk into the cache as soon as it comes back
(so an interrupted matrix resumes where it stopped) and, once every row is there, assembles
``energy-<key>.cache``.

A chunk job carries the energy model (pickled as its fields,
:meth:`etsearch.dynamics.energy.EnergyModel.__reduce__`), the node configurations and its row
range; the worker needs neither the scenario file nor the cache folder, so a Ray node elsewhere
only needs etsearch installed. Every row is computed by the same call as on demand
(:func:`~etsearch.dynamics.energy_rows.energy_rows_block`), so the matrix is the same to the bit
whichever executor made it.

Memory: a worker holds the arm model, one row's batch (O(n)) and its chunk, ``chunk_rows × n × 8``
bytes; the process that assembles holds the matrix, ``n² × 8`` bytes (docs/distributed.md).
"""

from __future__ import annotations

import dataclasses
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from etsearch.choices import Executor, PolicyName
from etsearch.config.scenario import Scenario
from etsearch.dynamics.energy import EnergyModel
from etsearch.dynamics.energy_rows import (
    DEFAULT_CHUNK_ROWS,
    EnergyRows,
    energy_rows_block,
    plan_chunks,
)
from etsearch.errors import ArgumentError

__all__ = [
    "FULL_MATRIX_POLICIES",
    "ChunkJob",
    "ChunkResult",
    "MatrixReport",
    "compute_chunk",
    "compute_matrix",
    "needs_matrix",
]

FloatArray = NDArray[np.float64]

#: Policies that read every row before their first move (the brute-force tour over all nodes).
FULL_MATRIX_POLICIES = frozenset({PolicyName.BRUTE_FORCE})


def needs_matrix(scenario: Scenario) -> bool:
    """Whether a run of ``scenario`` reads every energy row before its first move.

    True for the policies of :data:`FULL_MATRIX_POLICIES`; the others ask only for the rows of
    the nodes they visit.
    """
    return scenario.policy.name in FULL_MATRIX_POLICIES


@dataclass(frozen=True)
class ChunkJob:
    """One chunk of the matrix: rows ``start .. stop-1``.

    Attributes:
        model: The energy model (sent pickled as its fields).
        configurations: Joint configuration per node, shape (n, n_joints), in [rad].
        start: First row.
        stop: One past the last row.
    """

    model: EnergyModel
    configurations: FloatArray
    start: int
    stop: int

    def __repr__(self) -> str:  # the executor names failed jobs by their repr: keep it short
        return f"ChunkJob(rows {self.start}..{self.stop - 1} of {self.configurations.shape[0]})"


@dataclass(frozen=True)
class ChunkResult:
    """What a worker sends back for one chunk.

    Attributes:
        start: First row.
        rows: E[start:stop, :], shape (stop - start, n), in [J].
        cpu_s: CPU time the worker spent on the chunk, in [s].
        peak_rss_bytes: The worker process's peak resident memory so far, in [bytes].
    """

    start: int
    rows: FloatArray
    cpu_s: float
    peak_rss_bytes: int


def _peak_rss_bytes() -> int:
    """This process's peak resident set size, in [bytes] (``ru_maxrss``: KiB on Linux)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


def compute_chunk(job: ChunkJob) -> ChunkResult:
    """Compute one chunk (the body of every executor job; importable by module name)."""
    cpu = time.process_time()
    rows = energy_rows_block(job.model, job.configurations, job.start, job.stop)
    return ChunkResult(job.start, rows, time.process_time() - cpu, _peak_rss_bytes())


@dataclass(frozen=True)
class MatrixReport:
    """What :func:`compute_matrix` did.

    Attributes:
        key: The energies' cache key.
        nodes: n, the matrix is (n, n).
        chunk_rows: Rows per chunk.
        rows_cached: Rows the cache already held before this call.
        chunks_total: Chunks the missing rows were split into.
        chunks_computed: Chunks computed by this call (fewer than ``chunks_total`` only with
            ``max_chunks``).
        complete: Whether every row is now known (and the matrix assembled).
        matrix_file: ``energy-<key>.cache`` when assembled, else None.
        wall_s: Wall time of the call, in [s].
        cpu_s: CPU time of the chunks, summed over the workers, in [s].
        worker_peak_rss_bytes: Largest peak resident memory of a process that computed a chunk,
            in [bytes] (0 when no chunk ran; in-process: this process's own peak).
        matrix: The matrix, shape (n, n), in [J], when complete.
    """

    key: str
    nodes: int
    chunk_rows: int
    rows_cached: int
    chunks_total: int
    chunks_computed: int
    complete: bool
    matrix_file: Path | None
    wall_s: float
    cpu_s: float
    worker_peak_rss_bytes: int
    matrix: FloatArray | None = dataclasses.field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (``etsearch energy matrix --json``), without the matrix itself."""
        return {
            "key": self.key,
            "nodes": self.nodes,
            "chunk_rows": self.chunk_rows,
            "rows_cached": self.rows_cached,
            "chunks_total": self.chunks_total,
            "chunks_computed": self.chunks_computed,
            "complete": self.complete,
            "matrix_file": None if self.matrix_file is None else str(self.matrix_file),
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
            "worker_peak_rss_bytes": self.worker_peak_rss_bytes,
        }


def compute_matrix(
    rows: EnergyRows,
    cache_dir: str | Path,
    *,
    executor: Executor | str = Executor.LOCAL,
    workers: int | None = 1,
    address: str | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    max_chunks: int | None = None,
    retries: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> MatrixReport:
    """Fill the cache with every row of ``rows``' matrix, in chunks on an executor, and assemble it.

    Rows the cache already holds (the matrix file, rows written by earlier runs, chunks of an
    interrupted call) are not computed again. On success ``rows`` serves every row from the
    matrix.

    Args:
        rows: The energy rows (their model, configurations and key).
        cache_dir: The cache folder.
        executor: ``"local"`` (in this process with ``workers=1``, else a process pool) or
            ``"ray"`` (:func:`etsearch.experiments.executors.run_tasks`).
        workers: Parallel chunks; ``1`` (the default) computes them in this process.
        address: ``"ray"`` only: a running cluster (``"HEAD:6379"``, ``"auto"``).
        chunk_rows: Rows per chunk, >= 1.
        max_chunks: Compute at most this many chunks now (the rest on a later call); None: all.
        retries: How many times a failed chunk is tried again.
        progress: Called as ``progress(done_rows, total_rows)`` as chunks finish, in rows.

    Returns:
        The report; its ``matrix`` is set when ``complete``.

    Raises:
        ArgumentError: ``chunk_rows`` or ``max_chunks`` below 1.
        ExecutorError: A chunk still failed after ``retries`` retries, or the executor cannot
            start (the chunks finished before stay in the cache).
    """
    from etsearch.experiments.executors import run_tasks

    if max_chunks is not None and max_chunks < 1:
        raise ArgumentError(f"max_chunks = {max_chunks}: need at least 1, or None for all")
    wall = time.perf_counter()
    n = rows.size
    key = rows.cache_key()
    if rows.load_cached(cache_dir) and rows.matrix is not None:
        return MatrixReport(
            key, n, chunk_rows, n, 0, 0, True, rows.cache_file(cache_dir),
            time.perf_counter() - wall, 0.0, 0, rows.matrix,
        )  # fmt: skip
    store = rows.attach(cache_dir)
    missing = store.missing("r")
    chunks = plan_chunks(missing, chunk_rows)
    todo = chunks if max_chunks is None else chunks[:max_chunks]
    parallel = executor == Executor.RAY or (workers or 2) > 1
    # In a worker each chunk runs on one thread (the workers are the parallelism); the numbers
    # do not depend on the thread count.
    model = dataclasses.replace(rows.model, threads=1) if parallel else rows.model
    jobs = [ChunkJob(model, rows.configurations, a, b) for a, b in todo]
    cached = n - missing.size
    state = {"done": cached, "cpu": 0.0, "rss": 0}

    def finished(index: int, result: ChunkResult) -> None:
        store.write("r", result.start, result.rows)
        state["done"] += result.rows.shape[0]
        state["cpu"] += result.cpu_s
        state["rss"] = max(state["rss"], result.peak_rss_bytes)
        if progress is not None:
            progress(int(state["done"]), n)

    if progress is not None:
        progress(cached, n)
    run_tasks(
        compute_chunk,
        jobs,
        executor=executor,
        workers=workers,
        address=address,
        retries=retries,
        on_result=finished,
    )
    matrix = store.assemble() if len(todo) == len(chunks) else None
    if matrix is not None:
        rows.matrix = matrix
    return MatrixReport(
        key=key,
        nodes=n,
        chunk_rows=chunk_rows,
        rows_cached=cached,
        chunks_total=len(chunks),
        chunks_computed=len(todo),
        complete=matrix is not None,
        matrix_file=store.matrix_path if matrix is not None else None,
        wall_s=time.perf_counter() - wall,
        cpu_s=float(state["cpu"]),
        worker_peak_rss_bytes=int(state["rss"]),
        matrix=matrix,
    )
