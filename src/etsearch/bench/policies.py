"""``etsearch bench policies SUITE.yaml``: the policy benchmark run and timed.

The protocol (the suite, the runs, the metrics and their intervals) is
:mod:`etsearch.experiments.policy_benchmark`; this module runs it over the seeds and reports the
wall and CPU time it took.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from etsearch.choices import Executor
from etsearch.dynamics.energy_rows import default_cache_dir
from etsearch.errors import ArgumentError
from etsearch.experiments.policy_benchmark import (
    cache_suite_matrices,
    load_suite,
    policies_summary,
    run_suite,
)

__all__ = ["bench_policies"]


def bench_policies(
    path: str | Path,
    *,
    seeds: int | None = None,
    workers: int | None = None,
    executor: Executor | str = Executor.LOCAL,
    address: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, Any]:
    """Run every policy of a suite on every scenario over the seeds.

    Args:
        path: The suite YAML file, or a bundled suite's name.
        seeds: Seeds per scenario and policy, 1 to 10000; the suite's own by default.
        workers: Worker processes (the CPU count by default).
        executor: Where the runs go (local processes or a Ray cluster).
        address: The Ray cluster's address.
        progress: Called as ``progress(stage, done, total)``; stages ``energy`` and ``runs``.

    Returns:
        ``{"suite", "seeds", "policies", "scenarios", "rows": [{"scenario", "policy", "runs",
        <metric>: {"mean", "low", "high"}, ...}], "summary": [...]}`` (``summary``:
        :func:`~etsearch.experiments.policy_benchmark.policies_summary`), ``wall_s`` and
        ``cpu_s`` (this process and its finished workers; a Ray cluster's CPU is not counted).

    Raises:
        ArgumentError: ``seeds`` outside 1 to 10000.
    """
    if seeds is not None and not 1 <= seeds <= 10_000:
        raise ArgumentError(f"--seeds {seeds}: need 1 to 10000 seeds per cell")
    cfg, entries = load_suite(path)
    n_seeds = cfg.seeds if seeds is None else seeds
    wall0, cpu0 = time.perf_counter(), _cpu_s()
    cache_dir = str(default_cache_dir())
    options: dict[str, Any] = {
        "executor": executor,
        "workers": workers,
        "address": address,
        "progress": progress,
    }
    cache_suite_matrices(entries, cache_dir, **options)
    rows = run_suite(cfg, entries, n_seeds, cache_dir, **options)
    out: dict[str, Any] = {
        "suite": cfg.name,
        "seeds": n_seeds,
        "policies": list(cfg.policies),
        "scenarios": [e[0] for e in entries],
        "rows": rows,
    }
    out["summary"] = policies_summary(out)
    out["wall_s"] = time.perf_counter() - wall0
    out["cpu_s"] = _cpu_s() - cpu0
    return out


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished child processes (the workers), in [s]."""
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime
