"""``safe_bo``: energy-aware Bayesian optimisation inside the returnable set (issue 15).

What it assumes is what the project knows, not what it fits on the fly:

* **Surrogate.** A Gaussian process on y = ln N over the node positions with a constant prior
  mean (the mean of the measured ln N) and a sum of two squared-exponential kernels:
  a *basin* term of length ``length_long`` (0.15 m, the width of the suite's wide minima) and a
  *well* term of length ``length_short`` (0.03 m, the narrowest well the project's fields use,
  ``global_width`` of the narrow-well scenarios). The well term keeps prior variance at every
  node more than a few centimetres from a measurement, so a 3 cm well cannot be smoothed away
  by the basin term (the failure of a GP with one fitted length scale). The prior variance of
  ln N is the sample variance of the measured ln N (at least ``min_prior_sd``² before five
  measurements), split ``well_fraction`` to the well term and the rest to the basin term.
* **Noise.** σ̂ = σ(1 + ε), ε ~ 𝒩(0, e²) with e = ``noise.estimator_noise`` (the estimator's
  measured relative error), so ln N = 2 ln σ̂ has noise variance ≈ (2e)² (plus a 10⁻⁴ floor).
  Revisiting a node measures nothing new, so the posterior at measured nodes stays uncertain
  under noise and the run ends at the measured node of lowest *posterior* mean, not of lowest
  measured N.
* **Acquisition.** For a candidate j, EI_N(j) = E[max(b − N_j, 0)], N_j = e^{Y_j} log-normal
  under the posterior, b the lowest posterior-mean N among measured nodes (the N the camera
  would end at now): the expected frames saved by measuring j. Its price is the energy of the
  detour, the way back included: ΔE(j) = E(c, j) + E(j, h) − E(c, h) with h the home node. The
  exchange rate between frames and joules is the marginal value of the energy left,
  λ = EI_max / E_left: spending all that is left on one move must buy at least the best single
  expected saving. The policy moves to argmax EI_N(j) − λ ΔE(j). Unlike EI / (E + 1 J), a
  tiny move scores its own (small) expected saving and cannot win on a small denominator.
* **Stop rule.** Stop (and go home) when no candidate is expected to save ``min_gain`` frames
  (0.05 N by default), or when the best score is not positive.
* **Safety.** Candidates come from the shared returnable set (:meth:`BasePolicy.explorable`),
  so every move keeps the way back to the best measured node; the final move to the
  lowest-posterior node is taken only if the best measured node stays reachable from it.

Cost: one Cholesky factorisation of the k × k measured covariance and one k × n triangular
solve per decision (k measured nodes, n nodes): about 10 ms at k = 100, n = 2 185.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.special import ndtr

from etsearch.search.policy import BasePolicy, Decision
from etsearch.search.returnability import returnable_mask

__all__ = ["SafeBoPolicy", "lognormal_ei"]

FloatArray = NDArray[np.float64]


def lognormal_ei(mu: FloatArray, var: FloatArray, best: float) -> FloatArray:
    """E[max(b − e^Y, 0)] for Y ~ 𝒩(μ, v): the expected improvement in N below ``best``.

    E = b Φ(α) − e^{μ + v/2} Φ(α − √v), α = (ln b − μ)/√v; for v = 0 it is max(b − e^μ, 0).

    Args:
        mu: Posterior means of ln N, shape (m,).
        var: Posterior variances of ln N >= 0, shape (m,).
        best: The incumbent b > 0, in units of N.

    Returns:
        Shape (m,), in units of N (frames), >= 0.
    """
    mu = np.asarray(mu, dtype=float)
    v = np.maximum(np.asarray(var, dtype=float), 0.0)
    sd = np.sqrt(v)
    out = np.maximum(best - np.exp(mu), 0.0)
    pos = sd > 1e-12
    if np.any(pos):
        alpha = (np.log(best) - mu[pos]) / sd[pos]
        val = best * ndtr(alpha) - np.exp(mu[pos] + 0.5 * v[pos]) * ndtr(alpha - sd[pos])
        out[pos] = np.maximum(val, 0.0)
    return out


@dataclass(kw_only=True)
class SafeBoPolicy(BasePolicy):
    """Energy-aware Bayesian optimisation inside the returnable set (see the module docstring).

    Args:
        length_short: Length of the well term, in [m].
        length_long: Length of the basin term, in [m].
        well_fraction: Share of the prior variance of ln N given to the well term, in (0, 1).
        min_prior_sd: Prior standard deviation of ln N before five measurements.
        min_gain: Stop when no candidate's expected saving reaches this, in units of N.
    """

    length_short: float = 0.03
    length_long: float = 0.15
    well_fraction: float = 0.3
    min_prior_sd: float = 0.5
    min_gain: float = 0.05
    _d2: FloatArray | None = field(default=None, repr=False, compare=False)
    _d2_nodes: list[int] = field(default_factory=list, repr=False, compare=False)

    def _sq_dists(self, nodes: list[int]) -> FloatArray:
        """Squared distances from every node to each of ``nodes``, shape (n, k), in [m²]."""
        if nodes[: len(self._d2_nodes)] != self._d2_nodes:
            self._d2, self._d2_nodes = None, []
        n, k = self.positions.shape[0], len(nodes)
        if self._d2 is None or self._d2.shape[1] < k:
            grown = np.empty((n, max(32, 2 * k)))
            if self._d2 is not None:
                grown[:, : len(self._d2_nodes)] = self._d2[:, : len(self._d2_nodes)]
            self._d2 = grown
        for node in nodes[len(self._d2_nodes) :]:
            diff = self.positions - self.positions[node]
            self._d2[:, len(self._d2_nodes)] = np.einsum("nd,nd->n", diff, diff)
            self._d2_nodes.append(node)
        return self._d2[:, :k]

    def _kernel(self, d2: FloatArray, s2: float) -> FloatArray:
        ws = self.well_fraction
        return s2 * (
            ws * np.exp(-0.5 * d2 / self.length_short**2)
            + (1.0 - ws) * np.exp(-0.5 * d2 / self.length_long**2)
        )

    def posterior(self) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and variance of ln N at every node, shape (n,) each.

        Raises:
            ArgumentError: Nothing explored (via :func:`best_measured` callers).
        """
        nodes = list(self.explored)
        y = np.log(np.fromiter(self.explored.values(), dtype=float))
        d2 = self._sq_dists(nodes)  # (n, k)
        prior_mean = float(y.mean())
        s2 = float(y.var()) if y.size >= 5 else self.min_prior_sd**2
        s2 = max(s2, 1e-6)
        noise = (2.0 * self.estimator_noise) ** 2 + 1e-4
        kxx = self._kernel(d2[nodes], s2) + noise * np.eye(len(nodes))
        chol = cho_factor(kxx, lower=True)
        kx = self._kernel(d2, s2)  # (n, k)
        mean = prior_mean + kx @ cho_solve(chol, y - prior_mean)
        v = solve_triangular(chol[0], kx.T, lower=True)  # (k, n)
        var = np.maximum(s2 - np.einsum("kn,kn->n", v, v), 0.0)
        return mean, var

    def surrogate(self) -> FloatArray | None:
        """The posterior mean of N at every node, exp(mean of ln N), shape (n,), or None."""
        if not self.explored:
            return None
        return np.exp(self.posterior()[0])

    def _incumbent(self, mean: FloatArray) -> int:
        """The measured node of lowest posterior mean (ties to the lower index)."""
        nodes = np.fromiter(self.explored, dtype=np.int64)
        order = np.lexsort((nodes, mean[nodes]))
        return int(nodes[order[0]])

    def decide(self, current: int, energy_left: float) -> Decision:
        """The candidate of largest EI_N − λ ΔE in the returnable set, or the way home."""
        mask, home, low = self.explorable(current, energy_left)
        mask[current] = False
        mask[np.fromiter(self.explored, dtype=np.int64)] = False
        cand = np.flatnonzero(mask)
        if cand.size == 0:
            return self.finish(current, energy_left)
        mean, var = self.posterior()
        best = float(np.exp(mean[self._incumbent(mean)]))
        ei = lognormal_ei(mean[cand], var[cand], best)
        if ei.max() < self.min_gain:
            return self.finish(current, energy_left)
        row = self.rows.row(current)
        back = self.rows.column(home)
        detour = np.maximum(row[cand] + back[cand] - back[current], 0.0)
        price = ei.max() / max(energy_left, 1e-9)
        score = ei - price * detour
        k = int(np.lexsort((cand, detour, -score))[0])
        if score[k] <= 0.0:
            return self.finish(current, energy_left)
        return Decision(
            next_node=int(cand[k]),
            value=float(np.exp(mean[cand[k]])),
            n_feasible=int(np.count_nonzero(row <= energy_left)),
            n_explorable=int(cand.size + 1),
            low_energy=low,
            exp_min=home,
        )

    def finish(self, current: int, energy_left: float) -> Decision:
        """End at the measured node of lowest posterior mean, or else at the best measured node.

        The lowest-posterior node is chosen only if the best measured node stays reachable
        from it with the energy left.
        """
        base = super().finish(current, energy_left)
        if not self.explored:
            return base
        mean, _ = self.posterior()
        target = self._incumbent(mean)
        home = self.home()
        row = self.rows.row(current)
        ok = returnable_mask(row[[target]], self.rows.column(home)[[target]], energy_left)[0]
        if target == home or not ok:
            return base
        return Decision(
            next_node=target,
            value=float(np.exp(mean[target])),
            n_feasible=base.n_feasible,
            n_explorable=base.n_explorable,
            low_energy=base.low_energy,
            exp_min=home,
        )
