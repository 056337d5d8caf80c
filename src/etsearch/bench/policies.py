"""``etsearch bench policies SUITE.yaml``: the policy benchmark run and timed.

The protocol (the suite, the runs, the metrics and their intervals) is
:mod:`etsearch.experiments.policy_benchmark`; this module runs it over the seeds and reports the
wall and CPU time it took.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from etsearch.choices import Executor
from etsearch.dynamics.energy_rows import checked_cache_dir
from etsearch.errors import ArgumentError, ScenarioError
from etsearch.experiments.policy_benchmark import (
    cache_suite_matrices,
    load_suite,
    policies_summary,
    run_suite,
)
from etsearch.limits import MAX_RUNS

__all__ = ["PoliciesBench", "bench_policies"]


@dataclass(frozen=True)
class PoliciesBench:
    """The policy benchmark of a suite, timed (``policies.json`` is its :meth:`to_dict`).

    Attributes:
        suite: The suite's name.
        seeds: Seeds per scenario and policy.
        policies: The policies, in the suite's order.
        scenarios: The scenarios' names, in the suite's order.
        rows: One per scenario and policy: ``scenario``, ``policy``, ``runs`` and per metric
            ``{"mean", "low", "high"}`` (:func:`~etsearch.experiments.policy_benchmark.run_suite`).
        summary: Per policy, over the scenarios
            (:func:`~etsearch.experiments.policy_benchmark.policies_summary`).
        wall_s: Wall time of the benchmark, in [s].
        cpu_s: CPU time of this process and its finished workers, in [s] (a Ray cluster's CPU
            is not counted).
    """

    suite: str
    seeds: int
    policies: list[str]
    scenarios: list[str]
    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    wall_s: float
    cpu_s: float

    def to_dict(self) -> dict[str, Any]:
        """The benchmark as plain JSON, in the order above."""
        return asdict(self)


def bench_policies(
    path: str | Path,
    *,
    seeds: int | None = None,
    workers: int | None = None,
    executor: Executor | str = Executor.LOCAL,
    address: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> PoliciesBench:
    """Run every policy of a suite on every scenario over the seeds.

    Args:
        path: The suite YAML file, or a bundled suite's name.
        seeds: Seeds per scenario and policy, 1 to 10000; the suite's own by default.
        workers: Worker processes (the CPU count by default).
        executor: Where the runs go (local processes or a Ray cluster).
        address: The Ray cluster's address.
        progress: Called as ``progress(stage, done, total)``; stages ``energy`` and ``runs``.

    Returns:
        The benchmark and its wall and CPU time.

    Raises:
        ArgumentError: ``seeds`` outside 1 to 10000.
    """
    if seeds is not None and not 1 <= seeds <= 10_000:
        raise ArgumentError(f"--seeds {seeds}: need 1 to 10000 seeds per cell")
    cfg, entries = load_suite(path)
    n_seeds = cfg.seeds if seeds is None else seeds
    check_suite_size(str(path), len(entries), len(cfg.policies), n_seeds)
    wall0, cpu0 = time.perf_counter(), _cpu_s()
    cache_dir = str(checked_cache_dir())
    options: dict[str, Any] = {
        "executor": executor,
        "workers": workers,
        "address": address,
        "progress": progress,
    }
    cache_suite_matrices(entries, cache_dir, **options)
    rows = run_suite(cfg, entries, n_seeds, cache_dir, **options)
    policies = [str(p) for p in cfg.policies]
    scenarios = [e[0] for e in entries]
    summary = policies_summary({"policies": policies, "rows": rows})
    return PoliciesBench(
        suite=cfg.name,
        seeds=n_seeds,
        policies=policies,
        scenarios=scenarios,
        rows=rows,
        summary=summary,
        wall_s=time.perf_counter() - wall0,
        cpu_s=_cpu_s() - cpu0,
    )


def check_suite_size(suite: str, scenarios: int, policies: int, seeds: int) -> int:
    """The runs of a suite (scenarios, noisy variants included, x policies x seeds), checked.

    Raises:
        ScenarioError: The suite has no scenario or no policy.
        LimitError: More runs than :data:`etsearch.limits.MAX_RUNS`.
    """
    for count, name in ((scenarios, "scenarios"), (policies, "policies")):
        if count == 0:
            raise ScenarioError(f"{suite}: {name}: a suite needs at least one", field=name)
    return MAX_RUNS.check(scenarios * policies * seeds, f"suite {suite!r}")


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished child processes (the workers), in [s]."""
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime
