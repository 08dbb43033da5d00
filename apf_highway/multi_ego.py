"""Several egos at once: on a multi-ego env (intersection-multi-agent-*) each controlled car is
driven by a driver of its own, all of the same controller.

highway-env's multi-agent envs observe and act through tuples (`MultiAgentObservation`,
`MultiAgentAction`), one item per controlled car. `MultiEgo` asks for those tuples around the
single-ego observation and action its drivers ask for, and hands each driver a view of the env
(`ego_view`) in which that car is the ego: `vehicle`, `action_type`, `observation_type` and
the config's observation, action and destination are that car's, everything else is the env's
own. So a driver written for one ego (an APF shape, `idm-mobil`) drives any of them unchanged.
"""

from __future__ import annotations

import functools

import numpy as np

from apf_highway import envs

MULTI_EGO_CLASS = "MultiAgentIntersectionEnv"
"""highway-env's env class with several controlled cars."""


def is_multi_ego(env_id: str) -> bool:
    """Whether `env_id` controls several cars (`MULTI_EGO_CLASS` or a subclass)."""
    return envs.is_a(env_id, MULTI_EGO_CLASS)


@functools.cache
def _view_class(base: type, index: int) -> type:
    """A subclass of the env class `base` whose ego is its `index`-th controlled car."""

    def vehicle(self):
        return self.controlled_vehicles[index]

    def action_type(self):
        return self.__dict__["action_type"].agents_action_types[index]

    def observation_type(self):
        return self.__dict__["observation_type"].agents_observation_types[index]

    def config(self):
        own = self.__dict__["config"]
        route = getattr(vehicle(self), "route", None) or []
        return {**own, "observation": own["observation"]["observation_config"],
                "action": own["action"]["action_config"],
                "destination": route[-1][1] if route else own.get("destination")}

    members = {name: property(f) for name, f in (
        ("vehicle", vehicle), ("action_type", action_type),
        ("observation_type", observation_type), ("config", config))}
    return type(f"{base.__name__}Ego{index}", (base,), {**members, "ego_index": index})


class _EnvOf:
    """The `env.unwrapped` a driver's `reset` reads."""

    def __init__(self, core) -> None:
        self.unwrapped = core


def ego_view(core, index: int):
    """The env `core` seen by its `index`-th controlled car: an object of a subclass of its
    class that shares its attributes (the same `__dict__`, so the road, the time and the cars
    are live), with that car's vehicle, action and observation types and config."""
    view = object.__new__(_view_class(type(core), index))
    view.__dict__ = core.__dict__
    return view


class MultiEgo:
    """One driver per controlled car (`make()` for each), all of one controller."""

    def __init__(self, make) -> None:
        self.make = make
        self.first = make()  # the name and the config every driver shares
        self.drivers: list = []
        self.views: list = []

    @property
    def name(self) -> str:
        return self.first.name

    def env_config(self, env_id: str) -> dict:
        """The single-ego driver's config with its observation and action as the items of
        highway-env's multi-agent tuples."""
        own = self.first.env_config(env_id)
        return {**own, "observation": {"type": "MultiAgentObservation",
                                       "observation_config": own["observation"]},
                "action": {"type": "MultiAgentAction", "action_config": own["action"]}}

    def reset(self, env) -> None:
        core = env.unwrapped
        self.views = [ego_view(core, i) for i in range(len(core.controlled_vehicles))]
        self.drivers = [self.first, *(self.make() for _ in self.views[1:])]
        for driver, view in zip(self.drivers, self.views, strict=True):
            driver.reset(_EnvOf(view))

    def act(self, obs) -> tuple:
        return tuple(np.asarray(driver.act(o)) for driver, o in zip(self.drivers, obs,
                                                                    strict=True))
