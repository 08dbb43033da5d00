"""Which highway-env envs the drivers take, read from gymnasium's registry at run time.

Every id the installed highway-env registers is either driven or refused with a reason. An env
is known by its class, not its id: the connected-lane twins (merge-v1, exit-v1, ...) and the
generic and continuous variants subclass the env they vary, so what the project knows of
`RoundaboutEnv` (a destination, `route.ENV_DESTINATIONS`) or `TwoWayEnv` (an oncoming lane)
holds for them too (`is_a`).
"""

from __future__ import annotations

import functools

import gymnasium as gym

from apf_highway.errors import UsageError

REFUSED = {
    "ParkingEnv": "a parking lot: the ego parks at a goal pose, there are no lanes to drive "
                  "along",
    "LaneKeepingEnv": "one car tracking a lane with its own observation and dynamics, no "
                      "traffic",
}
"""Env classes the drivers cannot drive -> why (an env is refused when any class of its MRO
is here)."""


ROUTE_CLASSES = ("RoundaboutEnv", "IntersectionEnv", "UTurnEnv")
"""Env classes whose ego drives a route (`route.plan`: they have a destination)."""


@functools.cache
def env_class(env_id: str) -> type:
    """The class gymnasium's registry names for `env_id`; UsageError when it names none."""
    import highway_env  # noqa: F401  (registers its envs)

    try:
        entry = gym.spec(env_id).entry_point
    except gym.error.Error:
        raise UsageError(f"unknown env {env_id!r}; valid: {', '.join(driving_envs())}") from None
    module, name = entry.split(":")
    return getattr(__import__(module, fromlist=[name]), name)


def is_a(env_id: str, class_name: str) -> bool:
    """Whether `env_id`'s class is, or derives from, highway-env's `class_name`."""
    return any(c.__name__ == class_name for c in env_class(env_id).__mro__)


def has_route(env_id: str) -> bool:
    """Whether `env_id`'s ego drives a route (`ROUTE_CLASSES`)."""
    return any(is_a(env_id, name) for name in ROUTE_CLASSES)


def refusal(env_id: str) -> str | None:
    """Why the drivers cannot drive `env_id` (`REFUSED`), or None."""
    return next((REFUSED[c.__name__] for c in env_class(env_id).__mro__
                 if c.__name__ in REFUSED), None)


@functools.cache
def highway_env_ids() -> tuple[str, ...]:
    """Every env id the installed highway-env registers, in the registry's order."""
    import highway_env  # noqa: F401

    return tuple(k for k, spec in gym.registry.items()
                 if isinstance(spec.entry_point, str) and spec.entry_point.startswith(
                     "highway_env."))


def twin_of(env_id: str) -> str | None:
    """The older id of a connected-lane twin (exit-v1 -> exit-v0: the class that
    `ConnectedLaneNeighboursMixin` is mixed into), or None for an env that is no twin."""
    mro = env_class(env_id).__mro__
    names = [c.__name__ for c in mro]
    if "ConnectedLaneNeighboursMixin" not in names:
        return None
    base = mro[names.index("ConnectedLaneNeighboursMixin") + 1]
    return next((e for e in highway_env_ids() if env_class(e) is base), None)


def driving_envs() -> tuple[str, ...]:
    """The ids of `highway_env_ids` the drivers take (none refused)."""
    return tuple(e for e in highway_env_ids() if refusal(e) is None)


def check_env(env_id: str) -> None:
    """UsageError (one line) for an id that is not highway-env's or is refused (the reason)."""
    if env_id not in highway_env_ids():
        raise UsageError(f"unknown env {env_id!r}; valid: {', '.join(driving_envs())}")
    reason = refusal(env_id)
    if reason is not None:
        raise UsageError(f"env {env_id!r} cannot be driven here: {reason}")
