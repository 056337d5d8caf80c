"""One benchmark protocol for every policy: ``etsearch bench policies SUITE.yaml``.

A suite names scenarios (a base scenario file plus overrides), the policies and the seeds::

    name: policy_suite
    seeds: 20
    policies: [paper, greedy, random, brute_force, gp_ei]
    noisy_variant: {noise.estimator_noise: 0.15}   # adds "<name>_noisy" for each scenario
    scenarios:
      - {name: two_minimum, scenario: paper_fig22.yaml}
      - {name: smooth_bowl, scenario: paper_fig22.yaml, set: {noise.field: {...}}}

Every policy runs on every scenario with the same seeds (so the same start nodes and the same
estimator noise), the same energy model and the same budget. Per policy and scenario the report
gives the mean and a 95 % interval (Student t for means, Wilson for fractions) of the metrics of
:func:`run_metrics`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy import stats

from etsearch.choices import Executor
from etsearch.config.bundled import FileKind, not_found_hint, resolve_file
from etsearch.config.scenario import Scenario, load_scenario, read_yaml_file
from etsearch.dynamics.energy_rows import default_cache_dir
from etsearch.errors import ArgumentError, ScenarioError
from etsearch.files import check_name
from etsearch.search.baselines import POLICY_NAMES

__all__ = [
    "METRICS",
    "PolicyMetrics",
    "SuiteConfig",
    "bench_policies",
    "load_suite",
    "policies_table_markdown",
    "run_metrics",
]

#: The metrics reported per policy and scenario.
METRICS = (
    "final_regret",
    "best_regret",
    "reached_global_min",
    "energy_used_J",
    "budget_violations",
    "stranded_runs",
    "iterations",
    "images_total",
)
_FRACTIONS = ("reached_global_min", "budget_violations", "stranded_runs")


class SuiteScenario(BaseModel):
    """One scenario of a suite: a base file and overrides."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    name: Annotated[str, Field(min_length=1)]
    scenario: Annotated[str, Field(min_length=1)]
    set: dict[str, Any] = {}


