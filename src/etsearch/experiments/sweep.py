"""Sweeps: a grid of scenario overrides × seeds, run in parallel, summarised in a table.

A sweep file names a scenario, the seeds and the overrides::

    scenario: ../paper_fig22.yaml      # relative to the sweep file
    seeds: 20                          # seeds 0..19, or a list of seeds
    vary:                              # one table row per combination (cartesian product)
      policy.k_est: [90, 70, 50, 30, 10, 5, 1]
    set:                               # applied to every run
      policy.k_sd: 50

The runs ask for the energy rows they visit (:class:`~etsearch.dynamics.energy_rows.EnergyRows`),
which the cache folder keeps for every later run and sweep; a short sweep never waits for the
whole matrix. Only when a run needs every row (the brute-force policy,
:func:`etsearch.experiments.energy_matrix.needs_matrix`) is the matrix computed first, in
chunks on the sweep's executor (:func:`~etsearch.experiments.energy_matrix.compute_matrix`).

The runs go through :func:`etsearch.experiments.executors.run_tasks`, locally or on Ray. With an
output folder, each finished run is appended at once to ``OUT/runs.jsonl`` under a stable key (see
:func:`job_key`), so that a killed sweep can be resumed (``resume=True``, ``etsearch sweep
--resume``): the runs already there are not run again.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import statistics
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from etsearch.choices import Executor
from etsearch.config.bundled import FileKind, not_found_hint, resolve_file
from etsearch.config.scenario import Scenario, load_scenario, parse_override, read_yaml_file
from etsearch.dynamics.energy_rows import checked_cache_dir
from etsearch.errors import ArgumentError, ScenarioError
from etsearch.experiments.sweep_log import RUNS_FILE, RunLog, check_runs_file, job_key, read_runs
from etsearch.files import check_name
from etsearch.limits import MAX_RUNS

__all__ = [
    "RUNS_FILE",
    "SweepConfig",
    "SweepReport",
    "SweepRow",
    "check_size",
    "job_key",
    "load_sweep",
    "read_runs",
    "run_sweep",
    "sweep_table",
    "sweep_table_markdown",
    "with_overrides",
]

Scalar = float | int | str | bool


class SweepConfig(BaseModel):
    """A sweep file.

    Attributes:
        name: Name of the sweep (output names); the file name by default.
        scenario: The base scenario, relative to the sweep file.
        seeds: Number of seeds (0..n-1) or an explicit list.
        vary: Dotted field -> values; rows are the cartesian product.
        set: Dotted field -> value applied to every run.
        cache: Read and keep energy rows in the cache folder.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    name: str = ""
    scenario: Annotated[str, Field(min_length=1)]
    seeds: Annotated[int, Field(ge=1, le=100_000)] | tuple[Annotated[int, Field(ge=0)], ...] = 20
    vary: dict[str, tuple[Scalar, ...]] = {}
    set: dict[str, Scalar | tuple[Scalar, ...]] = {}
    cache: bool = True

    def seed_list(self) -> list[int]:
        """The seeds as a list."""
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)

    def combinations(self) -> list[dict[str, Scalar]]:
        """One dict of varied values per table row."""
        keys = list(self.vary)
        return [
            dict(zip(keys, vals, strict=True)) for vals in itertools.product(*self.vary.values())
        ]


