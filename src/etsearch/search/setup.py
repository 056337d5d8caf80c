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
    _coordinates: FloatArray | None = dataclasses.field(default=None, repr=False)
    _axes: FloatArray | None = dataclasses.field(default=None, repr=False)
    _orientation_names: tuple[str, ...] | None = dataclasses.field(default=None, repr=False)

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
        """Realistic node positions, shape (n, 3), in [m] (a pose grid repeats them)."""
        return self.nodes.realistic_positions

    @property
    def coordinates(self) -> FloatArray:
        """What the policies measure distances in, shape (n, 3) or (n, 6), in [m].

        The positions, or over a pose grid the pose coordinates
        (:meth:`etsearch.robot.node_grid.NodeGrid.coordinates`).
        """
        if self._coordinates is None:
            self._coordinates = self.nodes.coordinates()
        return self._coordinates

    def optical_axis(self, node: int) -> tuple[float, float, float]:
        """The camera's optical axis at realistic node ``node``, a unit vector (3,)."""
        if self._axes is None:
            rot = self.nodes.realistic_rotations
            n = self.positions.shape[0]
            axes = np.tile([0.0, 0.0, -1.0], (n, 1)) if rot is None else rot[:, :, 0]
            self._axes = np.ascontiguousarray(axes)
        a = self._axes[node]
        return (float(a[0]), float(a[1]), float(a[2]))

    def orientation_name(self, node: int) -> str:
        """The orientation of realistic node ``node`` (``down`` without poses)."""
        if self._orientation_names is None:
            self._orientation_names = self.nodes.realistic_orientation_names()
        return self._orientation_names[node]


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
    # over a pose grid, the initial tour is taken in the first orientation listed
    block = np.flatnonzero(nodes.realistic_orientation == 0)
    lattice = nodes.lattice[nodes.realistic][block]
    boundary = boundary_nodes(lattice)
    initial = initial_nodes(
        nodes.realistic_positions[block], boundary, scenario.policy.perpendicular_tolerance
    )
    return SearchSetup(scenario, nodes, q, rows, block[initial])
