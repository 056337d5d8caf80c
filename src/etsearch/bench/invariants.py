"""``etsearch bench invariants``: the search's guarantees checked over random configurations.

Each of N runs draws a configuration from a seeded generator: the noise field (Figure 22's two
wells, moved, deepened and widened, or one to three Gaussian terms), the budget E_bound, the
threshold E_T, K_est, K_sd, the evaluation (``expected``/``sampled``), the estimator noise, the
start (anywhere, or within a ball), the seed, the grid (two small grids) and the policy (every
policy in turn). Each run is checked for:

* ``budget_violations``: the energy used exceeds E_bound, or the energy left after any move of
  the path is below zero (:func:`budget_violated`);
* ``return_violations``: where the camera stopped it cannot reach the best node it measured with
  the energy left, priced by the energy graph (:func:`return_violated`). The paper's policy keeps
  that way back only below E_T (eqs. 10–13), so a run can end unable to return; this counts it;
* ``crashes``: the run raised;
* ``nondeterministic``: a sample of the runs is run again in a fresh process (spawned), and the
  two ``result.json`` objects differ.

``runs_per_s`` is the number of checked runs over the wall time of the checking loop (the
energy matrices are computed, or read from the cache, before it; the reruns after it).
"""

from __future__ import annotations

import json
import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from etsearch.assets import scenario_path
from etsearch.config.scenario import Scenario, load_scenario
from etsearch.dynamics.energy_rows import EnergyRows, checked_cache_dir
from etsearch.errors import ArgumentError
from etsearch.limits import MAX_RUNS
from etsearch.search.baselines import POLICY_NAMES
from etsearch.search.loop import SearchResult, SearchSetup, check_field, run_search, setup_search
from etsearch.search.returnability import energy_slack

__all__ = [
    "GRIDS",
    "InvariantCase",
    "InvariantReport",
    "bench_invariants",
    "budget_violated",
    "random_cases",
    "return_violated",
]

#: The grid resolutions the configurations are drawn on, in [m] (36 and 96 realistic nodes).
GRIDS: tuple[float, ...] = (0.07, 0.05)


@dataclass(frozen=True)
class InvariantCase:
    """One random configuration: overrides of Figure 22's scenario.

    Attributes:
        index: Its position among the runs.
        overrides: ``section.field=value`` strings applied to ``paper_fig22.yaml``.
    """

    index: int
    overrides: tuple[str, ...]

    @property
    def policy(self) -> str:
        """The policy's name."""
        return next(o.split("=", 1)[1] for o in self.overrides if o.startswith("policy.name="))


def _field(rng: np.random.Generator) -> list[str]:
    """A noise field whose σ stays above zero: all wells together shallower than the base."""
    base = float(rng.uniform(4.0, 12.0))
    centre = np.array([1.44, 0.0, 1.62])
    if rng.random() < 0.5:
        g = centre + rng.uniform(-0.25, 0.25, 3)
        loc = centre + rng.uniform(-0.25, 0.25, 3)
        gd = float(rng.uniform(0.3, 0.6)) * base  # the wells may overlap: keep their sum
        ld = float(rng.uniform(0.1, 0.95)) * min(gd, 0.35 * base)  # below 0.95 base
        fld = {
            "kind": "two_minimum",
            "base": base,
            "global_center": g.round(4).tolist(),
            "local_center": loc.round(4).tolist(),
            "global_depth": gd,
            "local_depth": ld,
            "global_width": float(rng.uniform(0.03, 0.3)),
            "local_width": float(rng.uniform(0.03, 0.3)),
            "jitter": float(rng.choice([0.0, 0.02])),
        }
    else:
        k = int(rng.integers(1, 4))
        share = rng.dirichlet(np.ones(k)) * float(rng.uniform(0.2, 0.9)) * base
        terms = [
            {
                "center": (centre + rng.uniform(-0.3, 0.3, 3)).round(4).tolist(),
                "amplitude": -float(share[i]) if rng.random() < 0.8 else float(share[i]),
                "width": float(rng.uniform(0.03, 0.4)),
            }
            for i in range(k)
        ]
        fld = {"kind": "gaussians", "base": base, "terms": terms}
    return [f"noise.field={json.dumps(fld)}"]


