"""Learned baselines, run with numpy (no torch needed): `sb3-dqn`, a DQN per road trained with
stable-baselines3 on the env's own default observation and actions
(experiments/training/train_dqn.py writes the networks beside this file): highway-env's own
recipe on highway-fast-v0 (`highway_fast_dqn.npz`, also driving highway-v0, the same road), and
on intersection-v0 (`intersection_dqn.npz`).

Each Q-network is stable-baselines3's MlpPolicy: the observation flattened (highway-env's default
Kinematics: on the highway 5 vehicles x presence, x, y, vx, vy; at the intersection 15 vehicles
x those and cos_h, sin_h), two layers of 256 with ReLU, one Q-value per DiscreteMetaAction; the
driver takes the greedy action, as `predict(..., deterministic=True)` does.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from apf_highway.errors import UsageError

NETWORKS = {"highway-fast-v0": "highway_fast_dqn.npz", "highway-v0": "highway_fast_dqn.npz",
            "intersection-v0": "intersection_dqn.npz"}
"""The envs `sb3-dqn` drives -> its network's file: each env's own, highway-v0 the highway's
(the same road, observation and actions as highway-fast-v0, at 15 Hz simulation)."""
DQN_ENVS = tuple(NETWORKS)
WEIGHTS = NETWORKS["highway-fast-v0"]


def load_weights(name: str = WEIGHTS) -> dict[str, np.ndarray]:
    """The stored arrays of a trained network (weights w0.., biases b0.., reference
    observations and actions, the training's episode returns and lengths)."""
    path = resources.files("apf_highway.learned").joinpath(name)
    with path.open("rb") as fh, np.load(fh) as data:
        return {key: data[key] for key in data.files}


class LearnedDQN:
    """The `sb3-dqn` driver: the greedy action of the env's stored Q-network each policy
    step."""

    name = "sb3-dqn"

    def __init__(self, arrays: dict[str, np.ndarray] | None = None) -> None:
        """arrays: a network's stored arrays (`load_weights`); None: the env's own network,
        loaded by `env_config` or `reset`."""
        self.layers = _layers(arrays) if arrays is not None else None

    def env_config(self, env_id: str) -> dict:
        """highway-env's own default observation, action and policy frequency of `env_id` (what
        the network was trained on), its network loaded; UsageError off `DQN_ENVS`."""
        check_env(self.name, env_id)
        from apf_highway.highway import default_config

        if self.layers is None:
            self.layers = _layers(load_weights(NETWORKS[env_id]))
        config = default_config(env_id)
        return {key: config[key] for key in ("observation", "action", "policy_frequency")}

    def reset(self, env) -> None:
        """The env's network, if none is loaded yet (the policy has no other state)."""
        if self.layers is None:
            self.env_config(env.unwrapped.spec.id)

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


def _layers(arrays: dict[str, np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(weight, bias) of each layer of a stored network, in float64."""
    n = sum(1 for key in arrays if key.startswith("w"))
    return [(arrays[f"w{k}"].astype(np.float64), arrays[f"b{k}"].astype(np.float64))
            for k in range(n)]


LEARNED_ENVS = {"sb3-dqn": DQN_ENVS}
"""Learned built-in drivers -> the envs they were trained for."""


def check_env(name: str, env_id: str) -> None:
    """UsageError, one line, for a learned driver on an env it was not trained for."""
    envs = LEARNED_ENVS.get(name)
    if envs is not None and env_id not in envs:
        raise UsageError(f"{name} drives {', '.join(envs)} only (the roads, "
                         f"observations and actions it was trained on), not {env_id}")
