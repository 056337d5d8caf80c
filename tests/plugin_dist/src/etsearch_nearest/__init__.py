"""An etsearch policy plugin: the nearest unexplored node (in metres), within the loop's rules."""

from dataclasses import dataclass

import numpy as np

from etsearch.search.policy import BasePolicy, Decision


@dataclass(kw_only=True)
class NearestFirst(BasePolicy):
    """Measure the unexplored allowed node nearest to the camera; go home when none is left."""

    def decide(self, current: int, energy_left: float) -> Decision:
        """The next node from ``current`` with ``energy_left`` [J] to spend."""
        mask, home, low = self.explorable(current, energy_left)
        new = [j for j in np.flatnonzero(mask) if j not in self.explored]
        if not new:
            return self.finish(current, energy_left)
        d = np.linalg.norm(self.positions[new] - self.positions[current], axis=1)
        row = self.rows.row(current)
        return Decision(
            next_node=int(new[int(np.argmin(d))]),
            value=float("nan"),
            n_feasible=int(np.count_nonzero(row <= energy_left)),
            n_explorable=int(np.count_nonzero(mask)),
            low_energy=low,
            exp_min=home,
        )
