"""One benchmark protocol for every policy: ``etsearch bench policies SUITE.yaml``.

A suite names scenarios (a base scenario file plus overrides), the policies and the seeds::

    name: policy_suite
    seeds: 20
    policies: [paper, greedy, random, brute_force, gp_ei]
    noisy_variant: {noise.estimator_noise: 0.15}   # adds "<name>_noisy" for each scenario
    set: {policy.return_reserve: always}          # overrides for every scenario (optional)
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
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from etsearch.choices import Executor
from etsearch.config.bundled import FileKind, not_found_hint, resolve_file
from etsearch.config.scenario import Scenario, load_scenario, read_yaml_file
from etsearch.errors import ArgumentError, PolicyError, ScenarioError
from etsearch.experiments.intervals import mean_interval, wilson_interval
from etsearch.experiments.policy_tables import policies_summary, policies_table_markdown
from etsearch.files import check_name
from etsearch.plugins import check_policy_name
from etsearch.search.baselines import POLICY_NAMES

__all__ = [
    "METRICS",
    "DecisionTiming",
    "PolicyMetrics",
    "SuiteConfig",
    "cache_suite_matrices",
    "decision_timing",
    "load_suite",
    "policies_summary",
    "policies_table_markdown",
    "run_metrics",
    "run_suite",
]

#: The metrics reported per policy and scenario.
METRICS = (
    "final_regret",
    "oracle_regret",
    "best_regret",
    "reached_global_min",
    "energy_used_J",
    "energy_to_best_J",
    "energy_after_best_J",
    "budget_violations",
    "return_violations",
    "stranded_runs",
    "iterations",
    "images_total",
    "decision_ms",
)
_FRACTIONS = ("reached_global_min", "budget_violations", "return_violations", "stranded_runs")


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
    set: dict[str, Any] = {}
    scenarios: tuple[SuiteScenario, ...]


def load_suite(path: str | Path) -> tuple[SuiteConfig, list[tuple[str, Path, dict[str, Any]]]]:
    """Read a suite; returns it and the expanded list of (name, scenario file, overrides).

    Raises:
        ScenarioError: Missing file, unknown policy or scenario, or invalid overrides.
    """
    path = resolve_file(path, FileKind.SUITE)
    if not path.exists():
        raise ScenarioError(f"{path}: suite file not found{not_found_hint(FileKind.SUITE, path)}")
    data = read_yaml_file(path, "suite")
    try:
        cfg = SuiteConfig.model_validate_json(json.dumps(data, default=str))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ScenarioError(f"{path}: {where}: {err['msg']} (got {err.get('input')!r})") from exc
    for policy in cfg.policies:
        try:
            check_policy_name(policy)
        except PolicyError as exc:
            raise ScenarioError(f"{path}: policies: {exc}") from exc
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
        base = {**cfg.set, **sc.set}
        entries.append((sc.name, file, base))
        if cfg.noisy_variant:
            entries.append((f"{sc.name}_noisy", file, {**base, **cfg.noisy_variant}))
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
        oracle_regret: True N at the final node minus the oracle's N
            (:func:`etsearch.search.oracle.oracle`: the lowest true N reachable from the start
            within the budget); >= 0.
        best_regret: The same as ``final_regret`` for the best node visited.
        reached_global_min: 1.0 if the final true N is within ``noise.global_min_tolerance``
            of the minimum, else 0.0.
        energy_used_J: Energy spent, in [J].
        energy_to_best_J: Spent until the final node was first measured, in [J].
        energy_after_best_J: Spent after that, the final node's frames left out, in [J]
            (:attr:`etsearch.search.result.SearchResult.energy_after_best_J`).
        budget_violations: 1.0 if the energy used exceeds the budget, else 0.0.
        return_violations: 1.0 if the run ended unable to reach its best measured node (ties to
            the lower index; cheapest multi-hop energy against the energy left,
            :func:`etsearch.search.returnability.return_check`), else 0.0.
        stranded_runs: 1.0 if the run ended away from its best measured node, reachable or not,
            else 0.0 (a policy that ends at a better-estimated node, as ``safe_bo`` may under
            noise, counts here without a return violation).
        iterations: Search moves (after the initial nodes; the move home not counted).
        images_total: Frames taken while exploring (one per visit) plus the ⌈N⌉ frames averaged
            at the final node.
        decision_ms: Mean wall time of one policy decision, in [ms] (0 without a decision).
    """

    final_regret: float
    oracle_regret: float
    best_regret: float
    reached_global_min: float
    energy_used_J: float
    energy_to_best_J: float
    energy_after_best_J: float
    budget_violations: float
    return_violations: float
    stranded_runs: float
    iterations: float
    images_total: float
    decision_ms: float = 0.0

    def to_dict(self) -> dict[str, float]:
        """Metric name -> value, in the order of :data:`METRICS`."""
        return asdict(self)


