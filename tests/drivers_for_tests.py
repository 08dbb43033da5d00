"""Drivers of the tests' own, imported by name (`--controllers drivers_for_tests:...`) as a user's
driver would be."""

import numpy as np


class KeepLane:
    """Holds its lane and its speed on highway-env's own discrete actions (IDLE), with
    highway-env's default Kinematics observation: a driver that is not an APF."""

    name = "keep-lane"

    def env_config(self, env_id: str) -> dict:
        return {"observation": {"type": "Kinematics"},
                "action": {"type": "DiscreteMetaAction"}}

    def reset(self, env) -> None:
        self.steps = 0

    def act(self, obs) -> int:
        self.steps += 1
        assert np.asarray(obs).shape == (5, 5)  # highway-env's default observation, as asked
        return 1  # DiscreteMetaAction's IDLE


def make_keep_lane() -> KeepLane:
    """A factory, as `pkg.module:attr` may name one."""
    return KeepLane()


class NoAct:
    """Not a driver: it cannot act."""

    name = "no-act"

    def env_config(self, env_id: str) -> dict:
        return {}

    def reset(self, env) -> None: ...


class WrongAction(KeepLane):
    """Acts outside the action space: `action` is what it returns."""

    name = "wrong-action"
    action = (1, 2)

    def act(self, obs):
        return self.action


def make_nan_action() -> WrongAction:
    driver = WrongAction()
    driver.env_config = lambda env_id: {"action": {"type": "ContinuousAction"}}
    driver.action = np.array([np.nan, 0.0], dtype=np.float32)
    return driver
