"""``etsearch bench run``: the README's first command, timed cold and warm, stage by stage.

The benchmark runs ``etsearch run SCENARIO`` twice in child processes that share one fresh,
empty cache folder (``ETSEARCH_CACHE``): the first run starts cold (no energy rows, no truth
map, no compiled caches of its own), the second finds what the first left. Each child times its
stages (:mod:`etsearch.stages`) and writes them to a file the benchmark reads back. Everything
goes to a temporary folder, so nothing is written into the checkout.

Wall time and CPU time are both reported: the machines are shared, and CPU time (the child's
user + system time, all threads) is the steadier figure. ``peak_rss_mb`` is the largest child's
maximum resident set (``getrusage(RUSAGE_CHILDREN).ru_maxrss``, the maximum over the waited-for
children), in [MB] of 2**20 bytes.

The warm command runs once more with ``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``,
``MKL_NUM_THREADS`` and ``ETSEARCH_THREADS`` forced to 1, and then once more as the default warm
run (``warm_again``): ``thread_ratio``, the mean CPU time of the two default warm runs over the
forced one's, says what the library's thread setting (``threads``, :mod:`etsearch.threads`)
costs; a second BLAS thread that spins on a busy machine shows as a ratio well above 1. The
forced run sits between the two default ones, so a drift of the machine's speed during the
benchmark falls on both sides alike.

Unless asked not to (``load=False``), the warm command also runs once with another job beside it:
:data:`LOAD_JOB`, a Python process multiplying matrices on two OpenBLAS threads (what a second
user's numerical job on a shared 2-core machine looks like). ``warm_loaded_s`` and
``warm_loaded_cpu_s`` are that run's wall and CPU time (the load's own CPU is not counted);
``load_average_1m`` is the machine's load average when the benchmark started, for how idle the
"idle" runs were.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from etsearch.errors import ExecutorError
from etsearch.stages import STAGES_FILE_ENV
from etsearch.threads import BLAS_THREAD_VARIABLES, THREADS_VARIABLE, library_threads

__all__ = [
    "COLD_TARGET_S",
    "HELP_TARGET_CPU_S",
    "THREAD_RATIO_TARGET",
    "WARM_TARGET_S",
    "RunBench",
    "bench_run",
]

#: The issue's targets for README command 1 on a 2-core CPU machine, in [s].
COLD_TARGET_S = 120.0
WARM_TARGET_S = 45.0
#: ``etsearch --help`` CPU time target, in [s].
HELP_TARGET_CPU_S = 0.5
#: The most the warm run's CPU time may exceed that of the same run on one forced thread.
THREAD_RATIO_TARGET = 1.1
#: The other job of the loaded warm run: matrix products on two OpenBLAS threads, for at most
#: 15 minutes (it is stopped as soon as the timed run ends).
LOAD_JOB = (
    "import time, numpy as np\n"
    "a = np.random.default_rng(0).random((600, 600))\n"
    "end = time.monotonic() + 900.0\n"
    "while time.monotonic() < end:\n"
    "    a = (a @ a) / 600.0\n"
)


@dataclass(frozen=True)
class ChildRun:
    """One timed child process.

    Attributes:
        wall_s: Its wall time, in [s].
        cpu_s: Its user + system CPU time (all threads), in [s].
        stages: Its stage totals (:meth:`etsearch.stages.StageClock.to_dict`), or empty.
    """

    wall_s: float
    cpu_s: float
    stages: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class RunBench:
    """The figures of ``etsearch bench run``.

    Attributes:
        scenario: The scenario reference given to ``etsearch run``.
        command: The command line timed (without the output and cache folders).
        cold, warm: The two runs.
        help: ``etsearch --help``.
        threads: The library's thread count as the runs resolve it (``ETSEARCH_THREADS``).
        warm_one_thread: The warm run again, every thread variable forced to 1.
        warm_again: The default warm run once more, after the forced one (None: not run).
        peak_rss_mb: The largest maximum resident set of a timed child, in [MB] (2**20 bytes).
        warm_loaded: The warm run again beside :data:`LOAD_JOB` (None when not asked).
        load_average_1m: The machine's 1-minute load average when the benchmark started.
    """

    scenario: str
    command: list[str]
    cold: ChildRun
    warm: ChildRun
    help: ChildRun
    threads: int
    warm_one_thread: ChildRun
    peak_rss_mb: float = 0.0
    warm_loaded: ChildRun | None = None
    warm_again: ChildRun | None = None
    load_average_1m: float | None = None

    @property
    def thread_ratio(self) -> float | None:
        """Mean CPU time of the default warm runs over that of the forced one-thread run."""
        forced = self.warm_one_thread.cpu_s
        runs = [self.warm.cpu_s] + ([] if self.warm_again is None else [self.warm_again.cpu_s])
        return sum(runs) / len(runs) / forced if forced else None

    def to_dict(self) -> dict[str, Any]:
        """The JSON contract: ``cold_s``, ``warm_s``, ``cpu_s``, ``stages`` (the cold run's).

        Then the warm run's CPU time and stages, ``--help``'s CPU time and the targets, and
        the thread figures: ``threads``, the forced one-thread warm run's wall and CPU time
        and ``thread_ratio``; ``peak_rss_mb``; last the loaded warm run's wall and CPU time,
        ``loaded_over_idle`` (its wall time over the warm run's) and ``load_average_1m``.
        """
        ratio = self.thread_ratio
        loaded = self.warm_loaded
        out = {
            "cold_s": self.cold.wall_s,
            "warm_s": self.warm.wall_s,
            "cpu_s": self.cold.cpu_s,
            "stages": self.cold.stages,
            "warm_cpu_s": self.warm.cpu_s,
            "warm_stages": self.warm.stages,
            "help_cpu_s": self.help.cpu_s,
            "warm_over_cold": self.warm.wall_s / self.cold.wall_s if self.cold.wall_s else None,
            "targets": {
                "cold_s": COLD_TARGET_S,
                "warm_s": WARM_TARGET_S,
                "help_cpu_s": HELP_TARGET_CPU_S,
                "cold_met": self.cold.wall_s <= COLD_TARGET_S,
                "warm_met": self.warm.wall_s <= WARM_TARGET_S,
                "help_met": self.help.cpu_s <= HELP_TARGET_CPU_S,
                "thread_ratio": THREAD_RATIO_TARGET,
                "thread_ratio_met": ratio is not None and ratio <= THREAD_RATIO_TARGET,
            },
            "scenario": self.scenario,
            "command": self.command,
            "threads": self.threads,
            "warm_one_thread_s": self.warm_one_thread.wall_s,
            "warm_one_thread_cpu_s": self.warm_one_thread.cpu_s,
            "warm_again_s": None if self.warm_again is None else self.warm_again.wall_s,
            "warm_again_cpu_s": None if self.warm_again is None else self.warm_again.cpu_s,
            "thread_ratio": ratio,
            "peak_rss_mb": self.peak_rss_mb,
        }
        out |= {
            "warm_loaded_s": None if loaded is None else loaded.wall_s,
            "warm_loaded_cpu_s": None if loaded is None else loaded.cpu_s,
            "loaded_over_idle": (
                None if loaded is None or not self.warm.wall_s else loaded.wall_s / self.warm.wall_s
            ),
            "load_job": "matrix products on 2 OpenBLAS threads" if loaded is not None else None,
            "load_average_1m": self.load_average_1m,
        }
        return out


def _child_peak_rss_mb() -> float:
    """The largest maximum resident set of the children waited for so far, in [MB]."""
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0  # KiB on Linux


def _child_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return float(usage.ru_utime + usage.ru_stime)


def _timed(cmd: Sequence[str], env: dict[str, str], stages_file: Path | None) -> ChildRun:
    if stages_file is not None:
        env = {**env, STAGES_FILE_ENV: str(stages_file)}
    cpu0, wall0 = _child_cpu_s(), time.perf_counter()
    proc = subprocess.run(list(cmd), env=env, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - wall0, _child_cpu_s() - cpu0
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise ExecutorError(f"{' '.join(cmd[2:])} exited with {proc.returncode}: {last}")
    stages: dict[str, dict[str, Any]] = {}
    if stages_file is not None and stages_file.is_file():
        stages = json.loads(stages_file.read_text(encoding="utf-8"))
    return ChildRun(wall_s=wall, cpu_s=cpu, stages=stages)


def _loaded(cmd: Sequence[str], env: dict[str, str]) -> ChildRun:
    """Time ``cmd`` while :data:`LOAD_JOB` runs beside it (its CPU is not counted)."""
    load_env = {**env} | dict.fromkeys(BLAS_THREAD_VARIABLES, "2")
    job = subprocess.Popen(
        [sys.executable, "-c", LOAD_JOB],
        env=load_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)  # let it start its threads
        return _timed(cmd, env, None)
    finally:
        job.terminate()
        try:
            job.wait(timeout=10)
        except subprocess.TimeoutExpired:
            job.kill()
            job.wait()


def bench_run(
    scenario: str = "paper",
    overrides: Sequence[str] = (),
    *,
    progress: Callable[[str], None] | None = None,
    load: bool = True,
) -> RunBench:
    """Time ``etsearch run SCENARIO`` cold and warm (and warm on one forced thread), and ``--help``.

    The runs get this process's environment without the BLAS and OpenMP thread variables (the
    library's own setting decides, as for a user who sets none); the forced run sets them and
    ``ETSEARCH_THREADS`` to 1.

    Args:
        scenario: A scenario path or bundled name (default: README command 1's ``paper``).
        overrides: ``--set`` values passed on to both runs.
        progress: Called with a short label as each timed command starts.
        load: Also time the warm run beside :data:`LOAD_JOB`.

    Returns:
        The figures.

    Raises:
        ExecutorError: A timed command failed; the message has its last line of stderr.
        ArgumentError: ``ETSEARCH_THREADS`` is set to a bad value.
    """
    threads = library_threads()
    load_average = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    base = [sys.executable, "-m", "etsearch"]
    sets = [arg for item in overrides for arg in ("--set", item)]
    with tempfile.TemporaryDirectory(prefix="etsearch-bench-run-") as tmp:
        root = Path(tmp)
        env = {**os.environ, "ETSEARCH_CACHE": str(root / "cache")}
        for name in (STAGES_FILE_ENV, *BLAS_THREAD_VARIABLES):
            env.pop(name, None)
        one_thread = {**env, THREADS_VARIABLE: "1"} | dict.fromkeys(BLAS_THREAD_VARIABLES, "1")
        runs: list[ChildRun] = []
        for label in ("cold", "warm"):
            if progress is not None:
                progress(f"{label} run of etsearch run {scenario}")
            cmd = [*base, "run", scenario, *sets, "--out", str(root / label)]
            runs.append(_timed(cmd, env, root / f"stages-{label}.json"))
        # The same warm run on one forced thread: part of the warm step for the caller's bar.
        cmd = [*base, "run", scenario, *sets, "--out", str(root / "warm-one-thread")]
        forced = _timed(cmd, one_thread, None)
        cmd = [*base, "run", scenario, *sets, "--out", str(root / "warm-again")]
        again = _timed(cmd, env, None)
        loaded = None
        if load:
            if progress is not None:
                progress(f"warm run of etsearch run {scenario} beside a 2-thread job")
            cmd = [*base, "run", scenario, *sets, "--out", str(root / "warm-loaded")]
            loaded = _loaded(cmd, env)
        if progress is not None:
            progress("etsearch --help")
        help_run = _timed([*base, "--help"], env, None)
    return RunBench(
        scenario=scenario,
        command=["etsearch", "run", scenario, *sets],
        cold=runs[0],
        warm=runs[1],
        help=help_run,
        threads=threads,
        warm_one_thread=forced,
        peak_rss_mb=_child_peak_rss_mb(),
        warm_loaded=loaded,
        warm_again=again,
        load_average_1m=load_average,
    )