def random_cases(runs: int, seed: int = 0, grids: Sequence[float] = GRIDS) -> list[InvariantCase]:
    """``runs`` random configurations drawn from ``seed``; policies in turn, so all occur.

    Every configuration runs under ``policy.return_reserve: always``, the rule whose way back
    the counts check (the paper's ``below_threshold`` rule can end out of reach by design).

    Args:
        runs: How many, >= 1.
        seed: Seed of the draws.
        grids: Grid resolutions to draw from, in [m].

    Raises:
        ArgumentError: ``runs`` < 1.
    """
    if runs < 1:
        raise ArgumentError(f"--runs {runs}: need at least 1 run")
    MAX_RUNS.check(runs, "--runs")
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(runs):
        e_bound = float(10 ** rng.uniform(1.5, 4.3))  # 30 J .. 2·10⁴ J
        e_threshold = float(rng.choice([0.0, rng.uniform(0.0, 1.2)])) * e_bound
        overrides = [
            f"space.grid_resolution={grids[int(rng.integers(len(grids)))]}",
            f"seed={int(rng.integers(0, 2**31))}",
            f"energy.e_bound={e_bound}",
            f"energy.e_threshold={e_threshold}",
            f"policy.name={POLICY_NAMES[i % len(POLICY_NAMES)]}",
            f"policy.k_est={float(10 ** rng.uniform(-0.3, 1.7))}",
            f"policy.k_sd={float(rng.choice([0.0, 10 ** rng.uniform(0.0, 2.3)]))}",
            f"policy.evaluation={rng.choice(['expected', 'sampled'])}",
            # the guaranteed protocol (the default); the base scenario, paper_fig22.yaml, keeps
            # the paper's below-E_T rule for Figure 22, which promises no way back above E_T
            "policy.return_reserve=always",
            f"noise.estimator_noise={float(rng.choice([0.0, rng.uniform(0.0, 0.3)]))}",
            *_field(rng),
        ]
        if rng.random() < 0.4:
            c = (np.array([1.44, 0.0, 1.62]) + rng.uniform(-0.3, 0.3, 3)).round(4).tolist()
            overrides += [
                f"policy.start.center={c}",
                f"policy.start.radius={rng.uniform(0.02, 0.3)}",
            ]
        cases.append(InvariantCase(i, tuple(overrides)))
    return cases


def budget_violated(result: SearchResult) -> bool:
    """Whether a run spent more than its budget, in total or at any point of its path.

    Within the slack of every reserve check (:func:`~etsearch.search.returnability.energy_slack`
    of the budget): sums of move energies in floating point.
    """
    budget = result.energy_budget_J
    slack = energy_slack(budget)
    if result.energy_used_J > budget + slack:
        return True
    return any(rec.energy_left_J < -slack for rec in result.path)


def return_violated(result: SearchResult, rows: EnergyRows) -> bool:
    """Whether the camera stopped where it cannot reach the best node it measured.

    The same definition as ``bench policies``' ``return_violations``
    (:func:`etsearch.search.returnability.return_check`): the best measured node is the visited
    node with the smallest N measured there (ties to the lower index), and the way back is
    priced on the energy graph (the cheapest multi-hop way with a full matrix, else the direct
    move) against the energy left.

    Args:
        result: The run.
        rows: The energy rows it ran with.
    """
    from etsearch.search.returnability import return_check

    left = result.energy_budget_J - result.energy_used_J
    visits = [(rec.index, rec.N, rec.measured) for rec in result.path]
    return return_check(visits, left, rows).violation


