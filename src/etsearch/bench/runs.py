"""Benchmarks that print figures: ratios against a baseline measured in the same run."""

from __future__ import annotations

import itertools
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from etsearch.choices import Gravity, MotorModel, MotorPreset, PolicyName, Reference, StopReason
from etsearch.config.scenario import Scenario
from etsearch.dynamics.energy import EnergyBatch, EnergyModel
from etsearch.dynamics.energy_rows import EnergyRows
from etsearch.errors import ArgumentError
from etsearch.robot.space import camera_configurations

__all__ = ["EnergyBench", "SearchBench", "SimBench", "bench_energy", "bench_search", "bench_sim"]


@dataclass(frozen=True)
class EnergyBench:
    """The figures of ``etsearch bench energy`` (:func:`bench_energy` describes each).

    Times in [s], energies in [J]; ``ratio`` is ``row_s / floor_s``.
    """

    row_s: float
    floor_s: float
    ratio: float
    max_rel_error: float
    targets: int
    samples_per_move: int
    inverse_dynamics_samples: int
    time_scaled_moves: int
    median_move_J: float
    max_peak_current_ratio: float
    reference: Reference
    preset: MotorPreset
    threads: int
    reference_rate_hz: float
    reference_moves: int
    motor_model: MotorModel
    gravity: Gravity

    def to_dict(self) -> dict[str, Any]:
        """The figures as plain JSON, in the order above."""
        return asdict(self)


@dataclass(frozen=True)
class SearchBench:
    """The figures of ``etsearch bench search`` (:func:`bench_search` describes each).

    ``decision_ms`` in [ms], ``run_s`` in [s].
    """

    decision_ms: float
    run_s: float
    nodes: int
    explored: int
    run_iterations: int
    run_stop_reason: StopReason
    scenario: str
    policy: PolicyName | str

    def to_dict(self) -> dict[str, Any]:
        """The figures as plain JSON, in the order above."""
        return asdict(self)


@dataclass(frozen=True)
class SimBench:
    """The figures of ``etsearch bench sim`` (:func:`bench_sim` describes each).

    Times in [s] (``*_us`` in [µs]); the energy ratios are measured / model energy.
    """

    sim_move_s: float
    realtime_factor: float
    cpu_s: float
    wall_s: float
    moves: int
    timestep_s: float
    mj_step_us: float
    python_step_us: float
    python_step_ratio: float
    energy_ratio_median: float
    energy_ratio_min: float
    energy_ratio_max: float
    scenario: str

    def to_dict(self) -> dict[str, Any]:
        """The figures as plain JSON, in the order above."""
        return asdict(self)


