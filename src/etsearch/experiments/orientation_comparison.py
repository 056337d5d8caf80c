"""Fixed against searched orientation: the same seeds with ``down`` alone and with poses.

:func:`compare_orientations` runs a scenario twice per seed:

* ``fixed``: the paper's grid, the camera looking ``down`` at every node and no frame check
  (``space.orientations: [down]``, ``space.marker_margin_px: 0``);
* ``searched``: the scenario as written, every orientation of its ``space.orientations`` and
  its frame margin.

Everything else (the field, the energy budget, the policy, the seed's start position and
streams) is the scenario's. Each run goes through the scenario's backend (the MuJoCo loop for
``paper_pose``); each row reports what the camera saw: how many visited nodes had the marker
unobservable, and the final observation's precision and error (rendering worlds only).

The row keys (:data:`ROW_KEYS`) are a contract: ``etsearch compare-orientations --json`` prints
them.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from etsearch.config.scenario import Scenario, load_scenario
from etsearch.errors import ArgumentError
from etsearch.robot.orientations import DOWN, orientation_names

__all__ = [
    "MODES",
    "ROW_KEYS",
    "OrientationComparison",
    "OrientationRow",
    "OrientationSummary",
    "compare_orientations",
    "orientation_run",
]

#: The two modes of a comparison.
MODES: tuple[str, str] = ("fixed", "searched")
#: The keys of each row, in order (the JSON contract).
ROW_KEYS: tuple[str, ...] = (
    "mode",
    "seed",
    "unobservable_visited",
    "precision_m",
    "marker_error_m",
    "energy_used_J",
    "final_N",
)
#: The overrides that make a scenario's ``fixed`` mode: the paper's grid.
FIXED_OVERRIDES: tuple[str, ...] = ("space.orientations=[down]", "space.marker_margin_px=0")


@dataclass(frozen=True)
class OrientationRow:
    """One run of a comparison.

    Attributes:
        mode: ``fixed`` or ``searched``.
        seed: The seed.
        unobservable_visited: Distinct visited nodes where the marker was not observable
            (rendering worlds; 0 in the analytic world, which has no marker).
        precision_m: The final observation's precision, in [m] (None: not observable there, or
            the analytic world).
        marker_error_m: The final observation's error against the marker's truth, in [m] (None
            as above).
        energy_used_J: Energy spent, in [J].
        final_N: N measured at the final node.
        final_orientation: The final node's orientation.
        final_node: The final node (an index into that mode's nodes).
        final_unobservable: Whether the marker was not observable at the final observation.
        final_position: The final node's optical centre, shape (3,), in [m].
        final_axis: Its optical axis, a unit vector, shape (3,).
        visited_orientations: How many visits each orientation had.
    """

    mode: str
    seed: int
    unobservable_visited: int
    precision_m: float | None
    marker_error_m: float | None
    energy_used_J: float
    final_N: float
    final_orientation: str
    final_node: int
    final_unobservable: bool
    final_position: tuple[float, float, float]
    final_axis: tuple[float, float, float]
    visited_orientations: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        """The :data:`ROW_KEYS` first, then the rest."""
        out = asdict(self)
        out["final_position"], out["final_axis"] = list(self.final_position), list(self.final_axis)
        return {key: out[key] for key in ROW_KEYS} | {
            k: v for k, v in out.items() if k not in ROW_KEYS
        }


@dataclass(frozen=True)
class OrientationSummary:
    """What a comparison adds up to.

    Attributes:
        seeds: Seeds run (each in both modes).
        final_unobservable: Per mode, the runs whose final observation did not find the marker.
        precision_compared: Seeds where either mode's final observation has a precision (the
            rendering worlds).
        searched_at_least_as_precise: Of those, the seeds where the searched mode's precision
            is as small or smaller (a missing precision, the marker not observable, counts as
            worse than any).
        mean_energy_used_J: Per mode, the mean energy spent, in [J].
    """

    seeds: int
    final_unobservable: dict[str, int]
    precision_compared: int
    searched_at_least_as_precise: int
    mean_energy_used_J: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return asdict(self)


@dataclass(frozen=True)
class OrientationComparison:
    """The rows of both modes over the seeds, and what they add up to.

    Attributes:
        scenario: The scenario's name.
        orientations: The searched mode's orientations.
        rows: One per (mode, seed), fixed then searched for each seed.
    """

    scenario: str
    orientations: tuple[str, ...]
    rows: tuple[OrientationRow, ...]

    def pairs(self) -> list[tuple[OrientationRow, OrientationRow]]:
        """(fixed, searched) per seed."""
        by = {(r.mode, r.seed): r for r in self.rows}
        seeds = sorted({r.seed for r in self.rows})
        return [(by["fixed", s], by["searched", s]) for s in seeds]

    def summary(self) -> OrientationSummary:
        """The targets' figures over the seeds (:class:`OrientationSummary`)."""
        compared = [
            (f, s) for f, s in self.pairs() if (f.precision_m, s.precision_m) != (None, None)
        ]

        def key(value: float | None) -> float:
            return math.inf if value is None else value

        return OrientationSummary(
            seeds=len(self.pairs()),
            final_unobservable={
                mode: sum(r.final_unobservable for r in self.rows if r.mode == mode)
                for mode in MODES
            },
            precision_compared=len(compared),
            searched_at_least_as_precise=sum(
                key(s.precision_m) <= key(f.precision_m) for f, s in compared
            ),
            mean_energy_used_J={
                mode: float(np.mean([r.energy_used_J for r in self.rows if r.mode == mode]))
                for mode in MODES
            },
        )

    def to_dict(self) -> dict[str, Any]:
        """``{"scenario", "orientations", "rows": [...], "summary": {...}}``."""
        return {
            "scenario": self.scenario,
            "orientations": list(self.orientations),
            "rows": [r.to_dict() for r in self.rows],
            "summary": self.summary().to_dict(),
        }


