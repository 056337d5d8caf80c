"""The paper's camera-location search policy (sections 3 and 4.1–4.3).

The policy sees only what a real camera arm would: the node positions, the energy model (through
energy rows), and the N measured at the nodes it has visited. It never sees the noise field.

One decision, given the current node c and the energy left E:

1. Estimate N at every node by inverse-distance weighting of the explored nodes, eq. (4), with
   weights |P_i − P_x|^(−K_est) (erratum 10: a node at distance 0 of an explored node takes its
   value).
2. Feasible set, eq. (8): nodes j with E(P_c, P_j) ≤ E. If E > E_T the explorable set is the
   feasible set (9); otherwise, eqs. (10)–(13), it keeps the nodes j with
   E(P_c, P_j) + E(P_j, P_exp_min) ≤ E, where exp_min is the best explored feasible node.
3. Evaluate each explorable node with Z ~ 𝒩(μ, σ), μ = Ñ (15), σ = K_sd · ED_min (16), capped at
   c = N_exp_min (17): ``expected`` uses N̂ = E[min(Z, c)] in closed form (erratum 9) and
   ranks the nodes by the log of the expected improvement c − N̂
   (:mod:`etsearch.search.improvement`), since N̂ itself rounds to c in double precision far
   above the cap; ``expected_direct`` ranks by the rounded N̂; ``sampled`` draws Z once and caps
   it (a Thompson-style variant).
4. Choose the smallest N̂, eq. (20). Ties go to the smaller uncapped estimate μ (the measured
   N at explored nodes), then to the cheaper move, then to the lower node index. Because the cap
   makes every explored node worth N_exp_min, this tie-break is what brings a finishing search
   back to its best explored node, as section 1 promises ("the camera ends up at a suboptimal
   location among the locations already searched"). If the choice is the current node, the
   search stops (section 3).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import Evaluation, ReturnReserve
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.errors import ArgumentError
from etsearch.search.improvement import expected_capped, log_improvement
from etsearch.search.returnability import (
    best_measured,
    combined_n,
    energy_slack,
    returnable_mask,
)
from etsearch.search.setup import frames_for

__all__ = [
    "BasePolicy",
    "Decision",
    "PaperPolicy",
    "boundary_nodes",
    "expected_capped",
    "idw_estimate",
    "initial_nodes",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def idw_estimate(
    positions: ArrayLike,
    explored: ArrayLike,
    values: ArrayLike,
    k_est: float,
    targets: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Inverse-distance-weighted estimate of N, eq. (4).

    Computed in the log domain, so large exponents (K_est = 90) neither overflow nor underflow.

    Args:
        positions: Node positions, shape (n, 3), in [m].
        explored: Indices of explored nodes, shape (k,), k >= 1.
        values: N measured at the explored nodes, shape (k,).
        k_est: Exponent K_est > 0.
        targets: Indices of the nodes to estimate, shape (m,); all nodes by default.

    Returns:
        ``(estimate, nearest)``: Ñ at each target, shape (m,) (the measured value at explored
        nodes), and the distance from each target to its nearest explored node, shape (m,), [m].
    """
    p = np.asarray(positions, dtype=float)
    idx = np.asarray(explored, dtype=np.int64)
    vals = np.asarray(values, dtype=float)
    if idx.size == 0:
        raise ArgumentError("eq. (4) needs at least one explored node")
    pt = p if targets is None else p[np.asarray(targets, dtype=np.int64)]
    diff = pt[:, None, :] - p[idx][None, :, :]
    dist = np.sqrt(np.einsum("nkd,nkd->nk", diff, diff))
    nearest = dist.min(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        logw = -k_est * np.log(dist)
        logw -= logw.max(axis=1, keepdims=True)
    w = np.exp(logw)
    # At a zero distance logw is +inf; after the shift that entry is inf - inf = nan and every
    # other entry of the row is -inf, so the row weights only the coincident node (erratum 10).
    w = np.where(np.isnan(w), 1.0, w)
    return (w @ vals) / w.sum(axis=1), nearest


def boundary_nodes(lattice: ArrayLike) -> IntArray:
    """Indices of the nodes with at least one of their six lattice neighbours missing.

    Args:
        lattice: Integer lattice coordinates of the nodes, shape (n, 3).
    """
    lat = np.asarray(lattice, dtype=np.int64)
    present = {tuple(v) for v in lat}
    steps = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
    out = [
        i
        for i, v in enumerate(lat)
        if any((v[0] + a, v[1] + b, v[2] + c) not in present for a, b, c in steps)
    ]
    return np.asarray(out, dtype=np.int64)


def initial_nodes(
    positions: ArrayLike, boundary: ArrayLike, perpendicular_tolerance: float = 0.05
) -> IntArray:
    """The four initial nodes of section 4.1.

    The pair of boundary nodes farthest apart, then the farthest pair of boundary nodes whose
    connecting line is perpendicular to the first: |cos(angle)| ≤ ``perpendicular_tolerance``
    (0.05, within about 2.9° of 90°). If no pair qualifies, the tolerance doubles until one
    does. Ties go to the lowest indices.

    Args:
        positions: Node positions, shape (n, 3), in [m].
        boundary: Indices of the boundary nodes, shape (b,), b >= 2.
        perpendicular_tolerance: Largest |cos| between the two connecting lines.

    Returns:
        Node indices ``[a, b, c, d]`` (a, b the first pair), shape (4,); fewer when the nodes
        are too few.
    """
    p = np.asarray(positions, dtype=float)
    bnd = np.asarray(boundary, dtype=np.int64)
    if bnd.size < 2:
        return bnd.copy()
    pb = p[bnd]
    best, pair = -1.0, (0, 1)
    for i in range(bnd.size - 1):
        d = np.linalg.norm(pb[i + 1 :] - pb[i], axis=1)
        j = int(np.argmax(d))
        if d[j] > best:
            best, pair = float(d[j]), (i, i + 1 + j)
    a, b = pair
    axis = (pb[b] - pb[a]) / best
    tol = perpendicular_tolerance
    while tol <= 1.0:
        best2, pair2 = -1.0, None
        for i in range(bnd.size - 1):
            v = pb[i + 1 :] - pb[i]
            d = np.linalg.norm(v, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                cos = np.abs(v @ axis) / d
            ok = (cos <= tol) & (d > 0)
            ok[np.isin(np.arange(i + 1, bnd.size), (a, b))] = False
            if i in (a, b) or not ok.any():
                continue
            dd = np.where(ok, d, -1.0)
            j = int(np.argmax(dd))
            if dd[j] > best2:
                best2, pair2 = float(dd[j]), (i, i + 1 + j)
        if pair2 is not None:
            return bnd[[a, b, pair2[0], pair2[1]]]
        tol *= 2.0
    return bnd[[a, b]]


@dataclass(frozen=True)
class Decision:
    """One decision of the policy.

    Attributes:
        next_node: The chosen node (the current node means: stop).
        value: Its modified estimate N̂.
        n_feasible: Size of the feasible set (8).
        n_explorable: Size of the explorable set (9) or (12).
        low_energy: Whether E ≤ E_T (under ``below_threshold``: the return reserve applies).
        exp_min: The home node: the best explored feasible node (11) under
            ``below_threshold``, the best node measured so far under ``always``.
        measure_again: With ``next_node`` the current node: stay and measure it once more
            instead of stopping (one frame's holding energy, :attr:`BasePolicy.frame_energy_J`;
            the fresh measurement is combined by :meth:`BasePolicy.remeasured`).
    """

    next_node: int
    value: float
    n_feasible: int
    n_explorable: int
    low_energy: bool
    exp_min: int
    measure_again: bool = False


@dataclass(kw_only=True)
class BasePolicy(ABC):
    """What every policy shares: the explored map, the feasibility sets and the return rule.

    Every policy chooses only from the explorable set, so it never spends more than the budget.
    Under ``return_reserve = always`` (the default) the explorable set is the returnable set of
    :func:`~etsearch.search.returnability.returnable_mask`: at every energy level no move is
    taken from which the best node measured so far is out of reach. Under ``below_threshold``
    it is the paper's set, eqs. (8)–(13): the reserve only at or below E_T, to the best explored
    *feasible* node. When a policy has nothing better to do it returns home and stops
    (:meth:`finish`).

    Args:
        positions: Node positions, shape (n, 3), in [m].
        rows: Energy rows over the same nodes.
        e_threshold: E_T, in [J] (used by ``below_threshold`` only).
        rng: Generator for the policy's own random draws.
        return_reserve: ``always`` or ``below_threshold``.
        estimator_noise: Relative standard deviation of one σ̂ (``noise.estimator_noise``), what
            the project knows about its measurement error; policies with a noise model use it.
        frame_energy_J: Holding still for one frame of the final observation at every node,
            shape (n,), in [J]; None where frames cost nothing (``energy.accounting: paper``).
            The loop keeps the final observation at home out of the energy a policy is given;
            a policy that ends elsewhere pays the difference (:meth:`extra_observation_J`).
    """

    positions: FloatArray
    rows: EnergyRows
    e_threshold: float
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    explored: dict[int, float] = field(default_factory=dict)
    return_reserve: ReturnReserve = ReturnReserve.ALWAYS
    estimator_noise: float = 0.0
    frame_energy_J: FloatArray | None = None
    #: Measured nodes that may not be the final node (the marker cannot be found there); their
    #: N still informs every estimate.
    unfit: set[int] = field(default_factory=set)
    #: Every measurement of the nodes measured more than once (:meth:`remeasured`).
    _measured: dict[int, list[float]] = field(default_factory=dict, repr=False, compare=False)

    #: K_est and K_sd [1/m] of the paper's estimate (eqs. 4, 16) that judges the expected
    #: reduction of a policy without a model of its own (:meth:`expected_reduction`).
    judge_k_est: float = 5.0
    judge_k_sd: float = 50.0

    #: Whether the search loop visits the four initial nodes of section 4.1 before the first
    #: decision (the paper's protocol; ``safe_bo`` chooses its own first moves).
    uses_initial_tour: ClassVar[bool] = True

    def observe(self, node: int, n_measured: float, *, fit: bool = True) -> None:
        """Record the N measured at a node (a second call keeps the first; see :meth:`remeasured`).

        Args:
            node: The node.
            n_measured: Its N.
            fit: False when the node may not be the final node (the marker is not observable
                there). Its N is kept for the estimates; only the choice of home skips it.
        """
        node = int(node)
        if node in self.explored:
            return
        self.explored[node] = float(n_measured)
        if not fit:
            self.unfit.add(node)

    def remeasured(self, node: int, n_measured: float, *, fit: bool = True) -> float:
        """Combine a fresh measurement of an explored node with the earlier ones.

        The node's N becomes :func:`~etsearch.search.returnability.combined_n` of its
        measurements, (mean of √N_i)²: the N of the mean σ̂, whose relative error is 1/√k of
        one's. The node's fitness is the latest measurement's.

        Args:
            node: An explored node.
            n_measured: The new measurement's N.
            fit: As for :meth:`observe`.

        Returns:
            The node's combined N.
        """
        node = int(node)
        if node not in self.explored:
            self.observe(node, n_measured, fit=fit)
            return self.explored[node]
        values = self._measured.setdefault(node, [self.explored[node]])
        values.append(float(n_measured))
        self.explored[node] = combined_n(values)
        if fit:
            self.unfit.discard(node)
        else:
            self.unfit.add(node)
        self._measurements_changed()
        return self.explored[node]

    def measurements(self, node: int) -> int:
        """How many times ``node`` was measured (0 if never)."""
        node = int(node)
        if node not in self.explored:
            return 0
        return len(self._measured.get(node, ())) or 1

    def _measurements_changed(self) -> None:  # noqa: B027 (a hook: most policies keep nothing)
        """Called when an explored node's N changed: a policy drops what it derived from it."""

    def final_candidates(self) -> dict[int, float]:
        """The measured nodes that may be the final node (all of them when none may)."""
        if not self.unfit:
            return self.explored
        fit = {i: v for i, v in self.explored.items() if i not in self.unfit}
        return fit or self.explored

    def extra_observation_J(self, node: int) -> float:
        """The final observation at explored ``node`` less the one at home, in [J].

        The energy a policy decides with already keeps home's ⌈N⌉ frames back (the loop's
        ``spendable``); ending at another explored node costs its own frames instead, and
        under noise a node of lower posterior N may have the higher *measured* N, whose frames
        the run then takes. Negative where ``node`` needs fewer frames; 0 without frame energy.
        """
        if self.frame_energy_J is None:
            return 0.0
        home = self.home()
        f = self.frame_energy_J
        own = frames_for(self.explored[node]) * float(f[node])
        return own - frames_for(self.explored[home]) * float(f[home])

    def runner_up(self, node: int) -> int | None:
        """The best measured node other than ``node`` that may be final (None if there is none).

        Ties go to the lower index, as :meth:`home`'s do.
        """
        others = {i: n for i, n in self.final_candidates().items() if i != int(node)}
        if not others:
            return None
        return min(others, key=lambda i: (others[i], i))

    def home(self) -> int:
        """The best node measured so far that may be final (ties to the lower index)."""
        return best_measured(self.final_candidates())

    def explorable(self, current: int, energy_left: float) -> tuple[NDArray[np.bool_], int, bool]:
        """The explorable set: the returnable set (``always``) or eqs. (8)–(13).

        Returns:
            ``(mask, exp_min, low_energy)``: mask over nodes, shape (n,) (the current node is
            always in it: staying costs nothing); the home node; whether E ≤ E_T.
        """
        row = self.rows.row(current)
        low = energy_left <= self.e_threshold
        if self.return_reserve == ReturnReserve.ALWAYS:
            home = self.home()
            mask = returnable_mask(row, self.rows.column(home), energy_left)
            mask[current] = True
            return mask, home, low
        feasible = row <= energy_left
        feasible[current] = True  # staying costs nothing
        candidates = self.final_candidates()
        idx = np.fromiter(candidates, dtype=np.int64)
        vals = np.fromiter(candidates.values(), dtype=float)
        ok = feasible[idx]
        if not ok.any():  # no node that may be final is affordable: any explored one
            idx = np.fromiter(self.explored, dtype=np.int64)
            vals = np.fromiter(self.explored.values(), dtype=float)
            ok = feasible[idx]
        # Best explored feasible node; ties to the lower index.
        order = np.lexsort((idx[ok], vals[ok]))
        exp_min = int(idx[ok][order[0]])
        if not low:
            return feasible, exp_min, False
        back = self.rows.column(exp_min)
        # eq. (12), E_1 + E_2 <= E, with the reserve checks' slack (returnability.RTOL)
        reserve = row + back <= energy_left + energy_slack(energy_left)
        return feasible & reserve, exp_min, True

    def finish(self, current: int, energy_left: float) -> Decision:
        """Go home (:meth:`explorable`'s ``exp_min``), or stop if already there."""
        mask, exp_min, low = self.explorable(current, energy_left)
        row = self.rows.row(current)
        return Decision(
            next_node=exp_min,
            value=self.explored[exp_min],
            n_feasible=int(np.count_nonzero(row <= energy_left)),
            n_explorable=int(np.count_nonzero(mask)),
            low_energy=low,
            exp_min=exp_min,
        )

    def expected_reduction(self, candidates: NDArray[np.int64]) -> FloatArray:
        """The expected reduction of the final N from measuring each candidate, in [frames].

        EI below the best measured N that may be final (eq. 19's c − N̂), under the paper's
        estimate (eqs. 4 and 16) at :attr:`judge_k_est` and :attr:`judge_k_sd`; a policy with
        a model of its own overrides it (the stop rule, :mod:`etsearch.search.stop_rule`).

        Args:
            candidates: Unexplored node indices, shape (m,).

        Returns:
            EI ≥ 0, shape (m,).
        """
        return self._paper_reduction(candidates, self.judge_k_est, self.judge_k_sd)

    def _paper_reduction(
        self, candidates: NDArray[np.int64], k_est: float, k_sd: float
    ) -> FloatArray:
        idx = np.fromiter(self.explored, dtype=np.int64)
        vals = np.fromiter(self.explored.values(), dtype=float)
        est, nearest = idw_estimate(self.positions, idx, vals, k_est, targets=candidates)
        cap = min(self.final_candidates().values())
        return np.asarray(np.exp(log_improvement(est, k_sd * nearest, cap)), dtype=float)

    @abstractmethod
    def decide(self, current: int, energy_left: float) -> Decision:
        """Choose the next node from ``current`` with ``energy_left`` [J]; ``current`` = stop."""

    def surrogate(self) -> FloatArray | None:
        """The policy's current estimate of N at every node, shape (n,), or None.

        Read-only: it changes neither the explored map nor any random state, so an observer
        (a Rerun recording) may call it between decisions. None where the policy has no
        surrogate (``random``, ``brute_force``) or nothing is explored yet.
        """
        return None


@dataclass(kw_only=True)
class PaperPolicy(BasePolicy):
    """The paper's algorithm, eqs. (4)–(21).

    Args:
        positions: Node positions, shape (n, 3), in [m].
        rows: Energy rows over the same nodes.
        k_est: K_est of eq. (4).
        k_sd: K_sd of eq. (16), in [1/m] (0: the ``greedy`` baseline, pure exploitation).
        e_threshold: E_T, in [J].
        evaluation: ``"expected"`` (closed form) or ``"sampled"``.
        rng: Generator for the ``sampled`` evaluation.
    """

    k_est: float
    k_sd: float
    evaluation: Evaluation = Evaluation.EXPECTED
    _d2: list[FloatArray] = field(default_factory=list, repr=False, compare=False)
    _d2_nodes: list[int] = field(default_factory=list, repr=False, compare=False)

    def surrogate(self) -> FloatArray | None:
        """Ñ of eq. (4) at every node, shape (n,) (the measured N at explored nodes), or None.

        The same numbers as :func:`idw_estimate` over all nodes, computed for many calls: the
        log squared distances to each explored node are kept (one column per node, added as
        the map grows), and the weights are (d_j / d_min)^(−K_est), which neither overflow nor
        underflow to all zeros.
        """
        if not self.explored:
            return None
        nodes = list(self.explored)
        if nodes[: len(self._d2_nodes)] != self._d2_nodes:  # the map was replaced: start over
            self._d2.clear()
            self._d2_nodes.clear()
        n, k = self.positions.shape[0], len(nodes)
        if not self._d2 or self._d2[0].shape[1] < k:  # grow the column store by doubling
            grown = np.empty((n, max(16, 2 * k)))
            if self._d2:
                grown[:, : len(self._d2_nodes)] = self._d2[0][:, : len(self._d2_nodes)]
            self._d2[:] = [grown]
        store = self._d2[0]
        for node in nodes[len(self._d2_nodes) :]:
            diff = self.positions - self.positions[node]
            with np.errstate(divide="ignore"):  # log 0 = -inf at the node itself
                store[:, len(self._d2_nodes)] = np.log(np.einsum("nd,nd->n", diff, diff))
            self._d2_nodes.append(node)
        logd2 = store[:, :k]
        vals = np.fromiter(self.explored.values(), dtype=float)
        nearest = logd2.min(axis=1)
        with np.errstate(invalid="ignore"):  # rows of explored nodes: fixed below
            w = np.exp(-0.5 * self.k_est * (logd2 - nearest[:, None]))
            out: FloatArray = (w @ vals) / w.sum(axis=1)
        zero = np.isneginf(nearest)  # an explored node takes its own value (erratum 10)
        out[zero] = vals[logd2[zero].argmin(axis=1)]
        return out

    def expected_reduction(self, candidates: NDArray[np.int64]) -> FloatArray:
        """EI below the best measured N under this policy's own K_est and K_sd, in [frames]."""
        return self._paper_reduction(candidates, self.k_est, self.k_sd)

    def decide(self, current: int, energy_left: float) -> Decision:
        """Choose the next node from ``current`` with ``energy_left`` [J]."""
        mask, exp_min, low = self.explorable(current, energy_left)
        mask[current] = True
        idx = np.fromiter(self.explored, dtype=np.int64)
        vals = np.fromiter(self.explored.values(), dtype=float)
        cand = np.flatnonzero(mask)
        est, nearest = idw_estimate(self.positions, idx, vals, self.k_est, targets=cand)
        sigma = self.k_sd * nearest
        cap = self.explored[exp_min]
        if self.evaluation == Evaluation.SAMPLED:
            value = np.minimum(est + sigma * self.rng.standard_normal(est.shape), cap)
            rank = value
        else:
            value = expected_capped(est, sigma, cap)
            # N̂ = c − EI: ranked by −log EI, which keeps the order exact arithmetic gives
            # where c − EI rounds to c (``expected_direct`` ranks by the rounded N̂)
            rank = (
                value
                if self.evaluation == Evaluation.EXPECTED_DIRECT
                else -log_improvement(est, sigma, cap)
            )
        if self.unfit:
            # a node where the marker cannot be found is no place to stop: were it worth its
            # low N, the search would settle there and then go home to a worse node
            unfit = np.isin(cand, np.fromiter(self.unfit, dtype=np.int64))
            value[unfit] = np.inf
            rank[unfit] = np.inf
        row = self.rows.row(current)
        # Ties in N̂ (every explored node is worth at most the cap, eq. 17) go to the smaller
        # uncapped estimate, so a search that stops ends at its best explored node; then to
        # the cheaper move, then to the lower index.
        order = np.lexsort((cand, row[cand], est, rank))
        choice = int(order[0])
        return Decision(
            next_node=int(cand[choice]),
            value=float(value[choice]),
            n_feasible=int(np.count_nonzero(row <= energy_left)),
            n_explorable=int(cand.size),
            low_energy=low,
            exp_min=exp_min,
        )
