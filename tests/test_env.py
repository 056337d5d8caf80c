"""The Gymnasium environment: the search loop's rules, one move a step.

Coarse grids (0.05 m) and the analytic world keep these fast; one small MuJoCo episode checks
the simulated backend through ``check_env``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from etsearch.choices import StopReason  # noqa: E402
from etsearch.config.scenario import Scenario, load_scenario  # noqa: E402
from etsearch.env import ENV_ID, CameraSearchEnv  # noqa: E402
from etsearch.errors import ArgumentError  # noqa: E402
from etsearch.search.loop import run_search, setup_search  # noqa: E402
from etsearch.search.stepped import SteppedRun  # noqa: E402

COARSE = ("space.grid_resolution=0.05",)


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("paper_fig22", list(COARSE))


@pytest.fixture(scope="module")
def env(scenario: Scenario) -> CameraSearchEnv:
    return CameraSearchEnv(scenario)


def _random_action(rng: np.random.Generator, mask: np.ndarray, current: int, stop_p: float) -> int:
    moves = np.flatnonzero(mask & (np.arange(mask.size) != current))
    if moves.size == 0 or rng.random() < stop_p:
        return current
    return int(rng.choice(moves))


def _episode(env: CameraSearchEnv, seed: int, action_seed: int) -> list[tuple]:
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    trace: list[tuple] = [(int(obs["current"]), obs["measured_N"].tolist(), info["energy_left_J"])]
    done = False
    while not done:
        action = _random_action(rng, info["action_mask"], int(obs["current"]), 0.02)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        trace.append((action, reward, obs["measured_N"].tolist(), info["energy_left_J"]))
    trace.append((info["final_regret"], info["stop_reason"], info["final_node"]))
    return trace


def test_check_env_on_the_analytic_world(env: CameraSearchEnv) -> None:
    check_env(env, skip_render_check=True)


def test_registered_and_made_by_name() -> None:
    made = gym.make(ENV_ID, scenario="paper_fig22", overrides=list(COARSE))
    assert isinstance(made.unwrapped, CameraSearchEnv)
    obs, info = made.reset(seed=0)
    assert made.observation_space.contains(obs)
    assert set(info) >= {"action_mask", "energy_used_J", "energy_budget_J", "energy_left_J"}
    made.close()


def test_the_same_seed_gives_the_same_episode(env: CameraSearchEnv) -> None:
    first = _episode(env, seed=4, action_seed=1)
    again = _episode(env, seed=4, action_seed=1)
    other = _episode(env, seed=5, action_seed=1)
    assert first == again
    assert first != other


def test_the_mask_keeps_the_budget_and_the_way_home(env: CameraSearchEnv) -> None:
    """1 000 random masked steps: no allowed move is unaffordable, every step keeps home in
    reach with its final frames, and every run ends at its best node within the budget."""
    rng = np.random.default_rng(7)
    steps, episodes, seed = 0, 0, 100
    while steps < 1000:
        _, info = env.reset(seed=seed)
        seed += 1
        done = False
        while not done:
            run = env._run
            assert run is not None
            mask = env.action_masks()
            np.testing.assert_array_equal(mask, info["action_mask"])
            spendable = run._run.spendable()
            row = run.policy.rows.row(run.current)
            allowed = np.flatnonzero(mask)
            assert run.current in allowed
            assert np.all(row[allowed] <= spendable * (1 + 1e-9) + 1e-9)
            action = _random_action(rng, mask, run.current, 0.01)
            _, _, terminated, truncated, info = env.step(action)
            steps += 1
            done = terminated or truncated
            assert info["energy_left_J"] >= 0.0
            assert info["energy_used_J"] == pytest.approx(
                info["energy_budget_J"] - info["energy_left_J"]
            )
            if not done:  # the way home and its final frames are still paid for
                home = run.policy.home()
                back = float(run.policy.rows.row(run.current)[home])
                assert back <= run._run.spendable() + 1e-6 * run.energy_budget_J
        episodes += 1
        assert run.result is not None
        assert run.result.ended_at_best_explored
        assert run.result.energy_used_J <= run.result.energy_budget_J
        assert run.result.final_frames >= np.ceil(run.result.final_N - 1e-9)
    assert episodes >= 3


def test_the_mask_keeps_the_papers_reserve_below_the_threshold() -> None:
    """Under ``return_reserve: below_threshold``, 300 random steps: at or below E_T every allowed
    move keeps the way back to the best explored feasible node (eq. 12)."""
    paper_rule = load_scenario("paper_fig22", [*COARSE, "policy.return_reserve=below_threshold"])
    env = CameraSearchEnv(paper_rule)
    rng = np.random.default_rng(11)
    steps, low_steps, seed = 0, 0, 0
    while steps < 300:
        _, info = env.reset(seed=seed)
        seed += 1
        done = False
        while not done:
            run = env._run
            assert run is not None
            spendable = run._run.spendable()
            rows = run.policy.rows
            row = rows.row(run.current)
            moves = np.flatnonzero(info["action_mask"])
            assert np.all(row[moves] <= spendable * (1 + 1e-9) + 1e-9)  # eq. (8)
            if spendable <= paper_rule.energy.e_threshold:
                low_steps += 1
                feasible = [i for i in run.policy.explored if row[i] <= spendable]
                exp_min = min(feasible, key=lambda i: (run.policy.explored[i], i))
                back = rows.column(exp_min)
                assert np.all(row[moves] + back[moves] <= spendable * (1 + 1e-9) + 1e-6)
            action = _random_action(rng, info["action_mask"], run.current, 0.01)
            _, _, terminated, truncated, info = env.step(action)
            steps += 1
            done = terminated or truncated
    assert low_steps > 20


def test_an_off_mask_action_is_refused_or_ends_the_episode(scenario: Scenario) -> None:
    tight = load_scenario("paper_fig22", [*COARSE, "energy.e_bound=1500"])
    env = CameraSearchEnv(tight)
    _, info = env.reset(seed=0)
    forbidden = np.flatnonzero(~info["action_mask"])
    assert forbidden.size > 0
    before = env._run.energy_left_J
    with pytest.raises(ArgumentError, match=rf"action {forbidden[0]}: .*not allowed"):
        env.step(int(forbidden[0]))
    assert env._run.energy_left_J == before and not env._run.done  # nothing was executed
    with pytest.raises(ArgumentError, match="node index"):
        env.step(env.action_space.n)
    ending = CameraSearchEnv(tight, off_mask="end")
    _, info = ending.reset(seed=0)
    current = ending._run.current
    _, _, terminated, _, info = ending.step(int(forbidden[0]))
    assert terminated and info["refused_action"] == int(forbidden[0])
    assert info["stop_reason"] in (StopReason.CONVERGED, StopReason.NO_AFFORDABLE_MOVE)
    assert forbidden[0] not in [r.index for r in ending._run.result.path]
    with pytest.raises(ArgumentError, match="reset"):
        ending.step(current)


def test_rewards(scenario: Scenario) -> None:
    dense = CameraSearchEnv(scenario)
    sparse = CameraSearchEnv(scenario, reward="final_regret")
    for env in (dense, sparse):
        rng = np.random.default_rng(3)
        obs, info = env.reset(seed=2)
        first_best = env._run.best_n()
        rewards, done = [], False
        while not done:
            obs, r, terminated, truncated, info = env.step(
                _random_action(rng, info["action_mask"], int(obs["current"]), 0.0)
            )
            rewards.append(r)
            done = terminated or truncated
        if env is dense:
            assert sum(rewards) == pytest.approx(first_best - env._run.best_n())
            assert max(rewards) > 0.0
        else:
            assert rewards[:-1] == [0.0] * (len(rewards) - 1)
            assert rewards[-1] == pytest.approx(-info["final_regret"])
    with pytest.raises(ArgumentError, match="reward='nope': choose one of best_reduction"):
        CameraSearchEnv(scenario, reward="nope")


def test_a_stepped_run_is_the_loop_run(scenario: Scenario) -> None:
    """Fed the moves the paper's policy chose, the stepped run is that run to the record."""
    setup = setup_search(scenario)
    for seed in (0, 1):
        sc = scenario.model_copy(update={"seed": seed})
        loop = run_search(sc, setup=setup)
        stepped = SteppedRun(sc, setup=setup)
        for record in loop.path:
            if record.phase == "search":
                assert stepped.step(record.index) is None or stepped.done
        if not stepped.done:
            stepped.step(stepped.current)
        assert stepped.result is not None
        mine = dataclasses.replace(stepped.result, parameters=loop.parameters)
        assert mine.to_dict() == loop.to_dict()


