"""The camera arms side by side: typical move energy, node count and the regret policies reach.

:func:`compare_arms` puts every arm in its bundled cell (:data:`ARM_CELLS`: the IRB 4600 in
``cell_lighting``, the cobots in ``ur5_cell``, ``ur10_cell``, ``panda_cell``) and makes the cells
comparable by construction, whatever their size:

* **The field**: the same two-minimum noise field in every cell, placed on the cell's own node
  cloud (noise.source ``field``, a ``gaussians`` field of base σ 8): the global minimum
  (amplitude −5, σ 3) at the realistic node nearest centroid + (¼, ¼, 0) of the cloud's extent,
  a local one (amplitude −3.5) at the node nearest centroid − (¼, ¼, 0), both with a width of a
  tenth of the cloud's X extent.
* **The budget**: E_bound = :data:`BUDGET_MOVES` typical moves of that arm (the median energy of
  :data:`TYPICAL_MOVES` seeded random pairs of realistic nodes), E_T = 0.3 E_bound.

Per arm it reports the realistic node count, the median move (energy, distance, energy per
metre) and, per policy over the seeds, the mean final regret (true N at the final node minus the
global minimum's), the fraction of runs that end at the global minimum and the mean energy used.
Everything runs in the analytic world. Energies in [J], distances in [m].
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from etsearch.choices import PolicyName
from etsearch.config.scenario import Scenario, load_scenario
from etsearch.errors import ArgumentError

__all__ = [
    "ARM_CELLS",
    "BUDGET_MOVES",
    "TYPICAL_MOVES",
    "ArmComparison",
    "ArmRow",
    "PolicyRow",
    "comparable_overrides",
    "compare_arms",
    "typical_moves",
]

#: ``robot.model`` -> the bundled scenario of its cell.
ARM_CELLS: dict[str, str] = {
    "irb4600": "cell_lighting",
    "ur10": "ur10_cell",
    "ur5": "ur5_cell",
    "panda": "panda_cell",
}
#: Random node pairs whose median move is an arm's typical move.
TYPICAL_MOVES = 300
#: The budget, in typical moves of the arm.
BUDGET_MOVES = 40.0


@dataclass(frozen=True)
class PolicyRow:
    """One policy on one arm, over the seeds.

    Attributes:
        policy: ``policy.name``.
        runs: Number of seeds.
        final_regret: Mean true N at the final node minus the global minimum's.
        reached_global_min: Fraction of runs that end at the global minimum, in [0, 1].
        energy_used_J: Mean energy used, in [J].
    """

    policy: PolicyName
    runs: int
    final_regret: float
    reached_global_min: float
    energy_used_J: float


@dataclass(frozen=True)
class ArmRow:
    """One arm in its cell.

    Attributes:
        robot: ``robot.model``.
        scenario: The cell's scenario name.
        grid_resolution: Node spacing, in [m].
        nodes: Realistic node count.
        median_move_J: Median energy of the typical moves, in [J].
        median_distance_m: Median optical-centre distance of those moves, in [m].
        median_J_per_m: Median of energy / distance over those moves, in [J/m].
        e_bound_J: The budget the policies ran with, in [J].
        policies: One row per policy.
    """

    robot: str
    scenario: str
    grid_resolution: float
    nodes: int
    median_move_J: float
    median_distance_m: float
    median_J_per_m: float
    e_bound_J: float
    policies: tuple[PolicyRow, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        out = {k: v for k, v in self.__dict__.items() if k != "policies"}
        out["policies"] = [p.__dict__.copy() for p in self.policies]
        return out


@dataclass(frozen=True)
class ArmComparison:
    """The result of :func:`compare_arms`.

    Attributes:
        rows: One per arm, in the order asked.
        seeds: Seeds per policy and arm.
        wall_s: Wall time, in [s].
        cpu_s: CPU time of this process, in [s].
    """

    rows: tuple[ArmRow, ...]
    seeds: int
    wall_s: float
    cpu_s: float

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return {
            "seeds": self.seeds,
            "rows": [r.to_dict() for r in self.rows],
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
        }

    def to_markdown(self) -> str:
        """A Markdown table: one line per arm and policy."""
        lines = [
            "| arm | grid | nodes | median move | per metre | E_bound | policy | final regret "
            "| at global min | energy used |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            for p in r.policies:
                lines.append(
                    f"| `{r.robot}` | {1000 * r.grid_resolution:.0f} mm | {r.nodes} "
                    f"| {r.median_move_J:.3g} J | {r.median_J_per_m:.3g} J/m "
                    f"| {r.e_bound_J:.4g} J | `{p.policy}` | {p.final_regret:.3g} "
                    f"| {p.reached_global_min:.2f} | {p.energy_used_J:.4g} J |"
                )
        return "\n".join(lines)


def typical_moves(
    scenario: Scenario, moves: int = TYPICAL_MOVES, seed: int = 0
) -> tuple[int, float, float, float]:
    """Realistic node count and the median move of a scenario's arm.

    Returns:
        ``(nodes, median energy [J], median distance [m], median energy per metre [J/m])`` over
        ``moves`` seeded random pairs of distinct realistic nodes.
    """
    from etsearch.search.loop import setup_search

    setup = setup_search(scenario)
    n = setup.positions.shape[0]
    rng = np.random.default_rng(seed)
    a, b = rng.integers(0, n, moves), rng.integers(0, n, moves)
    keep = a != b
    q = setup.configurations
    energy = setup.rows.model.energies(q[a[keep]], q[b[keep]]).energy_J
    dist = np.linalg.norm(setup.positions[a[keep]] - setup.positions[b[keep]], axis=1)
    return (
        int(n),
        float(np.median(energy)),
        float(np.median(dist)),
        float(np.median(energy / dist)),
    )


def comparable_overrides(scenario: Scenario, median_move_J: float) -> list[str]:
    """``--set`` overrides that give a cell the comparison's field and budget (module docstring)."""
    positions = scenario.nodes().realistic_positions
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    centre, span = positions.mean(axis=0), hi - lo
    offset = np.array([0.25 * span[0], 0.25 * span[1], 0.0])

    def node_near(point: np.ndarray) -> list[float]:
        near = positions[int(np.argmin(np.linalg.norm(positions - point, axis=1)))]
        return [round(float(v), 6) for v in near]

    width = round(max(0.1 * float(span[0]), 1.5 * scenario.space.grid_resolution), 6)
    noise_field = {
        "kind": "gaussians",
        "base": 8.0,
        "terms": [
            {"center": node_near(centre + offset), "amplitude": -5.0, "width": width},
            {"center": node_near(centre - offset), "amplitude": -3.5, "width": width},
        ],
    }
    budget = BUDGET_MOVES * median_move_J
    return [
        "noise.source=field",
        f"noise.field={json.dumps(noise_field)}",
        f"energy.e_bound={budget!r}",
        f"energy.e_threshold={0.3 * budget!r}",
        "backend=analytic",
    ]


