"""Runs side by side: the figures ``etsearch compare`` prints for each ``result.json``.

A run is read from its ``result.json`` (or the folder holding it, ``runs/latest`` included) and
reduced to the figures a reader compares: how it ended, the final N (measured and true), the
regret against the global minimum, the energy, the moves, and when the final node was first
measured with what was spent after it. Nothing is recomputed from a scenario: the figures are
the run's own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from etsearch.errors import ArgumentError
from etsearch.search.report import RunReport, load_run_report

__all__ = ["RunComparison", "RunFigures", "compare_runs", "run_figures"]


@dataclass(frozen=True)
class RunFigures:
    """One run's figures, as ``etsearch compare --json`` prints them (one entry of ``runs``).

    Attributes:
        run: The path given for the run.
        scenario: The scenario's name.
        seed: The run's seed.
        policy: ``policy.name`` of the run (None when its result.json has no scenario_config).
        stop_reason: Why the search stopped.
        reached_global_min: Whether the final node is the global minimum (within tolerance).
        final_node: The node the run ended at.
        final_N: N measured there.
        final_true_N: The true N there.
        regret_N: ``final_true_N`` minus the global minimum's true N.
        energy_budget_J: The budget, in [J].
        energy_used_J: Energy used, in [J].
        moves: Moves made (the search's iterations, the initial moves and the way home).
        final_first_visit: Position in the path of the first visit to the final node (0: the
            start).
        energy_to_best_J: Energy spent until the final node was first measured, in [J].
        energy_after_best_J: Energy spent after that (not the final frames), in [J].
    """

    run: str
    scenario: str
    seed: int
    policy: str | None
    stop_reason: str
    reached_global_min: bool
    final_node: int
    final_N: float
    final_true_N: float
    regret_N: float
    energy_budget_J: float
    energy_used_J: float
    moves: int
    final_first_visit: int
    energy_to_best_J: float
    energy_after_best_J: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the keys are the attribute names)."""
        return asdict(self)


def run_figures(report: RunReport, run: str) -> RunFigures:
    """The figures of one run's report.

    Args:
        report: The run's :class:`~etsearch.search.report.RunReport`.
        run: How the run was named (its path), for the table's header.
    """
    r = report.result
    config = report.scenario_config or {}
    policy = config.get("policy", {}).get("name") if isinstance(config, dict) else None
    return RunFigures(
        run=run,
        scenario=r.scenario,
        seed=r.seed,
        policy=None if policy is None else str(policy),
        stop_reason=str(r.stop_reason),
        reached_global_min=bool(r.reached_global_min),
        final_node=r.final_node,
        final_N=r.final_N,
        final_true_N=r.final_true_N,
        regret_N=r.regret_N,
        energy_budget_J=r.energy_budget_J,
        energy_used_J=r.energy_used_J,
        moves=len(r.path) - 1,
        final_first_visit=r.final_first_visit,
        energy_to_best_J=r.energy_to_best_J,
        energy_after_best_J=r.energy_after_best_J,
    )


@dataclass(frozen=True)
class RunComparison:
    """Several runs' figures and reports, in the order given.

    Attributes:
        runs: Each run's figures.
        reports: Each run's full report (for the figure).
    """

    runs: tuple[RunFigures, ...]
    reports: tuple[RunReport, ...]

    def to_dict(self) -> dict[str, Any]:
        """The ``etsearch compare --json`` object: ``{"runs": [<RunFigures>, ...]}``."""
        return {"runs": [f.to_dict() for f in self.runs]}

    def rows(self) -> list[tuple[str, list[str]]]:
        """The table's rows: (quantity, one value per run), as text."""
        f = self.runs

        def each(fmt: Any) -> list[str]:
            return [fmt(x) for x in f]

        return [
            ("scenario, seed", each(lambda x: f"{x.scenario}, {x.seed}")),
            ("policy", each(lambda x: x.policy or "?")),
            ("stop reason", each(lambda x: x.stop_reason)),
            ("reached global minimum", each(lambda x: "yes" if x.reached_global_min else "no")),
            ("final node", each(lambda x: str(x.final_node))),
            (
                "final N (measured / true)",
                each(lambda x: f"{x.final_N:.3f} / {x.final_true_N:.3f}"),
            ),
            ("regret N", each(lambda x: f"{x.regret_N:.3g}")),
            (
                "energy used [J]",
                each(lambda x: f"{x.energy_used_J:.4g} of {x.energy_budget_J:.4g}"),
            ),
            ("moves", each(lambda x: str(x.moves))),
            ("final node first measured", each(lambda x: f"visit {x.final_first_visit}")),
            ("energy until then [J]", each(lambda x: f"{x.energy_to_best_J:.4g}")),
            ("energy after it [J]", each(lambda x: f"{x.energy_after_best_J:.4g}")),
        ]


def compare_runs(paths: Sequence[str | Path]) -> RunComparison:
    """Read each run's ``result.json`` (a file or its folder) and gather their figures.

    Args:
        paths: Two or more runs.

    Raises:
        ArgumentError: Fewer than two runs.
        PlotInputError: A path is not a readable, valid ``result.json`` or a folder with one.
    """
    if len(paths) < 2:
        raise ArgumentError(f"compare needs two or more runs; got {len(paths)}")
    reports = tuple(load_run_report(p) for p in paths)
    figures = tuple(run_figures(rep, str(p)) for rep, p in zip(reports, paths, strict=True))
    return RunComparison(runs=figures, reports=reports)
