"""``safe_bo``: energy-aware Bayesian optimisation inside the returnable set.

What it assumes is what the project knows, not what it fits on the fly:

* **Surrogate.** A Gaussian process on y = ln N over the node positions with a constant prior
  mean (the mean of the measured ln N) and a sum of two Matérn ν = 3/2 kernels (a squared
  exponential's ripples around a deep well made the posterior mean absurd a few nodes away):
  a *basin* term of length ``length_long`` (0.15 m, the width of the suite's wide minima) and a
  *well* term of length ``length_short`` (0.03 m, the narrowest well the project's fields use,
  ``global_width`` of the narrow-well scenarios). The well term keeps prior variance at every
  node more than a few centimetres from a measurement, so a 3 cm well cannot be smoothed away
  by the basin term (the failure of a GP with one fitted length scale). The lengths are fixed;
  only the prior variance s² of ln N and the share of it in the well term are chosen, by
  marginal likelihood over a small grid (s² in 10⁻³…10, share in {0.1, 0.3, 0.6, 0.9}),
  every ``refit_every`` decisions; before five measurements s = ``min_prior_sd`` and the share
  is ``well_fraction``. The well term's variance is at least ``well_sd``² (0.3 in ln N):
  wherever no measurement is within a few centimetres, a well 30 % deep stays possible.
* **Noise.** σ̂ = σ(1 + ε), ε ~ 𝒩(0, e²) with e = ``noise.estimator_noise`` (the estimator's
  measured relative error), so ln N = 2 ln σ̂ has noise variance ≈ (2e)².
  A floor of 10⁻³ keeps the factorisation well conditioned on dense grids.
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
* **Stop rule.** Stop (and go home) when the saving expected from the rest of the budget is
  below ``min_gain`` frames (0.05 N by default). The rest of the budget buys
  m = ⌊(E_left − E(c, h)) / E_med⌋ more moves at the median cost E_med of a move from here; the
  saving is E[max(b − min_j N_j, 0)] over the m candidates of largest EI_N, treated as
  independent (:func:`budget_gain`). Energy left at the end buys nothing, so many small
  chances of a deeper unseen well are worth the search while the budget lasts (the single
  largest EI_N, m = 1, stopped the paper's two-minimum field at its local minimum with half
  the budget left; ``budget_lookahead=False`` restores it).
* **No initial tour.** The four initial nodes of section 4.1 cost about 1 kJ under the irb4600
  drive train (half of a tight budget); ``safe_bo`` declines them and lets the acquisition
  spread its first measurements.
* **Safety.** Candidates come from the shared returnable set (:meth:`BasePolicy.explorable`),
  so every move keeps the way back to the best measured node; the final move to the
  lowest-posterior node is taken only if the best measured node stays reachable from it.

Cost: the posterior is kept between decisions (:class:`~etsearch.search.gp_factor.GrowingPosterior`)
and grown by one rank-one step, O(k n), per new measurement (k measured nodes, n nodes); the mean
and variance at every node cost one k × n product. A fresh factorisation, O(k² n), is needed only
when the marginal likelihood changes s² or the share; the likelihood reads at most ``ml_max``
(256) measurements, and beyond that many it is chosen again only when the count has doubled.
``bench policies`` reports the mean decision time (``decision_ms``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve
from scipy.spatial.distance import cdist
from scipy.special import log_ndtr, ndtr

from etsearch.search.gp_factor import GrowingPosterior
from etsearch.search.policy import BasePolicy, Decision
from etsearch.search.pose_kernel import angle_correlation, split_coordinates
from etsearch.search.returnability import detour_energies, returnable_mask
from etsearch.threads import limited_threads

__all__ = ["SafeBoPolicy", "budget_gain", "lognormal_ei"]

FloatArray = NDArray[np.float64]

#: The marginal-likelihood grid: prior variance of ln N, and its share in the well term.
_S2_GRID = tuple(float(v) for v in np.logspace(np.log10(0.02), 1.0, 8))
_SHARE_GRID = (0.1, 0.3, 0.6)


def _matern32(r: FloatArray, length: float) -> FloatArray:
    """Matérn ν = 3/2 correlation (1 + √3 r/ℓ) exp(−√3 r/ℓ) of distances r [m], same shape."""
    a = np.sqrt(3.0) * r / length
    out: FloatArray = (1.0 + a) * np.exp(-a)
    return out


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


def budget_gain(mu: FloatArray, var: FloatArray, best: float, points: int = 129) -> float:
    """E[max(b − min_j e^{Y_j}, 0)], Y_j ~ 𝒩(μ_j, v_j) independent: the gain of measuring all.

    E = ∫₀ᵇ P(min_j N_j < t) dt = ∫₀ᵇ (1 − Π_j (1 − Φ((ln t − μ_j)/√v_j))) dt, by the
    trapezoidal rule on ``points`` equally spaced t. For one node it is :func:`lognormal_ei`.
    Treating the nodes as independent overstates the gain of correlated neighbours, so a stop
    rule built on it stops later, never earlier, than the exact joint gain would.

    Args:
        mu: Posterior means of ln N, shape (m,), m >= 1.
        var: Posterior variances of ln N >= 0, shape (m,).
        best: The incumbent b > 0, in units of N.
        points: Quadrature points on [0, b], >= 3.

    Returns:
        The expected saving, in units of N (frames), >= 0.
    """
    mu = np.asarray(mu, dtype=float)
    sd = np.sqrt(np.maximum(np.asarray(var, dtype=float), 1e-24))
    t = np.linspace(0.0, best, points)[1:]  # P(min N < 0) = 0 at t = 0
    z = (np.log(t)[:, None] - mu[None, :]) / sd[None, :]
    # log P(N_j >= t) = log Φ(−z); their sum is log P(min_j N_j >= t).
    p_below = -np.expm1(log_ndtr(-z).sum(axis=1))
    f = np.concatenate([[0.0], p_below])
    return float(np.sum(0.5 * (f[1:] + f[:-1])) * (best / (points - 1)))


@dataclass(kw_only=True)
class SafeBoPolicy(BasePolicy):
    """Energy-aware Bayesian optimisation inside the returnable set (see the module docstring).

    Args:
        length_short: Length of the well term, in [m].
        length_long: Length of the basin term, in [m].
        well_fraction: Share of the prior variance of ln N in the well term before five
            measurements, in (0, 1).
        min_prior_sd: Prior standard deviation of ln N before five measurements.
        well_sd: Smallest prior standard deviation of the well term, in ln N: wherever no
            measurement is within a few centimetres, a well 30 % deep or more stays possible.
        min_gain: Stop when the expected saving is below this, in units of N.
        refit_every: Decisions between two marginal-likelihood choices of s² and the share.
        ml_max: Most measurements the marginal likelihood reads (evenly spread over the
            order of measurement); beyond ``ml_max`` measurements s² and the share are chosen
            again only when the count has doubled since the last choice.
        budget_lookahead: Stop rule: ``True`` weighs the saving expected from the measurements
            the energy left still buys (:func:`budget_gain`), ``False`` that of one
            measurement (the rule before this option).
    """

    uses_initial_tour: ClassVar[bool] = False

    length_short: float = 0.03
    length_long: float = 0.15
    well_fraction: float = 0.3
    min_prior_sd: float = 0.5
    well_sd: float = 0.3
    min_gain: float = 0.05
    refit_every: int = 10
    ml_max: int = 256
    budget_lookahead: bool = True
    _hyper: tuple[float, float] | None = field(default=None, repr=False, compare=False)
    _hyper_k: int = field(default=0, repr=False, compare=False)
    _decisions: int = field(default=0, repr=False, compare=False)
    _gp: GrowingPosterior | None = field(default=None, repr=False, compare=False)
    _gp_hyper: tuple[float, float] | None = field(default=None, repr=False, compare=False)
    _split: tuple[FloatArray, FloatArray | None] | None = field(
        default=None, repr=False, compare=False
    )

    def _parts(self) -> tuple[FloatArray, FloatArray | None]:
        """(positions, optical axes or None) of the coordinates (:mod:`.pose_kernel`)."""
        if self._split is None:
            self._split = split_coordinates(self.positions)
        return self._split

    def _sq_dists(self, nodes: list[int], targets: list[int] | None = None) -> FloatArray:
        """Squared distances between positions, from ``targets`` (all nodes) to ``nodes``, [m²].

        Returns:
            Shape (m, k): m targets (n by default), k = len(nodes).
        """
        pos, _ = self._parts()
        pt = pos if targets is None else pos[targets]
        return np.asarray(cdist(pt, pos[nodes], "sqeuclidean"), dtype=float)

    def _angles(self, nodes: list[int], targets: list[int] | None = None) -> FloatArray | float:
        """The product kernel's orientation factor, shape (m, k), or 1.0 without poses."""
        _, axes = self._parts()
        if axes is None:
            return 1.0
        return angle_correlation(axes, nodes, None if targets is None else axes[targets])

    def _well_var(self, s2: float, share: float) -> float:
        """Prior variance of the well term: share · s², at least ``well_sd``²."""
        return max(share * s2, self.well_sd**2)

    def _kernel(self, d2: FloatArray, s2: float, share: float) -> FloatArray:
        r = np.sqrt(d2)
        return self._well_var(s2, share) * _matern32(r, self.length_short) + (
            1.0 - share
        ) * s2 * _matern32(r, self.length_long)

    def _noise_var(self) -> float:
        """Noise variance of one measured ln N: (2 e)² plus a 10⁻³ floor."""
        return (2.0 * self.estimator_noise) ** 2 + 1e-3

    def _hyperparameters(self, nodes: list[int], y: FloatArray, refit: bool) -> tuple[float, float]:
        """(s², share) by marginal likelihood over the grid, or the defaults before five.

        At most ``ml_max`` measurements enter the likelihood; beyond that many a new choice is
        made only once the count has doubled since the last one.
        """
        if y.size < 5:
            return self.min_prior_sd**2, self.well_fraction
        if self._hyper is not None and (
            not refit or (y.size > self.ml_max and y.size < 2 * self._hyper_k)
        ):
            return self._hyper
        pick = np.arange(y.size)
        if y.size > self.ml_max:
            pick = np.unique(np.linspace(0, y.size - 1, self.ml_max).round().astype(np.int64))
        sub = [nodes[i] for i in pick]
        ys = y[pick]
        r = ys - ys.mean()
        dist = np.sqrt(self._sq_dists(sub, sub))
        ang = self._angles(sub, sub)
        short = _matern32(dist, self.length_short) * ang
        long = _matern32(dist, self.length_long) * ang
        eye = self._noise_var() * np.eye(ys.size)
        best, choice = np.inf, (self.min_prior_sd**2, self.well_fraction)
        for share in _SHARE_GRID:
            for s2 in _S2_GRID:
                k = self._well_var(s2, share) * short + (1.0 - share) * s2 * long
                chol = cho_factor(k + eye, lower=True)
                nll = 0.5 * r @ cho_solve(chol, r) + np.log(np.diag(chol[0])).sum()
                if nll < best - 1e-12:
                    best, choice = float(nll), (float(s2), float(share))
        self._hyper, self._hyper_k = choice, int(y.size)
        return choice

    def posterior(self, *, refit: bool = False) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and variance of ln N at every node, shape (n,) each.

        The factorisation is kept between calls (:class:`GrowingPosterior`) and grown by one
        rank-one step per new measurement; it is rebuilt only when s² or the share change.

        Args:
            refit: Choose s² and the share again by marginal likelihood (else the last choice).
        """
        nodes = list(self.explored)
        y = np.log(np.fromiter(self.explored.values(), dtype=float))
        prior_mean = float(y.mean())
        s2, share = self._hyperparameters(nodes, y, refit or self._hyper is None)
        gp = self._gp
        if gp is None or self._gp_hyper != (s2, share) or nodes[: gp.size] != gp.nodes:
            prior_var = self._well_var(s2, share) + (1.0 - share) * s2
            gp = GrowingPosterior(self.positions.shape[0], prior_var, self._noise_var())
            k_all = self._kernel(self._sq_dists(nodes), s2, share) * self._angles(nodes)  # (n, k)
            gp.rebuild(nodes, y, k_all[nodes], k_all.T)
            self._gp, self._gp_hyper = gp, (s2, share)
        else:
            for i in range(gp.size, len(nodes)):
                column = self._kernel(self._sq_dists([nodes[i]]), s2, share) * self._angles(
                    [nodes[i]]
                )
                gp.append(nodes[i], float(y[i]), column[:, 0])
        return gp.posterior(prior_mean)

    def surrogate(self) -> FloatArray | None:
        """The posterior mean of N at every node, exp(mean of ln N), shape (n,), or None."""
        if not self.explored:
            return None
        return np.exp(self.posterior()[0])

    def expected_reduction(self, candidates: NDArray[np.int64]) -> FloatArray:
        """EI of N below the incumbent under the log-normal posterior, in [frames]."""
        if not self.explored:
            return super().expected_reduction(candidates)
        with limited_threads():
            mean, var = self.posterior()
        best = float(np.exp(mean[self._incumbent(mean)]))
        return np.asarray(lognormal_ei(mean[candidates], var[candidates], best), dtype=float)

    def _measurements_changed(self) -> None:
        """A re-measured node changed its N: the kept posterior is rebuilt at the next call."""
        self._gp = None

    def _incumbent(self, mean: FloatArray) -> int:
        """The measured node of lowest posterior mean that may be final (ties: lower index)."""
        nodes = np.fromiter(self.final_candidates(), dtype=np.int64)
        order = np.lexsort((nodes, mean[nodes]))
        return int(nodes[order[0]])

    def decide(self, current: int, energy_left: float) -> Decision:
        """The candidate of largest EI_N − λ ΔE in the returnable set, or the way home."""
        # the k × n solves are small: on a loaded two-core machine OpenBLAS's second thread made
        # one decision 30 times slower (600 ms instead of 20 ms at k = 150, n = 2 185)
        with limited_threads():
            return self._decide(current, energy_left)

    def _decide(self, current: int, energy_left: float) -> Decision:
        mask, home, low = self.explorable(current, energy_left)
        mask[current] = False
        mask[np.fromiter(self.explored, dtype=np.int64)] = False
        cand = np.flatnonzero(mask)
        if cand.size == 0:
            return self.finish(current, energy_left)
        refit = self._decisions % self.refit_every == 0
        self._decisions += 1
        mean, var = self.posterior(refit=refit)
        best = float(np.exp(mean[self._incumbent(mean)]))
        ei = lognormal_ei(mean[cand], var[cand], best)
        row = self.rows.row(current)
        back = self.rows.column(home)
        if (
            self._expected_gain(
                ei, mean[cand], var[cand], best, row[cand], energy_left - back[current]
            )
            < self.min_gain
        ):
            return self.finish(current, energy_left)
        detour = detour_energies(row, back, current, cand)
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

    def _expected_gain(
        self,
        ei: FloatArray,
        mean: FloatArray,
        var: FloatArray,
        best: float,
        moves: FloatArray,
        spare: float,
    ) -> float:
        """The saving the stop rule weighs, in units of N.

        Without ``budget_lookahead`` the largest single EI_N. With it, the joint gain
        (:func:`budget_gain`) of the m candidates of largest EI_N, m the number of moves the
        energy beyond the way home still buys at the median cost of a move from here.

        Args:
            ei: EI_N of the candidates, shape (c,).
            mean: Posterior means of ln N at the candidates, shape (c,).
            var: Posterior variances of ln N at the candidates, shape (c,).
            best: The incumbent, in units of N.
            moves: Energy of the move from the current node to each candidate, shape (c,), [J].
            spare: Energy left beyond the way home from the current node, in [J].
        """
        top = float(ei.max())
        if not self.budget_lookahead or top >= self.min_gain:
            return top
        step = max(float(np.median(moves)), 1e-9)
        m = int(np.clip(spare // step, 1, ei.size))
        if m == 1:
            return top
        order = np.argsort(-ei, kind="stable")[:m]
        return max(top, budget_gain(mean[order], var[order], best))

    def finish(self, current: int, energy_left: float) -> Decision:
        """End at the measured node of lowest posterior mean, or else at the best measured node.

        The lowest-posterior node is chosen only if the best measured node stays reachable
        from it with the energy left after its own final frames: the energy this policy is
        given keeps home's frames back, and under noise the target's measured N, whose frames
        the run takes there, may be the higher (:meth:`BasePolicy.extra_observation_J`).
        """
        base = super().finish(current, energy_left)
        if not self.explored:
            return base
        with limited_threads():
            mean, _ = self.posterior()
        target = self._incumbent(mean)
        home = self.home()
        row = self.rows.row(current)
        if target == home:
            return base
        budget = energy_left - max(self.extra_observation_J(target), 0.0)
        ok = returnable_mask(row[[target]], self.rows.column(home)[[target]], budget)[0]
        if not ok:
            return base
        return Decision(
            next_node=target,
            value=float(np.exp(mean[target])),
            n_feasible=base.n_feasible,
            n_explorable=base.n_explorable,
            low_energy=base.low_energy,
            exp_min=home,
        )
