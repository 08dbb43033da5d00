"""Train the learned baseline `sb3-dqn` for one env, on the env's own default observation and
action, seed 0:

- highway-fast-v0: highway-env's own stable-baselines3 recipe (its `scripts/sb3_highway_dqn.py`:
  DQN, MlpPolicy with two layers of 256, learning rate 5e-4, buffer 15,000, learning starts 200,
  batch 32, gamma 0.8, one gradient step per env step, target update every 50, 2e4 steps);
- intersection-v0 (its default discrete set-up: 15 cars x 7 features, target speeds 0 / 4.5 /
  9 m/s, 1 Hz): the same recipe with rl-agents' intersection DQN's discount, batch and
  exploration (`configs/IntersectionEnv/agents/DQNAgent`: gamma 0.95, batch 64, epsilon from 1 to
  0.05 over 15,000 steps), an MlpPolicy in place of its ego-attention network, 2e4 steps.

Writes the Q-network's weights and a few recorded observations with the actions the torch
policy took (the numpy forward pass is tested against them) to apf_highway/learned/<file>.npz,
and prints the training's last episode returns and lengths.

    pip install '.[rl]'
    python experiments/training/train_dqn.py --env highway-fast-v0|intersection-v0 [--steps N]
"""

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np

LEARNED = Path(__file__).resolve().parents[2] / "apf_highway" / "learned"
HIGHWAY = {"policy_kwargs": {"net_arch": [256, 256]}, "learning_rate": 5e-4,
           "buffer_size": 15_000, "learning_starts": 200, "batch_size": 32, "gamma": 0.8,
           "train_freq": 1, "gradient_steps": 1, "target_update_interval": 50}
RECIPES = {
    "highway-fast-v0": ("highway_fast_dqn.npz", 20_000, HIGHWAY),
    "intersection-v0": ("intersection_dqn.npz", 20_000,
                        {**HIGHWAY, "gamma": 0.95, "batch_size": 64,
                         "exploration_fraction": 0.5, "exploration_final_eps": 0.05}),
}
"""env id -> (weights file, training steps, DQN keyword arguments)."""
REFERENCE_SEEDS = range(0, 5)
"""Tuning seeds whose observations (with the torch policy's actions) are stored for the test."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=sorted(RECIPES), default="highway-fast-v0")
    parser.add_argument("--steps", type=int, help="training steps (default: the recipe's)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    try:
        import torch
        from stable_baselines3 import DQN
        from stable_baselines3.common.monitor import Monitor
    except ImportError:
        print("train_dqn: needs torch and stable-baselines3: pip install '.[rl]'",
              file=sys.stderr)
        return 2
    name, default_steps, kwargs = RECIPES[args.env]
    steps = args.steps or default_steps
    if kwargs.get("exploration_fraction"):
        kwargs = {**kwargs, "exploration_fraction": min(1.0, 15_000 / steps)}
    torch.set_num_threads(1)
    env = Monitor(gym.make(args.env))
    model = DQN("MlpPolicy", env, seed=args.seed, verbose=0, **kwargs)
    start = time.monotonic()
    model.learn(steps)
    returns, lengths = env.get_episode_rewards(), env.get_episode_lengths()
    print(f"{args.env}: {steps} steps in {time.monotonic() - start:.0f} s; last 20 episodes: "
          f"return {np.mean(returns[-20:]):.2f}, length {np.mean(lengths[-20:]):.1f}")
    layers = [m for m in model.q_net.q_net if isinstance(m, torch.nn.Linear)]
    weights = {f"w{k}": layer.weight.detach().numpy().astype(np.float32)
               for k, layer in enumerate(layers)}
    biases = {f"b{k}": layer.bias.detach().numpy().astype(np.float32)
              for k, layer in enumerate(layers)}
    observations, actions = [], []
    for seed in REFERENCE_SEEDS:
        plain = gym.make(args.env)
        obs, _ = plain.reset(seed=seed)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            observations.append(np.asarray(obs, dtype=np.float32))
            actions.append(int(action))
            obs, _, terminated, truncated, _ = plain.step(action)
            done = terminated or truncated
    out = LEARNED / name
    np.savez_compressed(out, **weights, **biases, observations=np.array(observations),
                        actions=np.array(actions), steps=steps, seed=args.seed,
                        returns=np.array(returns, dtype=np.float32),
                        lengths=np.array(lengths, dtype=np.int32))
    print(f"wrote {out} ({len(actions)} reference steps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
