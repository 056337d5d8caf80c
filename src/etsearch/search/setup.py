"""What a search run needs that does not depend on the seed: :class:`SearchSetup`.

:func:`setup_search` builds it: the node grid, each node's configuration,
the energy rows, the initial nodes, and the power of holding still at each node, which prices
standing still after a move and the final observation (:mod:`etsearch.dynamics.standstill`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from etsearch.config.scenario import Scenario
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.robot.space import NodeGrid

__all__ = ["SearchSetup", "frames_for", "setup_search"]

FloatArray = NDArray[np.float64]


@dataclass
class SearchSetup:
    """Everything a run needs that does not depend on the seed.

    Attributes:
        scenario: The scenario.
        nodes: The node grid.
        configurations: Joint configuration of each realistic node, shape (n, nq), in [rad].
        rows: Energy rows over the realistic nodes.
        initial: The four initial nodes (indices into the realistic nodes).
        holding_W: Power drawn holding still at each realistic node, shape (n,), in [W] (0
            unless ``energy.standstill``;
            :meth:`etsearch.dynamics.energy.EnergyModel.holding_power`).
    """

    scenario: Scenario
    nodes: NodeGrid
    configurations: FloatArray
    rows: EnergyRows
    initial: NDArray[np.int64]
    holding_W: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if self.holding_W.size == 0:
            self.holding_W = self.rows.model.holding_power(self.configurations)

    def arrival_J(self, node: int) -> float:
        """Standing still at ``node`` after a move, settle time and one frame, in [J]."""
        return float(self.holding_W[node]) * self.rows.model.standstill.arrival_s

    def frame_J(self, node: int) -> float:
        """Holding still at ``node`` for one frame, in [J]."""
        return float(self.holding_W[node]) * self.rows.model.standstill.frame_s

    def frame_energies(self) -> FloatArray:
        """:meth:`frame_J` at every node, shape (n,), in [J]."""
        out: FloatArray = self.holding_W * self.rows.model.standstill.frame_s
        return out

    def observation_J(self, node: int, n: float) -> float:
        """Holding still at ``node`` for the frames N calls for, ⌈N⌉ >= 1, in [J]."""
        return frames_for(n) * self.frame_J(node)

    @property
    def positions(self) -> FloatArray:
        """Realistic node positions, shape (n, 3), in [m]."""
        return self.nodes.realistic_positions


def frames_for(n: float) -> int:
    """The frames to average for N, ⌈N⌉, at least 1."""
    return max(1, math.ceil(float(n) - 1e-9))


def setup_search(
    scenario: Scenario, rows: EnergyRows | None = None, cache_dir: str | Path | None = None
) -> SearchSetup:
    """Build the node grid, configurations, energy rows and initial nodes of a scenario.

    Args:
        scenario: The scenario.
        rows: Energy rows to reuse (same grid and energy settings).
        cache_dir: Where a precomputed energy matrix may be (``etsearch sweep`` writes them);
            it is used when its key matches, and nothing is computed ahead otherwise.

    Raises:
        ScenarioError: The grid has too few realistic nodes, or the noise field is unusable
            on them (:func:`check_field`).
    """
    from etsearch.search.policy import boundary_nodes, initial_nodes  # policy imports this module
    from etsearch.search.seeded import check_field

    nodes = scenario.nodes()
    check_field(scenario, nodes.realistic_positions)
    q = scenario.configurations(nodes)
    if rows is None:
        rows = EnergyRows(scenario.energy_model(), q)
        if cache_dir is not None:
            rows.load_cached(cache_dir)
    lattice = nodes.lattice[nodes.realistic]
    boundary = boundary_nodes(lattice)
    initial = initial_nodes(
        nodes.realistic_positions, boundary, scenario.policy.perpendicular_tolerance
    )
    return SearchSetup(scenario, nodes, q, rows, initial)