def orientation_run(job: tuple[str, list[str], str, int]) -> OrientationRow:
    """Run one (scenario file, overrides, mode, seed) job: a worker's task.

    Raises:
        ScenarioError: A bad scenario or override.
    """
    from etsearch.search.loop import run_search
    from etsearch.search.setup import setup_search
    from etsearch.sim.backends import make_world

    path, overrides, mode, seed = job
    extra = [*overrides, *(FIXED_OVERRIDES if mode == "fixed" else ()), f"seed={seed}"]
    scenario = load_scenario(path, extra)
    setup = setup_search(scenario)
    run_world = make_world(scenario, setup, scenario.backend)
    try:
        result = run_search(scenario, setup=setup, world=run_world.world, true_n=run_world.true_n)
        unseen = {
            m.node
            for m in run_world.world.measurements
            if m.summary is not None and not m.summary.marker_detected
        }
    finally:
        run_world.close()
    final = result.final_observation
    return OrientationRow(
        mode=mode,
        seed=seed,
        unobservable_visited=len(unseen),
        precision_m=None if final is None else final.precision_m,
        marker_error_m=None if final is None else final.marker_error_m,
        energy_used_J=float(result.energy_used_J),
        final_N=float(result.final_N),
        final_orientation=result.final_orientation,
        final_node=int(result.final_node),
        final_unobservable=final is not None and not final.marker_detected,
        final_position=result.final_position,
        final_axis=result.path[-1].optical_axis,
        visited_orientations=dict(Counter(rec.orientation for rec in result.path)),
    )


def compare_orientations(
    scenario: Scenario,
    path: str,
    seeds: Sequence[int],
    overrides: Sequence[str] = (),
    *,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> OrientationComparison:
    """Run ``fixed`` and ``searched`` for every seed (module docstring).

    Args:
        scenario: The loaded scenario (its name and orientations; checked before the work).
        path: Its file, loaded again in each job with ``overrides``.
        seeds: The seeds.
        overrides: ``--set`` overrides, applied to both modes.
        workers: Parallel runs (processes; 1 runs them here, one after the other).
        progress: Called as ``progress(done, total)`` after each run.

    Raises:
        ArgumentError: The scenario lists ``down`` alone, or no seed is given.
    """
    from etsearch.experiments.executors import run_tasks

    names = orientation_names(scenario.space.orientations)
    if names == (DOWN,):
        raise ArgumentError(
            f"scenario {scenario.name!r} lists space.orientations [down] only: there is no "
            "orientation to search; list more (--set 'space.orientations=[down,tilt_10,"
            "tilt_20,look_at]') or use scenarios/paper_pose.yaml"
        )
    if not seeds:
        raise ArgumentError("--seeds must be at least 1")
    jobs = [(str(path), list(overrides), mode, int(s)) for s in seeds for mode in MODES]
    rows = run_tasks(orientation_run, jobs, workers=workers, progress=progress)
    return OrientationComparison(scenario.name, names, tuple(rows))