def _median_time(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def bench_energy(
    scenario: Scenario,
    *,
    targets: int = 2000,
    repeats: int = 5,
    reference_moves: int = 24,
    reference_rate_hz: float = 10_000.0,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> EnergyBench:
    """Time one energy row on the scenario's grid and check its accuracy.

    ``progress(done, total)`` is called after each timed step: the warm-up row, each repeat of
    the row and of the floor, and each reference move.

    * ``row_s``: median wall time of one uncached row from a source node to ``targets`` nodes
      (the shared unit responses are warm, the row cache is cleared before each repeat);
    * ``floor_s``: median time of ``rneaInParallel`` alone on the same number of samples, in the
      same run;
    * ``ratio`` = ``row_s`` / ``floor_s``;
    * ``max_rel_error``: worst relative error of the row's energies against a dense uniform
      grid at ``reference_rate_hz`` on ``reference_moves`` moves spread over the row;
    * ``median_move_J``: median energy of the row's moves (moves of no length left out);
    * ``max_peak_current_ratio``: the largest peak motor current over its limit, across the
      row's moves and joints (0 for a preset with no current rating, such as Table A4).

    Returns:
        The figures and the settings they were measured with (``to_dict()`` is the JSON).

    Raises:
        ArgumentError: ``targets`` exceeds the number of realistic nodes of the grid.
    """
    nodes = scenario.nodes()
    q = camera_configurations(nodes.realistic_positions)
    count = min(targets, q.shape[0])
    if count < targets:
        raise ArgumentError(
            f"targets = {targets}: the scenario's grid has only {q.shape[0]} realistic nodes"
        )
    model = scenario.energy_model(threads=threads)
    source = int(np.argmin(np.linalg.norm(q - q.mean(axis=0), axis=1)))
    rows = EnergyRows(model, q[:count] if source < count else np.vstack([q[:count], q[source]]))
    src = source if source < count else count

    steps = 1 + 2 * repeats + min(reference_moves, count)
    done = [0]

    def step() -> None:
        done[0] += 1
        if progress is not None:
            progress(min(done[0], steps), steps)

    first = rows.row_batch(src)  # warms the shared unit responses (incl. time-scaled ones)
    step()

    def one_row() -> None:
        rows.clear()
        rows.row_batch(src)
        step()

    row_s = _median_time(one_row, repeats)
    taus, counts = np.unique(first.scale_s[first.duration_s > 0], return_counts=True)
    samples = int(
        sum(model.profile(float(t)).t.size * int(c) for t, c in zip(taus, counts, strict=True))
    )
    rng = np.random.default_rng(scenario.seed)
    qs = rng.uniform(-1.0, 1.0, size=(samples, 6))

    def floor() -> None:
        model.torques(qs, qs, qs)
        step()

    floor_s = _median_time(floor, repeats)
    moving = np.flatnonzero(first.duration_s > 0)
    picks = moving[np.linspace(0, moving.size - 1, min(reference_moves, moving.size)).astype(int)]
    errors = []
    for j in picks:
        ref = model.energy_reference(
            rows.configurations[src], rows.configurations[j], reference_rate_hz
        )
        errors.append(abs(first.drive_J[j] / ref - 1.0))
        step()
    if progress is not None:
        progress(steps, steps)
    return EnergyBench(
        row_s=row_s,
        floor_s=floor_s,
        ratio=row_s / floor_s,
        max_rel_error=float(max(errors)),
        targets=int(rows.size),
        samples_per_move=model.settings.samples,
        inverse_dynamics_samples=samples,
        time_scaled_moves=_time_scaled(model, first),
        median_move_J=float(np.median(first.energy_J[moving])),
        max_peak_current_ratio=float(first.current_ratio[moving].max()),
        reference=model.settings.reference,
        preset=scenario.energy.motors.preset,
        threads=model.threads_used,
        reference_rate_hz=reference_rate_hz,
        reference_moves=len(errors),
        motor_model=model.settings.motor_model,
        gravity=model.settings.gravity,
    )


def _time_scaled(model: EnergyModel, batch: EnergyBatch) -> int:
    """How many moves were slowed down for a limit.

    A raised τ_delay (delayed step), or a drive limit passed at the shortest duration (smooth).
    """
    if model.smooth:
        return int(np.count_nonzero(batch.exceeds_speed_limit))
    return int(np.count_nonzero(batch.scale_s != model.settings.tau_delay))


def bench_search(
    scenario: Scenario,
    *,
    explored: int = 50,
    decisions: int = 50,
    progress: Callable[[str, int, int], None] | None = None,
) -> SearchBench:
    """Time the policy and one whole run.

    ``progress(stage, done, total)`` reports the run (stage ``"run"``: the energy spent out of
    the budget, in whole percent) and the timed decisions (stage ``"decisions"``).

    * ``decision_ms``: median wall time of one ``decide`` of the scenario's policy
      (``policy.name``, the paper's by default) with ``explored`` explored nodes, its energy row
      and column already cached (the cost the policy itself adds);
    * ``run_s``: wall time of one ``run_search`` of the scenario from a cold start (node grid,
      configurations and every energy row it needs computed inside the timing; no disk cache).
    """
    from etsearch.search.loop import run_search, scenario_policy, setup_search

    def report(stage: str, done: int, total: int) -> None:
        if progress is not None:
            progress(stage, done, total)

    e_bound = max(float(scenario.energy.e_bound), 1e-12)

    def run_progress(_iteration: int, energy_left: float) -> None:
        spent = min(max(e_bound - energy_left, 0.0), e_bound)
        report("run", round(100.0 * spent / e_bound), 100)

    start = time.perf_counter()
    setup = setup_search(scenario)
    result = run_search(scenario, setup=setup, progress=run_progress)
    run_s = time.perf_counter() - start
    report("run", 100, 100)
    n = setup.positions.shape[0]
    rng = np.random.default_rng(scenario.seed)
    pol = scenario.policy
    policy = scenario_policy(
        scenario, setup.coordinates, setup.rows, np.random.default_rng(scenario.seed)
    )
    nodes = rng.choice(n, size=min(explored, n), replace=False)
    for node in nodes:
        policy.observe(int(node), float(rng.uniform(1.0, 60.0)))
    current = int(nodes[0])
    budget = float(scenario.energy.e_threshold) * 0.5  # below E_T: the column is needed too
    policy.decide(current, budget)  # fills the row and column caches
    times = []
    for done in range(1, decisions + 1):
        t0 = time.perf_counter()
        policy.decide(current, budget)
        times.append(time.perf_counter() - t0)
        report("decisions", done, decisions)
    return SearchBench(
        decision_ms=1000.0 * statistics.median(times),
        run_s=run_s,
        nodes=int(n),
        explored=len(nodes),
        run_iterations=result.iterations,
        run_stop_reason=result.stop_reason,
        scenario=scenario.name,
        policy=pol.name,
    )


def bench_sim(
    scenario: Scenario,
    *,
    moves: int = 20,
    progress: Callable[[int, int], None] | None = None,
) -> SimBench:
    """Time simulated moves of the camera arm in the MuJoCo cell.

    Moves go between nodes drawn from the scenario's seed (each starting where the last ended).
    The planner's energy rows of the moves are computed before the timing starts (they are the
    planner's cost, not the simulator's; ``bench energy`` times them). ``progress(done, total)``
    is called after each simulated move (a draw of the node the arm is at makes no move).

    * ``sim_move_s``: median wall time to simulate one move (dwell included), in [s];
    * ``realtime_factor``: simulated seconds per wall second over all moves;
    * ``cpu_s``: CPU time of this process over all moves, in [s] (beside ``wall_s``, their wall
      time: on a loaded machine the wall time is the larger);
    * ``mj_step_us``, ``python_step_us``: mean wall time per physics step inside
      ``mujoco.mj_step`` and in the rest of the step (the controller, the drives, the logs), in
      [µs], and ``python_step_ratio``, their ratio;
    * ``energy_ratio_median``, ``energy_ratio_min``, ``energy_ratio_max``: measured / model energy.
    """
    from etsearch.search.loop import analytic_world, setup_search
    from etsearch.sim.world import MujocoWorld

    setup = setup_search(scenario)
    world = MujocoWorld(
        scenario,
        setup.positions,
        setup.configurations,
        setup.rows,
        analytic_world(scenario, setup).field,
    )
    try:
        rng = np.random.default_rng(scenario.seed)
        nodes = rng.choice(setup.positions.shape[0], size=moves + 1, replace=True)
        pairs = [(int(a), int(b)) for a, b in itertools.pairwise(nodes) if a != b]
        for a, _ in pairs:
            setup.rows.row(a)  # the planner's rows, outside the timing
        world.begin(int(nodes[0]))
        walls, sims = [], []
        cpu0, wall0 = time.process_time(), time.perf_counter()
        for done, (a, b) in enumerate(pairs, start=1):
            t0 = time.perf_counter()
            world.move(a, b)
            walls.append(time.perf_counter() - t0)
            sims.append(world.moves[-1].sim_time_s)
            if progress is not None:
                progress(done, len(pairs))
        cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
        timing = world.sim.timing
    finally:
        world.close()
    ratios = np.array([m.energy_ratio for m in world.moves])
    steps = max(1, timing.steps)
    return SimBench(
        sim_move_s=statistics.median(walls),
        realtime_factor=float(sum(sims) / sum(walls)),
        cpu_s=cpu_s,
        wall_s=wall_s,
        moves=len(walls),
        timestep_s=scenario.simulation.timestep,
        mj_step_us=1e6 * timing.mj_step_s / steps,
        python_step_us=1e6 * timing.python_step_s / steps,
        python_step_ratio=timing.python_step_s / max(timing.mj_step_s, 1e-12),
        energy_ratio_median=float(np.median(ratios)),
        energy_ratio_min=float(ratios.min()),
        energy_ratio_max=float(ratios.max()),
        scenario=scenario.name,
    )
