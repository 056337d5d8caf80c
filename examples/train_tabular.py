"""A short training loop: a tabular (bandit) agent learns where to look on the environment.

V[j] estimates the reward (the default, how much the best measured N falls) of measuring node
j; the agent moves ε-greedily among the allowed nodes it has not measured in this episode, and
stops when none is left. After training on seeds 0.., the greedy agent and a random one play the
same held-out seeds (other start nodes and measurement noise, the same field).

    python examples/train_tabular.py --episodes 30
"""

import argparse

import gymnasium as gym
import numpy as np

import etsearch.env  # noqa: F401 (registers etsearch/CameraSearch-v0)


def choose(value: np.ndarray, obs: dict, mask: np.ndarray, eps: float, rng) -> int:
    """ε-greedy over the allowed unmeasured nodes; the current node (stop) when none is left."""
    moves = np.flatnonzero(mask & (obs["measured"] == 0))
    if moves.size == 0:
        return int(obs["current"])
    if rng.random() < eps:
        return int(rng.choice(moves))
    return int(moves[np.argmax(value[moves])])


def episode(env, value, seed, eps, rng, alpha=0.2, learn=True) -> dict:
    """One episode; with ``learn``, the chosen node's value moves towards its reward."""
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        action = choose(value, obs, info["action_mask"], eps, rng)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if learn and not done:
            value[action] += alpha * (reward - value[action])
    return info


def main() -> None:
    """Train, then compare the trained agent with a random one on held-out seeds."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--test", type=int, default=5, help="held-out seeds")
    parser.add_argument("--grid", type=float, default=0.05, help="node spacing [m]")
    args = parser.parse_args()
    env = gym.make(
        "etsearch/CameraSearch-v0",
        scenario="paper_fig22",
        overrides=[f"space.grid_resolution={args.grid}"],
    )
    value = np.zeros(env.action_space.n)
    rng = np.random.default_rng(0)
    for k in range(args.episodes):
        episode(env, value, seed=k, eps=max(0.1, 1.0 - k / max(1, args.episodes - 1)), rng=rng)
    held_out = range(10_000, 10_000 + args.test)
    trained = [episode(env, value, s, 0.0, rng, learn=False) for s in held_out]
    random = [episode(env, value, s, 1.0, rng, learn=False) for s in held_out]
    for name, infos in (("tabular agent", trained), ("random agent", random)):
        regret = np.mean([i["final_regret"] for i in infos])
        energy = np.mean([i["energy_used_J"] for i in infos])
        print(f"{name}: mean final regret {regret:.3f} N, mean energy {energy:.0f} J")
    env.close()


if __name__ == "__main__":
    main()
