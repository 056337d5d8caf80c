"""One search run: the camera explores the node grid until it stops (section 3).

The loop: the camera starts at a node drawn from the seed and measures N there; it visits the
four initial nodes of section 4.1 (cheapest first, each only if the policy's explorable set
allows it, so under ``policy.return_reserve: always`` the tour is priced with its way back and
may be cut short); then the policy decides move after move until it chooses to stay
(converged), no other node is affordable, or the iteration cap is hit. Whatever stopped it, the
camera then moves home (the policy's :meth:`~etsearch.search.policy.BasePolicy.finish`, a
``"return"`` record) if it is not there. Every move's energy, the moves to the initial nodes
and the way home included, is debited from the budget, with standing still at its end for the
settle time and a frame (``energy.standstill``, part of the move's price). Last, the camera
holds still at the final node for its N frames, and that energy too is debited
(``final_observation_J``). So that it can always be paid, the policy decides with the budget
less the final observation at its home node, the best explored one
(:meth:`_Run.spendable`); a run that cannot get back there takes as many of its final node's
frames as the energy left pays (``final_frames``). With ``energy.accounting: paper`` both terms
are 0.

What a seed varies (each from its own stream of ``numpy.random.SeedSequence(seed)``): the start
node, the estimator noise on every measured N, the field jitter where the field asks for it,
and the draws of the ``sampled`` evaluation.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from etsearch.choices import StopReason
from etsearch.config.scenario import Scenario
from etsearch.dynamics.energy_rows import CorrectedRows, EnergyCorrection, EnergyRows
from etsearch.errors import Interrupted, PolicyError, SearchInterrupted
from etsearch.robot.configurations import wrist_flip_moves
from etsearch.search.baselines import scenario_policy
from etsearch.search.policy import BasePolicy
from etsearch.search.result import PathRecord, SearchResult
from etsearch.search.returnability import energy_slack
from etsearch.search.seeded import (
    analytic_world,
    check_field,
    draw_start_node,
    scenario_field,
    seed_streams,
    start_node,
)
from etsearch.search.setup import SearchSetup, frames_for, setup_search
from etsearch.search.stop_rule import StopRule
from etsearch.search.world import MoveOutcome, World

if TYPE_CHECKING:
    from etsearch.search.policy import BasePolicy, Decision

__all__ = [
    "PathRecord",
    "SearchObserver",
    "SearchResult",
    "SearchSetup",
    "analytic_world",
    "check_field",
    "run_search",
    "scenario_field",
    "scenario_policy",
    "setup_search",
    "start_node",
]

FloatArray = NDArray[np.float64]


class SearchObserver(Protocol):
    """Watches a run (a Rerun recording, a live plot); every method is called by :func:`run_search`.

    An observer must not change the run: it reads the setup, the world and the policy only.
    """

    def on_start(self, setup: SearchSetup, world: World, policy: BasePolicy) -> None:
        """Before the first measurement; the arm is at rest at the start node."""

    def on_visit(
        self,
        record: PathRecord,
        iteration: int,
        world: World,
        policy: BasePolicy,
        decision: Decision | None,
    ) -> None:
        """After a node is visited and measured (``decision`` is the one that chose it)."""

    def on_finish(self, result: SearchResult | None) -> None:
        """After the run; called also when the run raises (with ``result`` None)."""


def _nearest_distance(positions: FloatArray, explored: list[int], node: int) -> float:
    d = np.linalg.norm(positions[explored] - positions[node], axis=1)
    return float(d.min())


def run_search(
    scenario: Scenario,
    *,
    setup: SearchSetup | None = None,
    world: World | None = None,
    progress: Callable[[int, float], None] | None = None,
    observer: SearchObserver | None = None,
    true_n: ArrayLike | None = None,
    decision_timer: Callable[[float], None] | None = None,
) -> SearchResult:
    """Run one search.

    Args:
        scenario: The scenario (its seed drives every random draw).
        setup: A prepared :class:`SearchSetup` to reuse across seeds (same grid and energy).
        world: The world; an :class:`~etsearch.search.world.AnalyticWorld` from the scenario's noise
            field by default. The report's true N always comes from that field.
        progress: Called as ``progress(iterations, energy_left_J)`` after every move.
        observer: Told of the start, of every visit and of the end (see :class:`SearchObserver`).
        true_n: The true N at every realistic node, shape (n,), for the report (regret, global
            minimum); the scenario's noise field by default. ``etsearch truth`` makes one from
            rendered frames.
        decision_timer: Called with the wall time of every policy decision, in [s] (timings
            stay out of the result, which depends on the scenario and seed alone).

    Returns:
        The result.

    Raises:
        SearchInterrupted: Ctrl-C or SIGTERM (:class:`~etsearch.errors.Interrupted`) after the
            start node was measured; its ``result`` is the path so far.
    """
    try:
        result = _search(scenario, setup, world, progress, observer, true_n, decision_timer)
    except BaseException:
        if observer is not None:
            observer.on_finish(None)
        raise
    if observer is not None:
        observer.on_finish(result)
    return result


def _search(
    scenario: Scenario,
    setup: SearchSetup | None,
    world: World | None,
    progress: Callable[[int, float], None] | None,
    observer: SearchObserver | None,
    true_n: ArrayLike | None,
    decision_timer: Callable[[float], None] | None = None,
) -> SearchResult:
    setup = setup or setup_search(scenario)
    rng_start, rng_measure, _, rng_policy = seed_streams(scenario.seed)
    positions = setup.positions
    n = positions.shape[0]
    truth = analytic_world(scenario, setup)
    # the true N at every node, for the report
    truth_n = truth.true_n if true_n is None else np.asarray(true_n, dtype=float)
    if truth_n.shape != (n,):
        raise ValueError(f"true_n has shape {truth_n.shape}; expected ({n},), one per node")
    correction = EnergyCorrection() if scenario.energy.online_correction else None
    planner_rows = setup.rows if correction is None else CorrectedRows(setup.rows, correction)
    policy = scenario_policy(
        scenario, setup.coordinates, planner_rows, rng_policy, setup.frame_energies()
    )
    run = _Run(
        scenario,
        setup,
        truth if world is None else world,
        policy,
        rng_measure,
        progress,
        observer,
        start=draw_start_node(scenario, positions, rng_start),
        planner_rows=planner_rows,
        correction=correction,
        decision_timer=decision_timer,
    )
    try:
        run.start()
        if policy.uses_initial_tour:
            run.initial_tour()
        stop_reason = run.search()
        if stop_reason is not StopReason.BUDGET_OVERRUN:
            run.return_home()
        run.observe_final()
    except Interrupted as exc:
        if not run.path:
            raise
        raise SearchInterrupted(run.interrupted(truth_n), exc.signum) from None
    result = run.result(stop_reason, truth_n)
    frames = min(result.final_N, float(result.final_frames))  # N, or the frames it could pay
    final = run.world.observe_final(result.final_node, frames)  # None: not rendering
    if final is not None:
        result = dataclasses.replace(result, final_observation=final)
    return result


class _Run:
    """The state of one run while it goes: where the camera is, the energy left, the path.

    Args:
        scenario: The scenario.
        setup: Its search setup.
        world: The world the camera moves and measures in.
        policy: The policy (it keeps the explored nodes and their N).
        rng_measure: The stream of the measurements.
        progress: Called as ``progress(iterations, energy_left_J)`` after every move.
        observer: Told of the start and of every visit.
        start: The start node.
        planner_rows: The rows the policy prices moves with (corrected ones with
            ``energy.online_correction``); ``setup.rows`` by default.
        correction: The online correction the measured moves update, if any.
        decision_timer: Called with the wall time of every decision, in [s].
    """

    def __init__(
        self,
        scenario: Scenario,
        setup: SearchSetup,
        world: World,
        policy: BasePolicy,
        rng_measure: np.random.Generator,
        progress: Callable[[int, float], None] | None,
        observer: SearchObserver | None,
        *,
        start: int,
        planner_rows: EnergyRows | None = None,
        correction: EnergyCorrection | None = None,
        decision_timer: Callable[[float], None] | None = None,
    ) -> None:
        self.scenario = scenario
        self.planner_rows = setup.rows if planner_rows is None else planner_rows
        self.correction = correction
        self.setup = setup
        self.world = world
        self.policy = policy
        self.rng_measure = rng_measure
        self.progress = progress
        self.observer = observer
        self.budget = scenario.energy.e_bound
        self.energy = self.budget
        self.current = start
        self.path: list[PathRecord] = []
        self.initial_moves = 0
        self.iterations = 0
        self.distances: list[float] = []
        self.return_moves = 0
        self.decision_timer = decision_timer
        self.final_observation_J = 0.0
        self.final_frames = 0

    def spendable(self) -> float:
        """The energy left less the final observation at the policy's home node, in [J].

        What the policy may plan with: whatever it does, the camera can still take the final
        N frames at the best explored node (its N known, its holding power priced).
        """
        if not self.policy.explored:
            return self.energy
        home = self.policy.home()
        return self.energy - self.setup.observation_J(home, self.policy.explored[home])

    def observe_final(self) -> None:
        """Hold still at the final node for its ⌈N⌉ frames, or as many as the energy left pays.

        The policy kept back the observation at its home node; a run that ends elsewhere (it
        could not afford the way back) may need more frames than that, and takes what is left.
        """
        needed = frames_for(self.policy.explored[self.current])
        frame_J = self.setup.frame_J(self.current)
        if frame_J > 0.0:
            affordable = math.floor(max(self.energy, 0.0) / frame_J * (1.0 + 1e-12))
            self.final_frames = min(needed, affordable)
        else:
            self.final_frames = needed
        self.final_observation_J = self.final_frames * frame_J
        self.energy -= self.final_observation_J

    def start(self) -> None:
        """Put the camera at the start node and measure there."""
        self.world.begin(self.current)
        if self.observer is not None:
            self.observer.on_start(self.setup, self.world, self.policy)
        self._visit("start", None)

    def initial_tour(self) -> None:
        """Visit the initial nodes (section 4.1), cheapest first, each while it is allowed."""
        remaining = [int(i) for i in self.setup.initial if int(i) != self.current]
        while remaining:
            mask, _, _ = self.policy.explorable(self.current, self.spendable())
            allowed = [i for i in remaining if mask[i]]
            if not allowed:
                break
            row = self.setup.rows.row(self.current)
            nxt = min(allowed, key=lambda i: (row[i], i))
            remaining.remove(nxt)
            self.initial_moves += 1
            self._move(nxt, "initial", 0)
            if self.energy < 0.0:
                break

    def search(self) -> StopReason:
        """Let the policy decide move after move; the reason the search stopped."""
        for _ in range(self.scenario.policy.max_iterations):
            stop = self.step()
            if stop is not None:
                return stop
        return StopReason.MAX_ITERATIONS

    def step(self) -> StopReason | None:
        """One decision of the policy and its move; the reason to stop instead, or None."""
        if self.energy < 0.0:
            return StopReason.BUDGET_OVERRUN
        t0 = time.perf_counter()
        decision = self.policy.decide(self.current, self.spendable())
        worth = decision.next_node == self.current or self._worth_going_on()
        if self.decision_timer is not None:
            self.decision_timer(time.perf_counter() - t0)
        if not worth:
            return StopReason.NOT_WORTH_ENERGY
        if decision.measure_again:
            self._measure_again(decision)
            return None
        if decision.next_node == self.current:
            if decision.n_explorable <= 1:
                return StopReason.NO_AFFORDABLE_MOVE
            return StopReason.CONVERGED
        nxt = decision.next_node
        explored = list(self.policy.explored)
        self.distances.append(_nearest_distance(self.setup.coordinates, explored, nxt))
        self.iterations += 1
        self._move(nxt, "search", self.iterations, decision)
        return None

    def _measure_again(self, decision: Decision) -> None:
        """Stay and measure the current node once more, for one frame's holding energy."""
        node = self.current
        frame_J = self.setup.frame_J(node)
        if decision.next_node != node or node not in self.policy.explored:
            raise PolicyError(
                f"measure_again at node {decision.next_node} from node {node}: a policy may "
                "only measure again the explored node the camera is at"
            )
        if frame_J > self.spendable() + energy_slack(self.spendable()):
            raise PolicyError(
                f"measure_again at node {node}: one frame costs {frame_J:.4g} J, more than the "
                f"{self.spendable():.4g} J the policy may spend"
            )
        self.energy -= frame_J
        if not self._safe_to_remeasure(node):
            self.energy += frame_J
            raise PolicyError(
                f"measure_again at node {node}: a fresh N could make the runner-up the best "
                "node, and the energy left does not reach it with its final frames"
            )
        self._visit("remeasure", node, MoveOutcome(energy_J=frame_J), self.iterations, decision)

    def _worth_going_on(self) -> bool:
        """The stop rule: whether some move is expected to save frames worth its detour."""
        value = self.scenario.policy.frame_value_J
        if value is None:
            return True
        if value == "auto":
            value = self.setup.frame_J(self.policy.home())
        rule = StopRule(float(value))
        if not rule.enabled or float(value) <= 0.0:  # no frame energy to weigh: go on
            return True
        return rule.check(self.policy, self.current, self.spendable()).go_on

    def return_home(self) -> None:
        """After the search stopped: move to the policy's home node if not there and affordable.

        Under ``return_reserve: always`` home is always affordable; under the paper's rule it is
        the best explored *feasible* node, affordable by definition.
        """
        spendable = self.spendable()
        decision = self.policy.finish(self.current, spendable)
        target = decision.next_node
        if target == self.current or self.planner_rows.row(self.current)[target] > spendable:
            return
        self.return_moves += 1
        self._move(target, "return", self.iterations, decision)

    def _move(
        self, target: int, phase: str, iteration: int, decision: Decision | None = None
    ) -> None:
        """Move to ``target``, debit what the world says it cost, and visit it."""
        price = float(self.planner_rows.row(self.current)[target])  # before the move
        listed = float(self.setup.rows.row(self.current)[target])
        outcome = self.world.move(self.current, target)
        self.energy -= outcome.energy_J
        source, self.current = self.current, target
        error = None
        sim = outcome.measured
        if sim is not None and sim.energy_measured_J > 0.0:
            # the planner's price of the drives' part (its standby and standstill left out)
            theta = price / listed if listed > 0.0 else 1.0
            error = theta * sim.energy_model_J / sim.energy_measured_J - 1.0
            if self.correction is not None:
                self.correction.update(sim.energy_model_J, sim.energy_measured_J)
        self._visit(phase, source, outcome, iteration, decision, error)
        if self.progress is not None:
            self.progress(iteration, self.energy)

    def _visit(
        self,
        phase: str,
        source: int | None,
        outcome: MoveOutcome | None = None,
        iteration: int = 0,
        decision: Decision | None = None,
        model_error: float | None = None,
    ) -> None:
        """Measure at the current node and append its record.

        A node explored before is measured again only under ``policy.remeasure`` (the record
        then holds the new measurement, the policy the combined N), and not on the move home
        after the search: the final observation follows there.
        """
        node = self.current
        measured = self.policy.explored.get(node)
        measurement = None
        again = phase == "remeasure" or (
            self.scenario.policy.remeasure and source != node and phase != "return"
        )
        if measured is None or (again and self._safe_to_remeasure(node)):
            measurement = self.world.measure(node, self.rng_measure)
            if measured is None:
                self.policy.observe(node, measurement.N, fit=measurement.fit)
            else:
                self.policy.remeasured(node, measurement.N, fit=measurement.fit)
            measured = measurement.N
        p = self.setup.positions[node]
        axis = self.setup.optical_axis(node)
        sim = outcome.measured if outcome is not None else None
        model_cost = float(self.setup.rows.row(source)[node]) if source is not None else None
        move_J = float(outcome.energy_J) if outcome is not None else 0.0
        still_J = self.setup.arrival_J(node) if source is not None and source != node else 0.0
        if phase == "remeasure":
            still_J = move_J  # the frame it held still for
        q = self.setup.configurations
        flip = source is not None and bool(wrist_flip_moves(q[source], q[node]))
        before = self.path[-1] if self.path else None
        flips = (before.wrist_flip_moves if before else 0) + int(flip)
        flip_J = (before.wrist_flip_energy_J if before else 0.0) + (move_J if flip else 0.0)
        self.path.append(
            PathRecord(
                node,
                (float(p[0]), float(p[1]), float(p[2])),
                float(measured),
                float(self.energy),
                move_J,
                phase,
                energy_model_J=model_cost,
                energy_measured_J=sim.energy_measured_J if sim is not None else None,
                settling_s=sim.settling_s if sim is not None else None,
                tracking_error_rad=sim.tracking_error_rad if sim is not None else None,
                sigma_estimate=measurement.sigma_estimate if measurement is not None else None,
                sigma_true=measurement.sigma_true if measurement is not None else None,
                peak_current_A=tuple(float(i) for i in sim.peak_current_A) if sim else None,
                saturated_s=sim.saturated_s if sim is not None else None,
                energy_model_error=model_error,
                wrist_flip=flip,
                wrist_flip_moves=flips,
                orientation=self.setup.orientation_name(node),
                optical_axis=axis,
                wrist_flip_energy_J=flip_J,
                standstill_J=still_J,
                standstill_total_J=(before.standstill_total_J if before else 0.0) + still_J,
                measured=measurement is not None,
            )
        )
        if self.observer is not None:
            self.observer.on_visit(self.path[-1], iteration, self.world, self.policy, decision)

    def _safe_to_remeasure(self, node: int) -> bool:
        """Whether a fresh measurement of ``node`` keeps the way home, whatever it says.

        It may only change which node is best between ``node`` and the best of the others:
        when ``node`` is home, the runner-up must be reachable from here with its final frames
        paid (when it is not, the move's certificate already keeps the way to home).
        """
        policy = self.policy
        if node != policy.home():
            return True
        runner_up = policy.runner_up(node)
        if runner_up is None:
            return True
        cost = float(self.planner_rows.row(node)[runner_up])
        cost += self.setup.observation_J(runner_up, policy.explored[runner_up])
        return cost <= self.energy

    def _motion_s(self) -> float:
        """The model's duration of every move of the path, summed, in [s]."""
        visited = [rec.index for rec in self.path]
        moves = [(a, b) for a, b in itertools.pairwise(visited) if a != b]
        if not moves:
            return 0.0
        q = self.setup.configurations
        src, dst = (np.asarray(side, dtype=np.int64) for side in zip(*moves, strict=True))
        return float(self.setup.rows.model.energies(q[src], q[dst]).duration_s.sum())

    def interrupted(self, truth_n: FloatArray) -> SearchResult:
        """The path so far as a result (``stop_reason: interrupted``).

        It ends at the last measured node, without the way home or the final frames.
        """
        last = self.path[-1]
        self.current, self.energy = last.index, last.energy_left_J
        self.final_frames, self.final_observation_J = 0, 0.0
        return self.result(StopReason.INTERRUPTED, truth_n)

    def result(self, stop_reason: StopReason, truth_n: FloatArray) -> SearchResult:
        """The result of the run, scored against the true N at every node."""
        scenario, policy, current = self.scenario, self.policy, self.current
        pol = scenario.policy
        gmin_node = int(np.argmin(truth_n))
        gmin = float(truth_n.min())
        final_true = float(truth_n[current])
        fp = self.setup.positions[current]
        best_node = policy.home()
        tolerance = 1.0 + scenario.noise.global_min_tolerance
        motion = self._motion_s()
        return SearchResult(
            scenario=scenario.name,
            seed=scenario.seed,
            iterations=self.iterations,
            initial_moves=self.initial_moves,
            path=tuple(self.path),
            final_node=current,
            final_position=(float(fp[0]), float(fp[1]), float(fp[2])),
            final_N=float(policy.explored[current]),
            final_true_N=final_true,
            global_min_node=gmin_node,
            global_min_N=gmin,
            reached_global_min=bool(final_true <= gmin * tolerance),
            regret_N=final_true - gmin,
            energy_budget_J=float(self.budget),
            energy_used_J=float(self.budget - self.energy),
            avg_dis_new_m=float(np.mean(self.distances)) if self.distances else 0.0,
            stop_reason=stop_reason,
            best_explored_node=int(best_node),
            best_explored_N=float(policy.explored[best_node]),
            ended_at_best_explored=bool(best_node == current),
            explored_nodes=len(policy.explored),
            nodes=int(self.setup.positions.shape[0]),
            parameters={
                "policy": pol.name,
                "k_est": pol.k_est,
                "k_sd": pol.k_sd,
                "evaluation": pol.evaluation,
                "return_reserve": pol.return_reserve,
                "frame_value_J": None if pol.frame_value_J == math.inf else pol.frame_value_J,
                "e_bound_J": self.budget,
                "e_threshold_J": scenario.energy.e_threshold,
                "tau_delay_s": scenario.energy.tau_delay,
                "motor_model": scenario.energy.motor_model,
                "gravity": scenario.energy.gravity,
                "reference": scenario.energy.reference,
                "configuration": str(scenario.space.configuration),
                "accounting": str(scenario.energy.accounting),
                "bus": str(scenario.energy.bus),
                "gear_losses": scenario.energy.gear_losses,
                "standstill": scenario.energy.standstill,
                "initial_nodes": [int(i) for i in self.setup.initial],
                "online_correction": scenario.energy.online_correction,
                "energy_correction_scale": (
                    self.correction.scale if self.correction is not None else None
                ),
            },
            motion_s=motion,
            mean_power_W=float(self.budget - self.energy) / motion if motion > 0.0 else 0.0,
            preset=str(scenario.energy.motors.preset),
            return_moves=self.return_moves,
            unfit_nodes=tuple(int(i) for i in policy.explored if i in policy.unfit),
            wrist_flip_moves=self.path[-1].wrist_flip_moves if self.path else 0,
            wrist_flip_energy_J=self.path[-1].wrist_flip_energy_J if self.path else 0.0,
            standstill_J=self.path[-1].standstill_total_J if self.path else 0.0,
            final_observation_J=self.final_observation_J,
            final_frames=self.final_frames,
            stopped_early=stop_reason == StopReason.NOT_WORTH_ENERGY,
            energy_saved_J=(
                float(self.energy) if stop_reason == StopReason.NOT_WORTH_ENERGY else 0.0
            ),
            final_orientation=self.setup.orientation_name(current),
        )
