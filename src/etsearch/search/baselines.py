"""Baseline policies to compare the paper's algorithm with, under the same rules.

Every policy here derives from :class:`etsearch.search.policy.BasePolicy`: it sees the same things
as the paper's policy (node positions, energy rows, measured N), chooses only from the explorable
set of eqs. (8)–(13), so it never exceeds the budget and below E_T always keeps the way back to
the best explored feasible node, and it ends by returning there (:meth:`BasePolicy.finish`).

* ``random``: a uniformly random explorable unexplored node.
* ``greedy``: the paper's policy with K_sd = 0 (pure exploitation of eq. 4); see
  :func:`make_policy`.
* ``brute_force``: every node on one short tour (nearest neighbour, then 2-opt, on the energy
  metric), followed while the budget allows.
* ``gp_ei``: a Gaussian-process surrogate of N (scikit-learn's ``GaussianProcessRegressor``,
  Matérn 5/2 + white noise, hyperparameters fitted by marginal likelihood every 10 decisions,
  the posterior in between computed in numpy) and the expected
  improvement below the best measured N per joule of the detour (the way back included) plus
  the median move from the current node.
* ``safe_bo``: :class:`etsearch.search.safe_bo.SafeBoPolicy`, beyond the paper.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import cdist
from scipy.special import ndtr

from etsearch.choices import Evaluation, PolicyName, ReturnReserve
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.errors import ArgumentError
from etsearch.search.adaptive import AdaptivePaperPolicy
from etsearch.search.confirm import ConfirmingPaperPolicy
from etsearch.search.gp_factor import GrowingPosterior
from etsearch.search.policy import BasePolicy, Decision, PaperPolicy
from etsearch.search.pose_kernel import angle_correlation, split_coordinates
from etsearch.search.returnability import detour_energies
from etsearch.search.safe_bo import SafeBoPolicy
from etsearch.threads import limited_threads

if TYPE_CHECKING:
    from etsearch.config.scenario import Scenario

__all__ = [
    "POLICIES",
    "POLICY_NAMES",
    "BruteForcePolicy",
    "GpEiPolicy",
    "RandomPolicy",
    "SafeBoPolicy",
    "energy_tour",
    "make_policy",
    "matern52",
    "scenario_policy",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Every policy a scenario can name in ``policy.name``, the default first.
POLICY_NAMES: tuple[str, ...] = tuple(p.value for p in PolicyName)


def _decision(policy: BasePolicy, current: int, node: int, value: float, energy: float) -> Decision:
    mask, exp_min, low = policy.explorable(current, energy)
    row = policy.rows.row(current)
    return Decision(
        next_node=int(node),
        value=float(value),
        n_feasible=int(np.count_nonzero(row <= energy)),
        n_explorable=int(np.count_nonzero(mask)),
        low_energy=low,
        exp_min=exp_min,
    )


def _unexplored(policy: BasePolicy, mask: NDArray[np.bool_]) -> IntArray:
    cand = np.flatnonzero(mask)
    return cand[~np.isin(cand, np.fromiter(policy.explored, dtype=np.int64))]


@dataclass(kw_only=True)
class RandomPolicy(BasePolicy):
    """A uniformly random explorable node that has not been explored yet."""

    def decide(self, current: int, energy_left: float) -> Decision:
        """Pick at random; when nothing new is affordable, return to the best node."""
        mask, _, _ = self.explorable(current, energy_left)
        cand = _unexplored(self, mask)
        if cand.size == 0:
            return self.finish(current, energy_left)
        node = int(cand[self.rng.integers(cand.size)])
        return _decision(self, current, node, float("nan"), energy_left)


def energy_tour(
    cost: NDArray[np.float64], start: int, *, neighbours: int = 12, max_passes: int = 20
) -> IntArray:
    """A short tour over every node: nearest neighbour, then 2-opt, on an energy matrix.

    The matrix is asymmetric (E(i, j) ≠ E(j, i)); 2-opt reverses segments, so its moves are
    judged on the symmetric part (E + Eᵀ)/2, and each is kept only if the true (directed) tour
    energy falls. Candidate moves use each node's ``neighbours`` cheapest neighbours.

    Args:
        cost: E[i, j], shape (n, n), in [J]; inf where a move is impossible.
        start: The first node.
        neighbours: Candidate list size per node for 2-opt.
        max_passes: Cap on 2-opt passes.

    Returns:
        Node order, shape (n,), starting at ``start``.
    """
    c = np.asarray(cost, dtype=float)
    n = c.shape[0]
    sym = 0.5 * (c + c.T)
    finite = np.where(np.isfinite(sym), sym, 1e300)
    visited = np.zeros(n, dtype=bool)
    tour = [int(start)]
    visited[start] = True
    for _ in range(n - 1):
        row = np.where(visited, np.inf, finite[tour[-1]])
        nxt = int(np.argmin(row))
        tour.append(nxt)
        visited[nxt] = True
    order = np.asarray(tour, dtype=np.int64)

    def directed(o: IntArray) -> float:
        return float(np.sum(np.where(np.isfinite(c[o[:-1], o[1:]]), c[o[:-1], o[1:]], 1e300)))

    near = np.argsort(finite, axis=1)[:, 1 : neighbours + 1]
    best = directed(order)
    for _ in range(max_passes):
        improved = False
        pos = np.empty(n, dtype=np.int64)
        pos[order] = np.arange(n)
        for i in range(1, n - 1):
            a, b = order[i - 1], order[i]
            for cnode in near[a]:
                j = int(pos[cnode])
                if j <= i or j >= n - 1:
                    continue
                d = order[j + 1]
                delta = finite[a, cnode] + finite[b, d] - finite[a, b] - finite[cnode, d]
                if delta < -1e-9:
                    trial = order.copy()
                    trial[i : j + 1] = trial[i : j + 1][::-1]
                    value = directed(trial)
                    if value < best:
                        order, best, improved = trial, value, True
                        pos[order] = np.arange(n)
                        a, b = order[i - 1], order[i]
        if not improved:
            break
    return order


@dataclass(kw_only=True)
class BruteForcePolicy(BasePolicy):
    """Visit the nodes in the order of one short energy tour while the budget allows.

    The tour (:func:`energy_tour`) starts at the first node the policy observes. When the next
    node on it is not explorable (not affordable, or not with the way back below E_T), the
    policy returns to the best node seen and stops.
    """

    tour: IntArray | None = None
    _step: int = field(default=0, repr=False)

    def decide(self, current: int, energy_left: float) -> Decision:
        """The next unexplored node of the tour, or the way home."""
        if self.tour is None:
            n = self.rows.size
            cost = np.stack([self.rows.row(i) for i in range(n)])
            self.tour = energy_tour(cost, current)
        mask, _, _ = self.explorable(current, energy_left)
        while self._step < self.tour.size and int(self.tour[self._step]) in self.explored:
            self._step += 1
        if self._step >= self.tour.size or not mask[int(self.tour[self._step])]:
            return self.finish(current, energy_left)
        return _decision(self, current, int(self.tour[self._step]), float("nan"), energy_left)


def matern52(r: FloatArray, length: float) -> FloatArray:
    """Matérn ν = 5/2 correlation (1 + √5 r/ℓ + 5r²/(3ℓ²)) exp(−√5 r/ℓ); r in [m], same shape."""
    a = np.sqrt(5.0) * np.asarray(r, dtype=float) / length
    out: FloatArray = (1.0 + a + a * a / 3.0) * np.exp(-a)
    return out


@dataclass(kw_only=True)
class GpEiPolicy(BasePolicy):
    """Expected improvement per joule under a Gaussian-process surrogate of N.

    The GP is scikit-learn's ``GaussianProcessRegressor`` (Matérn ν = 5/2 times a constant
    plus white noise, ``normalize_y``). Its hyperparameters are fitted by scikit-learn
    (marginal likelihood, L-BFGS from ℓ = 0.1 m, c = 1, noise 10⁻²) at the
    first decision and every ``refit_every`` decisions. Every decision in between used to
    refit the GP with scikit-learn on the fixed kernel (0.6 s a decision); the same posterior
    is now computed in numpy and kept between decisions
    (:class:`~etsearch.search.gp_factor.GrowingPosterior`, one rank-one step per new
    measurement). On the values normalised to z = (N − mean)/sd the covariance is c R_ℓ + w I
    (R_ℓ the Matérn correlation of length ℓ, w the white noise); the predictive variance
    includes w, as scikit-learn's did. The decisions are those of the scikit-learn code up to
    rounding (tests/test_gp_ei.py).

    EI(j) = E[max(b − Z_j, 0)] with b the best measured N and Z_j the GP's posterior at node j;
    the policy takes the explorable unexplored node with the largest EI(j) / (ΔE(j) + E_med),
    where ΔE(j) = E(P_c, P_j) + E(P_j, P_h) − E(P_c, P_h) is the detour with the way back to the
    home node h and E_med the median energy of a move from c to an explorable node. Until issue
    15 the denominator was E(P_c, P_j) + 1 J, which rewarded tiny moves (180–200 of them on flat
    fields, up to 71 s a run); E_med bounds that. When the largest EI is below
    ``min_improvement`` (in units of N), it returns to the best node and stops.
    """

    min_improvement: float = 0.05
    refit_every: int = 10
    #: The chosen (ℓ [m], g, c), or None before the first fit.
    _kernel: tuple[float, float, float] | None = field(default=None, repr=False)
    _fits: int = field(default=0, repr=False)
    _gp: GrowingPosterior | None = field(default=None, repr=False, compare=False)
    _gp_for: tuple[float, float, float] | None = field(default=None, repr=False, compare=False)

    def _data(self) -> tuple[list[int], FloatArray]:
        return list(self.explored), np.fromiter(self.explored.values(), dtype=float)

    def _choose(self, nodes: list[int], y: FloatArray) -> tuple[float, float, float]:
        """(ℓ [m], g = w / c, c) fitted by scikit-learn's marginal likelihood (class docstring)."""
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        kernel = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
            length_scale=0.1, length_scale_bounds=(1e-2, 2.0), nu=2.5
        ) + WhiteKernel(1e-2, (1e-6, 1.0))
        gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, random_state=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gp.fit(split_coordinates(self.positions)[0][nodes], y)
        fitted = gp.kernel_
        c = float(fitted.k1.k1.constant_value)
        length = float(fitted.k1.k2.length_scale)
        w = float(fitted.k2.noise_level)
        return length, w / c, c

    def _fit(self) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and standard deviation of N at every node, shape (n,) each."""
        nodes, y = self._data()
        optimise = self._kernel is None or self._fits % self.refit_every == 0
        self._fits += 1
        if optimise:
            self._kernel = self._choose(nodes, y)
        return self._predict(nodes, y)

    def _predict(self, nodes: list[int], y: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self._kernel is None:
            raise ArgumentError("gp_ei has no fitted kernel yet")
        length, g, c = self._kernel
        pos, axes = split_coordinates(self.positions)
        gp = self._gp
        if gp is None or self._gp_for != self._kernel or nodes[: gp.size] != gp.nodes:
            # scikit-learn adds alpha = 1e-10 to the diagonal besides the white noise.
            gp = GrowingPosterior(self.positions.shape[0], c, c * g + 1e-10)
            k_all = c * matern52(cdist(pos, pos[nodes]), length) * angle_correlation(axes, nodes)
            gp.rebuild(nodes, y, k_all[nodes], k_all.T)
            self._gp, self._gp_for = gp, self._kernel
        else:
            for i in range(gp.size, len(nodes)):
                one = [nodes[i]]
                k = c * matern52(cdist(pos, pos[one]), length) * angle_correlation(axes, one)
                gp.append(nodes[i], float(y[i]), k[:, 0])
        sd = float(y.std())
        scale = sd if sd > 0.0 else 1.0
        mean, var = gp.posterior(float(y.mean()))
        # GrowingPosterior works in the units of z for the variance (its kernel is c R) and,
        # because the posterior mean is invariant to the kernel's scale, directly in N for
        # the mean. The predictive variance adds the white noise c g, as scikit-learn's did.
        return mean, scale * np.sqrt(var + c * g)

    def surrogate(self) -> FloatArray | None:
        """The GP's posterior mean of N at every node, shape (n,), or None before its first fit.

        Uses the last chosen hyperparameters without choosing them again and leaves the fit
        counter untouched.
        """
        if self._kernel is None or not self.explored:
            return None
        with limited_threads():
            return self._predict(*self._data())[0]

    def _measurements_changed(self) -> None:
        """A re-measured node changed its N: the kept posterior is rebuilt at the next call."""
        self._gp = None

    def expected_reduction(self, candidates: IntArray) -> FloatArray:
        """EI below the best measured N under the GP's last fit, in [frames].

        Before the first fit, the paper's estimate (:meth:`BasePolicy.expected_reduction`).
        """
        if self._kernel is None or not self.explored:
            return super().expected_reduction(candidates)
        with limited_threads():
            mean, sd_all = self._predict(*self._data())
        return np.asarray(np.maximum(self._ei(mean, sd_all, candidates)[1], 0.0), dtype=float)

    def _ei(
        self, mean: FloatArray, sd_all: FloatArray, cand: IntArray
    ) -> tuple[FloatArray, FloatArray]:
        """The posterior mean and the EI below the best measured N at ``cand``, shape (m,)."""
        mu, sd = mean[cand], np.maximum(sd_all[cand], 1e-12)
        best = min(self.final_candidates().values())
        z = (best - mu) / sd
        return mu, (best - mu) * ndtr(z) + sd * np.exp(-0.5 * z * z) / np.sqrt(2.0 * np.pi)

    def decide(self, current: int, energy_left: float) -> Decision:
        """The best EI per joule among explorable unexplored nodes, or the way home."""
        mask, home, _ = self.explorable(current, energy_left)
        cand = _unexplored(self, mask)
        if cand.size == 0:
            return self.finish(current, energy_left)
        with limited_threads():
            mean, sd_all = self._fit()
        mu, ei = self._ei(mean, sd_all, cand)
        if ei.max() < self.min_improvement:
            return self.finish(current, energy_left)
        row = self.rows.row(current)
        detour = detour_energies(row, self.rows.column(home), current, cand)
        score = ei / (detour + max(float(np.median(row[cand])), 1.0))
        k = int(np.lexsort((cand, -score))[0])
        return _decision(self, current, int(cand[k]), float(mu[k]), energy_left)


#: Builds a policy from the inputs every policy shares (``positions``, ``rows``,
#: ``e_threshold``, ``rng``) and the paper's tuning (K_est, K_sd, evaluation), which only the
#: paper's policy and ``greedy`` use.
PolicyFactory = Callable[[dict[str, Any], float, float, Evaluation], BasePolicy]

#: The policies by name (:class:`~etsearch.choices.PolicyName`).
POLICIES: dict[PolicyName, PolicyFactory] = {
    PolicyName.PAPER: lambda common, k_est, k_sd, evaluation: PaperPolicy(
        **common, k_est=k_est, k_sd=k_sd, evaluation=evaluation
    ),
    PolicyName.GREEDY: lambda common, k_est, k_sd, evaluation: PaperPolicy(
        **common, k_est=k_est, k_sd=0.0
    ),
    PolicyName.RANDOM: lambda common, *_: RandomPolicy(**common),
    PolicyName.BRUTE_FORCE: lambda common, *_: BruteForcePolicy(**common),
    PolicyName.GP_EI: lambda common, *_: GpEiPolicy(**common),
    PolicyName.SAFE_BO: lambda common, *_: SafeBoPolicy(**common),
    PolicyName.PAPER_ADAPTIVE: lambda common, k_est, k_sd, evaluation: AdaptivePaperPolicy(
        **common, k_est=k_est, k_sd=k_sd, evaluation=evaluation
    ),
    PolicyName.PAPER_CONFIRM: lambda common, k_est, k_sd, evaluation: ConfirmingPaperPolicy(
        **common, k_est=k_est, k_sd=k_sd, evaluation=evaluation
    ),
}


def make_policy(
    name: PolicyName | str,
    *,
    positions: FloatArray,
    rows: EnergyRows,
    e_threshold: float,
    rng: np.random.Generator,
    k_est: float = 5.0,
    k_sd: float = 50.0,
    evaluation: Evaluation = Evaluation.EXPECTED,
    return_reserve: ReturnReserve = ReturnReserve.ALWAYS,
    estimator_noise: float = 0.0,
    frame_energy_J: FloatArray | None = None,
) -> BasePolicy:
    """The policy called ``name``: a key of :data:`POLICIES`, or one from outside the package.

    Args:
        name: The policy's name (a plain string is checked here, the one place a caller's
            name is turned into a :class:`~etsearch.choices.PolicyName`); any other name is
            an installed entry point of ``etsearch.policies`` or a ``module:attribute``
            (:mod:`etsearch.search.external`, built from the inputs every policy shares).
        positions: Node positions, shape (n, 3), in [m].
        rows: Energy rows over the same nodes, in [J].
        e_threshold: E_T, in [J].
        rng: Generator of the policy's random draws.
        k_est: K_est of eq. (4) (``paper`` and ``greedy``).
        k_sd: K_sd of eq. (16), in [1/m] (``paper``; ``greedy`` uses 0).
        evaluation: ``expected`` or ``sampled`` (``paper``).
        return_reserve: ``always`` (default) or ``below_threshold`` (the paper's rule).
        estimator_noise: Relative standard deviation of one σ̂ (``safe_bo``'s noise model).
        frame_energy_J: One final frame's holding energy at every node, shape (n,), in [J]
            (:attr:`BasePolicy.frame_energy_J`); None where frames cost nothing.

    Raises:
        PolicyError: Unknown name, or a policy from outside that cannot be built.
    """
    common: dict[str, Any] = {
        "positions": positions,
        "rows": rows,
        "e_threshold": e_threshold,
        "rng": rng,
        "return_reserve": return_reserve,
        "estimator_noise": float(estimator_noise),
        "frame_energy_J": frame_energy_J,
    }
    try:
        key = PolicyName(name)
    except ValueError:
        from etsearch.search.external import build_external_policy

        return build_external_policy(name, common)  # an entry point or module:attribute
    return POLICIES[key](common, k_est, k_sd, evaluation)


def scenario_policy(
    scenario: Scenario,
    positions: FloatArray,
    rows: EnergyRows,
    rng: np.random.Generator,
    frame_energy_J: FloatArray | None = None,
) -> BasePolicy:
    """The scenario's policy (``policy.name`` with its settings) over ``positions`` [m].

    ``positions`` are the nodes' coordinates, shape (n, 3), or a pose grid's (n, 6) pose
    coordinates (:attr:`SearchSetup.coordinates`).

    ``rows`` are the planner's energy rows (:class:`~etsearch.dynamics.energy_rows.EnergyRows`
    or a corrected view); ``rng`` is the policy's own random stream; ``frame_energy_J`` one
    final frame's holding energy at every node, shape (n,), in [J]
    (:meth:`SearchSetup.frame_energies`).
    """
    pol = scenario.policy
    return make_policy(
        pol.name,
        positions=positions,
        rows=rows,
        e_threshold=scenario.energy.e_threshold,
        rng=rng,
        k_est=pol.k_est,
        k_sd=pol.k_sd,
        evaluation=pol.evaluation,
        return_reserve=pol.return_reserve,
        estimator_noise=scenario.noise.estimator_noise,
        frame_energy_J=frame_energy_J,
    )