def compare_arms(
    robots: Sequence[str] = tuple(ARM_CELLS),
    *,
    seeds: int = 5,
    policies: Sequence[PolicyName] = (PolicyName.PAPER, PolicyName.SAFE_BO),
    overrides: Sequence[str] = (),
    moves: int = TYPICAL_MOVES,
    grid_scale: float = 1.0,
) -> ArmComparison:
    """Every arm of ``robots`` in its cell, with the comparison's field and budget.

    Args:
        robots: ``robot.model`` values of :data:`ARM_CELLS`.
        seeds: Seeds 0 … seeds − 1 per policy and arm.
        policies: ``policy.name`` values.
        overrides: ``--set`` overrides applied to every cell first (e.g. a coarser grid).
        moves: Random node pairs for the typical move.
        grid_scale: Factor on each cell's own ``space.grid_resolution`` (> 1: coarser grids,
            fewer nodes, a quicker comparison).

    Raises:
        ArgumentError: An arm without a cell, or fewer than one seed.
    """
    from etsearch.search.loop import run_search, setup_search

    unknown = [r for r in robots if r not in ARM_CELLS]
    if unknown or seeds < 1 or not grid_scale > 0.0:
        raise ArgumentError(
            f"robots {unknown} / seeds {seeds} / grid_scale {grid_scale}: choose from "
            f"{', '.join(ARM_CELLS)}, seeds >= 1, grid_scale > 0"
        )
    wall0, cpu0 = time.perf_counter(), time.process_time()
    rows = []
    for robot in robots:
        grid = load_scenario(ARM_CELLS[robot]).space.grid_resolution * grid_scale
        own = [*overrides, f"space.grid_resolution={round(grid, 6)!r}"]
        base = load_scenario(ARM_CELLS[robot], own)
        nodes, move, dist, per_m = typical_moves(base, moves)
        extra = [*own, *comparable_overrides(base, move)]
        scenario = load_scenario(ARM_CELLS[robot], extra)
        setup = setup_search(scenario)
        policy_rows = []
        for policy in policies:
            results = [
                run_search(
                    load_scenario(ARM_CELLS[robot], [*extra, f"policy.name={policy}", f"seed={s}"]),
                    setup=setup,
                )
                for s in range(seeds)
            ]
            policy_rows.append(
                PolicyRow(
                    policy=policy,
                    runs=seeds,
                    final_regret=float(np.mean([r.regret_N for r in results])),
                    reached_global_min=float(np.mean([r.reached_global_min for r in results])),
                    energy_used_J=float(np.mean([r.energy_used_J for r in results])),
                )
            )
        rows.append(
            ArmRow(
                robot=robot,
                scenario=ARM_CELLS[robot],
                grid_resolution=float(scenario.space.grid_resolution),
                nodes=nodes,
                median_move_J=move,
                median_distance_m=dist,
                median_J_per_m=per_m,
                e_bound_J=float(scenario.energy.e_bound),
                policies=tuple(policy_rows),
            )
        )
    return ArmComparison(
        rows=tuple(rows),
        seeds=seeds,
        wall_s=time.perf_counter() - wall0,
        cpu_s=time.process_time() - cpu0,
    )
