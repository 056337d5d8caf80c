"""A random agent on the Gymnasium environment: uniformly among the moves the mask allows.

python examples/random_agent.py --episodes 5
"""

import argparse

import gymnasium as gym
import numpy as np

import etsearch.env  # noqa: F401 (registers etsearch/CameraSearch-v0)


def play(env: gym.Env, seed: int, rng: np.random.Generator) -> dict:
    """One episode of masked random moves; its last info (final regret, energy used)."""
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        mask = info["action_mask"]
        moves = np.flatnonzero(mask & (np.arange(mask.size) != obs["current"]))
        action = int(rng.choice(moves)) if moves.size else int(obs["current"])
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info


def main() -> None:
    """Play a few episodes and print each one's outcome."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--grid", type=float, default=0.05, help="node spacing [m]")
    args = parser.parse_args()
    env = gym.make(
        "etsearch/CameraSearch-v0",
        scenario="paper_fig22",
        overrides=[f"space.grid_resolution={args.grid}"],
    )
    rng = np.random.default_rng(0)
    for seed in range(args.episodes):
        info = play(env, seed, rng)
        print(
            f"seed {seed}: final regret {info['final_regret']:.3f} N, "
            f"energy {info['energy_used_J']:.0f} of {info['energy_budget_J']:.0f} J, "
            f"{info['stop_reason']}"
        )
    env.close()


if __name__ == "__main__":
    main()