@dataclass
class InvariantReport:
    """What :func:`bench_invariants` found; :meth:`to_dict` is the ``--json`` object.

    Attributes:
        runs: Runs checked.
        budget_violations, return_violations, crashes, nondeterministic: The counts.
        reruns: Runs run again in a fresh process.
        runs_per_s: Checked runs per second of the checking loop.
        wall_s: Wall time of everything, in [s].
        seed: The seed of the configurations.
        by_policy: Policy -> its runs and counts.
        examples: Up to five failing runs per count: index, policy, overrides, what happened.
    """

    runs: int
    budget_violations: int = 0
    return_violations: int = 0
    crashes: int = 0
    nondeterministic: int = 0
    reruns: int = 0
    runs_per_s: float = 0.0
    wall_s: float = 0.0
    seed: int = 0
    by_policy: dict[str, dict[str, int]] = field(default_factory=dict)
    examples: dict[str, list[dict[str, Any]]] = field(default_factory=dict)

    def count(self, what: str, case: InvariantCase, detail: str) -> None:
        """Count one failure of kind ``what`` for ``case``."""
        setattr(self, what, getattr(self, what) + 1)
        self.by_policy[case.policy][what] += 1
        found = self.examples.setdefault(what, [])
        if len(found) < 5:
            found.append(
                {
                    "index": case.index,
                    "policy": case.policy,
                    "overrides": list(case.overrides),
                    "detail": detail,
                }
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON; the five contract keys first."""
        return {
            "budget_violations": self.budget_violations,
            "return_violations": self.return_violations,
            "crashes": self.crashes,
            "nondeterministic": self.nondeterministic,
            "runs_per_s": self.runs_per_s,
            "runs": self.runs,
            "reruns": self.reruns,
            "wall_s": self.wall_s,
            "seed": self.seed,
            "by_policy": {k: dict(v) for k, v in self.by_policy.items()},
            "examples": {k: list(v) for k, v in self.examples.items()},
        }


def _base() -> Path:
    return scenario_path("paper_fig22")


def _setups(
    grids: Sequence[float],
    cache_dir: str | None,
    progress: Callable[[str, int, int], None] | None,
) -> dict[float, SearchSetup]:
    """One search setup per grid, its energy matrix computed or read from the cache."""
    out = {}
    for grid in grids:
        sc = load_scenario(_base(), [f"space.grid_resolution={grid}"])
        setup = setup_search(sc, cache_dir=cache_dir)
        if setup.rows.matrix is None:
            report = (
                (lambda d, n, g=grid: progress(f"energy matrix ({g} m)", d, n))
                if progress
                else None
            )
            setup.rows.precompute(cache_dir, progress=report)
        out[grid] = setup
    return out


def _grid(scenario: Scenario) -> float:
    return float(scenario.space.grid_resolution)


def _run_case(case: InvariantCase, setups: dict[float, SearchSetup]) -> SearchResult:
    scenario = load_scenario(_base(), list(case.overrides))
    setup = setups[_grid(scenario)]
    check_field(scenario, setup.positions)  # what setup_search checks for a run of its own
    return run_search(scenario, setup=setup)


_WORKER_SETUPS: dict[float, SearchSetup] = {}


def _rerun(job: tuple[InvariantCase, str | None, tuple[float, ...]]) -> str:
    """A run again, in a worker process: its result.json as canonical JSON."""
    case, cache_dir, grids = job
    if not _WORKER_SETUPS:
        _WORKER_SETUPS.update(_setups(grids, cache_dir, None))
    return json.dumps(_run_case(case, _WORKER_SETUPS).to_dict(), sort_keys=True)


def bench_invariants(
    runs: int,
    *,
    seed: int = 0,
    reruns: int | None = None,
    cache_dir: str | Path | None = None,
    grids: Sequence[float] = GRIDS,
    progress: Callable[[str, int, int], None] | None = None,
) -> InvariantReport:
    """Check the invariants over ``runs`` random configurations.

    Args:
        runs: How many configurations, >= 1.
        seed: Seed of the configurations.
        reruns: How many runs to repeat in a fresh process (default: one in twenty, at least 1,
            at most 50); 0 skips the determinism check.
        cache_dir: Where the energy matrices are cached (default: the etsearch cache).
        grids: The grid resolutions the configurations use, in [m] (:data:`GRIDS`).
        progress: Called as ``progress(stage, done, total)``.

    Raises:
        ArgumentError: ``runs`` < 1 or ``reruns`` < 0.
    """
    if reruns is not None and reruns < 0:
        raise ArgumentError(f"--reruns {reruns}: need 0 or more")
    start = time.perf_counter()
    grids = tuple(float(g) for g in grids)
    cases = random_cases(runs, seed, grids)
    folder = str(cache_dir if cache_dir is not None else checked_cache_dir())
    setups = _setups(grids, folder, progress)
    report = InvariantReport(runs=runs, seed=seed)
    for name in POLICY_NAMES:
        report.by_policy[name] = {
            "runs": 0,
            "budget_violations": 0,
            "return_violations": 0,
            "crashes": 0,
            "nondeterministic": 0,
        }
    results: dict[int, str] = {}
    loop_start = time.perf_counter()
    for k, case in enumerate(cases):
        report.by_policy[case.policy]["runs"] += 1
        try:
            result = _run_case(case, setups)
        except Exception as exc:  # a crash is what this bench counts
            report.count("crashes", case, f"{type(exc).__name__}: {exc}")
        else:
            rows = setups[_grid_of(case)].rows
            if budget_violated(result):
                report.count("budget_violations", case, f"used {result.energy_used_J:.6g} J")
            if return_violated(result, rows):
                left = result.energy_budget_J - result.energy_used_J
                back = float(rows.row(result.final_node)[result.best_explored_node])
                report.count(
                    "return_violations",
                    case,
                    f"stopped at {result.final_node} with {left:.6g} J left; the best measured "
                    f"node {result.best_explored_node} is {back:.6g} J away",
                )
            results[case.index] = json.dumps(result.to_dict(), sort_keys=True)
        if progress is not None:
            progress("runs", k + 1, runs)
    loop_s = time.perf_counter() - loop_start
    report.runs_per_s = runs / loop_s if loop_s > 0 else float("inf")
    sample = _sample(sorted(results), reruns)
    report.reruns = len(sample)
    if sample:
        _check_reruns(report, [cases[i] for i in sample], results, (folder, grids), progress)
    report.wall_s = time.perf_counter() - start
    return report


def _grid_of(case: InvariantCase) -> float:
    return float(next(o.split("=", 1)[1] for o in case.overrides if o.startswith("space.grid")))


def _sample(indices: Sequence[int], reruns: int | None) -> list[int]:
    """Evenly spread indices to rerun."""
    want = min(50, max(1, len(indices) // 20)) if reruns is None else reruns
    want = min(want, len(indices))
    if want == 0:
        return []
    picks = np.linspace(0, len(indices) - 1, want).round().astype(int)
    return [indices[i] for i in sorted(set(picks.tolist()))]


def _check_reruns(
    report: InvariantReport,
    cases: list[InvariantCase],
    results: dict[int, str],
    where: tuple[str, tuple[float, ...]],
    progress: Callable[[str, int, int], None] | None,
) -> None:
    """Run ``cases`` again in one fresh (spawned) process and count the results that differ.

    Args:
        report: Where the count goes.
        cases: The runs to repeat.
        results: Their first result.json, as canonical JSON, by case index.
        where: The cache folder and the grids the worker builds its setups from.
        progress: Called as ``progress("reruns", done, total)``.
    """
    cache_dir, grids = where
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        again = pool.map(_rerun, [(c, cache_dir, grids) for c in cases])
        for k, (case, other) in enumerate(zip(cases, again, strict=True)):
            if other != results[case.index]:
                report.count("nondeterministic", case, "the rerun's result.json differs")
            if progress is not None:
                progress("reruns", k + 1, len(cases))
