"""Sweeps: a grid of scenario overrides × seeds, run in parallel, summarised in a table.

A sweep file names a scenario, the seeds and the overrides::

    scenario: ../paper_fig22.yaml      # relative to the sweep file
    seeds: 20                          # seeds 0..19, or a list of seeds
    vary:                              # one table row per combination (cartesian product)
      policy.k_est: [90, 70, 50, 30, 10, 5, 1]
    set:                               # applied to every run
      policy.k_sd: 50

Runs that share the grid and the energy settings share one energy matrix, computed once (and
kept in the cache folder) before the workers start; the workers only run the policy.
"""

from __future__ import annotations

import itertools
import json
import multiprocessing
import os
import statistics
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from etsearch.errors import ScenarioError
from etsearch.rows import default_cache_dir
from etsearch.scenario import Scenario, _StrictLoader, load_scenario

__all__ = ["SweepConfig", "load_sweep", "run_sweep", "sweep_table", "sweep_table_markdown"]

Scalar = float | int | str | bool


class SweepConfig(BaseModel):
    """A sweep file.

    Attributes:
        name: Name of the sweep (output names); the file name by default.
        scenario: The base scenario, relative to the sweep file.
        seeds: Number of seeds (0..n-1) or an explicit list.
        vary: Dotted field -> values; rows are the cartesian product.
        set: Dotted field -> value applied to every run.
        cache: Keep energy matrices in the cache folder.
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


def load_sweep(path: str | Path) -> tuple[SweepConfig, Path]:
    """Read a sweep file; returns it and the resolved scenario path.

    Raises:
        ScenarioError: The file or its scenario is missing or invalid.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: sweep file not found")
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_StrictLoader)
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{path}: cannot read the sweep file: {exc}") from exc
    try:
        cfg = SweepConfig.model_validate_json(json.dumps(data, default=str))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ScenarioError(f"{path}: {where}: {err['msg']} (got {err.get('input')!r})") from exc
    if not cfg.name:
        cfg = cfg.model_copy(update={"name": path.stem})
    if any(len(v) == 0 for v in cfg.vary.values()):
        raise ScenarioError(f"{path}: every 'vary' entry needs at least one value")
    scenario = (path.parent / cfg.scenario).resolve()
    if not scenario.is_file():
        raise ScenarioError(f"{path}: scenario {cfg.scenario!r} not found at {scenario}")
    return cfg, scenario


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
    from etsearch.search import setup_search

    key = _energy_key(scenario)
    setup = _SETUPS.get(key)
    if setup is None:
        setup = setup_search(scenario)
        if cache_dir is not None:
            setup.rows.load_cached(cache_dir)
        _SETUPS[key] = setup
    setup.scenario = scenario
    return setup


def _one_run(job: tuple[str, list[str], str | None]) -> dict[str, Any]:
    from etsearch.search import run_search

    path, overrides, cache_dir = job
    scenario = load_scenario(path, overrides)
    result = run_search(scenario, setup=_setup_for(scenario, cache_dir))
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
) -> dict[str, Any]:
    """Run a sweep.

    Args:
        path: The sweep file.
        workers: Worker processes; all cores by default.
        progress: Called as ``progress(stage, done, total)``; stage is ``"energy"`` or ``"runs"``.

    Returns:
        ``{"name", "scenario", "seeds", "vary", "set", "rows": [...], "runs": [...]}``; each row
        holds the varied values, ``runs``, ``iterations`` (mean), ``avg_dis_new_m`` (mean),
        ``reached_fraction``, ``energy_used_J`` (mean) and ``stop_reasons``.
    """
    cfg, scenario_file = load_sweep(path)
    seeds = cfg.seed_list()
    combos = cfg.combinations() or [{}]
    cache_dir = str(default_cache_dir()) if cfg.cache else None
    jobs: list[tuple[str, list[str], str | None]] = []
    keys: dict[str, Scenario] = {}
    for combo in combos:
        overrides = _overrides(dict(cfg.set)) + _overrides(combo)
        first = load_scenario(scenario_file, overrides)  # validates every combination up front
        keys.setdefault(_energy_key(first), first)
        jobs += [(str(scenario_file), [*overrides, f"seed={s}"], cache_dir) for s in seeds]
    if cache_dir is not None:
        for k, sc in enumerate(keys.values()):
            setup = _setup_for(sc, cache_dir)
            if setup.rows.matrix is not None:
                continue

            def rows_done(done: int, total: int, k: int = k) -> None:
                if progress is not None:
                    progress("energy", done + k * total, total * len(keys))

            setup.rows.precompute(cache_dir, progress=rows_done)
    workers = max(1, workers or os.cpu_count() or 1)
    results: list[dict[str, Any]] = []
    if workers == 1:
        for i, job in enumerate(jobs):
            results.append(_one_run(job))
            if progress:
                progress("runs", i + 1, len(jobs))
    else:
        # "spawn", not fork: a forked child inherits Pinocchio's OpenMP thread pool and can
        # deadlock in it.
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            for i, res in enumerate(pool.map(_one_run, jobs, chunksize=max(1, len(seeds) // 2))):
                results.append(res)
                if progress:
                    progress("runs", i + 1, len(jobs))
    rows = []
    for c, combo in enumerate(combos):
        runs = results[c * len(seeds) : (c + 1) * len(seeds)]
        rows.append(
            {
                **combo,
                "runs": len(runs),
                "iterations": statistics.fmean(r["iterations"] for r in runs),
                "avg_dis_new_m": statistics.fmean(r["avg_dis_new_m"] for r in runs),
                "reached_fraction": sum(r["reached_global_min"] for r in runs) / len(runs),
                "ended_at_best_fraction": sum(r["ended_at_best_explored"] for r in runs)
                / len(runs),
                "explored_nodes": statistics.fmean(r["explored_nodes"] for r in runs),
                "energy_used_J": statistics.fmean(r["energy_used_J"] for r in runs),
                "stop_reasons": dict(Counter(r["stop_reason"] for r in runs)),
            }
        )
        for r in runs:
            r.update(combo)
    return {
        "name": cfg.name,
        "scenario": str(scenario_file),
        "seeds": seeds,
        "vary": {k: list(v) for k, v in cfg.vary.items()},
        "set": dict(cfg.set),
        "rows": rows,
        "runs": results,
    }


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
