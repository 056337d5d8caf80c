"""A policy of one's own: always the cheapest unexplored move the loop allows.

Use it without installing anything, from this folder (or with it on PYTHONPATH):

    etsearch run paper_fig22 --set policy.name=cheapest_policy:CheapestFirst
    etsearch bench policies suite.yaml --seeds 3
"""

from dataclasses import dataclass

import numpy as np

from etsearch.search.policy import BasePolicy, Decision


@dataclass(kw_only=True)
class CheapestFirst(BasePolicy):
    """Measure the unexplored node cheapest to reach; go home when none is allowed."""

    def decide(self, current: int, energy_left: float) -> Decision:
        """The next node from ``current`` with ``energy_left`` [J] to spend."""
        mask, home, low = self.explorable(current, energy_left)  # budget and return rule
        row = self.rows.row(current)  # E(current, j) in [J], shape (n,)
        new = [j for j in np.flatnonzero(mask) if j not in self.explored]
        if not new:
            return self.finish(current, energy_left)  # the way home, then stop
        node = min(new, key=lambda j: (row[j], j))
        return Decision(
            next_node=int(node),
            value=float("nan"),
            n_feasible=int(np.count_nonzero(row <= energy_left)),
            n_explorable=int(np.count_nonzero(mask)),
            low_energy=low,
            exp_min=home,
        )