class SuiteConfig(BaseModel):
    """A benchmark suite file."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    name: str = ""
    seeds: Annotated[int, Field(ge=1, le=10_000)] = 20
    policies: tuple[str, ...] = POLICY_NAMES
    noisy_variant: dict[str, Any] = {}
    scenarios: tuple[SuiteScenario, ...]


def load_suite(path: str | Path) -> tuple[SuiteConfig, list[tuple[str, Path, dict[str, Any]]]]:
    """Read a suite; returns it and the expanded list of (name, scenario file, overrides).

    Raises:
        ScenarioError: Missing file, unknown policy or scenario, or invalid overrides.
    """
    path = resolve_file(path, FileKind.SUITE)
    if not path.exists():
        raise ScenarioError(f"{path}: suite file not found{not_found_hint(FileKind.SUITE)}")
    data = read_yaml_file(path, "suite")
    try:
        cfg = SuiteConfig.model_validate_json(json.dumps(data, default=str))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ScenarioError(f"{path}: {where}: {err['msg']} (got {err.get('input')!r})") from exc
    bad = [p for p in cfg.policies if p not in POLICY_NAMES]
    if bad:
        raise ScenarioError(
            f"{path}: unknown policy {bad[0]!r}; choose from {', '.join(POLICY_NAMES)}"
        )
    if not cfg.name:
        cfg = cfg.model_copy(update={"name": path.stem})
    try:
        check_name(cfg.name, "suite name")
        for sc in cfg.scenarios:
            check_name(sc.name, "suite scenario name")
    except ArgumentError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    entries: list[tuple[str, Path, dict[str, Any]]] = []
    for sc in cfg.scenarios:
        file = (path.parent / sc.scenario).resolve()
        if not file.is_file():
            raise ScenarioError(f"{path}: scenario {sc.scenario!r} not found at {file}")
        entries.append((sc.name, file, dict(sc.set)))
        if cfg.noisy_variant:
            entries.append((f"{sc.name}_noisy", file, {**sc.set, **cfg.noisy_variant}))
    for name, file, overrides in entries:
        try:
            load_scenario(file, _overrides(overrides))
        except ScenarioError as exc:
            raise ScenarioError(f"{path}: scenario {name!r}: {exc}") from exc
    return cfg, entries


def _overrides(values: dict[str, Any]) -> list[str]:
    return [f"{k}={json.dumps(v)}" for k, v in values.items()]


@dataclass(frozen=True)
class PolicyMetrics:
    """The protocol's metrics of one run (:func:`run_metrics`); the fields are :data:`METRICS`.

    Attributes:
        final_regret: True N at the final node minus the true minimum over the realistic nodes.
        best_regret: The same for the best node visited.
        reached_global_min: 1.0 if the final true N is within ``noise.global_min_tolerance``
            of the minimum, else 0.0.
        energy_used_J: Energy spent, in [J].
        budget_violations: 1.0 if the energy used exceeds the budget, else 0.0.
        stranded_runs: 1.0 if the run ended at or below E_T away from the best explored node it
            could still afford to reach, else 0.0.
        iterations: Search moves (after the initial nodes).
        images_total: Frames taken while exploring (one per visit) plus the ⌈N⌉ frames averaged
            at the final node.
    """

    final_regret: float
    best_regret: float
    reached_global_min: float
    energy_used_J: float
    budget_violations: float
    stranded_runs: float
    iterations: float
    images_total: float

    def to_dict(self) -> dict[str, float]:
        """Metric name -> value, in the order of :data:`METRICS`."""
        return asdict(self)


def run_metrics(scenario: Scenario, result: Any, rows: Any, true_n: Any) -> PolicyMetrics:
    """The protocol's metrics for one run.

    Args:
        scenario: The run's scenario.
        result: Its :class:`~etsearch.search.loop.SearchResult`.
        rows: The energy rows it ran with.
        true_n: True N at every node, shape (n,).

    Metrics:

    * ``final_regret``: true N at the final node minus the true minimum over realistic nodes;
    * ``best_regret``: the same for the best node visited;
    * ``reached_global_min``: final true N within ``noise.global_min_tolerance`` of the minimum;
    * ``energy_used_J``; ``budget_violations``: 1 if the energy used exceeds the budget;
    * ``stranded_runs``: 1 if the run ended at or below E_T away from the best explored node it
      could still afford to reach;
    * ``iterations``; ``images_total``: frames taken while exploring (one per visit) plus the
      ⌈N⌉ frames averaged at the final node (N as measured there).
    """
    path = result.path
    visited = sorted({rec.index for rec in path})
    left = result.energy_budget_J - result.energy_used_J
    explored: dict[int, float] = {}
    for rec in path:
        explored.setdefault(rec.index, rec.N)
    row = rows.row(result.final_node)
    affordable = [i for i in explored if row[i] <= left or i == result.final_node]
    best_affordable = min(affordable, key=lambda i: (explored[i], i))
    stranded = left <= scenario.energy.e_threshold and best_affordable != result.final_node
    return PolicyMetrics(
        final_regret=result.regret_N,
        best_regret=float(min(float(true_n[i]) for i in visited) - result.global_min_N),
        reached_global_min=float(result.reached_global_min),
        energy_used_J=result.energy_used_J,
        budget_violations=float(result.energy_used_J > result.energy_budget_J * (1 + 1e-9)),
        stranded_runs=float(stranded),
        iterations=float(result.iterations),
        images_total=float(len(path) + math.ceil(result.final_N)),
    )


_SETUPS: dict[str, Any] = {}


def _setup(scenario: Scenario, cache_dir: str | None) -> Any:
    from etsearch.search.loop import setup_search

    key = json.dumps(
        [scenario.space.model_dump(), scenario.energy.model_dump(), scenario.robot.model_dump()],
        sort_keys=True,
        default=str,
    )
    setup = _SETUPS.get(key)
    if setup is None:
        setup = setup_search(scenario, cache_dir=cache_dir)
        _SETUPS[key] = setup
    return setup


def _policy_job(job: tuple[str, list[str], str | None]) -> PolicyMetrics:
    from etsearch.search.loop import analytic_world, run_search

    path, overrides, cache_dir = job
    scenario = load_scenario(path, overrides)
    setup = _setup(scenario, cache_dir)
    result = run_search(scenario, setup=setup)
    return run_metrics(scenario, result, setup.rows, analytic_world(scenario, setup).true_n)


def _interval(values: list[float], fraction: bool) -> dict[str, float]:
    x = np.asarray(values, dtype=float)
    n = x.size
    mean = float(x.mean())
    if fraction:  # Wilson score interval
        z = 1.959963984540054
        centre = (mean + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(mean * (1 - mean) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        return {"mean": mean, "low": max(0.0, centre - half), "high": min(1.0, centre + half)}
    if n < 2:
        return {"mean": mean, "low": mean, "high": mean}
    half = float(stats.t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "low": mean - half, "high": mean + half}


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

    Returns:
        ``{"suite", "seeds", "policies", "scenarios", "rows": [{"scenario", "policy",
        <metric>: {"mean", "low", "high"}, ...}]}``.
    """
    from etsearch.experiments.executors import run_tasks

    if seeds is not None and not 1 <= seeds <= 10_000:
        raise ArgumentError(f"--seeds {seeds}: need 1 to 10000 seeds per cell")
    cfg, entries = load_suite(path)
    n_seeds = cfg.seeds if seeds is None else seeds
    cache_dir = str(default_cache_dir())
    # Every energy matrix the suite needs is computed (or loaded) once, before the workers.
    done_keys: set[str] = set()
    for _, file, overrides in entries:
        sc = load_scenario(file, _overrides(overrides))
        setup = _setup(sc, cache_dir)
        key = setup.rows.cache_key()
        if key in done_keys:
            continue
        done_keys.add(key)
        if setup.rows.matrix is None:
            setup.rows.precompute(
                cache_dir, progress=(lambda d, n: progress("energy", d, n)) if progress else None
            )
    jobs = []
    index = []
    for name, file, overrides in entries:
        for policy in cfg.policies:
            for seed in range(n_seeds):
                extra = [*_overrides(overrides), f"policy.name={policy}", f"seed={seed}"]
                jobs.append((str(file), extra, cache_dir))
                index.append((name, policy))
    results = run_tasks(
        _policy_job,
        jobs,
        executor=executor,
        workers=workers or os.cpu_count() or 1,
        address=address,
        progress=(lambda d, n: progress("runs", d, n)) if progress else None,
    )
    rows = []
    for name, _, _ in entries:
        for policy in cfg.policies:
            runs = [
                r.to_dict()
                for (s, p), r in zip(index, results, strict=True)
                if s == name and p == policy
            ]
            row: dict[str, Any] = {"scenario": name, "policy": policy, "runs": len(runs)}
            for metric in METRICS:
                row[metric] = _interval([r[metric] for r in runs], metric in _FRACTIONS)
            rows.append(row)
    return {
        "suite": cfg.name,
        "seeds": n_seeds,
        "policies": list(cfg.policies),
        "scenarios": [e[0] for e in entries],
        "rows": rows,
    }


def policies_table_markdown(result: dict[str, Any]) -> str:
    """The benchmark as a Markdown table (mean [95 % interval])."""
    head = [
        "scenario",
        "policy",
        "final regret",
        "best regret",
        "reached",
        "E used [kJ]",
        "violations",
        "stranded",
        "iterations",
        "images",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cell(x: dict[str, float], scale: float = 1.0, digits: int = 2) -> str:
        return (
            f"{x['mean'] / scale:.{digits}f} [{x['low'] / scale:.{digits}f}, "
            f"{x['high'] / scale:.{digits}f}]"
        )

    for r in result["rows"]:
        lines.append(
            "| "
            + " | ".join(
                [
                    r["scenario"],
                    r["policy"],
                    cell(r["final_regret"]),
                    cell(r["best_regret"]),
                    cell(r["reached_global_min"]),
                    cell(r["energy_used_J"], 1e3, 1),
                    f"{r['budget_violations']['mean']:.0f}",
                    f"{r['stranded_runs']['mean']:.2f}",
                    cell(r["iterations"], 1.0, 1),
                    cell(r["images_total"], 1.0, 0),
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"