def test_vector_envs() -> None:
    kwargs = {"scenario": "paper_fig22", "overrides": list(COARSE)}
    for vec in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        envs = vec([lambda: CameraSearchEnv(**kwargs) for _ in range(2)])
        try:
            obs, info = envs.reset(seed=[1, 2])
            assert obs["measured_N"].shape == (2, envs.single_action_space.n)
            for _ in range(3):
                masks = info["action_mask"]
                # an ended episode's mask is empty: its next step is the autoreset's
                actions = np.array([int(np.flatnonzero(m)[-1]) if m.any() else 0 for m in masks])
                obs, _, _, _, info = envs.step(actions)
                assert info["energy_left_J"].shape == (2,)
                assert np.all(info["energy_left_J"] >= 0.0)
        finally:
            envs.close()


#: A small MuJoCo cell: five nodes, the Zed 2's smallest mode, the cheapest scene settings.
SMALL_MUJOCO = (
    "space.grid_resolution=0.1",
    "robot.resolution=[672, 376]",
    "scene.msaa_samples=0",
    "scene.shadow_size=256",
    "scene.floor_reflectance=0",
)


@pytest.mark.slow
def test_check_env_on_the_mujoco_world() -> None:
    coarse = load_scenario("paper_fig22", list(SMALL_MUJOCO))
    env = CameraSearchEnv(coarse, backend="mujoco", initial_tour=False)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_a_pose_grid_env_observes_each_nodes_optical_axis() -> None:
    poses = load_scenario(
        "paper_fig22", [*COARSE, "space.orientations=[down,tilt_20]", "space.grid_resolution=0.07"]
    )
    env = CameraSearchEnv(poses)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    axes = env.setup.nodes.realistic_rotations[:, :, 0]
    np.testing.assert_allclose(obs["optical_axes"], axes, atol=1e-6)
    assert len({tuple(np.round(a, 6)) for a in obs["optical_axes"]}) > 2
    down, _ = CameraSearchEnv(load_scenario("paper_fig22", list(COARSE))).reset(seed=1)
    assert np.all(down["optical_axes"] == np.array([0.0, 0.0, -1.0], dtype=np.float32))
