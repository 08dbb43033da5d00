"""Learned baselines, run with numpy (no torch needed): `sb3-dqn`, a DQN trained with
highway-env's own stable-baselines3 recipe on highway-fast-v0
(experiments/training/train_highway_dqn.py writes `highway_fast_dqn.npz` beside this file).

Its Q-network is stable-baselines3's MlpPolicy: the observation flattened (highway-env's default
Kinematics: 5 vehicles x presence, x, y, vx, vy, normalised), two layers of 256 with ReLU, one
Q-value per DiscreteMetaAction; the driver takes the greedy action, as `predict(...,
deterministic=True)` does.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from apf_highway.errors import UsageError

WEIGHTS = "highway_fast_dqn.npz"
DQN_ENVS = ("highway-fast-v0", "highway-v0")
"""The envs `sb3-dqn` drives: the one it was trained on and its slower twin (the same road,
observation and actions)."""


def load_weights(name: str = WEIGHTS) -> dict[str, np.ndarray]:
    """The stored arrays of a trained network (weights w0.., biases b0.., reference
    observations and actions, the training's episode returns and lengths)."""
    path = resources.files("apf_highway.learned").joinpath(name)
    with path.open("rb") as fh, np.load(fh) as data:
        return {key: data[key] for key in data.files}


class LearnedDQN:
    """The `sb3-dqn` driver: the stored Q-network's greedy action each policy step."""

    name = "sb3-dqn"

    def __init__(self, arrays: dict[str, np.ndarray] | None = None) -> None:
        arrays = arrays if arrays is not None else load_weights()
        n = sum(1 for key in arrays if key.startswith("w"))
        self.layers = [(arrays[f"w{k}"].astype(np.float64), arrays[f"b{k}"].astype(np.float64))
                       for k in range(n)]

    def env_config(self, env_id: str) -> dict:
        """highway-env's own default observation, action and policy frequency of `env_id` (what
        the network was trained on); UsageError off `DQN_ENVS`."""
        check_env(self.name, env_id)
        from apf_highway.highway import default_config

        config = default_config(env_id)
        return {key: config[key] for key in ("observation", "action", "policy_frequency")}

    def reset(self, env) -> None:
        """Nothing to reset: the policy has no state."""

    def q_values(self, obs) -> np.ndarray:
        """The Q-value of each action for one observation."""
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        for k, (w, b) in enumerate(self.layers):
            x = w @ x + b
            if k < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return x

    def act(self, obs) -> int:
        """The greedy action (an index of DiscreteMetaAction's actions)."""
        return int(np.argmax(self.q_values(obs)))


LEARNED_ENVS = {"sb3-dqn": DQN_ENVS}
"""Learned built-in drivers -> the envs they were trained for."""


def check_env(name: str, env_id: str) -> None:
    """UsageError, one line, for a learned driver on an env it was not trained for."""
    envs = LEARNED_ENVS.get(name)
    if envs is not None and env_id not in envs:
        raise UsageError(f"{name} drives {', '.join(envs)} only (its training's road, "
                         f"observation and actions), not {env_id}")
