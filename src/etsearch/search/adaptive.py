"""The paper's future work: K_est and K_sd chosen online from the measured nodes.

``policy.name: paper_adaptive`` is the paper's algorithm (:class:`PaperPolicy`) whose two tuning
constants are re-chosen before every decision once :attr:`AdaptivePaperPolicy.min_measured`
nodes are measured (before that, the scenario's K_est and K_sd):

* **K_est by leave-one-out error.** Each measured node's N is estimated by eq. (4) from the
  others, for every K_est of :attr:`AdaptivePaperPolicy.k_est_choices`; the K_est of the least
  root-mean-square error in ln N wins (ln N: an error of 2 frames at N = 4 counts as much as one
  of 30 at N = 60). Ties go to the smaller K_est.
* **K_sd by calibration.** Eq. (16) says the error of the estimate at distance d from the
  nearest measured node has standard deviation K_sd · d. With the chosen K_est, each measured
  node's leave-one-out residual r_i and its distance d_i to the nearest other measured node
  give K_sd = √(mean((r_i / d_i)²)): the spread at which the residuals have unit variance,
  the maximum-likelihood K_sd of a zero-mean normal error model. It is clipped to
  [:attr:`~AdaptivePaperPolicy.k_sd_min`, :attr:`~AdaptivePaperPolicy.k_sd_max`].

Both are the policy's own reading of its measurements, never of the true field. The values
chosen are kept in :attr:`AdaptivePaperPolicy.chosen` (one (measured nodes, K_est, K_sd) per
decision).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from etsearch.search.policy import Decision, PaperPolicy

__all__ = ["AdaptivePaperPolicy", "leave_one_out"]

FloatArray = NDArray[np.float64]


def leave_one_out(
    positions: FloatArray, values: FloatArray, k_est: float
) -> tuple[FloatArray, FloatArray]:
    """Eq. (4)'s estimate of each measured node from the others, and each one's nearest distance.

    Args:
        positions: The measured nodes' positions, shape (k, 3), in [m], k >= 2, all distinct.
        values: Their N, shape (k,).
        k_est: K_est > 0.

    Returns:
        ``(estimate, nearest)``: shape (k,) each; ``nearest`` in [m].
    """
    diff = positions[:, None, :] - positions[None, :, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    np.fill_diagonal(d, np.inf)
    nearest = d.min(axis=1)
    with np.errstate(divide="ignore"):
        logw = -k_est * np.log(d)  # -inf on the diagonal: weight 0
    logw -= logw.max(axis=1, keepdims=True)
    w = np.exp(logw)
    return (w @ values) / w.sum(axis=1), nearest


@dataclass(kw_only=True)
class AdaptivePaperPolicy(PaperPolicy):
    """The paper's policy with K_est and K_sd re-chosen from its measurements (see the module).

    Args:
        k_est, k_sd: The values used until :attr:`min_measured` nodes are measured.
        k_est_choices: The K_est the leave-one-out error chooses from.
        min_measured: Measured nodes before the first choice (>= 3).
        k_sd_min, k_sd_max: The range K_sd is clipped to, in [1/m].
        adapt_k_est, adapt_k_sd: Which of the two are re-chosen (both by default).
    """

    k_est_choices: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 30.0, 50.0, 90.0)
    min_measured: int = 6
    k_sd_min: float = 1.0
    k_sd_max: float = 1000.0
    #: Which of the two are re-chosen (an ablation turns one off).
    adapt_k_est: bool = True
    adapt_k_sd: bool = True
    #: (measured nodes, K_est, K_sd) chosen before each decision.
    chosen: list[tuple[int, float, float]] = field(default_factory=list)

    def adapt(self) -> tuple[float, float]:
        """Choose K_est and K_sd from the measured nodes now; returns (K_est, K_sd [1/m])."""
        nodes = np.fromiter(self.explored, dtype=np.int64)
        if nodes.size < max(self.min_measured, 3):
            return self.k_est, self.k_sd
        values = np.fromiter(self.explored.values(), dtype=float)
        pos = self.positions[nodes]
        best: tuple[float, float, FloatArray, FloatArray] | None = None
        for k in sorted(self.k_est_choices) if self.adapt_k_est else [self.k_est]:
            est, nearest = leave_one_out(pos, values, k)
            error = math.sqrt(float(np.mean((np.log(est) - np.log(values)) ** 2)))
            if best is None or error < best[0]:
                best = (error, k, est, nearest)
        assert best is not None
        _, k_est, est, nearest = best
        k_sd = math.sqrt(float(np.mean(((values - est) / nearest) ** 2)))
        self.k_est = float(k_est)
        if self.adapt_k_sd:
            self.k_sd = float(min(max(k_sd, self.k_sd_min), self.k_sd_max))
        self.chosen.append((int(nodes.size), self.k_est, self.k_sd))
        return self.k_est, self.k_sd

    def decide(self, current: int, energy_left: float) -> Decision:
        """Re-choose K_est and K_sd, then decide as the paper's policy does."""
        self.adapt()
        return super().decide(current, energy_left)