@dataclass(frozen=True)
class SweepRow:
    """One row of a sweep's table: a combination of the varied values, over its seeds.

    Attributes:
        values: The varied field -> its value in this row (``vary`` order).
        runs: Number of runs (seeds).
        iterations: Mean number of search moves.
        avg_dis_new_m: Mean Avg_Dis_new (Eq. (87)), in [m].
        reached_fraction: Fraction of runs that reached the global minimum.
        ended_at_best_fraction: Fraction of runs that stopped at their best explored node.
        explored_nodes: Mean number of distinct nodes visited.
        energy_used_J: Mean energy spent, in [J].
        stop_reasons: Stop reason -> number of runs, in order of first appearance.
    """

    values: Mapping[str, Scalar]
    runs: int
    iterations: float
    avg_dis_new_m: float
    reached_fraction: float
    ended_at_best_fraction: float
    explored_nodes: float
    energy_used_J: float
    stop_reasons: Mapping[str, int]

    @classmethod
    def from_runs(cls, values: Mapping[str, Scalar], runs: Sequence[Mapping[str, Any]]) -> SweepRow:
        """The row of ``runs`` (the per-run entries of ``runs.jsonl``, see ``_one_run``)."""
        return cls(
            values=dict(values),
            runs=len(runs),
            iterations=statistics.fmean(r["iterations"] for r in runs),
            avg_dis_new_m=statistics.fmean(r["avg_dis_new_m"] for r in runs),
            reached_fraction=sum(r["reached_global_min"] for r in runs) / len(runs),
            ended_at_best_fraction=sum(r["ended_at_best_explored"] for r in runs) / len(runs),
            explored_nodes=statistics.fmean(r["explored_nodes"] for r in runs),
            energy_used_J=statistics.fmean(r["energy_used_J"] for r in runs),
            stop_reasons=dict(Counter(r["stop_reason"] for r in runs)),
        )

    def to_dict(self) -> dict[str, Any]:
        """The row of ``sweep.json``: the varied values, then the figures."""
        return {
            **self.values,
            "runs": self.runs,
            "iterations": self.iterations,
            "avg_dis_new_m": self.avg_dis_new_m,
            "reached_fraction": self.reached_fraction,
            "ended_at_best_fraction": self.ended_at_best_fraction,
            "explored_nodes": self.explored_nodes,
            "energy_used_J": self.energy_used_J,
            "stop_reasons": dict(self.stop_reasons),
        }


