"""``paper_confirm``: the paper's search, and a new best node measured again until it is the best.

Under estimator noise the paper's run ends at the node of lowest *measured* N, the lowest of some
thirty noisy draws, and so usually at a node whose draw was lucky: the winner's curse. On the
wide suite at 15 % estimator noise, `paper`'s runs visit a node within 0–10 N of the global
minimum and end 1–16 N above it (docs/policies.md). Measuring the best node again, while the
camera is there, costs one frame's holding energy (about 6.4 J on the IRB 4600, against 67–109 J
for the cheapest move) and undoes the luck.

The rule is a sequential selection test of the kind used to pick the best of several noisy
systems (indifference-zone and racing procedures; S.-H. Kim and B. L. Nelson, "Selecting the
best system", Handbooks in OR & MS 13, 2006): the node just measured is measured again while

* it is the best measured node that may be final (the home node),
* the probability that it is in fact worse than the runner-up exceeds α (0.05, the conventional
  level; not chosen on any benchmark),
* it has been measured fewer than ⌈N⌉ times (never more measurements than the frames its final
  observation would average), and
* one more frame is affordable.

With k measurements, ln N of a node has the standard error 2e/√k, e = ``noise.estimator_noise``
(σ̂ = σ(1 + ε), ε ~ 𝒩(0, e²), so ln N = 2 ln σ̂ has the standard deviation 2e; the combined N
is that of the mean σ̂, :meth:`~etsearch.search.policy.BasePolicy.remeasured`). The probability
of an incorrect selection is then Φ((ln N_home − ln N_runner) / √(s_home² + s_runner²)).

Without estimator noise no node is measured again, and the runs are the paper's, move for move.
The measurement in place is :attr:`~etsearch.search.policy.Decision.measure_again`; the loop
debits one frame's holding energy for it and records it with phase ``"remeasure"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from etsearch.errors import PolicyError
from etsearch.search.policy import Decision, PaperPolicy
from etsearch.search.setup import frames_for

__all__ = ["ConfirmingPaperPolicy", "incorrect_selection"]

#: The largest probability of an incorrect selection at which a node counts as the best.
ALPHA = 0.05


def incorrect_selection(
    n_best: float, k_best: int, n_other: float, k_other: int, noise: float
) -> float:
    """P(the node measured best is in fact worse than the other), under log-normal errors.

    Args:
        n_best: The combined N of the node measured best, > 0.
        k_best: Its number of measurements, >= 1.
        n_other: The combined N of the other node, > 0 (>= ``n_best`` for a runner-up).
        k_other: Its number of measurements, >= 1.
        noise: e, the relative standard deviation of one σ̂ [-], >= 0.

    Returns:
        The probability in [0, 1]: Φ((ln n_best − ln n_other) / s), s² = 4e²(1/k_best +
        1/k_other); 0 (or 1 for ``n_best > n_other``) without noise.
    """
    diff = math.log(n_best) - math.log(n_other)
    s = 2.0 * noise * math.sqrt(1.0 / k_best + 1.0 / k_other)
    if s <= 0.0:
        return 0.0 if diff <= 0.0 else 1.0
    return float(ndtr(diff / s))


@dataclass(kw_only=True)
class ConfirmingPaperPolicy(PaperPolicy):
    """The paper's algorithm (:class:`PaperPolicy`), with the confirmation of a new best node.

    Args:
        alpha: The probability of an incorrect selection below which the home node counts as
            the best (see the module docstring), in (0, 0.5).
        (the rest as :class:`PaperPolicy`)
    """

    alpha: float = ALPHA

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha < 0.5:
            raise PolicyError(f"paper_confirm: alpha must be in (0, 0.5), got {self.alpha!r}")

    def unresolved(self, node: int) -> bool:
        """Whether ``node``, the home node, may still be worse than the runner-up (P > α).

        False for a node that is not home, or is the only one that may be final, or has been
        measured ⌈N⌉ times already.
        """
        node = int(node)
        if self.estimator_noise <= 0.0 or node not in self.explored or node != self.home():
            return False
        k = self.measurements(node)
        if k >= frames_for(self.explored[node]):
            return False
        runner = self.runner_up(node)
        if runner is None:
            return False
        p = incorrect_selection(
            self.explored[node],
            k,
            self.explored[runner],
            self.measurements(runner),
            self.estimator_noise,
        )
        return p > self.alpha

    def _frame_J(self, node: int) -> float:
        return 0.0 if self.frame_energy_J is None else float(self.frame_energy_J[node])

    def _affordable(self, current: int, energy_left: float) -> bool:
        """One more frame here, and after it the way to the runner-up with its final frames.

        A fresh N may make the runner-up the best node; the way there must stay paid.
        ``energy_left`` keeps home's (here: this node's) final frames back already.
        """
        frame = self._frame_J(current)
        runner = self.runner_up(current)
        if frame > energy_left or runner is None:
            return frame <= energy_left
        total = energy_left + frames_for(self.explored[current]) * frame - frame
        back = frames_for(self.explored[runner]) * self._frame_J(runner)
        return float(self.rows.row(current)[runner]) + back <= total

    def decide(self, current: int, energy_left: float) -> Decision:
        """Measure the current node again while it is an unconfirmed best; else the paper's."""
        if self.unresolved(current) and self._affordable(current, energy_left):
            mask, exp_min, low = self.explorable(current, energy_left)
            row = self.rows.row(current)
            return Decision(
                next_node=int(current),
                value=self.explored[current],
                n_feasible=int(np.count_nonzero(row <= energy_left)),
                n_explorable=int(np.count_nonzero(mask)),
                low_energy=low,
                exp_min=exp_min,
                measure_again=True,
            )
        return super().decide(current, energy_left)
