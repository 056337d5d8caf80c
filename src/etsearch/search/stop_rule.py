"""A stop rule with a reason: stop when no move is expected to save frames worth its energy.

The paper spends its budget until no move is affordable, although a search may have found its
answer long before (README command 1 first measures its final node at visit 19 and spends half
its budget after it). This rule stops instead when, for every explorable unexplored node j,

    frame_value_J · EI_j  ≤  detour_j,

where EI_j is the policy's expected reduction of the final N (in frames) from measuring j, and
detour_j = E(c → j) + E(j → h) − E(c → h) ≥ 0 is the energy the visit adds to going home from
the current node c to the best node h now. It is Weitzman's rule for Pandora's box (Weitzman,
"Optimal search for the best alternative", Econometrica 47(3), 1979), the stopping half of the
Pandora's-box Gittins index of cost-aware Bayesian optimisation (Xie, Astudillo, Frazier, Scully
and Terenin, NeurIPS 2024): open a box only while its reservation value, the z with
E[(z − N_j)⁺] = cost_j, beats the best found; with the cost in frames, cost_j =
detour_j / frame_value_J, that is EI_j(best) > cost_j. The rule is exact for independent boxes
and a one-step lookahead otherwise.

``policy.frame_value_J`` is the energy a user would pay to save one frame, in [J]. ``null``
(the default) or ``.inf`` turns the rule off: the paper's "spend until nothing is affordable",
since the value of a frame is the user's (the time the cell waits for the average, the
precision it buys), not a property of the arm. ``auto`` values a frame for its energy alone,
holding still for it at the best node (about 6.4 J at 1080p and 30 fps on the IRB 4600): a
move then has to save a frame for every 6.4 J of its detour, 47 frames for a 300 J move, so a
search stops as soon as its best N is within that of anything it could hope for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from etsearch.search.policy import BasePolicy
from etsearch.search.returnability import detour_energies

__all__ = ["StopCheck", "StopRule"]


@dataclass(frozen=True)
class StopCheck:
    """What the rule found at one decision.

    Attributes:
        go_on: Whether some explorable unexplored node is worth its detour.
        node: That node of the largest net value (−1 when there is no candidate).
        gain_frames: Its expected reduction of the final N, in [frames].
        detour_J: Its detour, in [J].
        net_J: frame_value_J · gain_frames − detour_J, in [J] (−inf without a candidate).
    """

    go_on: bool
    node: int
    gain_frames: float
    detour_J: float
    net_J: float


@dataclass(frozen=True)
class StopRule:
    """Weitzman's stopping rule with frames priced in joules (see the module).

    Args:
        frame_value_J: The energy one frame is worth, in [J] (> 0); ``math.inf``: off.
    """

    frame_value_J: float

    @property
    def enabled(self) -> bool:
        """Whether the rule can stop a search (a finite frame value)."""
        return math.isfinite(self.frame_value_J)

    def check(self, policy: BasePolicy, current: int, energy_left: float) -> StopCheck:
        """Whether a further move is worth its energy, from ``current`` with ``energy_left``.

        Args:
            policy: The search's policy (its explorable set, home and expected reductions).
            current: The current node.
            energy_left: The energy it may plan with, in [J].
        """
        mask, home, _ = policy.explorable(current, energy_left)
        mask[current] = False
        cand = np.flatnonzero(mask)
        if policy.explored:
            cand = cand[~np.isin(cand, np.fromiter(policy.explored, dtype=np.int64))]
        if cand.size == 0:
            return StopCheck(False, -1, 0.0, 0.0, -math.inf)
        gain = np.asarray(policy.expected_reduction(cand), dtype=float)
        row = policy.rows.row(current)
        detour = detour_energies(row, policy.rows.column(home), current, cand)
        with np.errstate(invalid="ignore"):  # inf · 0 where the rule is off: never here
            net = self.frame_value_J * gain - detour
        k = int(np.lexsort((cand, -net))[0])
        return StopCheck(
            bool(net[k] > 0.0), int(cand[k]), float(gain[k]), float(detour[k]), float(net[k])
        )