@dataclass(frozen=True)
class SweepReport:
    """What a sweep gave; :meth:`to_dict` is the ``sweep.json`` object.

    Attributes:
        name: The sweep's name.
        scenario: The base scenario file, resolved.
        seeds: The seeds of every row.
        vary: Varied field -> its values.
        set: Field -> value applied to every run.
        rows: One row per combination of the varied values, in order.
        runs: One entry per (row, seed), in that order: the run's figures (``runs.jsonl``'s
            ``run``) with the row's varied values.
    """

    name: str
    scenario: str
    seeds: tuple[int, ...]
    vary: Mapping[str, tuple[Scalar, ...]]
    set: Mapping[str, Any]
    rows: tuple[SweepRow, ...]
    runs: tuple[dict[str, Any], ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (the ``sweep.json`` contract)."""
        return {
            "name": self.name,
            "scenario": self.scenario,
            "seeds": list(self.seeds),
            "vary": {k: list(v) for k, v in self.vary.items()},
            "set": dict(self.set),
            "rows": [row.to_dict() for row in self.rows],
            "runs": list(self.runs),
        }


def load_sweep(path: str | Path) -> tuple[SweepConfig, Path]:
    """Read a sweep file; returns it and the resolved scenario path.

    Raises:
        ScenarioError: The file or its scenario is missing or invalid.
    """
    path = resolve_file(path, FileKind.SWEEP)
    if not path.exists():
        raise ScenarioError(f"{path}: sweep file not found{not_found_hint(FileKind.SWEEP, path)}")
    data = read_yaml_file(path, "sweep")
    try:
        cfg = SweepConfig.model_validate_json(json.dumps(data, default=str))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ScenarioError(f"{path}: {where}: {err['msg']} (got {err.get('input')!r})") from exc
    if not cfg.name:
        cfg = cfg.model_copy(update={"name": path.stem})
    try:
        check_name(cfg.name, "sweep name")
    except ArgumentError as exc:
        raise ScenarioError(f"{path}: name: {exc}", field="name") from exc
    _check_plan(path, cfg)
    scenario = (path.parent / cfg.scenario).resolve()
    if not scenario.is_file():
        raise ScenarioError(f"{path}: scenario {cfg.scenario!r} not found at {scenario}")
    return cfg, scenario


def _check_plan(path: Path, cfg: SweepConfig) -> None:
    """The rules a sweep's seeds, ``vary`` and ``set`` keep, and its size, before any work.

    Raises:
        ScenarioError: A ``vary`` entry without values, no seeds or a seed twice, ``seed`` in
            ``vary`` or ``set`` (the seeds are ``seeds``), or a field both set and varied.
        LimitError: The sweep expands to more runs than :data:`etsearch.limits.MAX_RUNS`.
    """
    if any(len(v) == 0 for v in cfg.vary.values()):
        raise ScenarioError(f"{path}: every 'vary' entry needs at least one value")
    seeds = cfg.seed_list()
    if not seeds:
        raise ScenarioError(
            f"{path}: seeds: give a number of seeds or a non-empty list", field="seeds"
        )
    if len(set(seeds)) != len(seeds):
        twice = sorted({s for s in seeds if seeds.count(s) > 1})
        raise ScenarioError(f"{path}: seeds: {twice} appear more than once", field="seeds")
    for section in ("vary", "set"):
        if "seed" in getattr(cfg, section):
            raise ScenarioError(
                f"{path}: {section}.seed: the seeds of a sweep are its 'seeds' (a number or a "
                "list), not a field to vary or set",
                field=f"{section}.seed",
            )
    both = sorted(set(cfg.vary) & set(cfg.set))
    if both:
        raise ScenarioError(
            f"{path}: {', '.join(both)} is both in 'set' and in 'vary'; keep it in one",
            field=f"set.{both[0]}",
        )
    check_size(cfg, f"sweep {str(path)!r}")


def check_size(cfg: SweepConfig, what: str) -> int:
    """The number of runs ``cfg`` expands to, counted without expanding it.

    Raises:
        LimitError: More than :data:`etsearch.limits.MAX_RUNS`.
    """
    runs = len(cfg.seed_list()) * math.prod(len(v) for v in cfg.vary.values())
    return MAX_RUNS.check(runs, what)


def with_overrides(
    cfg: SweepConfig, overrides: Sequence[str] = (), seeds: int | None = None
) -> SweepConfig:
    """The sweep with ``--set`` overrides added to its ``set`` and its seeds replaced.

    Args:
        cfg: The sweep as read by :func:`load_sweep`.
        overrides: ``section.field=value`` strings; values parse as YAML (``3``, ``0.5``,
            ``true``). They take precedence over the file's ``set``.
        seeds: Number of seeds (``0..seeds-1``), 1 to 100 000; ``None`` keeps the file's.

    Raises:
        ScenarioError: An override is malformed or names a field the sweep varies, or
            ``seeds`` is out of range.
    """
    extra: dict[str, Any] = {}
    for item in overrides:
        key, value = parse_override(item)
        if key in cfg.vary:
            raise ScenarioError(
                f"--set {item!r}: the sweep varies {key} over {list(cfg.vary[key])}; "
                f"set only fields it does not vary ({', '.join(cfg.vary)})"
            )
        extra[key] = value
    update: dict[str, Any] = {}
    if extra:
        update["set"] = {**cfg.set, **extra}
    if seeds is not None:
        if not 1 <= seeds <= 100_000:
            raise ScenarioError(f"--seeds {seeds}: need a number of seeds from 1 to 100000")
        update["seeds"] = seeds
    return cfg.model_copy(update=update) if update else cfg


def _overrides(values: dict[str, Any]) -> list[str]:
    return [f"{k}={json.dumps(v)}" for k, v in values.items()]


_SETUPS: dict[str, Any] = {}


def _energy_key(scenario: Scenario) -> str:
    return json.dumps(
        {
            "space": scenario.space.model_dump(),
            "energy": scenario.energy.model_dump(),
            "robot": scenario.robot.model_dump(),
        },
        sort_keys=True,
        default=str,
    )


def _setup_for(scenario: Scenario, cache_dir: str | None) -> Any:
    from etsearch.search.loop import setup_search

    key = _energy_key(scenario)
    setup = _SETUPS.get(key)
    if setup is None or (cache_dir is not None and setup.rows.store is None):
        setup = setup_search(scenario, cache_dir=cache_dir)
        _SETUPS[key] = setup
    elif cache_dir is not None and setup.rows.matrix is None:
        setup.rows.load_cached(cache_dir)  # assembled meanwhile (compute_matrix)
    setup.scenario = scenario
    return setup


def _matrices_first(
    scenarios: Sequence[Scenario],
    cache_dir: str,
    *,
    executor: Executor | str,
    workers: int | None,
    address: str | None,
    retries: int,
    progress: Callable[[str, int, int], None] | None,
) -> None:
    """Compute, in chunks on the executor, the whole matrix of the runs that need one."""
    from etsearch.experiments.energy_matrix import compute_matrix, needs_matrix

    wanted: dict[str, Scenario] = {}
    for sc in scenarios:
        if needs_matrix(sc):
            wanted.setdefault(_energy_key(sc), sc)
    for k, sc in enumerate(wanted.values()):

        def rows_done(done: int, total: int, k: int = k) -> None:
            if progress is not None:
                progress("energy", done + k * total, total * len(wanted))

        compute_matrix(
            _setup_for(sc, cache_dir).rows,
            cache_dir,
            executor=executor,
            workers=workers,
            address=address,
            retries=retries,
            progress=rows_done,
        )


def _one_run(job: tuple[str, list[str], str | None]) -> dict[str, Any]:
    from etsearch.search.loop import run_search

    path, overrides, cache_dir = job
    scenario = load_scenario(path, overrides)
    setup = _setup_for(scenario, cache_dir)
    scenario.policy.start.check_within(setup.positions)
    result = run_search(scenario, setup=setup)
    return {
        "seed": result.seed,
        "iterations": result.iterations,
        "avg_dis_new_m": result.avg_dis_new_m,
        "reached_global_min": result.reached_global_min,
        "energy_used_J": result.energy_used_J,
        "final_true_N": result.final_true_N,
        "global_min_N": result.global_min_N,
        "stop_reason": result.stop_reason,
        "ended_at_best_explored": result.ended_at_best_explored,
        "explored_nodes": result.explored_nodes,
    }


def run_sweep(
    path: str | Path,
    *,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    out_dir: str | Path | None = None,
    resume: bool = False,
    executor: Executor | str = Executor.LOCAL,
    address: str | None = None,
    retries: int = 2,
    overrides: Sequence[str] = (),
    seeds: int | None = None,
) -> SweepReport:
    """Run a sweep.

    Args:
        path: The sweep file.
        workers: Parallel runs (see :func:`etsearch.experiments.executors.run_tasks`); all cores
            by default, ``1`` runs them one after the other in this process.
        progress: Called as ``progress(stage, done, total)``; stage is ``"energy"`` (rows of a
            whole matrix, only when a run needs one) or ``"runs"``.
            For ``"runs"`` it is called once per run finished by this call, and ``done`` counts
            the runs taken from ``runs.jsonl`` too.
        out_dir: Folder for ``runs.jsonl``, one JSON line per finished run, written (flushed and
            fsynced) as soon as the run finishes. ``None``: no file.
        resume: Keep the runs already in ``out_dir/runs.jsonl`` and run only the missing ones.
            Without it an existing ``runs.jsonl`` is replaced.
        executor: ``"local"`` (processes on this machine) or ``"ray"``.
        address: Ray cluster address for ``executor="ray"`` (``"HEAD:6379"``, ``"auto"``);
            ``None`` starts a local Ray runtime.
        retries: How many times a failed run is tried again.
        overrides: ``section.field=value`` strings (``etsearch sweep --set``) added to the
            file's ``set``, taking precedence over it; a field the file varies cannot be set.
        seeds: Run seeds ``0..seeds-1`` instead of the file's ``seeds``.

    Returns:
        The report (:meth:`SweepReport.to_dict` is ``sweep.json``): one :class:`SweepRow` per
        combination, and one entry in ``runs`` per (row, seed), in that order, resumed or not.

    Raises:
        ScenarioError: The sweep file or a combination of its overrides is invalid, or
            ``resume`` is asked for without ``out_dir``.
        ExecutorError: A run still failed after ``retries`` retries, or the executor cannot
            start. The runs finished before it stay in ``runs.jsonl``.
    """
    if resume and out_dir is None:
        raise ScenarioError("resume needs out_dir, the folder that holds runs.jsonl")
    cfg, scenario_file = load_sweep(path)
    plan = _plan(with_overrides(cfg, overrides, seeds), scenario_file)
    log_path = Path(out_dir) / RUNS_FILE if out_dir is not None else None
    if log_path is not None:
        check_runs_file(log_path)  # before the work: the finished runs must have a place
    stored = read_runs(log_path) if resume and log_path is not None else {}
    results: list[dict[str, Any] | None] = [
        dict(stored[k]["run"]) if k in stored else None for k in plan.keys
    ]
    todo = [i for i, r in enumerate(results) if r is None]
    if plan.cache_dir is not None:
        _matrices_first(
            [plan.firsts[i // len(plan.seed_list)] for i in todo],
            plan.cache_dir,
            executor=executor,
            workers=workers,
            address=address,
            retries=retries,
            progress=progress,
        )
    log = RunLog(log_path, list(stored.values())) if log_path is not None else None
    try:
        _run_todo(
            plan,
            todo,
            results,
            log,
            executor=executor,
            workers=workers,
            address=address,
            retries=retries,
            progress=progress,
        )
    finally:
        if log is not None:
            log.close()
    return _report(plan, results)


@dataclass(frozen=True)
class _SweepPlan:
    """Every run of a sweep: one job and one key per (combination, seed), combination-major."""

    cfg: SweepConfig
    scenario_file: Path
    seed_list: list[int]
    combos: list[dict[str, Any]]
    cache_dir: str | None
    jobs: list[tuple[str, list[str], str | None]]
    keys: list[str]
    firsts: list[Scenario]  # the scenario of each combination (its first seed's)


def _plan(cfg: SweepConfig, scenario_file: Path) -> _SweepPlan:
    """The jobs and keys of the sweep; every combination is validated as it is loaded."""
    check_size(cfg, f"sweep {cfg.name!r}")  # --seeds may have changed the count
    scenario_sha = hashlib.sha256(scenario_file.read_bytes()).hexdigest()
    seed_list = cfg.seed_list()
    combos = cfg.combinations() or [{}]
    cache_dir = str(checked_cache_dir()) if cfg.cache else None
    jobs: list[tuple[str, list[str], str | None]] = []
    keys: list[str] = []
    firsts: list[Scenario] = []
    for combo in combos:
        overrides = _overrides(dict(cfg.set)) + _overrides(combo)
        firsts.append(load_scenario(scenario_file, overrides))  # validates every combination
        effective = {**cfg.set, **combo}
        for s in seed_list:
            jobs.append((str(scenario_file), [*overrides, f"seed={s}"], cache_dir))
            keys.append(job_key(scenario_sha, effective, s))
    return _SweepPlan(cfg, scenario_file, seed_list, combos, cache_dir, jobs, keys, firsts)


def _run_todo(
    plan: _SweepPlan,
    todo: list[int],
    results: list[dict[str, Any] | None],
    log: RunLog | None,
    *,
    executor: Executor | str,
    workers: int | None,
    address: str | None,
    retries: int,
    progress: Callable[[str, int, int], None] | None,
) -> None:
    """Run the jobs ``todo`` into ``results``, each logged as soon as it finishes."""
    from etsearch.experiments.executors import run_tasks

    cfg, seed_list = plan.cfg, plan.seed_list
    resumed = len(plan.jobs) - len(todo)

    def finished(n: int, run: dict[str, Any]) -> None:
        i = todo[n]
        results[i] = run
        if log is not None:
            combo = plan.combos[i // len(seed_list)]
            seed = seed_list[i % len(seed_list)]
            overrides = {**cfg.set, **combo}
            log.append({"key": plan.keys[i], "seed": seed, "overrides": overrides, "run": run})

    def runs_done(done: int, total: int) -> None:
        if progress is not None:
            progress("runs", resumed + done, len(plan.jobs))

    run_tasks(
        _one_run,
        [plan.jobs[i] for i in todo],
        executor=executor,
        workers=workers,
        address=address,
        retries=retries,
        progress=runs_done,
        on_result=finished,
    )


def _report(plan: _SweepPlan, results: list[dict[str, Any] | None]) -> SweepReport:
    """One row per combination over its seeds; each run tagged with its combination."""
    seed_list = plan.seed_list
    runs_all = [r for r in results if r is not None]
    rows = []
    for c, combo in enumerate(plan.combos):
        runs = runs_all[c * len(seed_list) : (c + 1) * len(seed_list)]
        rows.append(SweepRow.from_runs(combo, runs))
        for r in runs:
            r.update(combo)
    return SweepReport(
        name=plan.cfg.name,
        scenario=str(plan.scenario_file),
        seeds=tuple(seed_list),
        vary=dict(plan.cfg.vary),
        set=dict(plan.cfg.set),
        rows=tuple(rows),
        runs=tuple(runs_all),
    )


def sweep_table(result: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The sweep's rows as text cells: ``(header, rows)``."""
    varied = list(result["vary"])
    head = [*varied, "runs", "iterations", "Avg_Dis_new [m]", "reached global min",
            "ended at best explored", "E used [J]"]  # fmt: skip
    rows = [
        [str(row[k]) for k in varied]
        + [
            str(row["runs"]),
            f"{row['iterations']:.1f}",
            f"{row['avg_dis_new_m']:.4f}",
            f"{row['reached_fraction']:.2f}",
            f"{row['ended_at_best_fraction']:.2f}",
            f"{row['energy_used_J']:.4g}",
        ]
        for row in result["rows"]
    ]
    return head, rows


def sweep_table_markdown(result: dict[str, Any]) -> str:
    """The sweep's rows as a Markdown table."""
    head, rows = sweep_table(result)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    return "\n".join(lines) + "\n"