def run_metrics(
    scenario: Scenario,
    result: Any,
    rows: Any,
    true_n: Any,
    *,
    oracle_n: float | None = None,
    decision_ms: float = 0.0,
) -> PolicyMetrics:
    """The protocol's metrics for one run (see :class:`PolicyMetrics`).

    Args:
        scenario: The run's scenario.
        result: Its :class:`~etsearch.search.loop.SearchResult`.
        rows: The energy rows it ran with (with the full matrix the return check is multi-hop).
        true_n: True N at every node, shape (n,).
        oracle_n: The oracle's N for the run's start and budget; computed from ``rows.matrix``
            when omitted (which then must be loaded).
        decision_ms: Mean wall time of one decision, in [ms].

    Raises:
        ArgumentError: ``oracle_n`` omitted and no full energy matrix to compute it from.
    """
    from etsearch.search.oracle import oracle
    from etsearch.search.returnability import return_check

    del scenario  # every figure comes from the result, the rows and the true N
    path = result.path
    visited = sorted({rec.index for rec in path})
    left = result.energy_budget_J - result.energy_used_J
    check = return_check([(rec.index, rec.N, rec.measured) for rec in path], left, rows)
    if oracle_n is None:
        if rows.matrix is None:
            raise ArgumentError("run_metrics needs oracle_n or energy rows with the full matrix")
        oracle_n = oracle(rows.matrix, true_n, path[0].index, result.energy_budget_J).oracle_N
    return PolicyMetrics(
        final_regret=result.regret_N,
        oracle_regret=float(result.final_true_N - oracle_n),
        best_regret=float(min(float(true_n[i]) for i in visited) - result.global_min_N),
        reached_global_min=float(result.reached_global_min),
        energy_used_J=result.energy_used_J,
        energy_to_best_J=result.energy_to_best_J,
        energy_after_best_J=result.energy_after_best_J,
        budget_violations=float(result.energy_used_J > result.energy_budget_J * (1 + 1e-9)),
        return_violations=float(check.violation),
        stranded_runs=float(not check.at_best),
        iterations=float(result.iterations),
        images_total=float(len(path) + math.ceil(result.final_N)),
        decision_ms=decision_ms,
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
    times: list[float] = []
    result = run_search(scenario, setup=setup, decision_timer=times.append)
    return run_metrics(
        scenario,
        result,
        setup.rows,
        analytic_world(scenario, setup).true_n,
        decision_ms=1000.0 * float(np.mean(times)) if times else 0.0,
    )


def _interval(values: list[float], fraction: bool) -> dict[str, float]:
    """Mean and 95 % interval: Wilson for 0/1 fractions, Student t for means."""
    if fraction:
        iv = wilson_interval(round(math.fsum(values)), len(values))
    else:
        iv = mean_interval(values)
    return {"mean": iv.value, "low": iv.low, "high": iv.high}


@dataclass(frozen=True)
class DecisionTiming:
    """Time of one policy's decisions with a given number of measured nodes.

    Attributes:
        measured: Nodes measured before the first timed decision.
        candidates: Unmeasured nodes in the returnable set at the first timed decision.
        nodes: Nodes of the grid.
        first_ms: Wall time of the first decision on that map (a policy that keeps a
            factorisation builds it there), in [ms].
        mean_ms: Mean wall time of the following decisions, each after one new measurement
            (the map grows as in a run), in [ms].
        max_ms: The largest of those, in [ms].
        cpu_ms: Mean CPU time of those decisions (this process), in [ms]; on a loaded
            machine the honest figure (the wall time includes waiting for a core).
        max_cpu_ms: The largest CPU time of those decisions, in [ms].
        first_cpu_ms: CPU time of the first decision, in [ms].
        decisions: Number of those decisions.
    """

    measured: int
    candidates: int
    nodes: int
    first_ms: float
    mean_ms: float
    max_ms: float
    cpu_ms: float
    max_cpu_ms: float
    first_cpu_ms: float
    decisions: int

    def to_dict(self) -> dict[str, float]:
        """Plain-JSON view."""
        return asdict(self)


def decision_timing(
    scenario: Scenario, measured: int, *, decisions: int = 20, cache_dir: str | None = None
) -> DecisionTiming:
    """Time the decisions of ``scenario``'s policy after ``measured`` random nodes are measured.

    The measured nodes are drawn with the scenario's seed and take their true N; every timed
    decision is followed by the measurement of the chosen node (true N), or of a random
    unmeasured node where the policy would stop, so the map grows by one node a decision, as
    in a run. The energy left stays at the scenario's budget (a timing harness, not a run).
    The energy rows a decision reads are computed before its clock starts: they are the energy
    model's (cached, or precomputed by ``etsearch sweep``), not the policy's.

    Raises:
        ArgumentError: ``measured`` outside 1..n−1 or ``decisions`` < 1.
    """
    from etsearch.search.loop import analytic_world, scenario_policy

    setup = _setup(scenario, cache_dir)
    n = setup.positions.shape[0]
    if not 1 <= measured < n:
        raise ArgumentError(f"measured = {measured}: need 1 to {n - 1} on this {n}-node grid")
    if decisions < 1:
        raise ArgumentError(f"decisions = {decisions}: need at least 1")
    true_n = analytic_world(scenario, setup).true_n
    rng = np.random.default_rng(scenario.seed)
    policy = scenario_policy(
        scenario, setup.coordinates, setup.rows, np.random.default_rng(scenario.seed)
    )
    nodes = rng.choice(n, size=measured, replace=False)
    for node in nodes:
        policy.observe(int(node), float(true_n[node]))
    current, energy = int(nodes[0]), float(scenario.energy.e_bound)
    mask, _, _ = policy.explorable(current, energy)
    mask[nodes] = False
    candidates = int(np.count_nonzero(mask))
    walls: list[float] = []
    cpus: list[float] = []
    for _ in range(decisions + 1):
        # the energy rows the decision reads (the current node's, home's) are the energy
        # model's, cached once computed: computed here, before the clock starts
        policy.explorable(current, energy)
        t0, c0 = time.perf_counter(), time.process_time()
        decision = policy.decide(current, energy)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        nxt = decision.next_node
        if nxt in policy.explored:  # it would stop or go home: time the next map anyway
            unmeasured = np.setdiff1d(np.arange(n), np.fromiter(policy.explored, dtype=np.int64))
            if unmeasured.size == 0:
                break
            nxt = int(rng.choice(unmeasured))
        current = nxt
        policy.observe(current, float(true_n[current]))
    rest = walls[1:] or walls
    return DecisionTiming(
        measured=measured,
        candidates=candidates,
        nodes=n,
        first_ms=1000.0 * walls[0],
        mean_ms=1000.0 * float(np.mean(rest)),
        max_ms=1000.0 * float(np.max(rest)),
        cpu_ms=1000.0 * float(np.mean(cpus[1:] or cpus)),
        max_cpu_ms=1000.0 * float(np.max(cpus[1:] or cpus)),
        first_cpu_ms=1000.0 * cpus[0],
        decisions=len(rest),
    )


def cache_suite_matrices(
    entries: list[tuple[str, Path, dict[str, Any]]],
    cache_dir: str,
    *,
    executor: Executor | str = Executor.LOCAL,
    workers: int | None = None,
    address: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> None:
    """Compute every energy matrix a suite needs once, before its runs, into ``cache_dir``.

    The oracle and the multi-hop return check read all rows; they are computed in chunks on the
    suite's executor (:func:`~etsearch.experiments.energy_matrix.compute_matrix`), one matrix
    per distinct cache key, and only where none is cached yet.
    """
    from etsearch.experiments.energy_matrix import compute_matrix

    done_keys: set[str] = set()
    for _, file, overrides in entries:
        sc = load_scenario(file, _overrides(overrides))
        setup = _setup(sc, cache_dir)
        key = setup.rows.cache_key()
        if key in done_keys:
            continue
        done_keys.add(key)
        if setup.rows.matrix is None:
            compute_matrix(
                setup.rows,
                cache_dir,
                executor=executor,
                workers=workers or os.cpu_count() or 1,
                address=address,
                progress=(lambda d, n: progress("energy", d, n)) if progress else None,
            )


def run_suite(
    cfg: SuiteConfig,
    entries: list[tuple[str, Path, dict[str, Any]]],
    n_seeds: int,
    cache_dir: str,
    *,
    executor: Executor | str = Executor.LOCAL,
    workers: int | None = None,
    address: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every policy of a suite on every scenario over ``n_seeds`` seeds.

    Returns:
        One row per scenario and policy: ``{"scenario", "policy", "runs", <metric>: {"mean",
        "low", "high"}, ...}`` (the metrics of :data:`METRICS`).
    """
    from etsearch.experiments.executors import run_tasks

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
    return _suite_rows(cfg, entries, index, results)


def _suite_rows(
    cfg: SuiteConfig,
    entries: list[tuple[str, Path, dict[str, Any]]],
    index: list[tuple[str, str]],
    results: list[PolicyMetrics],
) -> list[dict[str, Any]]:
    """The rows of :func:`run_suite`: the runs of each scenario and policy, as intervals."""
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
            row["final_regret_by_seed"] = [r["final_regret"] for r in runs]  # seed order
            rows.append(row)
    return rows
