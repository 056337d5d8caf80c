"""The search loop driven one move at a time from outside: :class:`SteppedRun`.

An agent (a reinforcement-learning policy, a planner in another library) chooses every move; the
run is the one :func:`~etsearch.search.loop.run_search` makes, with the same start node, initial
tour, energy accounting, stop rule, way home and final observation. The agent's choices enter as
the decisions of a policy, :class:`ChosenMoves`, so the loop treats them as it treats every
policy's: a move is allowed only in the explorable set of
:meth:`~etsearch.search.policy.BasePolicy.explorable` under the budget less the final observation
(:meth:`allowed`), and choosing the current node stops the search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import StopReason
from etsearch.config.scenario import Scenario
from etsearch.dynamics.energy_rows import CorrectedRows, EnergyCorrection
from etsearch.errors import ArgumentError
from etsearch.search.loop import _Run, setup_search
from etsearch.search.policy import BasePolicy, Decision
from etsearch.search.result import SearchResult
from etsearch.search.seeded import analytic_world, draw_start_node, seed_streams
from etsearch.search.setup import SearchSetup
from etsearch.search.world import World

__all__ = ["ChosenMoves", "SteppedRun"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(kw_only=True)
class ChosenMoves(BasePolicy):
    """A policy whose next move is chosen from outside (:attr:`next_node`).

    Every other rule is :class:`~etsearch.search.policy.BasePolicy`'s: the explored map, the
    explorable set and the way home (:meth:`~etsearch.search.policy.BasePolicy.finish`).

    Attributes:
        next_node: The node the next decision chooses (the current node: stop).
    """

    next_node: int | None = None

    def decide(self, current: int, energy_left: float) -> Decision:
        """The chosen node, if the explorable set allows it.

        Raises:
            ArgumentError: No node was chosen, or the chosen one is not explorable.
        """
        mask, exp_min, low = self.explorable(current, energy_left)
        node = self.next_node
        if node is None or not 0 <= node < mask.size or not mask[node]:
            allowed = np.flatnonzero(mask).tolist()
            raise ArgumentError(
                f"move to node {node!r} is not allowed from node {current} with "
                f"{energy_left:.6g} J to spend; allowed: {allowed}"
            )
        row = self.rows.row(current)
        return Decision(
            next_node=int(node),
            value=float(self.explored.get(int(node), np.nan)),
            n_feasible=int(np.count_nonzero(row <= energy_left)),
            n_explorable=int(np.count_nonzero(mask)),
            low_energy=low,
            exp_min=exp_min,
        )


class SteppedRun:
    """One search run whose moves come from :meth:`step`.

    Building it starts the run: the camera measures N at the start node drawn from the
    scenario's seed and, with ``initial_tour``, visits the initial nodes of section 4.1 as the
    loop does. Then each :meth:`step` is one decision and its move; a step that ends the run
    (the current node chosen, the budget overrun, the stop rule, ``policy.max_iterations``, or
    no move left) also moves home and takes the final observation, and :attr:`result` is set.

    Args:
        scenario: The scenario (its seed draws the start node and the measurement noise).
        setup: Its search setup, to reuse across runs (built from the scenario by default).
        world: The world; the scenario's analytic world by default.
        true_n: The true N at every node, shape (n,), for the result; the field's by default.
        initial_tour: Whether the run begins with the loop's tour of the initial nodes.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        setup: SearchSetup | None = None,
        world: World | None = None,
        true_n: ArrayLike | None = None,
        initial_tour: bool = True,
    ) -> None:
        setup = setup or setup_search(scenario)
        rng_start, rng_measure, _, rng_policy = seed_streams(scenario.seed)
        n = setup.positions.shape[0]
        truth = analytic_world(scenario, setup)
        self.true_n = truth.true_n if true_n is None else np.asarray(true_n, dtype=float)
        if self.true_n.shape != (n,):
            raise ArgumentError(f"true_n has shape {self.true_n.shape}; expected ({n},)")
        correction = EnergyCorrection() if scenario.energy.online_correction else None
        rows = setup.rows if correction is None else CorrectedRows(setup.rows, correction)
        self.policy = ChosenMoves(
            positions=setup.coordinates,
            rows=rows,
            e_threshold=scenario.energy.e_threshold,
            rng=rng_policy,
            return_reserve=scenario.policy.return_reserve,
            estimator_noise=scenario.noise.estimator_noise,
            frame_energy_J=setup.frame_energies(),
        )
        start = draw_start_node(scenario, setup.positions, rng_start)
        self._run = _Run(
            scenario,
            setup,
            truth if world is None else world,
            self.policy,
            rng_measure,
            None,
            None,
            start=start,
            planner_rows=rows,
            correction=correction,
        )
        self.result: SearchResult | None = None
        self.stop_reason: StopReason | None = None
        self._run.start()
        if initial_tour:
            self._run.initial_tour()

    @property
    def current(self) -> int:
        """The node the camera is at."""
        return int(self._run.current)

    @property
    def energy_budget_J(self) -> float:
        """E_bound, in [J]."""
        return float(self._run.budget)

    @property
    def energy_left_J(self) -> float:
        """The budget less every move and (at the end) the final observation, in [J]."""
        return float(self._run.energy)

    @property
    def iterations(self) -> int:
        """The moves chosen through :meth:`step` so far (the initial tour not counted)."""
        return int(self._run.iterations)

    @property
    def done(self) -> bool:
        """Whether the run has ended (:attr:`result` is set)."""
        return self.result is not None

    def measured_n(self) -> FloatArray:
        """The measured N at every node, shape (n,), NaN where not measured yet."""
        out = np.full(self._run.setup.positions.shape[0], np.nan)
        for node, value in self.policy.explored.items():
            out[node] = value
        return out

    def best_n(self) -> float:
        """The best measured N of a node that may be final (the home node's N)."""
        return float(self.policy.explored[self.policy.home()])

    def allowed(self) -> BoolArray:
        """The moves the next step may choose, shape (n,): all False once the run has ended.

        The explorable set under the energy the loop lets a policy spend (the budget left less
        the final observation at home): every move in it keeps the budget and the return
        rule. The current node (stop) is always in it while the run goes on.
        """
        n = self._run.setup.positions.shape[0]
        if self.done:
            return np.zeros(n, dtype=bool)
        mask, _, _ = self.policy.explorable(self.current, self._run.spendable())
        mask = np.asarray(mask, dtype=bool).copy()
        mask[self.current] = True
        return mask

    def step(self, node: int) -> StopReason | None:
        """Move to ``node`` (the current node: stop) through the loop's rules.

        Returns:
            None while the run goes on, else why it ended (it has then moved home and taken
            the final observation; :attr:`result` is set).

        Raises:
            ArgumentError: The run has ended, or ``node`` is not in :meth:`allowed`.
        """
        if self.done:
            raise ArgumentError("the run has ended; start a new one")
        self.policy.next_node = int(node)
        stop = self._run.step()
        if stop is None and self._run.iterations >= self._run.scenario.policy.max_iterations:
            stop = StopReason.MAX_ITERATIONS
        if stop is None and np.count_nonzero(self.allowed()) <= 1:
            self.policy.next_node = self.current  # nothing but staying: the loop's stop
            stop = self._run.step()
        if stop is not None:
            self._finish(stop)
        return stop

    def _finish(self, stop: StopReason) -> None:
        """Move home (unless the budget is overrun), take the final observation, score."""
        if stop is not StopReason.BUDGET_OVERRUN:
            self._run.return_home()
        self._run.observe_final()
        self.stop_reason = stop
        self.result = self._run.result(stop, self.true_n)
