"""The oracle: the lowest true N the camera can end at within its budget.

With full knowledge of the true N map and of the energy graph, the best a camera starting at node
s with budget E_bound can do is to move along the cheapest (multi-hop) path to the node of
lowest true N among those whose cheapest energy from s is within the budget. No policy that
only measures can do better, so ``final true N − oracle_N`` (the ``oracle_regret`` of ``bench
policies``) is never negative; the gap between it and ``final_regret`` (against the global
minimum) is what the budget alone forbids.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from etsearch.errors import ArgumentError
from etsearch.search.returnability import (
    energy_slack,
    path_from_predecessors,
    shortest_energies,
)

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario
    from etsearch.search.loop import SearchSetup

__all__ = ["OracleResult", "oracle", "scenario_oracle"]


@dataclass(frozen=True)
class OracleResult:
    """The oracle's answer; :meth:`to_dict` is the ``etsearch oracle --json`` object.

    Attributes:
        start_node: The start node s.
        energy_budget_J: E_bound, in [J].
        oracle_node: The node of lowest true N reachable within the budget (ties: the cheaper
            to reach, then the lower index).
        oracle_N: Its true N.
        oracle_path: The cheapest path from s to it, node indices, s first.
        oracle_energy_J: That path's energy, in [J].
        reachable_nodes: Number of nodes whose cheapest energy from s is within the budget.
        global_min_node, global_min_N: The true minimum over all nodes, reachable or not.
    """

    start_node: int
    energy_budget_J: float
    oracle_node: int
    oracle_N: float
    oracle_path: tuple[int, ...]
    oracle_energy_J: float
    reachable_nodes: int
    global_min_node: int
    global_min_N: float

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view.

        The contract keys ``oracle_N``, ``oracle_node``, ``oracle_path``, ``oracle_energy_J``
        first, then the rest of the attributes.
        """
        return {
            "oracle_N": self.oracle_N,
            "oracle_node": self.oracle_node,
            "oracle_path": list(self.oracle_path),
            "oracle_energy_J": self.oracle_energy_J,
            "start_node": self.start_node,
            "energy_budget_J": self.energy_budget_J,
            "reachable_nodes": self.reachable_nodes,
            "global_min_node": self.global_min_node,
            "global_min_N": self.global_min_N,
        }


def oracle(matrix: ArrayLike, true_n: ArrayLike, start: int, budget: float) -> OracleResult:
    """The lowest true N reachable from ``start`` within ``budget``, with its cheapest path.

    Args:
        matrix: E[i, j] >= 0, the energy of the move i → j, shape (n, n), in [J].
        true_n: True N at every node, shape (n,).
        start: The start node s.
        budget: E_bound >= 0, in [J].

    Raises:
        ArgumentError: Shapes that do not match, a negative budget or a bad start node.
    """
    n_true = np.asarray(true_n, dtype=float)
    m = np.asarray(matrix, dtype=float)
    if n_true.shape != (m.shape[0],):
        raise ArgumentError(
            f"true_n has shape {n_true.shape}; the energy matrix needs ({m.shape[0]},)"
        )
    if not budget >= 0.0:
        raise ArgumentError(f"budget = {budget} J; it must be >= 0")
    dist, pred = shortest_energies(m, start)
    # the reserve checks' slack; budget >= 0 (checked above), so its |budget| is budget
    reachable = dist <= budget + energy_slack(budget)
    idx = np.flatnonzero(reachable)
    order = np.lexsort((idx, dist[idx], n_true[idx]))
    node = int(idx[order[0]])
    return OracleResult(
        start_node=int(start),
        energy_budget_J=float(budget),
        oracle_node=node,
        oracle_N=float(n_true[node]),
        oracle_path=tuple(path_from_predecessors(pred, start, node)),
        oracle_energy_J=float(dist[node]),
        reachable_nodes=int(idx.size),
        global_min_node=int(np.argmin(n_true)),
        global_min_N=float(n_true.min()),
    )


def scenario_oracle(
    scenario: Scenario,
    *,
    setup: SearchSetup | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> OracleResult:
    """The oracle of a scenario: its seed's start node, its budget, its field's true N.

    The full energy matrix is needed: it is loaded from ``cache_dir`` when its key matches,
    else computed (and written there when ``cache_dir`` is given; minutes on the paper's grid).

    Args:
        scenario: The scenario.
        setup: Its search setup, to reuse.
        cache_dir: Where energy matrices are cached.
        progress: Called as ``progress(done, total)`` while the matrix is computed.
    """
    from etsearch.search.loop import analytic_world, setup_search, start_node

    setup = setup or setup_search(scenario, cache_dir=cache_dir)
    matrix = setup.rows.matrix
    if matrix is None:
        matrix = setup.rows.precompute(cache_dir, progress=progress)
    true_n = analytic_world(scenario, setup).true_n
    return oracle(matrix, true_n, start_node(scenario, setup), scenario.energy.e_bound)
