"""Run one episode: env + driver + seed -> metrics. A plain documented function."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from apf_highway import multi_ego, route
from apf_highway.controller import APFController
from apf_highway.driver import built_in_names, make_driver
from apf_highway.errors import UsageError
from apf_highway.metrics import EpisodeMetrics, MetricsRecorder
from apf_highway.params import Params

CONTROLLERS = built_in_names()
"""The built-in controller names (any other driver: `driver.import_driver`)."""


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that determines an episode (timing aside)."""

    env: str
    controller: str
    seed: int
    density: float | None = None
    params: Params = Params()
    env_config: dict = field(default_factory=dict)
    """Further highway-env config keys (`highway.check_env_config`)."""
    stock_sim: bool = False
    """Run highway-env's own road instead of `fast_road.FastRoad` (the same results, slower)."""


def run_episode(spec: EpisodeSpec, render: bool = False,
                on_frame: Callable | None = None) -> EpisodeMetrics | list[EpisodeMetrics]:
    """Drive one episode to its end (crash or time limit) and return its metrics: on a
    multi-ego env (`multi_ego.is_multi_ego`) a list, one per controlled car, each driven by a
    driver of its own (`multi_ego.MultiEgo`).

    The seed flows through `env.reset(seed=...)`. With `render`, `on_frame(env, driver)` is called
    after reset and after every step (every simulation frame: policy = simulation frequency).
    """
    env, driver = open_episode(spec, render)
    try:
        obs, _ = env.reset(seed=spec.seed)
        return drive(env, driver, obs, on_frame)
    finally:
        env.close()


def open_episode(spec: EpisodeSpec, render: bool = False) -> tuple:
    """The (env, driver) an episode runs with, the env not reset yet: the spec's driver (on a
    multi-ego env a `multi_ego.MultiEgo` of them) and an env with the observation and action
    it asks for (`Driver.env_config`). Tools that rerun a stored episode open it here too."""
    from apf_highway.highway import make_env

    if multi_ego.is_multi_ego(spec.env):
        driver = multi_ego.MultiEgo(lambda: make_driver(spec.controller, spec.params))
    else:
        driver = make_driver(spec.controller, spec.params)
    env = make_env(spec.env, density=spec.density, render=render, env_config=spec.env_config,
                   stock_sim=spec.stock_sim, driver_config=driver.env_config(spec.env))
    return env, driver


def drive(env, driver, obs, on_frame: Callable | None = None
          ) -> EpisodeMetrics | list[EpisodeMetrics]:
    """Reset `driver` on the (already reset) env and step until the episode ends; an action
    outside the env's action space (a wrong shape, a non-finite value) is a UsageError. A
    `multi_ego.MultiEgo` driver gets a list of metrics, one per ego (each with its share of
    the drivers' time)."""
    driver.reset(env)
    core = env.unwrapped
    several = isinstance(driver, multi_ego.MultiEgo)
    views = driver.views if several else [core]  # the env as each ego sees it
    recorders = [MetricsRecorder(1.0 / view.config["policy_frequency"], route.plan(view),
                                 route.arrival_test(view), route.off_route_roads(view))
                 for view in views]
    if on_frame:
        on_frame(env, driver)
    done = False
    while not done:
        t0 = time.perf_counter()
        action = driver.act(obs)
        t1 = time.perf_counter()
        if not env.action_space.contains(action):
            raise UsageError(f"{driver.name}'s act returned {action!r}, not an action of "
                             f"{env.action_space} (t = {core.time:.2f} s)")
        obs, _, terminated, truncated, _ = env.step(action)
        t2 = time.perf_counter()
        for view, recorder in zip(views, recorders, strict=True):
            recorder.update(view, (t1 - t0) / len(views), t2 - t1)
        if on_frame:
            on_frame(env, driver)
        done = terminated or truncated
    results = [recorder.result() for recorder in recorders]
    return results if several else results[0]


def drive_staged(env_id: str, ego: tuple, cars: list, shape: str, env_config: dict | None = None,
                 seconds: float = 10.0, params: Params | None = None) -> tuple[bool, float, float]:
    """Drive a staged route scene (`highway.staged_route_scene`) with one APF shape for up to
    `seconds` [s] (the episode's duration): (crashed, the ego's lowest speed [m/s], its progress
    along the route [m])."""
    from apf_highway.highway import staged_route_scene

    env, obs = staged_route_scene(env_id, ego, cars, {**(env_config or {}), "duration": seconds})
    seen: list[tuple[float, float]] = []  # (speed, s along the route) at every frame

    def on_frame(env, driver) -> None:
        vehicle = env.unwrapped.vehicle
        seen.append((float(vehicle.speed), driver.route.coords(vehicle.position)[0]))

    try:
        metrics = drive(env, APFController(shape, params), obs, on_frame)
    finally:
        env.close()
    speeds, s = zip(*seen, strict=True)
    return metrics.crashed, min(speeds), s[-1] - s[0]


def step_times(env_id: str, seed: int, shape: str, params: Params | None = None) -> list[float]:
    """Wall time of every policy step of one episode [s] (the first, which builds the scene's
    caches, left out), with `params` (default: the defaults)."""
    from apf_highway.highway import make_env

    env = make_env(env_id)
    obs, _ = env.reset(seed=seed)
    driver = APFController(shape, params)
    driver.reset(env)
    times, done = [], False
    while not done:
        t0 = time.perf_counter()
        action = driver.act(obs)
        times.append(time.perf_counter() - t0)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()
    return times[1:]
