"""The camera search as a Gymnasium environment: :class:`CameraSearchEnv`.

One episode is one run of the search loop (:class:`~etsearch.search.stepped.SteppedRun`): the
camera starts at a node drawn from the seed, measures N there and, by default, tours the initial
nodes of section 4.1; then every step is one move the agent chooses and the measurement at its
end. The loop's rules hold as for every policy: the moves allowed are those that keep the budget
(less the final observation) and the return rule, and the episode ends where a run ends (the
agent chose its current node, the stop rule, the budget overrun, ``policy.max_iterations``, or
nothing but staying is allowed), after the way home and the final observation.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from etsearch.choices import Backend, OffMaskAction, RewardName, StopReason
from etsearch.config.scenario import Scenario, load_scenario
from etsearch.errors import ArgumentError
from etsearch.search.setup import SearchSetup
from etsearch.search.stepped import SteppedRun
from etsearch.search.world import World

if TYPE_CHECKING:
    from etsearch.sim.backends import RunWorld

__all__ = ["ENV_ID", "MAX_N", "CameraSearchEnv"]

#: The id the environment is registered under (``gymnasium.make(ENV_ID, scenario=...)``).
ENV_ID = "etsearch/CameraSearch-v0"

#: The largest N the observation holds [frames] (a larger one is clipped to it).
MAX_N = 1e9

#: The largest seed a reset draws when none is given (the scenario's seed is >= 0).
_SEED_RANGE = 2**31 - 1


def _choice(kind: type[Any], value: Any, argument: str) -> Any:
    try:
        return kind(value)
    except ValueError:
        choices = ", ".join(m.value for m in kind)
        raise ArgumentError(f"{argument}={value!r}: choose one of {choices}") from None


class CameraSearchEnv(gym.Env[dict[str, Any], np.int64]):
    """The energy-aware camera search of a scenario, one move a step.

    Action: the index of the node to move to, ``Discrete(n)`` over the scenario's realistic
    nodes (their positions are ``observation["positions"]``); the current node means stop. The
    allowed moves are :meth:`action_masks` and ``info["action_mask"]``, shape (n,), bool (the
    convention of MaskablePPO); a move outside the mask is refused with an
    :class:`~etsearch.errors.ArgumentError`, or with ``off_mask="end"`` ends the episode as a
    stop would. It is never executed.

    Observation, a ``Dict``:

    - ``measured``: MultiBinary(n), 1 where N has been measured.
    - ``measured_N``: Box, shape (n,), the N measured at each node [frames], 0 where not yet
      (at most :data:`MAX_N`).
    - ``current``: Discrete(n), the node the camera is at.
    - ``energy_left_J``: Box, shape (1,), the budget left [J], in [−E_bound, E_bound] (below 0
      only where a simulated move cost more than its price).
    - ``positions``: Box, shape (n, 3), the nodes' positions [m] in the visual-system frame.
    - ``optical_axes``: Box, shape (n, 3), each node's optical axis, a unit vector in the same
      frame ((0, 0, −1) everywhere on the paper's grid; a pose grid's orientations otherwise).

    Reward (``reward``): ``best_reduction`` (default), how much the best measured N (of a node
    that may be final) fell in the step; ``final_regret``, 0 but at the last step, where it is
    minus the run's final regret (the final node's true N above the global minimum).

    Info at every step: ``action_mask``, ``energy_used_J``, ``energy_budget_J``,
    ``energy_left_J`` [J]; at the end also ``final_regret`` [frames], ``stop_reason`` and
    ``final_node``.

    Args:
        scenario: A bundled scenario's name, a scenario file, or a :class:`Scenario`.
        backend: ``analytic`` (default) or ``mujoco`` (simulated moves, rendered frames).
        overrides: ``section.field=value`` strings applied to a named or file scenario.
        reward: ``best_reduction`` or ``final_regret``.
        off_mask: ``raise`` (default) or ``end``.
        initial_tour: Whether each episode begins with the loop's tour of the initial nodes.
        cache_dir: Where the energy matrix and a rendered truth map may be cached.
        render_mode: Only None (the environment draws nothing itself).

    Raises:
        ArgumentError: An unknown ``backend``, ``reward`` or ``off_mask``, or a render mode.
        ScenarioError: The scenario cannot be loaded.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's attribute)

    def __init__(
        self,
        scenario: str | Path | Scenario = "paper_fig22",
        *,
        backend: Backend | str = Backend.ANALYTIC,
        overrides: tuple[str, ...] | list[str] = (),
        reward: RewardName | str = RewardName.BEST_REDUCTION,
        off_mask: OffMaskAction | str = OffMaskAction.RAISE,
        initial_tour: bool = True,
        cache_dir: str | Path | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ArgumentError(f"render_mode={render_mode!r}: the environment renders nothing")
        self.backend = _choice(Backend, backend, "backend")
        self.reward_name = _choice(RewardName, reward, "reward")
        self.off_mask = _choice(OffMaskAction, off_mask, "off_mask")
        if isinstance(scenario, Scenario):
            if overrides:
                raise ArgumentError("overrides apply to a scenario name or file, not a Scenario")
            self.scenario = scenario
        else:
            self.scenario = load_scenario(scenario, list(overrides))
        self.initial_tour = bool(initial_tour)
        self.cache_dir = cache_dir
        self.setup: SearchSetup = _setup(self.scenario, cache_dir)
        positions = self.setup.positions
        n = positions.shape[0]
        self._n = n
        self.action_space = spaces.Discrete(n)
        self._budget = float(self.scenario.energy.e_bound)
        self.observation_space = _observation_space(positions, self._budget)
        self._positions = positions.astype(np.float32)
        rotations = self.setup.nodes.realistic_rotations
        axes = np.tile([0.0, 0.0, -1.0], (n, 1)) if rotations is None else rotations[:, :, 0]
        self._axes = np.ascontiguousarray(axes, dtype=np.float32)
        self._run: SteppedRun | None = None
        self._closers: list[RunWorld] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start a run: the scenario with ``seed`` (drawn from the env's generator if None).

        The same seed gives the same start node, measurements and, for the same actions, the
        same episode.
        """
        super().reset(seed=seed)
        run_seed = seed if seed is not None else int(self.np_random.integers(_SEED_RANGE))
        scenario = self.scenario.model_copy(update={"seed": int(run_seed)})
        self._close_world()
        world, true_n = self._world(scenario)
        self._run = SteppedRun(
            scenario,
            setup=self.setup,
            world=world,
            true_n=true_n,
            initial_tour=self.initial_tour,
        )
        return self._observation(), self._info()

    def step(
        self, action: np.int64 | int
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Move to node ``action`` (its current node: stop) and measure there.

        Raises:
            ArgumentError: No episode is running (call :meth:`reset`), the action is not a
                node index, or (``off_mask="raise"``) the mask forbids it.
        """
        run = self._running()
        node = self._node(action)
        mask = run.allowed()
        refused = not mask[node]
        if refused:
            if self.off_mask == OffMaskAction.RAISE:
                raise ArgumentError(
                    f"action {node}: the move is not allowed (budget or return rule) from node "
                    f"{run.current}; allowed: {np.flatnonzero(mask).tolist()} "
                    "(env.action_masks())"
                )
            node = run.current  # refused: the episode ends as a stop
        best = run.best_n()
        stop = run.step(node)
        reward = self._reward(best, run)
        info = self._info()
        if refused:
            info["refused_action"] = int(self._node(action))
        truncated = stop is StopReason.MAX_ITERATIONS
        return self._observation(), reward, stop is not None and not truncated, truncated, info

    def action_masks(self) -> NDArray[np.bool_]:
        """The moves allowed now, shape (n,), bool (all False with no episode running)."""
        if self._run is None:
            return np.zeros(self._n, dtype=np.bool_)
        return self._run.allowed()

    def close(self) -> None:
        """Free the world of the last episode (the MuJoCo renderer)."""
        self._close_world()
        super().close()

    def _running(self) -> SteppedRun:
        if self._run is None or self._run.done:
            raise ArgumentError("no episode is running: call reset() first")
        return self._run

    def _node(self, action: np.int64 | int) -> int:
        n = self._n
        try:
            node = int(action)
        except (TypeError, ValueError):
            raise ArgumentError(f"action {action!r}: need a node index in [0, {n})") from None
        if not 0 <= node < n or node != action:
            raise ArgumentError(f"action {action!r}: need a node index in [0, {n})")
        return node

    def _reward(self, best_before: float, run: SteppedRun) -> float:
        if self.reward_name == RewardName.FINAL_REGRET:
            return -float(run.result.regret_N) if run.result is not None else 0.0
        return float(best_before - run.best_n())

    def _observation(self) -> dict[str, Any]:
        run = self._running_or_last()
        measured_n = run.measured_n()
        measured = np.isfinite(measured_n)
        return {
            "measured": measured.astype(np.int8),
            "measured_N": np.clip(np.where(measured, measured_n, 0.0), 0.0, MAX_N).astype(
                np.float32
            ),
            "current": np.int64(run.current),
            "energy_left_J": np.clip(
                np.array([run.energy_left_J], dtype=np.float32), -self._budget, self._budget
            ),
            "positions": self._positions.copy(),
            "optical_axes": self._axes.copy(),
        }

    def _info(self) -> dict[str, Any]:
        run = self._running_or_last()
        info: dict[str, Any] = {
            "action_mask": run.allowed(),
            "energy_used_J": run.energy_budget_J - run.energy_left_J,
            "energy_budget_J": run.energy_budget_J,
            "energy_left_J": run.energy_left_J,
        }
        if run.result is not None:
            info["final_regret"] = float(run.result.regret_N)
            info["stop_reason"] = str(run.result.stop_reason)
            info["final_node"] = int(run.result.final_node)
        return info

    def _running_or_last(self) -> SteppedRun:
        if self._run is None:
            raise ArgumentError("no episode has started: call reset() first")
        return self._run

    def _world(self, scenario: Scenario) -> tuple[World, NDArray[np.float64] | None]:
        """The world of one episode and its true N (None: the scenario's field)."""
        from etsearch.sim.backends import make_world

        run_world = make_world(scenario, self.setup, self.backend, cache_dir=self.cache_dir)
        self._closers.append(run_world)
        return run_world.world, run_world.true_n

    def _close_world(self) -> None:
        while self._closers:
            self._closers.pop().close()


def _setup(scenario: Scenario, cache_dir: str | Path | None) -> SearchSetup:
    from etsearch.search.loop import setup_search

    return setup_search(scenario, cache_dir=cache_dir)


def _observation_space(positions: NDArray[np.float64], budget: float) -> spaces.Dict:
    """The observation space over ``positions`` [m], shape (n, 3), and E_bound [J]."""
    n = positions.shape[0]
    low = np.floor(positions.min(axis=0) * 100.0) / 100.0 - 0.01
    high = np.ceil(positions.max(axis=0) * 100.0) / 100.0 + 0.01
    return spaces.Dict(
        {
            "measured": spaces.MultiBinary(n),
            "measured_N": spaces.Box(0.0, MAX_N, shape=(n,), dtype=np.float32),
            "current": spaces.Discrete(n),
            "energy_left_J": spaces.Box(-budget, budget, shape=(1,), dtype=np.float32),
            "positions": spaces.Box(
                np.broadcast_to(low, (n, 3)).astype(np.float32),
                np.broadcast_to(high, (n, 3)).astype(np.float32),
                dtype=np.float32,
            ),
            "optical_axes": spaces.Box(-1.0, 1.0, shape=(n, 3), dtype=np.float32),
        }
    )
